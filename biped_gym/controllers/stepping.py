"""The reactive stepping planner: footholds and step timing re-planned from the measured DCM.

Not in the paper (its discussion names footstep re-planning as the way past the ankle and
hip strategies); on with ``ControllerConfig.footstep_adjustment``, off for the paper's
experiments. :class:`SteppingPlanner` plans the walk like
:class:`~biped_gym.controllers.planner.GaitPlanner`, then every tick:

1. measures the DCM error ``e = xi - xi_plan`` against the plan (the measured DCM
   low-passed over ``dcm_filter_s``), each from its stance foot (the measured sole, the
   planned foothold), less the walk's own error at this phase of the step: the periodic
   lag of the closed loop behind its plan, learned per phase from the undisturbed steps
   before (``gait_error_rate``);
2. leaves errors inside ``trigger_m`` to the paper's controller (what its ankle and hip
   strategies recover without a step, from the push map);
3. beyond that, solves the step location and timing QP
   (:class:`~biped_gym.controllers.dcm_step.StepQp`) for ``e``: this touch-down's place
   and time, the next foothold and, in flight, the ankle's CoP offset on the stance sole
   (up to ``cop_margin_m`` inside it) held to the touch-down, within the reach box around
   the stance foot, the leg's reach of the CoM and the no-crossing width;
4. when the solution moves a foothold or the touch-down by more than ``replan_tol``,
   re-plans the rest of the walk for the measured DCM: the in-flight swing re-targets
   from its current reference (position, velocity, acceleration), the later steps keep
   the gait from where this one moved them (``return_per_step_m``: back toward the
   walk's original footholds by that much per step; default 0), the
   ZMP reference follows the new footholds and times and the CoP offset, and the CoM
   reference is the bounded LIPM solution of the new ZMP reference from the plan's own
   CoM at this sample. The references stay continuous in position and the MPC keeps its
   offsets, so what the paper's controller is doing about the measured error goes on;
   the new footholds move the plan's DCM toward the measured one (by the QP's capture
   condition), which is what the QP solved for.

When the walk's last step before its closing step lands more than half a stride short of
its foothold (re-plans shorten steps, and the swing foot lands relative to the lagging CoM),
a stride is inserted before the closing step, so a walk pushed short finishes its distance.
A rising swing foot whose F/T reads a load above the ground it left has met an obstacle the
plan does not know (a riser): the rest of its swing is re-planned up by the swing height from
where it is, then to its foothold (``obstacle_lift``).

From outside (residual RL, :meth:`SteppingPlanner.set_step_target`), the next touch-down may
be moved by a foothold and time offset from where the planner has it; it is re-planned as a
step QP solution is, within the same bounds (with ``offsets_when_disturbed``, only within two
step periods of the planner's own answer to a disturbance).

The plan object stays the same: its tables are views of buffers written in place from
the current sample on, so the stages bound to them need no rebinding (a plan that grows, for
a recovery from standing or an added stride, is a new object, which the reference stage
follows).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit

from biped_gym.controllers.config import ControllerConfig
from biped_gym.controllers.dcm_step import StepQp, StepSolution, capture_time_bounds
from biped_gym.controllers.dynamics import RobotDynamics
from biped_gym.controllers.estimator import StateEstimator
from biped_gym.controllers.gait import DOUBLE, WalkPlan, cubic_blend, swing_height_profile
from biped_gym.controllers.planner import SWING_PEAK_ACC_FACTOR, GaitPlanner, contact_ramps
from biped_gym.controllers.walk_planner import (
    PlanArrays,
    reference_forces,
    support_box,
    swing_zmp_shift,
    write_support,
    write_swing,
    write_transfer,
)
from biped_gym.controllers.zmp_mpc import ZmpMpc
from biped_gym.robot import SOLE_X_MAX, SOLE_X_MIN, SOLE_Y_HALF

__all__ = ["AGENT_STATE_DIM", "SteppingPlanner", "lipm_com"]

#: Length of :meth:`SteppingPlanner.agent_state` (DCM error x, y; time to the touch-down;
#: its foothold less the CoM x, y).
AGENT_STATE_DIM = 5

#: The plan tables a re-plan writes (writable buffers behind the plan's read-only views).
_WRITTEN = (
    "com_pos", "com_vel", "com_acc", "zmp_ref", "zmp_com", "foot_pos", "foot_vel",
    "foot_acc", "contact", "force_ref_z", "phase", "support", "swing_s", "support_lo",
    "support_hi", "footsteps", "step_times",
)  # fmt: skip


@njit(cache=True, nogil=True)
def lipm_com(
    zmp: np.ndarray,  # (m, 2) ZMP reference from the current sample on [m]
    c0: np.ndarray,  # (2,) CoM at the first sample [m]
    omega: float,
    dt: float,
    pos: np.ndarray,  # out (m, 2)
    vel: np.ndarray,  # out (m, 2)
    acc: np.ndarray,  # out (m, 2)
) -> None:
    """The bounded LIPM CoM from ``c0`` under a piecewise-constant ZMP (held after the end).

    The DCM is ``xi_j = sum_i w_i p_{j+i}`` (exact weights of one sample, backward), the
    CoM follows ``c_dot = omega (xi - c)`` exactly over each sample with ``xi`` held.
    """
    m = zmp.shape[0]
    decay = math.exp(-omega * dt)
    w = 1.0 - decay
    for a in range(2):
        xi = zmp[m - 1, a]
        for j in range(m - 1, -1, -1):
            xi = decay * xi + w * zmp[j, a]
            vel[j, a] = xi  # the DCM, turned into the velocity below
        c = c0[a]
        for j in range(m):
            xi_j = vel[j, a]
            pos[j, a] = c
            vel[j, a] = omega * (xi_j - c)
            acc[j, a] = omega * omega * (c - zmp[j, a])
            c = xi_j + (c - xi_j) * decay


#: Phase bins per step of the walk's own DCM error (``footstep.gait_error_rate``).
GAIT_ERROR_BINS = 50
#: Below this plan speed [m/s] the walk's own error is not learned (standing: no lag).
_LEARN_MIN_SPEED = 0.05


@njit(cache=True, nogil=True)
def gait_error_update(
    t: float,
    j: int,  # the step in flight or next
    e: np.ndarray,  # (2,) the DCM error against the plan at t [m]
    speed: float,  # the plan's CoM speed at t [m/s]
    times: np.ndarray,  # (n, 3) step lift-off, touch-down, end [s]
    sides: np.ndarray,  # (n,) swing foot of each step (0 right, 1 left)
    rate: float,  # share of a bin's new mean the baseline takes on per visit, (0, 1]
    learn: bool,  # learn from this tick (the walk is undisturbed)
    base: np.ndarray,  # (GAIT_ERROR_BINS, 2) lag per phase [s], y for a left swing (in/out)
    visit: np.ndarray,  # (4,) bin being visited, its ticks, sum x, sum y (in/out)
    dev: np.ndarray,  # out (2,) e less the walk's own error at this phase [m]
) -> None:
    """The walk's own DCM error at each phase of a step, learned from the steps before.

    The closed loop lags its plan by a pattern that repeats every step and grows with the
    speed (6 km/h: up to 0.15 m; 1.4 km/h: about 0.01 m); it is learned as a lag per
    phase, ``error / plan speed`` [s], the lateral part mirrored for a right swing. The
    phase is the fraction of the step's cycle (lift-off to the next lift-off) at ``t``.
    ``dev = e - speed * lag(phase)`` from the steps before; each visit of a bin in which
    every tick could ``learn`` moves that bin's lag ``rate`` of the way to the visit's
    mean. Before the first lift-off there is no phase: ``dev = e``.
    """
    c = j if times[j, 0] <= t else j - 1
    b = -1
    sg = 1.0
    if c >= 0:
        dur = max(times[c, 2] - times[c, 0], 1e-6)
        b = min(max(int((t - times[c, 0]) / dur * GAIT_ERROR_BINS), 0), GAIT_ERROR_BINS - 1)
        sg = 1.0 if sides[c] == 1 else -1.0
    last = int(visit[0])
    if b != last:
        if last >= 0 and visit[1] > 0:  # the visit of bin `last` ends
            base[last, 0] += rate * (visit[2] / visit[1] - base[last, 0])
            base[last, 1] += rate * (visit[3] / visit[1] - base[last, 1])
        visit[:] = 0.0
        visit[0] = b
    if b < 0:
        dev[0] = e[0]
        dev[1] = e[1]
        return
    if learn and speed > _LEARN_MIN_SPEED:
        visit[1] += 1.0
        visit[2] += e[0] / speed
        visit[3] += sg * e[1] / speed
    else:  # a disturbed or standing visit teaches nothing
        visit[1:] = 0.0
    dev[0] = e[0] - speed * base[b, 0]
    dev[1] = e[1] - speed * sg * base[b, 1]


@njit(cache=True, nogil=True)
def step_check(
    k: int,
    t: float,
    com: np.ndarray,  # (3,) estimated CoM [m]
    com_vel: np.ndarray,  # (3,) its velocity [m/s]
    sole_pos: np.ndarray,  # (2, 3) estimated sole positions [m]
    par: np.ndarray,  # omega, DCM filter coefficient, min_remaining_s, trigger (3), rate,
    # cop_margin_m
    filt: bool,  # low-pass the measured DCM this tick (once per tick)
    xi_f: np.ndarray,  # (2,) the low-passed measured DCM (in/out)
    times: np.ndarray,  # (n, 3) step lift-off, touch-down, end [s]
    sides: np.ndarray,  # (n,) swing foot of each step
    com_pos: np.ndarray,  # (m, 3) the plan's CoM
    com_vel_plan: np.ndarray,  # (m, 3)
    foot_pos: np.ndarray,  # (m, 2, 3) the plan's feet
    e_res: np.ndarray,  # (2,) the last re-plan's uncaptured error, if of step e_res_step
    e_res_step: int,
    learn: bool,  # the walk is undisturbed (gait_error_update)
    base: np.ndarray,  # the walk's own lag per phase (gait_error_update)
    visit: np.ndarray,  # (gait_error_update)
    e_raw: np.ndarray,  # scratch (2,)
    e: np.ndarray,  # out (2,) the DCM error against the plan, less the walk's own
) -> int:
    """The per-tick part of :meth:`SteppingPlanner.step`: low-pass the measured DCM, find the
    step in flight or next, and the DCM error relative to the stance foot (the measured
    DCM from the measured sole against the plan's from the plan's: where a foot landed is
    not a DCM error) less the walk's own at this phase (:func:`gait_error_update`). Returns
    that step's index, or -1 when there is nothing to solve (too close to its touch-down, a
    non-finite error, an error inside the trigger box; no step left and the DCM inside the
    support), or -2 when no step is left and the DCM is outside the CoP's reach in double
    support: standing, the CoP cannot capture it (zero-step capturability, Koolen et al.
    2012) and a step must be taken. The reach is the soles' box less ``cop_margin_m``
    fore and aft and, sideways, the outer feet's centre lines (the reference forces split
    the weight between the feet's centres, so beyond them one ankle holds it all; standing,
    the paper's controller falls to a side push whose DCM peaks there)."""
    om = par[0]
    alpha = par[1]
    if filt:
        for a in range(2):
            xi_f[a] += alpha * (com[a] + com_vel[a] / om - xi_f[a])
    n = times.shape[0]
    j = 0
    while j < n and times[j, 1] <= t:  # touch-downs stay in order
        j += 1
    if j == n:
        if n > 0 and times[n - 1, 2] >= t:  # the last step's transfer is still under way
            return -1
        m = par[7]
        lo_x = min(sole_pos[0, 0], sole_pos[1, 0]) + SOLE_X_MIN + m
        hi_x = max(sole_pos[0, 0], sole_pos[1, 0]) + SOLE_X_MAX - m
        lo_y = min(sole_pos[0, 1], sole_pos[1, 1])
        hi_y = max(sole_pos[0, 1], sole_pos[1, 1])
        if lo_x <= xi_f[0] <= hi_x and lo_y <= xi_f[1] <= hi_y:
            return -1
        return -2 if math.isfinite(xi_f[0]) and math.isfinite(xi_f[1]) else -1
    st = 1 - sides[j]  # the stance foot of step j's cycle
    for a in range(2):
        e_raw[a] = xi_f[a] - (com_pos[k, a] + com_vel_plan[k, a] / om)
        e_raw[a] -= sole_pos[st, a] - foot_pos[k, st, a]
    if not (math.isfinite(e_raw[0]) and math.isfinite(e_raw[1])):
        return -1
    if par[6] > 0.0:
        v = math.hypot(com_vel_plan[k, 0], com_vel_plan[k, 1])
        gait_error_update(t, j, e_raw, v, times, sides, par[6], learn, base, visit, e)
    else:
        e[0] = e_raw[0]
        e[1] = e_raw[1]
    if times[j, 0] <= t and times[j, 1] - t < par[2]:
        return -1  # too close to its touch-down: the next step takes what is left
    ex = e[0] - e_res[0] if e_res_step == j else e[0]
    ey = e[1] - e_res[1] if e_res_step == j else e[1]
    if -par[4] <= ex <= par[3] and abs(ey) <= par[5]:
        return -1
    return j


