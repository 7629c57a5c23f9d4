"""The paper's two-level controller for one robot, as a pipeline of stages.

Each 1 ms tick runs, in this order (each stage documents what it reads and writes):

1. :class:`StateEstimator`: observation -> base/joint state, sole poses, wrenches, ZMP;
2. :class:`~biped_gym.controllers.planner.GaitPlanner`: the walk plan (made once per
   episode from the command), or with ``footstep_adjustment``
   :class:`~biped_gym.controllers.stepping.SteppingPlanner` (footholds and step timing
   re-planned per tick from the measured DCM);
3. :class:`~biped_gym.controllers.reference.ReferenceStage`: plan sample -> the QP's
   references (ground and slope following, touch-down rules, arm swing);
4. :mod:`~biped_gym.controllers.adaptations`: the QP's parameters adapted to the sensors
   (yielding base task, ankle settle, uneven-ground CoP range);
5. :class:`~biped_gym.controllers.zmp_stage.ZmpStage`: ZMP MPC CoM offsets, desired CoP;
6. :class:`WholeBodyQP`: the whole-body QP -> joint torques;
7. :func:`~biped_gym.controllers.diagnostics.finish_tick`: normalised torques, diagnostics.

The plan assumes flat ground (Kajita preview control, offline as in the paper).

Where later work plugs in: a different planner stage (footholds, step timing) is passed
as ``WBCController(config, planner=...)``; offsets on the references (CoM, feet, arms,
torso ``ref.base_rot``) belong right after :meth:`ReferenceStage.step`, before the ZMP
stage adds the MPC's CoM offsets: :class:`~.reference_offsets.ReferenceOffsets` (``offsets``,
CoM x/y and torso pitch/roll, set by ``WBCPolicy.set_reference_offsets``) plugs in there;
the next touch-down's foothold and time offsets go to the stepping planner itself
(``WBCPolicy.set_step_offsets``).
"""

from __future__ import annotations

import copy
import dataclasses
import time
from collections.abc import Mapping

import numpy as np

from biped_gym import robot
from biped_gym._jit import bind
from biped_gym.controllers.adaptations import AnkleSettle, BaseRelax, UnevenCop, scheduled_gains
from biped_gym.controllers.config import STIFF_SLOW_BASE, ControllerConfig, WbcGains
from biped_gym.controllers.diagnostics import (
    DIAG_ROWS,
    NOW_K,
    NOW_ROW,
    NOW_SOLVE_S,
    NOW_T,
    TIMING_KEYS,
    TickLog,
    finish_tick,
    new_diagnostics,
)
from biped_gym.controllers.dynamics import RobotDynamics
from biped_gym.controllers.estimator import StateEstimator
from biped_gym.controllers.gait import WalkPlan
from biped_gym.controllers.planner import GaitPlanner
from biped_gym.controllers.reference import ReferenceStage
from biped_gym.controllers.reference_offsets import ReferenceOffsets
from biped_gym.controllers.sensor_guard import (
    LOG_ROWS_MAX,
    OBS_DIM,
    grow_log,
    guard_tick,
    new_guard_state,
)
from biped_gym.controllers.stepping import SteppingPlanner
from biped_gym.controllers.wbc import WbcReference, WholeBodyQP
from biped_gym.controllers.zmp_mpc import ZmpMpc
from biped_gym.controllers.zmp_stage import ZmpStage

__all__ = ["STIFF_SLOW_BASE", "TIMING_KEYS", "ControllerConfig", "WBCController"]

_perf_counter = time.perf_counter  #: the stage stamps' clock (one lookup per tick)


