"""Adaptations of the whole-body QP to what the sensors read (not in the paper).

Three rules, each a stage with ``reset`` (once per episode) and ``step`` (once per tick),
run by :class:`~biped_gym.controllers.controller.WBCController` after the reference stage
and before the MPC. Each changes QP parameters only through :class:`WholeBodyQP`'s
setters, and each is switched off by its config value (see the classes):

* :class:`BaseRelax`: the yielding base task (stiff at slow gaits, compliant under a push);
* :class:`UnevenCop`: the narrowed CoP range while the loaded soles disagree;
* :class:`AnkleSettle`: bounded ankle torques just after a touch-down.

Also here: the speed schedule of the base task (:func:`scheduled_gains`), which picks the
stiff gains :class:`BaseRelax` relaxes from.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numba import njit

from biped_gym import robot
from biped_gym._jit import bind
from biped_gym.controllers.config import (
    AnkleSettleConfig,
    BaseRelaxConfig,
    Pair,
    UnevenCopConfig,
    WbcGains,
)
from biped_gym.controllers.estimator import StateEstimator
from biped_gym.controllers.wbc import WholeBodyQP

#: The desired CoP is kept this far inside the sole rectangle [m] (and inside the QP's range).
COP_BOX_MARGIN_M = 0.02


def ramp(s: float, up: bool, rise_s: float, fall_s: float, dt: float) -> float:
    """One tick of a blend weight in [0, 1]: toward 1 over ``rise_s`` while ``up``, else
    toward 0 over ``fall_s`` [s] (at least one tick each)."""
    if up:
        return min(1.0, s + dt / max(rise_s, dt))
    return max(0.0, s - dt / max(fall_s, dt))


def schedule_fraction(schedule_mps: tuple[float, float], speed: float) -> float:
    """Where a gait of commanded ``speed`` [m/s] lies in ``schedule_mps`` (lo, hi):
    0 at and below lo (slow), 1 at and above hi (fast)."""
    lo, hi = schedule_mps
    return min(1.0, max(0.0, (speed - lo) / (hi - lo)))


def scheduled_gains(
    gains: WbcGains,
    slow_base_gains: tuple[float, tuple[float, float, float], tuple[float, float, float]] | None,
    schedule_mps: tuple[float, float],
    speed: float,
) -> WbcGains:
    """The QP's gains for a gait of commanded ``speed`` [m/s]: ``gains`` with its base task
    blended from ``slow_base_gains`` (slow) to its own (fast) over ``schedule_mps``."""
    s = schedule_fraction(schedule_mps, speed)
    if slow_base_gains is None or s >= 1.0:
        return gains
    w_s, kp_s, kd_s = slow_base_gains
    g = gains
    return dataclasses.replace(
        g,
        w_base=(1.0 - s) * float(w_s) + s * g.w_base,
        kp_base=(1.0 - s) * np.asarray(kp_s, dtype=float) + s * g.kp_base,
        kd_base=(1.0 - s) * np.asarray(kd_s, dtype=float) + s * g.kd_base,
    )


class BaseRelax:
    """Yielding base task: blend the QP's base gains from the stiff (scheduled) ones toward
    ``qp.gains``'s (Table 2) while the IMU reads a tilt or roll/pitch rate over the thresholds,
    and for ``hold_s`` after.

    Reads: the estimated base rotation and angular velocity, the time.
    Writes: the QP's base gains (``set_base_gains``); ``s`` (0 stiff … 1 relaxed),
    ``n_events`` (relaxations this episode). Config ``adaptations.base_relax``; off
    (``enabled`` false) when ``tilt_deg`` is ``None`` or the stiff and relaxed gains are equal.
    """

    def __init__(self, cfg: BaseRelaxConfig, qp: WholeBodyQP, dt: float) -> None:
        self.cfg, self.qp, self.dt = cfg, qp, dt
        self.enabled = False
        self.s = 0.0
        self.n_events = 0

    def reset(self, relaxed: WbcGains) -> None:
        """Take the QP's current base gains as the stiff ones; ``relaxed`` holds the others."""
        cfg = self.cfg
        # The base gains (w, kp[3], kd[3]) the QP reads, and the stiff and relaxed values
        # they blend between.
        self._stiff = self.qp.base_gains()
        self._now = self._stiff.copy()
        self._delta = (
            np.concatenate([[relaxed.w_base], relaxed.kp_base, relaxed.kd_base]) - self._stiff
        )
        self.enabled = cfg.tilt_deg is not None and bool(np.any(self._delta))
        f = cfg.keep_factor
        tilt0 = cfg.tilt_deg or 0.0
        self._cos = (math.cos(math.radians(tilt0)), math.cos(math.radians(f * tilt0)))
        rate0 = math.radians(cfg.rate_dps)
        self._rate2 = (rate0 * rate0, (f * rate0) ** 2)
        self.s = 0.0
        self._until = -math.inf
        self.n_events = 0

    def step(self, t: float, est: StateEstimator) -> None:
        """One tick at time ``t`` [s]."""
        cfg = self.cfg
        s0 = s = self.s
        i = 1 if s0 > 0.0 else 0  # relaxed or returning: the keep thresholds
        tilted = est.base_rot[2, 2] < self._cos[i]
        wx, wy = est.v[3:5].tolist()  # Python floats: the same doubles, cheaper arithmetic
        if tilted or wx * wx + wy * wy > self._rate2[i]:
            if t >= self._until:
                self.n_events += 1
            self._until = t + cfg.hold_s
        s = ramp(s, t < self._until, cfg.attack_s, cfg.return_s, self.dt)
        if s != s0:
            self.s = s
            now = self._now
            np.multiply(self._delta, s, out=now)
            now += self._stiff
            self.qp.set_base_gains(now)