@njit(cache=True, nogil=True)
def _rest_quintic(p0: float, v0: float, a0: float, goal: float, dur: float) -> tuple:
    """``(c3, c4, c5)`` of the quintic ``p0 + v0 t + a0 t^2 / 2 + c3 t^3 + c4 t^4 + c5 t^5``
    that comes to rest on ``goal`` at ``dur`` [s] (one axis)."""
    d = goal - p0 - v0 * dur - 0.5 * a0 * dur * dur
    v = -v0 - a0 * dur
    acc = -a0
    c3 = (20.0 * d - 8.0 * v * dur + acc * dur * dur) / (2.0 * dur**3)
    c4 = (-30.0 * d + 14.0 * v * dur - 2.0 * acc * dur * dur) / (2.0 * dur**4)
    c5 = (12.0 * d - 6.0 * v * dur + acc * dur * dur) / (2.0 * dur**5)
    return c3, c4, c5


@njit(cache=True, nogil=True)
def _quintic_acc(a0: float, c3: float, c4: float, c5: float, x: float) -> float:
    """That quintic's acceleration at ``x`` [s] into it."""
    return a0 + 6.0 * c3 * x + 12.0 * c4 * x * x + 20.0 * c5 * x * x * x


@njit(cache=True, nogil=True)
def _quintic_peak_ratio(
    p0: np.ndarray, v0: np.ndarray, a0: np.ndarray, goal: np.ndarray, budget: float, dur: float
) -> float:
    """The peak acceleration of the quintic of duration ``dur`` from ``(p0, v0, a0)`` to rest
    on ``goal``, over ``budget`` (or the starting acceleration where that is larger), the
    larger of both axes (33 samples each)."""
    peak = 0.0
    for ax in range(2):
        c3, c4, c5 = _rest_quintic(p0[ax], v0[ax], a0[ax], goal[ax], dur)
        lim = max(budget, abs(a0[ax]))
        for i in range(33):
            peak = max(peak, abs(_quintic_acc(a0[ax], c3, c4, c5, dur * i / 32.0)) / lim)
    return peak


@njit(cache=True, nogil=True)
def _shortest_within(
    p0: np.ndarray, v0: np.ndarray, a0: np.ndarray, goal: np.ndarray, budget: float, hi: float
) -> float:
    """Bisection (40 halvings) on ``[1 ms, hi]`` for the shortest duration whose quintic
    stays within ``budget`` (:func:`_quintic_peak_ratio`)."""
    lo = 1e-3
    for _ in range(40):
        dur = 0.5 * (lo + hi)
        if _quintic_peak_ratio(p0, v0, a0, goal, budget, dur) > 1.0:
            lo = dur
        else:
            hi = dur
    return hi


@njit(cache=True, nogil=True)
def swing_time_needed(
    p0: np.ndarray, v0: np.ndarray, a0: np.ndarray, goal: np.ndarray, budget: float,
    hint: float = 0.0,
) -> float:
    """The shortest duration [s] of the quintic from ``(p0, v0, a0)`` (2,) each to rest on
    ``goal`` (the re-targeted swing's horizontal part) whose peak acceleration stays within
    ``budget`` [m/s^2] on both axes, or within the starting acceleration where that is larger
    (bisection on the duration, 1 ms to 2 s). The peak is not monotonic in the duration for
    a foot in fast flight: a duration ``hint`` known to be within budget (the swing's own)
    bounds the search when the bisection over the whole range ends beyond it."""
    hi = _shortest_within(p0, v0, a0, goal, budget, 2.0)
    if 1e-3 < hint < hi and _quintic_peak_ratio(p0, v0, a0, goal, budget, hint) <= 1.0:
        hi = _shortest_within(p0, v0, a0, goal, budget, hint)
    return hi


