"""The stepping planner's configuration section (``footstep``), used with
``ControllerConfig.footstep_adjustment``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from biped_gym.controllers.config_base import (
    Pair,
    Section,
    check_bool,
    check_array,
    check_num,
    check_pair,
    config_error,
)

__all__ = ["FootstepConfig"]


@dataclass(kw_only=True)
class FootstepConfig(Section):
    """The reactive stepping planner (``footstep``; on with ``footstep_adjustment``): step
    location and timing re-planned from the measured DCM (see ``stepping.py``)."""

    KEY: ClassVar[str] = "footstep"

    #: foothold x relative to the stance foot [m], -1 <= a < b <= 1 (leg reach)
    reach_x_m: Pair = (-0.3, 0.5)
    #: lateral distance between the feet [m], 0 <= a < b <= 1 (no crossing; leg reach)
    width_m: Pair = (0.12, 0.4)
    leg_reach_m: float = 0.3  #: foothold within this of the CoM at touch-down (x, y) [m]
    min_swing_s: float = 0.2  #: shortest lift-off to touch-down [s], (0, 2]
    max_swing_s: float = 0.8  #: longest lift-off to touch-down [s], >= min_swing_s
    min_remaining_s: float = 0.1  #: a swing's touch-down is not moved closer than this [s]
    #: DCM error [m] (forward, backward, sideways) past which a step is re-planned: inside
    #: it the paper's controller recovers (ankle and hip; the push map's limits), each >= 0
    trigger_m: tuple[float, float, float] = (0.1, 0.07, 0.04)
    cop_margin_m: float = 0.03  #: ankle CoP kept this far inside the sole [m], [0, 0.1]
    dcm_filter_s: float = 0.02  #: time constant of the measured DCM's low-pass [s], [0, 1]
    #: the walk's own DCM error at each phase of a step (its periodic lag behind the plan,
    #: learned from the undisturbed steps before as error / plan speed) is left out of the
    #: error the planner answers; the share of each phase's new lag learned per step,
    #: [0, 1]; 0: off (the whole error)
    gait_error_rate: float = 0.5
    #: the share of a walk's DCM error its steps answer, (0, 1]: the paper's controller's
    #: ankle and hip strategies take the rest (they act on the same error; stands in for a
    #: model of that closed loop's DCM feedback); a recovery from standing answers it all
    error_share: float = 0.7
    w_step: float = 1.0  #: cost of moving this step's foothold [1/m^2], > 0
    w_next: float = 1.0  #: cost of moving the next foothold [1/m^2], > 0
    w_time: float = 0.002  #: cost of (exp(omega T) - nominal)^2 [-], > 0
    #: cost of a walk's capture residual [1/m^2], > 0 (1: a centimetre of it costs as much
    #: as a centimetre of foothold change; as error_share, the paper's controller acts on
    #: what is left)
    w_capture: float = 1.0
    #: the same for a recovery from standing, > 0: its steps must capture (their trigger is
    #: the CoP's reach, the ankle has nothing left)
    w_capture_stand: float = 1000.0
    w_cop: float = 0.1  #: cost of the CoP offset held to touch-down (ankle) [1/m^2], > 0
    #: a re-plan is written when the solution moves a foothold or touch-down this much
    replan_tol: Pair = (0.01, 0.01)  #: ([m], [s]), each > 0
    #: later footholds move back toward the walk's original ones by this per step [m],
    #: [0, 1]; 0: they keep the re-planned offset (the walk goes on from where it was moved,
    #: at its stride and direction, and added strides finish its distance)
    return_per_step_m: float = 0.0
    #: the roll gains (kp [1/s^2], kd [1/s]) the base task yields to under a push at slow
    #: gaits, blended to ``qp.gains``'s over ``qp.base_gain_schedule_mps`` as the stiff task
    #: is, each >= 0: with Table 2's (10, 3.2) the torso rolls with a side push, which a step
    #: answers here; None (default): ``qp.gains``'s. (50, 14.1) walks 68 of the 88 side
    #: cells of the push grid against 54, and the paper's push on 9 of 10 seeds (10) and the
    #: standing forward push on 6 (9)
    relaxed_roll_gains: Pair | None = None
    #: a swing foot that meets an obstacle while it rises (its F/T reads a loaded sole's
    #: force, ``touchdown.force_n``, above the least since its lift-off, ``uneven_cop.step_m``
    #: or more above the ground it left, before ``touchdown.early_swing_frac``) is lifted by
    #: the gait's swing height from where it is and held there before it moves on (a riser
    #: the plan does not know); False: the swing goes on as planned
    obstacle_lift: bool = True
    #: step offsets from outside (residual RL, ``set_step_target``) act only on a walk
    #: this planner has answered a disturbance on (a step QP re-plan or a recovery from
    #: standing) within the last two step periods, its own window for a disturbed walk (the
    #: walk's error is learned again after it); False (default): they always act
    offsets_when_disturbed: bool = False

    def validate(self) -> None:
        k = self._k
        check_pair(self.reach_x_m, k("reach_x_m"), -1.0, 1.0)
        check_pair(self.width_m, k("width_m"), 0.0, 1.0)
        check_num(self.leg_reach_m, k("leg_reach_m"), 0.0, 1.0, lo_open=True)
        check_num(self.min_swing_s, k("min_swing_s"), 0.0, 2.0, lo_open=True)
        check_num(self.max_swing_s, k("max_swing_s"), float(self.min_swing_s), 5.0)
        check_num(self.min_remaining_s, k("min_remaining_s"), 0.0, 1.0)
        check_num(self.cop_margin_m, k("cop_margin_m"), 0.0, 0.1)
        check_array(self.trigger_m, k("trigger_m"), 3)
        check_num(self.dcm_filter_s, k("dcm_filter_s"), 0.0, 1.0)
        check_num(self.gait_error_rate, k("gait_error_rate"), 0.0, 1.0)
        check_num(self.error_share, k("error_share"), 0.0, 1.0, lo_open=True)
        for name in ("w_step", "w_next", "w_time", "w_capture", "w_capture_stand", "w_cop"):
            check_num(getattr(self, name), k(name), 0.0, lo_open=True)
        check_pair(self.replan_tol, k("replan_tol"), 0.0, 1.0, strict=False)
        if min(float(x) for x in self.replan_tol) <= 0.0:
            raise config_error(k("replan_tol"), "(m, s), each in (0, 1]", self.replan_tol)
        check_num(self.return_per_step_m, k("return_per_step_m"), 0.0, 1.0)
        check_bool(self.obstacle_lift, k("obstacle_lift"))
        check_bool(self.offsets_when_disturbed, k("offsets_when_disturbed"))
        if self.relaxed_roll_gains is not None:
            check_array(self.relaxed_roll_gains, k("relaxed_roll_gains"), 2)