@njit(cache=True, nogil=True)
def soles_disagree(
    wrench: np.ndarray,  # (2, 6) measured sole wrenches
    sole_pos: np.ndarray,  # (2, 3) estimated sole positions [m]
    sole_rot: np.ndarray,  # (2, 3, 3) estimated sole orientations
    f_min: float,  # both normal forces above this [N]
    cos_tilt: float,  # cosine of the largest relative tilt of the two soles
    dz_max: float,  # largest height difference of the two soles [m]
) -> bool:
    """Whether two loaded soles stand on different ground: both F/T normal forces exceed
    ``f_min`` and the soles are tilted against each other by more than ``acos(cos_tilt)``
    or stand more than ``dz_max`` apart in height."""
    if wrench[0, 2] <= f_min or wrench[1, 2] <= f_min:
        return False
    tr = 0.0  # trace(R0^T R1) = 1 + 2 cos(relative angle)
    for a in range(3):
        for b in range(3):
            tr += sole_rot[0, a, b] * sole_rot[1, a, b]
    return 0.5 * (tr - 1.0) < cos_tilt or abs(sole_pos[0, 2] - sole_pos[1, 2]) > dz_max


class UnevenCop:
    """Uneven-ground CoP range (``adaptations.uneven_cop``): narrow the QP's CoP x range to
    ``cop_x_m`` while the two loaded soles disagree in tilt or height, and for ``hold_s``
    after (slow gaits only: the range fades out over the base-gain speed schedule).

    Owns the desired-CoP box (``cop_box``, sole frame [m]: x_min, x_max, y_min, y_max) the
    ZMP stage clamps the CoP reference to: :data:`COP_BOX_MARGIN_M` inside the sole and
    inside the QP's range.

    Reads: the measured wrenches, the estimated sole poses, :class:`BaseRelax`'s ``s``.
    Writes: the QP's CoP x range (``set_cop_x``), ``cop_box``, ``s``, ``n_events``.
    Off (``enabled`` false) when ``cop_x_m`` is ``None`` or at fast gaits.
    """

    def __init__(
        self, cfg: UnevenCopConfig, qp: WholeBodyQP, dt: float, force_n: float, schedule: Pair
    ) -> None:
        # force_n: F/T normal force of a loaded sole [N]; schedule: the base-gain speed
        # schedule (lo, hi) [m/s] the range fades out over
        self.cfg, self.qp, self.dt = cfg, qp, dt
        self.force_n, self.schedule = force_n, schedule
        m = COP_BOX_MARGIN_M
        self.cop_box = np.array(
            [
                robot.SOLE_X_MIN + m,
                robot.SOLE_X_MAX - m,
                -robot.SOLE_Y_HALF + m,
                robot.SOLE_Y_HALF - m,
            ]
        )
        self.enabled = False
        self.s = 0.0
        self.n_events = 0
        self._disagree: Callable[..., bool] | None = None  # soles_disagree, bound

    def reset(self, speed: float) -> None:
        """New episode at commanded ``speed`` [m/s]: the whole sole's range (limits) and the
        narrowed one; the QP gets the whole one."""
        cfg = self.cfg
        full = self.qp.cop_x_range()
        self._full = np.array(full)
        self._narrow = self._full.copy()
        if cfg.cop_x_m is not None:
            # slow gaits only, like qp.slow_base_gains
            sp = schedule_fraction(self.schedule, speed)
            narrow = (max(full[0], cfg.cop_x_m[0]), min(full[1], cfg.cop_x_m[1]))
            self._narrow[:] = (1.0 - sp) * np.array(narrow) + sp * self._full
        self.enabled = bool(np.any(self._narrow != self._full))
        self._cos = math.cos(math.radians(cfg.tilt_deg))
        self.s = 0.0
        self._until = -math.inf
        self.n_events = 0
        self.set_cop_x(full[0], full[1])

    def step(self, t: float, est: StateEstimator, base_relax_s: float) -> None:
        """One tick at time ``t`` [s]; ``base_relax_s``: :class:`BaseRelax`'s blend weight."""
        cfg = self.cfg
        # a push tips the feet: while the base task yields, only an active range is held
        pushed = cfg.calm_only and base_relax_s > 0.0 and self.s == 0.0
        if self._disagree is None:  # bound to the estimator's arrays' types, once
            self._disagree = bind(
                soles_disagree, est.wrench, est.sole_pos, est.sole_rot, self.force_n,
                self._cos, cfg.step_m,
            )  # fmt: skip
        if not pushed and self._disagree(
            est.wrench, est.sole_pos, est.sole_rot, self.force_n, self._cos,
            cfg.step_m,
        ):  # fmt: skip
            if t >= self._until:
                self.n_events += 1
            self._until = t + cfg.hold_s
        s0 = self.s
        s = ramp(s0, t < self._until, cfg.blend_s, cfg.blend_s, self.dt)
        if s != s0:
            self.s = s
            lo, hi = self._full, self._narrow
            self.set_cop_x(lo[0] + s * (hi[0] - lo[0]), lo[1] + s * (hi[1] - lo[1]))

    def set_cop_x(self, xmin: float, xmax: float) -> None:
        """The QP's CoP x range [m] (both soles) and the desired-CoP box inside it."""
        self.qp.set_cop_x(xmin, xmax)
        box = self.cop_box
        box[0] = max(robot.SOLE_X_MIN + COP_BOX_MARGIN_M, xmin)
        box[1] = min(robot.SOLE_X_MAX - COP_BOX_MARGIN_M, xmax)