class WBCController:
    """Stateful controller for one robot (one environment index): the stages in order."""

    def __init__(
        self, config: ControllerConfig | None = None, planner: GaitPlanner | None = None
    ) -> None:
        # planner: the planner stage (default: GaitPlanner of the config's gait rules)
        self.cfg = config or ControllerConfig()
        cfg = self.cfg
        self.dyn = RobotDynamics()
        # the estimator runs at the controller's period (dt is defined once, at the top)
        self.est = StateEstimator(self.dyn, dataclasses.replace(cfg.estimator, dt=cfg.dt))
        qp = cfg.qp
        # the QP's own copies: the config is never changed (WholeBodyQP.set_friction would)
        self.qp = WholeBodyQP(
            self.dyn,
            gains=copy.deepcopy(qp.gains),
            limits=copy.deepcopy(qp.limits),
            solver=cfg.qp_solver,
        )
        self._gains = self.qp.gains  # qp.gains (Table 2), the QP's copy
        self.tau_max = self.qp.tau_max
        self.ref = WbcReference()
        ad = cfg.adaptations
        if planner is None:
            planner = SteppingPlanner(cfg) if cfg.footstep_adjustment else GaitPlanner(cfg)
        self.planner = planner
        self.reference = ReferenceStage(cfg, self.ref)
        # offsets on the CoM / torso references (residual RL); inactive unless set
        self.offsets = ReferenceOffsets(cfg.dt)
        self.base_relax = BaseRelax(ad.base_relax, self.qp, cfg.dt)
        self.ankle_settle = AnkleSettle(ad.ankle_settle, self.qp)
        self.uneven_cop = UnevenCop(
            ad.uneven_cop, self.qp, cfg.dt, cfg.touchdown.force_n, qp.base_gain_schedule_mps
        )
        self.zmp = ZmpStage(cfg.mpc, cfg.dt, self.ref, follow_feet=cfg.footstep_adjustment)
        self.action = np.zeros(robot.N_JOINTS, dtype=np.float32)
        self.n_ticks = 0
        self.n_qp_failures = 0
        self.n_step_errors = 0  # ticks whose step raised (the last torques held), this episode
        self.last_step_error = ""
        self._timing_sum = np.zeros(len(TIMING_KEYS))
        self._stamps = np.zeros(5)
        self._diag_f = np.zeros((0, 0))
        self.diag: dict[str, np.ndarray] = {}
        self._now = np.zeros(4)  # finish_tick's per-tick scalars (NOW_*)
        self._log_plan: WalkPlan | None = None
        # per-tick sensor validation (sensor_guard), bound to a flat observation's type
        self.guard = new_guard_state(cfg.dt, self.dyn.total_mass)
        self._guard_tick = bind(guard_tick, np.zeros(OBS_DIM), self.guard, False)

    def check(self, obs: np.ndarray, force_reset: bool) -> int:
        """Validate the flat observation ``obs`` in place (see :mod:`.sensor_guard`); bit 0:
        reset before this tick, bit 1: a reading held too long (send no torque), bit 3: the
        clock's first step is not dt (bit 2, a full log, is handled here)."""
        flags = int(self._guard_tick(obs, self.guard, force_reset))
        if flags & 4:  # the raw-observation log is full: double it (rare)
            row = int(self.guard.counts[1]) - 1
            self.guard = grow_log(self.guard, row + 1)
            self.guard.log[row] = self.guard.raw
        return flags

    def observation_log(self) -> np.ndarray:
        """This episode's observations as they came (the ticks a replay repeats); a copy."""
        return self.guard.log[: int(self.guard.counts[1])].copy()

    # ------------------------------------------------- stage state, by name
    @property
    def plan(self) -> WalkPlan | None:
        """The walk plan being followed (``None``: reset at the next observation)."""
        return self.planner.plan

    @plan.setter
    def plan(self, plan: WalkPlan | None) -> None:
        self.planner.plan = plan

    @property
    def mpc(self) -> ZmpMpc | None:
        """The ZMP MPC (``None`` with ``mpc_enabled`` false or before the first reset)."""
        return self.zmp.mpc

    @property
    def n_mpc_failures(self) -> int:
        """MPC solves that did not return "ok" this episode."""
        return self.zmp.n_failures

    @property
    def n_step_adjustments(self) -> int:
        """Footstep adjustments this episode."""
        return self.planner.n_step_adjustments

    @property
    def n_stand_recoveries(self) -> int:
        """Recoveries from standing (a step and a closing step added) this episode."""
        return self.planner.n_stand_recoveries

    @property
    def n_walk_extensions(self) -> int:
        """Strides added to a disturbed walk to finish its distance this episode."""
        return self.planner.n_walk_extensions

    @property
    def n_obstacle_lifts(self) -> int:
        """Swings lifted over an obstacle the swing foot met this episode."""
        return self.planner.n_obstacle_lifts

    @property
    def step_adjustments(self) -> list[tuple[float, int, float, float]]:
        """(t [s], step index, dx [m], dy [m]) of each footstep adjustment this episode."""
        return self.planner.step_adjustments

    @property
    def n_base_relax(self) -> int:
        """Times the base task yielded to a disturbance this episode."""
        return self.base_relax.n_events

    @property
    def n_uneven(self) -> int:
        """Times the uneven-ground CoP range was switched on this episode."""
        return self.uneven_cop.n_events

    @property
    def timing(self) -> dict[str, float]:
        """Summed wall time [s] of each stage since the episode began (keys TIMING_KEYS)."""
        return {k: float(v) for k, v in zip(TIMING_KEYS, self._timing_sum, strict=True)}

    def _relaxed_gains(self, speed: float) -> WbcGains:
        """The base task :class:`BaseRelax` yields to under a push: ``qp.gains``'s; with
        stepping on, its roll gains ``footstep.relaxed_roll_gains`` at slow gaits, scheduled
        to ``qp.gains``'s as the stiff task is (a step answers a side push, so the torso
        need not roll with it)."""
        g, rg = self._gains, self.cfg.footstep.relaxed_roll_gains
        if not self.cfg.footstep_adjustment or rg is None:
            return g
        kp, kd = g.kp_base.copy(), g.kd_base.copy()
        kp[0], kd[0] = (float(x) for x in rg)
        q = self.cfg.qp
        return scheduled_gains(g, (g.w_base, kp, kd), q.base_gain_schedule_mps, speed)

    # ------------------------------------------------------------------ reset
    def reset(self, obs: Mapping[str, np.ndarray]) -> None:
        """Start a new episode from its first observation (every stage's ``reset``)."""
        cfg, est = self.cfg, self.est
        est.reset(obs)
        self.dyn.update(est.q, est.v)
        speed = float(obs["command"][0])
        # the base task of this gait's speed (stiff when slow), relaxing toward qp.gains's
        q = cfg.qp
        self.qp.gains = scheduled_gains(
            self._gains, q.slow_base_gains, q.base_gain_schedule_mps, speed
        )
        self.qp.refresh()
        self.base_relax.reset(self._relaxed_gains(speed))
        self.uneven_cop.reset(speed)
        plan = self.planner.reset(obs["command"], est, self.dyn)
        self.reference.reset(plan, self.planner.contact_ramp, est, obs["joint_pos"][10:12])
        self.offsets.reset(self.ref.base_rot)
        self.zmp.reset(plan)
        self.ankle_settle.reset()
        self.n_ticks = 0
        self.n_qp_failures = 0
        self.n_step_errors = 0
        self.last_step_error = ""
        self._timing_sum[:] = 0.0
        # Float diagnostics share one packed (rows, DIAG_WIDTH) array written by a kernel;
        # the dict holds views of its columns. Rows are plan samples: the first DIAG_ROWS
        # now, more as the episode reaches them (so a long plan costs memory as it runs).
        self._diag_f, self.diag = new_diagnostics(min(plan.n, DIAG_ROWS))
        # the log holds the planned episode (up to LOG_ROWS_MAX rows; longer ones double it)
        self.guard = grow_log(self.guard, min(plan.n + 1, LOG_ROWS_MAX))
        self._dx_log = self.diag["mpc_dx"]
        self._qp_ok_log, self._qp_iter_log = self.diag["qp_ok"], self.diag["qp_iter"]
        self._bind_log(plan)

    def _grow_diagnostics(self, rows: int, plan: WalkPlan) -> None:
        """Room for ``rows`` diagnostics rows (doubling, at most the plan's), rows kept."""
        old_f, old = self._diag_f, self.diag
        n_old = old_f.shape[0]
        self._diag_f, self.diag = new_diagnostics(max(rows, min(2 * n_old, plan.n)))
        self._diag_f[:n_old] = old_f
        for key in ("qp_ok", "qp_iter"):
            self.diag[key][:n_old] = old[key]
        self._dx_log = self.diag["mpc_dx"]
        self._qp_ok_log, self._qp_iter_log = self.diag["qp_ok"], self.diag["qp_iter"]
        self._bind_log(plan)

    def _bind_log(self, plan: WalkPlan) -> None:
        """finish_tick's bundle (this episode's diagnostics, ``plan``'s ZMP reference) and
        its bound entry point (at reset, and again when the planner replaces the plan)."""
        self._log_plan = plan
        self._log = TickLog(
            self.qp.tau, self.tau_max, self.action, self._stamps, self._timing_sum,
            self._diag_f, self.ref.com_pos, self.dyn.com, plan.zmp_ref, self.est.zmp,
            self.reference.contact,
        )  # fmt: skip
        self._finish_tick = bind(finish_tick, self._now, self._log)

    # ------------------------------------------------------------------- step
    def step(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """One control tick: returns normalised torques (12,) in [-1, 1]."""
        planner, ref, est, dyn, qp = self.planner, self.ref, self.est, self.dyn, self.qp
        plan = planner.plan
        assert plan is not None
        st = self._stamps
        pc = _perf_counter
        st[0] = pc()
        est.update(obs)
        dyn.update(est.q, est.v)
        st[1] = pc()
        t = float(obs["clock"][0])
        k = plan.index(t)
        new_plan = planner.step(k, t, dyn, self.zmp.mpc)
        if new_plan is not plan:  # a longer plan (a recovery from standing): its sample of t
            plan = new_plan
            k = plan.index(t)
            self.reference.follow(plan, planner.contact_ramp)
        self.reference.step(k, t, plan, est)
        if self.offsets.active:  # reference offsets (reference_offsets.py), before the ZMP stage
            self.offsets.apply(ref.com_pos, ref.base_rot)
        if self.base_relax.enabled:
            self.base_relax.step(t, est)
        if self.ankle_settle.enabled:
            self.ankle_settle.step(t, ref.contact)
        uneven = self.uneven_cop
        if uneven.enabled:
            uneven.step(t, est, self.base_relax.s)
        st[2] = pc()
        j = min(k, plan.n - 1)  # this tick's diagnostics row
        if j >= self._diag_f.shape[0]:
            self._grow_diagnostics(j + 1, plan)
        self.zmp.step(k, plan, est, uneven.cop_box, self._dx_log)  # ZMP ref: plan's [k]
        st[3] = pc()
        n_fail = qp.n_failures
        tau, res = qp.solve(ref, est.q_arm, est.v_arm)
        st[4] = pc()
        qp_ok = qp.n_failures == n_fail  # every fallback of either solver counts
        if not qp_ok:
            self.n_qp_failures += 1
        if plan is not self._log_plan:
            self._bind_log(plan)
        assert tau is qp.tau  # the bundle's array
        now = self._now
        now[NOW_ROW] = j
        now[NOW_SOLVE_S] = res.solve_time_s
        now[NOW_T] = t
        now[NOW_K] = k
        self._finish_tick(now, self._log)
        self._qp_ok_log[j] = qp_ok
        self._qp_iter_log[j] = res.iterations
        self.n_ticks += 1
        return self.action