@njit(cache=True, nogil=True)
def swing_reach_box(
    p0: np.ndarray, v0: np.ndarray, a0: np.ndarray, budget: float, dur: float,
    lo: np.ndarray, hi: np.ndarray,
) -> bool:
    """Where the quintic of duration ``dur`` from ``(p0, v0, a0)`` (2,) each can come to rest
    with its acceleration within ``budget`` [m/s^2] (or the starting acceleration where that
    is larger), at the 33 samples of :func:`swing_time_needed`: per axis an interval, as the
    acceleration is affine in the goal; written to ``lo``/``hi`` (2,). False where no goal
    is (the swing's own motion exceeds the budget at a sample the goal does not move)."""
    for ax in range(2):
        lim = max(budget, abs(a0[ax]))
        # the acceleration at goal 0 and its derivative in the goal, at each sample
        c3, c4, c5 = _rest_quintic(p0[ax], v0[ax], a0[ax], 0.0, dur)
        g_lo, g_hi = -np.inf, np.inf
        for i in range(33):
            s = i / 32.0
            a = _quintic_acc(a0[ax], c3, c4, c5, dur * s)
            da = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (dur * dur)
            if abs(da) < 1e-9:
                if abs(a) > lim:
                    return False
                continue
            b0, b1 = (-lim - a) / da, (lim - a) / da
            g_lo = max(g_lo, min(b0, b1))
            g_hi = min(g_hi, max(b0, b1))
        if g_lo > g_hi:
            return False
        lo[ax], hi[ax] = g_lo, g_hi
    return True


