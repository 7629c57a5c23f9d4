"""The ZMP stage: the paper's ZMP MPC on top of the reference stage's CoM reference.

:class:`ZmpStage` compares the measured ZMP with the plan's, both through the F/T sensor
lag, lets :class:`~biped_gym.controllers.zmp_mpc.ZmpMpc` turn the error into CoM offsets,
adds them to the QP's CoM reference, and sets the desired CoP of each sole from the
plan's ZMP. With ``follow_feet`` (the stepping controller) the plan's ZMP and support box
are first moved with the feet where they landed (:func:`follow_feet`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numba import njit

from biped_gym._jit import bind
from biped_gym.controllers.config import MpcConfig
from biped_gym.controllers.estimator import StateEstimator
from biped_gym.controllers.gait import WalkPlan
from biped_gym.controllers.wbc import WbcReference
from biped_gym.controllers.zmp_mpc import ZmpMpc


@njit(cache=True, nogil=True)
def zmp_error(
    zmp_ref: np.ndarray,  # (2,) planned ZMP [m]
    zmp_ref_lag: np.ndarray,  # in/out (2,) the reference through the sensor lag
    alpha: float,  # lag filter coefficient
    zmp_meas: np.ndarray,  # (2,) measured ZMP (NaN without contact force)
    err: np.ndarray,  # out (2,) measured minus lagged reference
) -> bool:
    """Lag the reference like the F/T sensors; True when the measured ZMP is finite."""
    for a in range(2):
        zmp_ref_lag[a] += alpha * (zmp_ref[a] - zmp_ref_lag[a])
        err[a] = zmp_meas[a] - zmp_ref_lag[a]
    return math.isfinite(zmp_meas[0]) and math.isfinite(zmp_meas[1])


@njit(cache=True, nogil=True)
def follow_feet(
    zmp_ref: np.ndarray,  # (2,) planned ZMP [m]
    lo: np.ndarray,  # (2,) planned support box [m]
    hi: np.ndarray,
    force_z: np.ndarray,  # (2,) the plan's reference normal forces (right, left) [N]
    foot_plan: np.ndarray,  # (2, 3) the plan's feet [m]
    sole_pos: np.ndarray,  # (2, 3) the estimated soles [m]
    out: np.ndarray,  # out (3, 2): the moved ZMP, lo, hi
) -> None:
    """The plan's ZMP and support box moved with the feet: by each foot's landing offset
    (estimated sole less planned foot) weighted by its share of the reference normal force
    (the ZMP is the force-weighted mean of the soles' CoPs). The QP's stance tasks hold the
    CoM relative to the soles, and the swing foot lands relative to the CoM, so a foot
    off its planned foothold moves the whole support; a world-frame ZMP would put the CoP
    reference that far off on the sole (a stepping plan's footholds are where the planner
    would have the feet, not where they are)."""
    f = force_z[0] + force_z[1]
    w = 0.5 if f <= 0.0 else force_z[0] / f
    for a in range(2):
        o = w * (sole_pos[0, a] - foot_plan[0, a]) + (1.0 - w) * (sole_pos[1, a] - foot_plan[1, a])
        out[0, a] = zmp_ref[a] + o
        out[1, a] = lo[a] + o
        out[2, a] = hi[a] + o


class ComOffsets(NamedTuple):
    """:func:`add_com_offsets`'s arrays: the MPC's outputs, the CoM reference, the log."""

    dx: np.ndarray  # (2,) [m]
    dv: np.ndarray  # (2,) [m/s]
    da: np.ndarray  # (2,) [m/s^2]
    com_pos: np.ndarray  # in/out (3,)
    com_vel: np.ndarray
    com_acc: np.ndarray
    log: np.ndarray  # out (n, 2) the episode's logged dx


@njit(cache=True, nogil=True)
def add_com_offsets(row: np.ndarray, offs: ComOffsets) -> None:
    """Add the MPC's CoM offsets to the reference (x, y); log dx in row ``row[0]`` (a float:
    exact)."""
    dx, dv, da, com_pos, com_vel, com_acc, log_all = offs
    log = log_all[int(row[0])]
    for a in range(2):
        com_pos[a] += dx[a]
        com_vel[a] += dv[a]
        com_acc[a] += da[a]
        log[a] = dx[a]


@njit(cache=True, nogil=True)
def cop_reference(
    zmp_ref: np.ndarray,  # (2,) world xy
    sole_pos: np.ndarray,  # (2, 3)
    sole_rot: np.ndarray,  # (2, 3, 3)
    box: np.ndarray,  # x_min, x_max, y_min, y_max in the sole frame [m]
    cop: np.ndarray,  # out (2, 2)
) -> None:
    """The reference ZMP seen from each sole frame (z = 0 offset), clamped to ``box``."""
    for i in range(2):
        dx = zmp_ref[0] - sole_pos[i, 0]
        dy = zmp_ref[1] - sole_pos[i, 1]
        R = sole_rot[i]  # noqa: N806
        cx = R[0, 0] * dx + R[1, 0] * dy
        cy = R[0, 1] * dx + R[1, 1] * dy
        cop[i, 0] = min(max(cx, box[0]), box[1])
        cop[i, 1] = min(max(cy, box[2]), box[3])


class ZmpStage:
    """ZMP error -> MPC CoM offsets -> desired CoP per sole.

    Reads: plan sample ``k`` (ZMP reference, support box), the measured ZMP, the sole
    poses, the desired-CoP box. Writes: ``ref.com_*`` (x, y offsets added), ``ref.cop``,
    the logged offset row, ``n_failures``. Config ``mpc``; with ``mpc.enabled`` false only
    the CoP is set. ``follow_feet``: the plan's ZMP and support box move with the feet where
    they landed (:func:`follow_feet`; the stepping controller's).
    """

    def __init__(
        self, cfg: MpcConfig, dt: float, ref: WbcReference, follow_feet: bool = False
    ) -> None:
        self.cfg, self.dt, self.ref = cfg, dt, ref
        self.follow_feet = follow_feet
        self._moved = np.zeros((3, 2))  # follow_feet's ZMP, lo, hi
        self._follow: Callable[..., None] | None = None
        self.mpc: ZmpMpc | None = None
        self._zmp_ref_lag = np.zeros(2)
        self._zmp_err = np.zeros(2)
        lag = cfg.sensor_lag_s
        self._lag_alpha = dt / (dt + lag) if lag > 0 else 1.0
        self.n_failures = 0
        self._row = np.zeros(1)  # add_com_offsets's log row (per tick)
        self._offs: ComOffsets | None = None
        # zmp_error and cop_reference bound to their arguments' types at the first step
        self._zmp_error: Callable[..., bool] | None = None
        self._cop_reference: Callable[..., None] = cop_reference

    def reset(self, plan: WalkPlan) -> None:
        """New episode on ``plan`` (a new MPC for its CoM height)."""
        cfg = self.cfg
        self.mpc = (
            ZmpMpc(
                dt=self.dt,
                horizon=cfg.horizon,
                knot_dt=cfg.knot_dt_s,
                sensor_lag_s=cfg.sensor_lag_s,
                com_height_m=plan.com_height_m,
                R=cfg.R,
                acc_bound=cfg.acc_bound_mps2,
            )
            if cfg.enabled
            else None
        )
        self._zmp_ref_lag[:] = plan.zmp_ref[0]
        self.n_failures = 0

    def step(
        self, k: int, plan: WalkPlan, est: StateEstimator, cop_box: np.ndarray, dx_log: np.ndarray
    ) -> np.ndarray:
        """One tick on plan sample ``k``; row ``k`` of ``dx_log`` (n, 2) gets the CoM offset.
        Returns the ZMP reference (2,) [m] (the plan's, moved with the feet with
        ``follow_feet``)."""
        ref = self.ref
        # measured (lagged) ZMP against the reference passed through the same lag
        zr, lo, hi = plan.zmp_ref[k], plan.support_lo[k], plan.support_hi[k]
        if self.follow_feet:
            mv = self._moved
            if self._follow is None:
                row = np.zeros((2, 2))[:, 0]  # a plan row's layout ("A")
                self._follow = bind(follow_feet, row, row, row, row, np.zeros((2, 6))[:, ::2],
                                    est.sole_pos, mv)  # fmt: skip
            self._follow(zr, lo, hi, plan.force_ref_z[k], plan.foot_pos[k], est.sole_pos, mv)
            zr, lo, hi = mv[0], mv[1], mv[2]
        err = self._zmp_err
        if self._zmp_error is None:
            # a plan's row may be strided (a planner's own table): bound to any layout ("A")
            zr_any = np.zeros((2, 2))[:, 0]
            self._zmp_error = bind(
                zmp_error, zr_any, self._zmp_ref_lag, self._lag_alpha, est.zmp, err
            )
            self._cop_reference = bind(
                cop_reference, zr_any, est.sole_pos, est.sole_rot, cop_box, ref.cop
            )
        finite = self._zmp_error(zr, self._zmp_ref_lag, self._lag_alpha, est.zmp, err)
        if self.mpc is not None and finite:
            dx, dv, da = self.mpc.step(err, zr, lo, hi)
            if self.mpc.last_status != "ok":
                self.n_failures += 1
            o = self._offs
            if o is None or dx is not o.dx or dx_log is not o.log:  # a new MPC or log
                o = ComOffsets(dx, dv, da, ref.com_pos, ref.com_vel, ref.com_acc, dx_log)
                self._offs = o
                self._add_com_offsets = bind(add_com_offsets, self._row, o)
            self._row[0] = min(k, plan.n - 1)
            self._add_com_offsets(self._row, o)
        # Desired CoP per foot: the reference ZMP seen from each sole, clamped to the sole.
        self._cop_reference(zr, est.sole_pos, est.sole_rot, cop_box, ref.cop)
        return zr