class AnkleSettle:
    """Ankle settle (``adaptations.ankle_settle``): bound the ankle torques of a foot whose
    contact began less than ``free_s`` ago to ``torque_frac`` of their limits.

    Reads: the reference contact weights (after the touch-down rules), the time.
    Writes: the QP's torque limits (``set_torque_limits``). Off (``enabled`` false) when
    ``free_s`` is 0 (the limits stay the QP's ``tau_max``).
    """

    def __init__(self, cfg: AnkleSettleConfig, qp: WholeBodyQP) -> None:
        self.cfg, self.qp = cfg, qp
        self.enabled = cfg.free_s > 0.0
        self._lim = qp.tau_max.copy()
        self._was_on = [True, True]
        self._on_since = [-1e9, -1e9]
        self._frac = [1.0, 1.0]

    def reset(self) -> None:
        """Both feet start on the ground; the QP gets its full torque limits."""
        self._was_on = [True, True]  # both feet start on the ground
        self._on_since = [-1e9, -1e9]
        self._lim = self.qp.tau_max.copy()
        self._frac = [1.0, 1.0]  # each foot's fraction of the ankle limits in _lim
        self.qp.set_torque_limits(self._lim)

    def step(self, t: float, contact: np.ndarray) -> None:
        """One tick at time ``t`` [s] with the reference ``contact`` weights (2,)."""
        cfg = self.cfg
        lim, tmax = self._lim, self.qp.tau_max
        fracs = self._frac
        changed = False
        for i in range(2):
            on = bool(contact[i] > 0.0)
            if on and not self._was_on[i]:
                self._on_since[i] = t
            self._was_on[i] = on
            frac = 1.0
            if on and t - self._on_since[i] < cfg.free_s:
                frac = cfg.torque_frac
            if frac != fracs[i]:  # the limits are written only when a fraction changes
                fracs[i] = frac
                changed = True
                j = 5 * i + 3  # ankle pitch, ankle roll of this leg (actuated order)
                lim[j] = frac * tmax[j]
                lim[j + 1] = frac * tmax[j + 1]
        if changed:
            self.qp.set_torque_limits(lim)