class SteppingPlanner(GaitPlanner):
    """Command -> walk plan, then footholds and touch-down times re-planned per tick.

    Reads (per tick): the estimated CoM, its velocity and the sole positions. Writes: the
    plan's tables from the current sample on (in place), ``contact_ramp``,
    ``step_adjustments`` (one row per re-plan), ``n_capture_shortfalls`` (re-plans whose
    bounds left a capture residual over 1 cm), ``gait_error`` (the walk's own lag per phase
    of a step [s], :func:`gait_error_update`). The MPC (``mpc`` of :meth:`step`) is left as
    it is.
    """

    def __init__(self, cfg: ControllerConfig) -> None:
        super().__init__(cfg)
        fs = self.fs
        self.qp = StepQp(fs.w_step, fs.w_next, fs.w_time, fs.w_capture, fs.w_cop, cfg.qp_solver)
        self.n_capture_shortfalls = 0
        self.last_solution: StepSolution | None = None
        self._buf: dict[str, np.ndarray] = {}
        self._orig_steps = np.zeros((0, 2))
        self._reach_lo, self._reach_hi = np.zeros(2), np.zeros(2)  # _swing_reach's
        # offsets set from outside (residual RL, set_step_target): the next touch-down's
        # foothold (dx, dy) [m] and time (dt) [s], and what of them its re-plans applied
        self.step_target = np.zeros(3)
        self.step_applied = np.zeros(3)
        self._step_j = -1  # the step they apply to
        self._step_dirty = False  # a new target since it was last applied
        self.n_offset_replans = 0
        # footstep.offsets_when_disturbed: the offsets act until then [s] (a disturbance
        # answered), and whether they act now
        self._disturbed_until = 0.0
        self._offsets_open = True
        self._t = 0.0  # the last tick's time [s]
        self._dyn: RobotDynamics | None = None  # the estimated state's (agent_state)

    def reset(self, command: np.ndarray, est: StateEstimator, dyn: RobotDynamics) -> WalkPlan:
        nominal = super().reset(command, est, dyn)
        self._e_res_step, self._e_res = -1, np.zeros(2)  # a re-plan's uncaptured DCM error
        self._omega = math.sqrt(nominal.g / nominal.com_height_m)
        self._xi_f = dyn.com[:2] + dyn.com_vel[:2] / self._omega
        tau_f = self.fs.dcm_filter_s
        alpha = self.cfg.dt / (self.cfg.dt + tau_f) if tau_f > 0 else 1.0
        tb = [float(x) for x in self.fs.trigger_m]
        self._check_par = np.array(
            [self._omega, alpha, self.fs.min_remaining_s, *tb, self.fs.gait_error_rate,
             self.fs.cop_margin_m]
        )  # fmt: skip
        self._stand_step, self._stand_liftoff = -1, 0.0  # a recovery from standing's first step
        self._e = np.zeros(2)
        self._e_raw = np.zeros(2)
        self._dp_step, self._dp_held = -1, np.zeros(2)  # the CoP offset held in step's swing
        self.gait_error = np.zeros((GAIT_ERROR_BINS, 2))
        self._visit = np.array([-1.0, 0.0, 0.0, 0.0])
        self._learn_from = 0.0  # the walk's own error is learned from here on [s]
        self._buf = {f: np.array(getattr(nominal, f)) for f in _WRITTEN}  # writable copies
        self.plan = dataclasses.replace(nominal, **{f: b.view() for f, b in self._buf.items()})
        self.contact_ramp = np.array(self.contact_ramp)
        self._orig_steps = nominal.footsteps.copy()
        self._n_walk = len(nominal.footsteps)  # the walk's own steps (recoveries come after)
        self.n_walk_extensions = 0
        # a swing foot loaded before the touch-down rules accept a landing has met an
        # obstacle (touchdown.force_n, early_swing_frac): its swing is lifted over it once
        self._est = est
        td = self.cfg.touchdown
        self._obstacle_f, self._obstacle_s = td.force_n, td.early_swing_frac
        self._air_foot = -1  # the foot of the swing under way
        self._air_z = 0.0  # its sole's height at the lift-off [m]
        self._f_min = 0.0  # the least force its F/T has read since [N]
        # above the ground it left by what counts as uneven ground, not the same ground
        self._obstacle_dz = self.cfg.adaptations.uneven_cop.step_m
        self._lifted, self._lift_apex = -1, 0.0  # the step whose swing was lifted, its apex
        self._lift_times = (0.0, 0.0)  # when its rise ends and its descent starts [s]
        # the walk's last foothold before its closing step and its stride (None: too short a
        # walk, or in place): what finishing the distance is measured against (_walk_short)
        nw = self._n_walk
        self._goal, self._stride = np.zeros(2), np.zeros(2)
        if nw >= 5:
            self._goal = nominal.footsteps[nw - 2].copy()
            self._stride = nominal.footsteps[nw - 2] - nominal.footsteps[nw - 4]
        length = float(np.hypot(*self._stride))
        self._along = self._stride / length if length > 1e-6 else None  # unit, along the walk
        self._half_stride = 0.5 * length
        self._max_extensions = (nw - 1) // 2  # at most as many strides as the walk has
        self._feet0 = nominal.foot_pos[0, :, :2].copy()
        b = self._buf
        self._arr = PlanArrays(
            b["foot_pos"], b["foot_vel"], b["foot_acc"], b["contact"], b["zmp_ref"],
            b["phase"], b["support"], b["swing_s"],
        )  # fmt: skip
        # the horizontal acceleration re-targeted swings may use: the gait's budget, or the
        # walk's own swings' peak where they need more (a fast walk's swings exceed the
        # budget, so its own remaining swing must not read as too slow to land in time;
        # 1 % over it, as swing_time_needed samples the peak at the limit it is held to)
        w0, w1 = nominal.params.swing_xy_window
        self._acc_budget = self.gait.swing_acc_budget_mps2
        for j in range(nw):
            travel = float(np.hypot(*(nominal.footsteps[j]
                                       - self._foothold_before(j, int(nominal.footstep_side[j])))))
            t_xy = (w1 - w0) * float(nominal.step_times[j, 1] - nominal.step_times[j, 0])
            if t_xy > 0.0:
                self._acc_budget = max(self._acc_budget,
                                       1.01 * SWING_PEAK_ACC_FACTOR * travel / t_xy**2)
        self._budget = self._acc_budget  # this tick's swing's (_swing_budget)
        self.n_capture_shortfalls = 0
        self.qp.n_failures = 0
        self.last_solution = None
        self.step_applied[:] = 0.0
        self._step_j = -1
        self._step_dirty = bool(self.step_target.any())
        self.n_offset_replans = 0
        self._disturbed_until = 0.0
        self._offsets_open = not self.fs.offsets_when_disturbed
        self._t = 0.0
        self._dyn = dyn
        return self.plan

    # ------------------------------------------------------- offsets from outside
    def set_step_target(self, target: np.ndarray) -> None:
        """The next touch-down's foothold offset (dx, dy) [m] and time change (dt) [s] from
        where the planner has them, applied from the next tick on (and again to each later
        step while it is held). Zeros leave the planner bit for bit as it was. Kept across
        a reset (set it before the first tick)."""
        arr = np.asarray(target, dtype=np.float64).reshape(-1)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"step offsets: 3 finite numbers (dx, dy [m], dt [s]), got {target!r}")
        if arr.any() or self.step_target.any():
            self._step_dirty = True
        self.step_target[:] = arr

    def agent_state(self) -> np.ndarray:
        """What the planner knows at the last tick, for an agent's observation (5,): the
        DCM error it answers (x, y) [m], the time to the next touch-down [s], and that
        touch-down's foothold less the estimated CoM (x, y) [m]."""
        out = np.zeros(AGENT_STATE_DIM)
        out[:2] = self._e
        if self.plan is None or self._dyn is None:
            return out
        times, steps = self._buf["step_times"], self._buf["footsteps"]
        j = self._next_touchdown(self._t)
        if j < len(steps):
            out[2] = float(times[j, 1]) - self._t
            out[3:] = steps[j] - self._dyn.com[:2]
        return out

    def _next_touchdown(self, t: float) -> int:
        """The first step whose touch-down is after ``t`` (the number of steps: none)."""
        return int(np.searchsorted(self._buf["step_times"][:, 1], t, side="right"))

    def _offset_step(self, k: int, t: float) -> None:
        """Move the next touch-down (not the closing step) by what of ``step_target`` its
        re-plans have not applied yet, within the step QP's bounds: the stance box and, in
        flight, where the swing can reach by then; the time within the swing's bounds and
        no shorter than the swing to the moved foothold needs. Re-planned as the step QP's
        solutions are (:meth:`_replan`)."""
        fs, b = self.fs, self._buf
        assert self.plan is not None
        times, steps, sides = b["step_times"], b["footsteps"], self.plan.footstep_side
        j = self._next_touchdown(t)
        if j != self._step_j:  # a new step: nothing of the target applied to it yet
            self._step_j = j
            self.step_applied[:] = 0.0
        self._step_dirty = False
        if j >= len(steps) - 1:
            return
        d = (self.step_target if self._offsets_open else 0.0) - self.step_applied
        tol_m, tol_s = (float(x) for x in fs.replan_tol)
        if max(abs(d[0]), abs(d[1])) < tol_m and abs(d[2]) < tol_s:
            return
        sw = int(sides[j])
        rem_nom = float(times[j, 1]) - t
        flight = t >= float(times[j, 0])
        if flight and rem_nom <= fs.min_remaining_s:
            return
        lo_s, hi_s = self._time_bounds(j, t, rem_nom)
        rem = min(max(rem_nom + d[2], lo_s), hi_s)
        p_st = self._foothold_before(j, 1 - sw)
        lo, hi = self._box(sw)
        goal = np.minimum(np.maximum(steps[j] + d[:2], p_st + lo), p_st + hi)
        self._budget = self._swing_budget(k, j, t)
        if flight:
            reach = self._swing_reach(k, j, t, rem)
            if reach is None:  # past the swing's horizontal part: only the time moves
                goal = steps[j].copy()
            else:
                goal = np.minimum(np.maximum(goal, reach[0]), reach[1])
        else:
            rem = max(rem, min(self._swing_remaining_s(k, j, t, goal), hi_s))
        du = goal - steps[j]
        if max(abs(float(du[0])), abs(float(du[1]))) < tol_m and abs(rem - rem_nom) < tol_s:
            return
        z = np.zeros(2)
        self._replan(k, t, j, StepSolution(du, z, z.copy(), rem, z.copy(), 0.0, True))
        self.step_applied[:2] += du
        self.step_applied[2] += rem - rem_nom
        self.n_offset_replans += 1
        # the walk as moved is not the walk's own: learn its error again a stride later
        self._learn_from = t + 2.0 * self.plan.params.step_period_s

    # ------------------------------------------------------------------ tick
    def step(self, k: int, t: float, dyn: RobotDynamics, mpc: ZmpMpc | None) -> WalkPlan:
        plan = self.plan
        assert plan is not None
        if not self.cfg.footstep_adjustment:
            return plan
        fs, b, om = self.fs, self._buf, self._omega
        times, steps, sides = b["step_times"], b["footsteps"], plan.footstep_side
        # the measured DCM low-passed, the step in flight or next, the DCM error against the
        # plan from the stance foot, less the walk's own at this phase (the MPC's offsets are
        # the ankle strategy at work, and a re-plan keeps them). Errors inside trigger_m (what
        # the paper's controller recovers without a step, from the push map) less what the
        # last re-plan of this step knew it could not capture are left to it: j = -1. The
        # walk's own error is learned while undisturbed: from a stride after a re-plan on.
        if (self._along is not None and self.n_walk_extensions < self._max_extensions
                and self._walk_short(t, dyn)):  # fmt: skip
            k = self._extend_walk(k, t)
            plan, b = self.plan, self._buf
            assert plan is not None
            times, steps, sides = b["step_times"], b["footsteps"], plan.footstep_side
        self._t = t
        if fs.offsets_when_disturbed and (t < self._disturbed_until) != self._offsets_open:
            self._offsets_open = not self._offsets_open  # the offsets start or stop acting
            self._step_dirty |= bool(self.step_target.any() or self.step_applied.any())
        sj = self._step_j
        if self._step_dirty or (0 <= sj < len(times) and t >= times[sj, 1]):
            self._offset_step(k, t)  # offsets from outside (set_step_target)
        s_k = self._arr.swing_s[k]
        if 0.0 <= s_k < self._obstacle_s and self.fs.obstacle_lift:
            self._check_obstacle(k, t, dyn)
        else:
            self._air_foot = -1
        e = self._e
        j = step_check(k, t, dyn.com, dyn.com_vel, dyn.sole_pos, self._check_par, True,
                       self._xi_f, times, sides, b["com_pos"], b["com_vel"], b["foot_pos"],
                       self._e_res, self._e_res_step, t >= self._learn_from, self.gait_error,
                       self._visit, self._e_raw, e)  # fmt: skip
        if j == -2:  # standing, the DCM beyond what the CoP can capture: two steps are added
            k = self._add_recovery_steps(k, t, dyn)
            plan, b = self.plan, self._buf
            assert plan is not None
            times, steps, sides = b["step_times"], b["footsteps"], plan.footstep_side
            j = step_check(k, t, dyn.com, dyn.com_vel, dyn.sole_pos, self._check_par, False,
                           self._xi_f, times, sides, b["com_pos"], b["com_vel"],
                           b["foot_pos"], self._e_res, self._e_res_step, False,
                           self.gait_error, self._visit, self._e_raw, e)  # fmt: skip
        if j < 0:
            return plan
        sw = int(sides[j])
        st = 1 - sw
        t_lo, t_td = float(times[j, 0]), float(times[j, 1])
        p_st = self._foothold_before(j, st)
        # the CoP held to the touch-down: the planned ZMP in flight; before the lift-off the
        # stance foot's (not the table's transfer, which a re-plan of this step rewrites)
        if t >= t_lo:
            p0 = b["zmp_ref"][k]
        else:
            p0 = p_st + np.array([plan.params.zmp_offset_x_m, 0.0])
        rem_nom = t_td - t
        tau_nom = math.exp(om * rem_nom)
        cop_box = None
        if t >= t_lo:  # in flight: the ankle's CoP offset within the stance sole is a variable
            m = fs.cop_margin_m
            d_hi = p_st + np.array([SOLE_X_MAX - m, SOLE_Y_HALF - m]) - p0
            d_lo = p_st + np.array([SOLE_X_MIN + m, -(SOLE_Y_HALF - m)]) - p0
            cop_box = (np.minimum(d_lo, 0.0), np.maximum(d_hi, 0.0))
        c_td = dyn.com[:2] + dyn.com_vel[:2] * rem_nom  # the CoM near the touch-down
        # the swing must reach its foothold within the gait's acceleration budget: the time
        # that takes to the planned foothold bounds the solve, to the solved one a re-solve
        self._budget = self._swing_budget(k, j, t)
        need = self._swing_remaining_s(k, j, t, steps[j])
        # a walk's step answers error_share of its error and may leave a capture residual
        # (w_capture): its ankle and hip strategies act on the same error (the MPC keeps its
        # offsets, its CoP has reach left, its swing foot lands relative to the CoM); a
        # recovery from standing starts where the CoP has none: its steps answer the whole
        # error and must capture it (w_capture_stand)
        walk = j < self._n_walk
        share = fs.error_share if walk else 1.0
        w_cap = fs.w_capture if walk else fs.w_capture_stand
        e = e * share
        # d sets how the touch-down DCM moves with the step time (d + e per unit of tau):
        # for a walk, the held-CoP pendulum's at the plan's own DCM at the nominal
        # touch-down, (xi_td - p0) / tau_nom, not at its DCM now (before the lift-off the
        # plan's CoP is still on its way to the stance foot, so its DCM can sit behind p0 and
        # a longer step would read as moving it back; in flight its CoM follows the ZMP less
        # the swing leg's share); a recovery from standing's plan was laid just now, not
        # followed: there d + e = xi - p0, the measured DCM's own pendulum
        if walk:
            xi_plan = p0 + (self._plan_dcm(plan.index(t_td)) - p0) / tau_nom
        else:
            xi_plan = self._plan_dcm(k)
        sol = self._solve(j, t, p_st, p0, xi_plan, e, rem_nom, tau_nom, c_td, cop_box, w_cap,
                          need)  # fmt: skip
        if sol.ok:
            need = self._swing_remaining_s(k, j, t, steps[j] + sol.du1)
            if sol.remaining_s < need - 1e-3:
                # the swing cannot reach that foothold by then: land later, or (in flight)
                # land then where it can; the reach depends on the time, so the two convex
                # halves of the problem are solved and the one that captures more is kept
                # (not the cheaper: the walk's soft capture trades residual for foot motion)
                reach = self._swing_reach(k, j, t, sol.remaining_s)
                sol = self._solve(j, t, p_st, p0, xi_plan, e, rem_nom, tau_nom, c_td, cop_box,
                                  w_cap, need)  # fmt: skip
                if reach is not None:
                    near = self._solve(j, t, p_st, p0, xi_plan, e, rem_nom, tau_nom, c_td,
                                       cop_box, w_cap, reach=reach)  # fmt: skip
                    if near.ok and (not sol.ok or near.residual_m < sol.residual_m):
                        sol = near
        self.last_solution = sol
        if not sol.ok:
            return plan
        tol_m, tol_s = (float(x) for x in fs.replan_tol)
        moved = max(float(np.abs(sol.du1).max()), float(np.abs(sol.du2).max()))
        if moved < tol_m and abs(sol.remaining_s - rem_nom) < tol_s:
            return plan
        if sol.residual_m > 0.01:
            self.n_capture_shortfalls += 1
        self._replan(k, t, j, sol)
        # a disturbed walk is not the walk's own: learn again a stride after the last re-plan
        self._learn_from = t + 2.0 * plan.params.step_period_s
        self._disturbed_until = self._learn_from
        self._e_res_step = j
        self._e_res = sol.residual / (share * math.exp(om * sol.remaining_s))
        self.n_step_adjustments += 1
        self.step_adjustments.append(
            (t, j, float(sol.du1[0]), float(sol.du1[1]))
        )
        return plan

    def _solve(
        self,
        j: int,
        t: float,
        p_st: np.ndarray,
        p0: np.ndarray,
        xi_plan: np.ndarray,
        e_step: np.ndarray,
        rem_nom: float,
        tau_nom: float,
        c_td: np.ndarray,
        cop_box: tuple[np.ndarray, np.ndarray] | None,
        w_capture: float,
        min_rem_s: float = 0.0,
        reach: tuple[np.ndarray, np.ndarray, float] | None = None,
    ) -> StepSolution:
        """The step QP for step ``j`` (its foothold and touch-down, the next foothold and
        the CoP offset held until then); ``c_td``: the CoM expected at the touch-down, which
        the foothold stays within the leg's reach of; ``cop_box``: the CoP offset's bounds
        (``None``: none); ``w_capture``: the capture residual's weight; ``min_rem_s``: a
        floor on the time left to the touch-down; ``reach``: ``(lo, hi, T)``, the footholds
        the swing can reach [m] by the touch-down ``T`` from now [s], which is then fixed."""
        fs, b, om = self.fs, self._buf, self._omega
        assert self.plan is not None
        times, steps, sides = b["step_times"], b["footsteps"], self.plan.footstep_side
        sw = int(sides[j])
        lo_s, hi_s = self._time_bounds(j, t, rem_nom, min_rem_s)
        if reach is not None:
            lo_s = hi_s = reach[2]
        tau_b = capture_time_bounds(om, lo_s, hi_s)
        u1 = steps[j]
        lo, hi = self._box(sw)
        r = fs.leg_reach_m
        lo = np.maximum(p_st + lo, c_td - r)
        hi = np.minimum(p_st + hi, c_td + r)
        lo = np.minimum(lo, hi)  # out of reach of both: the stance box's nearest edge
        if reach is not None:  # and within the swing's reach, or its nearest edge: where the
            # swing can land by then comes before the boxes' kinematic estimates
            lo = np.minimum(np.maximum(lo, reach[0]), reach[1])
            hi = np.maximum(np.minimum(hi, reach[1]), lo)
        du1_box = (lo - u1, hi - u1)
        sigma = self._sigma(j)
        if j + 1 < len(steps):
            rel = steps[j + 1] - u1
            lo2, hi2 = self._box(1 - sw)
            rel2 = (lo2 - rel, hi2 - rel)
        else:
            rel2 = None
        return self.qp.solve(xi_plan - p0, e_step, tau_nom, tau_b, sigma, du1_box, rel2, om,
                             cop_box, self._closes_after(j), w_capture)  # fmt: skip

    def _time_bounds(
        self, j: int, t: float, rem_nom: float, min_rem_s: float = 0.0
    ) -> tuple[float, float]:
        """The least and most time [s] from ``t`` to step ``j``'s touch-down (planned
        ``rem_nom`` from now): a swing in flight lasts at least ``min_swing_s`` and lands
        no sooner than ``min_remaining_s``; one not lifted may lift off as soon as the other
        foot has landed and taken the load (``_earliest_liftoff``); at most ``max_swing_s``
        (or the plan's, if longer); at least ``min_rem_s``."""
        fs = self.fs
        t_lo = float(self._buf["step_times"][j, 0])
        if t >= t_lo:
            lo_s = max(fs.min_remaining_s, t_lo + fs.min_swing_s - t)
        else:
            lo_s = self._earliest_liftoff(j, t) + fs.min_swing_s - t
        lo_s = max(lo_s, min_rem_s)
        return lo_s, max(rem_nom, t_lo + fs.max_swing_s - t, lo_s)

    def _swing_budget(self, k: int, j: int, t: float) -> float:
        """The horizontal acceleration [m/s^2] step ``j``'s swing may use from sample ``k``:
        the walk's (``_acc_budget``) or, in flight, 1 % over the peak of what is left of its
        own trajectory where that is more: the reset's rule for the walk's own swings, for a
        swing as re-targeted (re-targets end on the budget's edge and sample a little over it
        on the plan's ticks; its own foothold must not read as out of reach)."""
        base = self._acc_budget
        times = self._buf["step_times"]
        dur = self._xy_time_left(j, t, float(times[j, 1]))
        if t < float(times[j, 0]) or dur <= 1e-3:
            return base
        assert self.plan is not None
        a, sw = self._arr, int(self.plan.footstep_side[j])
        ratio = _quintic_peak_ratio(a.foot_pos[k, sw, :2], a.foot_vel[k, sw, :2],
                                    a.foot_acc[k, sw, :2], self._buf["footsteps"][j], base,
                                    dur)  # fmt: skip
        return max(base, 1.01 * ratio * base)

    def _xy_time_left(self, j: int, t: float, t_td: float) -> float:
        """From ``t`` to the end of step ``j``'s horizontal swing part [s] for a touch-down at
        ``t_td``: ``swing_xy_window[1]`` of its lift-off to touch-down."""
        assert self.plan is not None
        t_a = float(self._buf["step_times"][j, 0])
        return t_a + (t_td - t_a) * self.plan.params.swing_xy_window[1] - t

    def _swing_remaining_s(self, k: int, j: int, t: float, goal: np.ndarray) -> float:
        """The shortest time to step ``j``'s touch-down [s] in which its swing to ``goal``
        keeps within the swing's horizontal acceleration budget (:meth:`_swing_budget`:
        ``gait.swing_acc_budget_mps2``, as planned swings do, or the walk's own swings'
        peak where that is more, or in flight its own trajectory's). In flight: the re-targeted
        quintic from the swing's reference at sample ``k``, whose horizontal part ends at
        ``swing_xy_window[1]`` of the swing; not lifted: a swing from the earliest lift-off
        moving inside ``swing_xy_window`` (the planner's rest-to-rest rule)."""
        assert self.plan is not None
        a, sw = self._arr, int(self.plan.footstep_side[j])
        budget = self._budget
        t_a = float(self._buf["step_times"][j, 0])
        w0, w1 = self.plan.params.swing_xy_window
        if t >= t_a:
            t_td = float(self._buf["step_times"][j, 1])
            dur = swing_time_needed(a.foot_pos[k, sw, :2], a.foot_vel[k, sw, :2],
                                    a.foot_acc[k, sw, :2], goal, budget,
                                    self._xy_time_left(j, t, t_td))  # fmt: skip
            return t_a + (t + dur - t_a) / w1 - t
        travel = float(np.hypot(*(goal - a.foot_pos[k, sw, :2])))
        t_sw = math.sqrt(SWING_PEAK_ACC_FACTOR * travel / budget) / (w1 - w0)
        return self._earliest_liftoff(j, t) + t_sw - t

    def _swing_reach(
        self, k: int, j: int, t: float, rem: float
    ) -> tuple[np.ndarray, np.ndarray, float] | None:
        """In flight: the footholds step ``j``'s re-targeted swing (from its reference at
        sample ``k``) can reach within the acceleration budget by a touch-down ``rem`` from
        now, and ``rem`` (:meth:`_solve`'s ``reach``); ``None`` before the lift-off, after
        the swing's horizontal part, or where none is."""
        assert self.plan is not None
        t_a = float(self._buf["step_times"][j, 0])
        if t < t_a:
            return None
        dur = self._xy_time_left(j, t, t + rem)  # the horizontal part's time left
        if dur <= 1e-3:
            return None
        a, sw = self._arr, int(self.plan.footstep_side[j])
        lo, hi = self._reach_lo, self._reach_hi
        if not swing_reach_box(a.foot_pos[k, sw, :2], a.foot_vel[k, sw, :2],
                               a.foot_acc[k, sw, :2], self._budget, dur, lo, hi):  # fmt: skip
            return None
        return lo, hi, rem

    def _plan_dcm(self, i: int) -> np.ndarray:
        """The plan's DCM at sample ``i`` (2,) [m]."""
        b = self._buf
        return b["com_pos"][i, :2] + b["com_vel"][i, :2] / self._omega

    def _sigma(self, j: int) -> float:
        """``exp(-omega T2)`` of the step after ``j`` (0 when ``j`` is the last)."""
        times = self._buf["step_times"]
        if j + 1 >= len(times):
            return 0.0
        return math.exp(-self._omega * (float(times[j + 1, 1]) - float(times[j, 1])))

    def _earliest_liftoff(self, j: int, t: float) -> float:
        """Step ``j``'s earliest lift-off [s]: now, but not before the previous step's
        touch-down plus the contact ramp (the other foot must carry the weight); a
        recovery from standing's first step: not before the weight is on its stance foot."""
        if j == self._stand_step:
            return max(t, self._stand_liftoff)
        if j == 0:
            return t
        return max(t, float(self._buf["step_times"][j - 1, 1]) + self.gait.contact_ramp_s)

    def _closes_after(self, j: int) -> bool:
        """Step ``j + 1`` is the closing step: it lands beside step ``j``'s foothold, so it
        moves with it (the step QP's ``follow``)."""
        return j + 2 == len(self._buf["footsteps"])

    def _foothold_before(self, j: int, foot: int) -> np.ndarray:
        """Where ``foot`` stands before step ``j``: its last foothold, or where it started."""
        sides = self.plan.footstep_side  # type: ignore[union-attr]
        for i in range(j - 1, -1, -1):
            if sides[i] == foot:
                return self._buf["footsteps"][i]
        return self._feet0[foot]

    def _box(self, foot: int) -> tuple[np.ndarray, np.ndarray]:
        """Where foot ``foot`` may land relative to the other foot: ``(lo, hi)`` [m]."""
        fs = self.fs
        x0, x1 = (float(v) for v in fs.reach_x_m)
        w0, w1 = (float(v) for v in fs.width_m)
        if foot == 0:  # right foot: to the right of the left one
            return np.array([x0, -w1]), np.array([x1, -w0])
        return np.array([x0, w0]), np.array([x1, w1])

    # ------------------------------------------------------- finishing the distance
    def _walk_short(self, t: float, dyn: RobotDynamics) -> bool:
        """Between the touch-down of the walk's last step before its closing step and the
        closing step's lift-off: whether the foot that landed stands more than half a
        stride short of the walk's last foothold, along the walk (re-plans shorten steps
        and the swing foot lands relative to the CoM, so a disturbed walk ends short).

        Stands in for re-planning the walk's step count from the measured feet: the
        shortfall rounded to whole strides, one stride at a time."""
        nw = self._n_walk
        times = self._buf["step_times"]
        if not (times[nw - 2, 1] <= t < times[nw - 1, 0]):
            return False
        assert self._along is not None and self.plan is not None
        foot = int(self.plan.footstep_side[nw - 2])
        short = float(np.dot(self._goal - dyn.sole_pos[foot, :2], self._along))
        return short > self._half_stride

    def _extend_walk(self, k: int, t: float) -> int:
        """One stride (two steps of the gait) inserted before the closing step, from where the
        plan's feet stand, the closing step and the final stand after it: a walk pushed
        short finishes its distance. Returns the plan sample of ``t``."""
        plan, b = self.plan, self._buf
        assert plan is not None
        nw, stride = self._n_walk, self._stride
        assert len(b["footsteps"]) == nw  # before the closing step: no recovery steps yet
        period = plan.params.step_period_s
        steps, times, sides = b["footsteps"], b["step_times"], plan.footstep_side
        # the stride's two steps, each a stride ahead of its foot's last foothold; the first
        # takes the closing step's place and times, the second and the closing step (beside
        # it) are appended a step and two steps later
        first, second = steps[nw - 3] + stride, steps[nw - 2] + stride
        closing = second + (steps[nw - 1] - steps[nw - 2])
        t0 = times[nw - 1]
        new_orig = self._orig_steps[nw - 3 : nw] + stride
        self._grow(plan.n + int(round(2 * period / plan.dt)), np.array([second, closing]),
                   sides[[nw - 2, nw - 1]], np.array([t0 + period, t0 + 2 * period]))  # fmt: skip
        plan, b = self.plan, self._buf
        assert plan is not None
        b["footsteps"][nw - 1] = first
        self._orig_steps[nw - 1 :] = new_orig
        self._n_walk = nw + 2
        self.n_walk_extensions += 1
        k = plan.index(t)
        j = nw - 1
        self._replan(k, t, j, StepSolution(np.zeros(2), np.zeros(2), np.zeros(2),
                                           float(b["step_times"][j, 1]) - t, np.zeros(2), 0.0,
                                           True))  # fmt: skip
        return k

    # ------------------------------------------------------- recovery from standing
    def _add_recovery_steps(self, k: int, t: float, dyn: RobotDynamics) -> int:
        """Append a step and a closing step to a plan with none left (standing), nominally in
        place: the foot on the side the DCM leaves toward swings first (the outward step),
        after the gait's double-support transfer of the CoP to the other foot; the step QP
        then places and times them. The tables grow when the plan ends too soon. Returns
        the plan sample of ``t``."""
        plan = self.plan
        assert plan is not None
        params, dt = plan.params, plan.dt
        period, ratio = params.step_period_s, params.double_support_ratio
        ds = ratio * period
        mid_y = 0.5 * (float(dyn.sole_pos[0, 1]) + float(dyn.sole_pos[1, 1]))
        sw = 1 if float(self._xi_f[1]) > mid_y else 0  # left foot toward +y
        st = 1 - sw
        cur = self._buf["foot_pos"][k, :, :2].copy()  # where the plan's feet stand
        ticks = lambda x: round(x / dt) * dt  # noqa: E731 (times on the plan's samples)
        t_lo = ticks(t + ds)
        t_td = ticks(t_lo + (1.0 - ratio) * period)
        t_end = ticks(t_td + ds)
        t_td2 = ticks(t_end + (1.0 - ratio) * period)
        t_end2 = ticks(t_td2 + ds)
        # room for the QP's latest touch-down, the closing step and the final stand
        room = t_lo + self.fs.max_swing_s + ds + period + max(ds, 0.5 * period)
        self._grow(int(round((room + params.final_stand_s) / dt)) + 1,
                   np.array([cur[sw], cur[st]]), np.array([sw, st]),
                   np.array([[t_lo, t_td, t_end], [t_end, t_td2, t_end2]]))  # fmt: skip
        plan, b = self.plan, self._buf
        assert plan is not None
        k = plan.index(t)
        j = len(b["footsteps"]) - 2
        self._stand_step, self._stand_liftoff = j, t_lo
        self.gait_error[:] = 0.0  # the walk's own lag is not a recovery's
        self._learn_from = t + 2.0 * period
        self._disturbed_until = self._learn_from
        # the CoP moves to the stance foot by the lift-off (cubic, as the walk's transfers)
        i_a = plan.index(t_lo)
        goal = cur[st] + np.array([params.zmp_offset_x_m, 0.0])
        zmp = b["zmp_ref"]
        if i_a > k:
            bd, _, _ = cubic_blend((np.arange(k, i_a + 1) - k) / (i_a - k))
            zmp[k : i_a + 1] = zmp[k] + (goal - zmp[k]) * bd[:, None]
        rem = t_td - t
        self._replan(k, t, j, StepSolution(np.zeros(2), np.zeros(2), np.zeros(2), rem,
                                           np.zeros(2), 0.0, True))  # fmt: skip
        self.n_stand_recoveries += 1
        return k

    def _grow(self, n: int, steps: np.ndarray, sides: np.ndarray, times: np.ndarray) -> None:
        """A new plan object: ``steps``/``sides``/``times`` appended, the tables ``n`` samples
        long at least (the rows added hold the last sample)."""
        plan, old = self.plan, self._buf
        assert plan is not None
        n = max(n, plan.n)
        buf: dict[str, np.ndarray] = {}
        for f, arr in old.items():
            if f == "footsteps":
                buf[f] = np.concatenate([arr, steps])
            elif f == "step_times":
                buf[f] = np.concatenate([arr, times])
            else:
                new = np.empty((n, *arr.shape[1:]), dtype=arr.dtype)
                new[: plan.n] = arr
                new[plan.n :] = arr[-1]
                buf[f] = new
        ramp = np.empty((n, 2))
        ramp[: plan.n] = self.contact_ramp
        ramp[plan.n :] = self.contact_ramp[-1]
        self.contact_ramp = ramp
        self._orig_steps = np.concatenate([self._orig_steps, steps])
        self._buf = buf
        t = np.arange(n) * plan.dt
        side = np.concatenate([plan.footstep_side, sides]).astype(plan.footstep_side.dtype)
        self.plan = dataclasses.replace(
            plan, t=t, duration_s=float(t[-1]), footstep_side=side,
            **{f: a.view() for f, a in buf.items()},
        )  # fmt: skip
        self._arr = PlanArrays(
            buf["foot_pos"], buf["foot_vel"], buf["foot_acc"], buf["contact"], buf["zmp_ref"],
            buf["phase"], buf["support"], buf["swing_s"],
        )  # fmt: skip

    # ---------------------------------------------------------------- re-plan
    def _replan(self, k: int, t: float, j: int, sol: StepSolution) -> None:
        """Rewrite the plan from sample ``k`` with step ``j`` moved as ``sol`` says."""
        plan, b, fs = self.plan, self._buf, self.fs
        assert plan is not None
        dt, n = plan.dt, plan.n
        times, steps, sides = b["step_times"], b["footsteps"], plan.footstep_side
        n_st = len(steps)
        tick = plan.index
        # footholds: this step and the next as solved, later ones from the one before (its
        # offset kept, less return_per_step_m toward the original plan)
        steps[j] += sol.du1
        if j + 1 < n_st:
            steps[j + 1] += sol.du2 + sol.du1 if self._closes_after(j) else sol.du2
        ret = fs.return_per_step_m
        for i in range(j + 2, n_st):
            prev = steps[i - 1] - self._orig_steps[i - 1]
            shift = prev - np.clip(prev, -ret, ret)
            if i == n_st - 1:  # the closing step lands beside the last foothold
                shift = prev
            lo, hi = self._box(int(sides[i]))  # and within reach of the foothold before
            steps[i] = np.clip(self._orig_steps[i] + shift, steps[i - 1] + lo, steps[i - 1] + hi)
        # times: this touch-down as solved, later steps shifted with it
        t_td_new = t + sol.remaining_s
        shift_t = t_td_new - float(times[j, 1])
        t_lo = float(times[j, 0])
        if t_lo > t:  # not lifted yet: keep the swing's length where there is time
            t_lo = max(self._earliest_liftoff(j, t), min(t_lo, t_td_new - (times[j, 1] - t_lo)))
            times[j, 0] = t_lo
            if j > 0 and times[j - 1, 2] >= t:  # the step before ends at this lift-off
                times[j - 1, 2] = t_lo
        times[j, 1] = t_td_new
        times[j, 2] += shift_t
        times[j + 1 :] += shift_t

        params = plan.params
        a = self._arr
        ratio, period = params.double_support_ratio, params.step_period_s
        # where each foot stands (its last foothold landed by t), the in-flight swing's state
        cur = self._feet0.copy()
        for i in range(n_st):
            if times[i, 1] <= t:
                cur[int(sides[i])] = steps[i]
        state = a.foot_pos[k].copy(), a.foot_vel[k].copy(), a.foot_acc[k].copy()
        s_k = float(a.swing_s[k])
        # clear the tables from k on (feet standing, double support), then write each step
        # that has not ended by t
        a.foot_vel[k:] = 0.0
        a.foot_acc[k:] = 0.0
        a.foot_pos[k:, :, :2] = cur
        a.foot_pos[k:, :, 2] = 0.0
        a.contact[k:] = True
        a.support[k:] = DOUBLE
        a.swing_s[k:] = -1.0
        a.phase[k:] = -1
        for i in range(n_st):
            if times[i, 2] < t and i < n_st - 1:
                continue
            s_i = int(sides[i])
            i_a, i_l, i_e = tick(times[i, 0]), tick(times[i, 1]), tick(times[i, 2])
            if i_a >= n - 1:  # delayed past the plan's end: the feet stand from here on
                break
            last = i == n_st - 1
            i_g = tick(times[i, 1] + max(ratio * period, 0.5 * period)) if last else i_e
            # the holds end where a later step rewrites the tables (as plan_walk): the foot's
            # at its next lift-off, the ZMP's at the next step's end, if those are written
            foot_until = zmp_until = None
            if i + 2 < n_st and tick(times[i + 2, 0]) < n - 1:
                foot_until = tick(times[i + 2, 0])
            if i + 1 < n_st and tick(times[i + 1, 0]) < n - 1:
                zmp_until = tick(times[i + 1, 2]) + 1
            if times[i, 1] > t:  # not landed: this step's support and swing
                write_support(a, params, i, s_i, i_a, i_l, i_e, cur)
                if times[i, 0] <= t:  # in flight
                    swing = (state[0][s_i], state[1][s_i], state[2][s_i], s_k)
                    self._retarget(k, i_a, i_l, s_i, swing, steps[i], dt)
                    if i == self._lifted:  # over its obstacle still, on the lift's times
                        z0, vz0, az0 = (float(x[s_i][2]) for x in state)
                        self._lift_height(k, i_l, s_i, self._lift_apex, z0, vz0, az0)
                else:
                    write_swing(a, params, s_i, i_a, max(i_l, i_a + 1), cur[s_i], steps[i], dt,
                                foot_until)  # fmt: skip
            cur[s_i] = steps[i]
            write_transfer(a, params, s_i, i_l, i_g, cur, last, zmp_until)
        # the ankle's CoP offset, held on the stance sole to this touch-down
        # (the QP's dp moves the plan's CoP, which holds the offsets of this swing's
        # re-plans before; the support just written is the nominal one)
        if times[j, 0] <= t:
            held = sol.dp + (self._dp_held if self._dp_step == j else 0.0)
            b["zmp_ref"][k : tick(times[j, 1])] += held
            self._dp_held, self._dp_step = held, j
        # support boxes, eq. 5 forces, CoM from the plan's own state at k, contact ramps
        fp = a.foot_pos[k:, :, :2]
        con = a.contact[k:]
        b["support_lo"][k:], b["support_hi"][k:] = support_box(fp, con)
        zmp = b["zmp_ref"][k:]
        off = np.array([params.zmp_offset_x_m, 0.0])
        weight = plan.total_mass_kg * plan.g
        b["force_ref_z"][k:] = reference_forces(zmp, fp, a.support[k:], off, weight)
        self._com_from(k)

    def _com_from(self, k: int) -> None:
        """The CoM reference from sample ``k`` on: the bounded LIPM solution of the ZMP
        reference (less the swing legs' share) from the plan's own CoM at ``k``."""
        plan, b, a = self.plan, self._buf, self._arr
        assert plan is not None
        n, dt = plan.n, plan.dt
        zmp = b["zmp_ref"][k:]
        pos, vel, acc = (np.empty((n - k, 2)) for _ in range(3))
        c0 = b["com_pos"][k, :2].copy()
        lipm_com(np.ascontiguousarray(zmp), c0, self._omega, dt, pos, vel, acc)
        m_sw = plan.params.swing_zmp_mass_kg
        if m_sw > 0.0:  # the swing legs' share of the ZMP, as plan_walk's second pass
            ratio = m_sw / (plan.total_mass_kg * plan.g)
            shift = swing_zmp_shift(a.foot_pos[k:], a.foot_acc[k:], a.contact[k:], pos, acc,
                                    plan.com_height_m, ratio)  # fmt: skip
            lipm_com(np.ascontiguousarray(zmp - shift), c0, self._omega, dt, pos, vel, acc)
        b["com_pos"][k:, :2] = pos
        b["com_vel"][k:, :2] = vel
        b["com_acc"][k:, :2] = acc
        b["zmp_com"][k:] = pos - acc / self._omega**2
        self.contact_ramp[:] = contact_ramps(a.contact, self.gait.contact_ramp_s, dt)

    def _retarget(
        self,
        k: int,
        i_a: int,
        i_l: int,
        sw: int,
        state: tuple[np.ndarray, np.ndarray, np.ndarray, float],
        goal: np.ndarray,
        dt: float,
    ) -> None:
        """The in-flight swing of foot ``sw`` from its reference at ``k`` to ``goal`` at ``i_l``.

        Horizontal: a quintic from the current position, velocity and acceleration to rest
        on ``goal`` at the end of the swing's horizontal window (re-timed). Vertical: the
        gait's height profile, its normalised time carried linearly from the current value
        to 1 at touch-down.
        """
        assert self.plan is not None
        a, params = self._arr, self.plan.params
        p0, v0, a0, s0 = state
        s0 = min(max(s0, 0.0), 1.0)
        i_l = max(i_l, k + 1)
        b_xy = params.swing_xy_window[1]
        i_b = max(k + 1, int(round(i_a + b_xy * (i_l - i_a))))
        idx = np.arange(k, i_l + 1)
        tt = (idx - k) * dt
        dur = (i_b - k) * dt
        for ax in range(2):
            c = _quintic(p0[ax], v0[ax], a0[ax], float(goal[ax]), dur)
            a.foot_pos[idx, sw, ax], a.foot_vel[idx, sw, ax], a.foot_acc[idx, sw, ax] = (
                _quintic_samples(c, np.minimum(tt, dur), tt < dur)
            )
        rate = (1.0 - s0) / max((i_l - k) * dt, dt)
        s = s0 + rate * tt
        z, dz, ddz = swing_height_profile(s, params.swing_height_m, params.swing_height_window)
        a.foot_pos[idx, sw, 2] = z
        a.foot_vel[idx, sw, 2] = dz * rate
        a.foot_acc[idx, sw, 2] = ddz * rate * rate
        a.swing_s[k:i_l] = s[:-1]
        a.foot_pos[i_l:, sw, :2] = goal
        a.foot_pos[i_l:, sw, 2] = 0.0

    # ------------------------------------------------------------------ obstacles
    def _check_obstacle(self, k: int, t: float, dyn: RobotDynamics) -> None:
        """Sample ``k`` is in a swing before the touch-down rules accept a landing: if the
        swing foot's F/T reads a loaded sole's force more than the least it read since the
        lift-off, while the foot is to rise and above the ground it left, it has met an
        obstacle (a riser, unknown to the plan) and its swing is lifted over it, once per
        step. Stands in for re-planning the swing from the terrain the foot has felt."""
        a = self._arr
        sw = 1 if a.contact[k, 0] else 0
        fx, fy, fz = self._est.wrench[sw, :3].tolist()  # Python floats: cheaper arithmetic
        f = math.sqrt(fx * fx + fy * fy + fz * fz)
        if self._air_foot != sw:  # this swing's first sample: the height it lifts off from
            self._air_foot, self._air_z, self._f_min = sw, float(dyn.sole_pos[sw, 2]), f
        if f < self._f_min:  # the least it has read since (a lagging F/T's decay included)
            self._f_min = f
        if not f - self._f_min > self._obstacle_f:  # NaN: no
            return
        if dyn.sole_pos[sw, 2] - self._air_z < self._obstacle_dz:  # the ground it left
            return
        if a.foot_vel[k, sw, 2] <= 0.0:  # descending: a landing, the reference stage's
            return
        times = self._buf["step_times"]
        j, n = 0, len(times)
        while j < n and times[j, 1] <= t:
            j += 1
        if j == n or times[j, 0] > t or j == self._lifted:
            return
        assert self.plan is not None
        if int(self.plan.footstep_side[j]) != sw:
            return
        i_l = self.plan.index(float(times[j, 1]))
        if i_l - k < 6:
            return
        # up from where the foot is, by the gait's own clearance, before it moves on
        z0, vz0, az0 = (float(x[k, sw, 2]) for x in (a.foot_pos, a.foot_vel, a.foot_acc))
        apex = z0 + self.plan.params.swing_height_m
        xy0 = dyn.sole_pos[sw, :2].copy()
        i_r, i_d = k + (i_l - k) // 3, k + (2 * (i_l - k)) // 3
        dt, goal = self.plan.dt, self._buf["footsteps"][j]
        self._lift_times = (t + (i_r - k) * dt, t + (i_d - k) * dt)
        self._lift_height(k, i_l, sw, apex, z0, vz0, az0)
        tt = np.arange(i_l - k + 1) * dt
        t_r, dur = (i_r - k) * dt, (i_d - i_r) * dt
        moving = (tt > t_r) & (tt < t_r + dur)
        u = np.clip(tt - t_r, 0.0, dur)
        sl = slice(k, i_l + 1)
        for ax in range(2):  # held where it is while it rises, then rest to rest to the foothold
            c = _quintic(float(xy0[ax]), 0.0, 0.0, float(goal[ax]), dur)
            a.foot_pos[sl, sw, ax], a.foot_vel[sl, sw, ax], a.foot_acc[sl, sw, ax] = (
                _quintic_samples(c, u, moving)
            )
        self._lifted, self._lift_apex = j, apex
        self.n_obstacle_lifts += 1
        self._com_from(k)

    def _lift_height(
        self, k: int, i_l: int, sw: int, apex: float, z0: float, v0: float, a0: float
    ) -> None:
        """Foot ``sw``'s height from sample ``k`` to its touch-down at ``i_l``, from its
        reference at ``k`` (``z0`` [m], ``v0``, ``a0``): up to ``apex`` [m], held, and down
        to the ground (quintics), so it moves on above what it met; once descending, down
        from where it is. The rise ends and the descent starts at ``_lift_times`` (the
        first and last thirds of what was left of the swing when the foot met the
        obstacle); a touch-down re-planned sooner shortens the hold, then the descent."""
        plan = self.plan
        assert plan is not None
        a, dt = self._arr, plan.dt
        up_t, down_t = self._lift_times
        i_r = min(max(plan.index(up_t), k), i_l)  # the rise ends now at the soonest
        # the descent starts at its time, but leaves it a third of what is left at least
        i_d = max(min(plan.index(down_t), k + (2 * (i_l - k)) // 3), i_r)
        tt = np.arange(i_l - k + 1) * dt
        t_r, t_d, t_l = (i_r - k) * dt, (i_d - k) * dt, (i_l - k) * dt
        sl = slice(k, i_l + 1)
        if v0 < 0.0:  # descending: down from where it is to the touch-down
            c = _quintic(z0, v0, a0, 0.0, max(t_l, dt))
            a.foot_pos[sl, sw, 2], a.foot_vel[sl, sw, 2], a.foot_acc[sl, sw, 2] = (
                _quintic_samples(c, np.minimum(tt, t_l), True)
            )
            return
        up = _quintic(z0, v0, a0, apex, max(t_r, dt))
        down = _quintic(apex, 0.0, 0.0, 0.0, max(t_l - t_d, dt))
        rising, falling = tt < t_r, tt >= t_d
        u_up, u_dn = np.minimum(tt, t_r), np.maximum(tt - t_d, 0.0)
        a.foot_pos[sl, sw, 2] = np.where(
            rising, np.polyval(up, u_up), np.where(falling, np.polyval(down, u_dn), apex)
        )
        for d, x in ((1, a.foot_vel), (2, a.foot_acc)):
            x[sl, sw, 2] = np.where(
                rising,
                np.polyval(np.polyder(up, d), u_up),
                np.where(falling, np.polyval(np.polyder(down, d), u_dn), 0.0),
            )


def _quintic_samples(
    c: np.ndarray, u: np.ndarray, live: np.ndarray | bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration of the polynomial ``c`` (highest first) at times
    ``u`` [s]; the rates are 0 where ``live`` is False (the foot at rest)."""
    vel = np.where(live, np.polyval(np.polyder(c), u), 0.0)
    return np.polyval(c, u), vel, np.where(live, np.polyval(np.polyder(c, 2), u), 0.0)


def _quintic(p0: float, v0: float, a0: float, p1: float, dur: float) -> np.ndarray:
    """Coefficients (highest first) of the quintic from ``(p0, v0, a0)`` to ``(p1, 0, 0)``
    in ``dur`` [s]."""
    T = max(dur, 1e-3)  # noqa: N806
    m = np.array(
        [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
    )
    rhs = np.array([p1 - p0 - v0 * T - 0.5 * a0 * T * T, -v0 - a0 * T, -a0])
    c3, c4, c5 = np.linalg.solve(m, rhs)
    return np.array([c5, c4, c3, 0.5 * a0, v0, p0])
