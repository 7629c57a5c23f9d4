"""Footsteps, ZMP reference, swing-foot trajectories and reference forces (paper §2.1).

This module holds the gait's data (:class:`GaitParams`, :class:`WalkPlan`) and profiles;
:func:`~biped_gym.controllers.walk_planner.plan_walk` builds a plan as described here.
The walk is planned once, offline, on flat ground (the planner is never told
about stairs, slopes or rocking ground) and sampled every ``dt``:

Footsteps.
    The command gives a step length :math:`L = v T` (distance between
    consecutive footholds along x; the CoM advances L per step period).
    ``n_steps`` footholds are placed at ``L, 2L, ..., n L`` ahead of the start,
    alternating feet (the right foot first by default), followed by a closing
    step that brings the trailing foot beside the last foothold, so the plan has
    ``n_steps + 1`` swings (``GaitParams.n_swings``) and the CoM travels
    ``n L`` (the paper's 10 steps of 0.2 m cover 2.0 m). The first swing moves
    its foot by L, half the 2L of a regular swing (acceleration step), and so
    does the closing swing (deceleration step). With ``ramp_steps = r > 0``
    there are ``n + r`` footholds, the first and last ``r`` of them shorter
    (``L j / (r + 1)``), so the CoM speed ramps over ``r + 1`` steps and the
    walk still covers ``n L`` (the controller picks ``r`` from the commanded
    speed: 0 at the paper's 1.44 km/h, 4 at 6 km/h). Footholds are at
    ``centre_y -/+ step_width_m/2`` (right/left), where ``centre`` is the mean of
    the initial foot centres. Walking is straight along +x.

Timing (choice documented here, relied on by the integrator).
    ``[0, t0)``, ``t0 = initial_stand_s``: double-support stand in which the ZMP
    moves (cubic) from the initial CoM (or the mid-feet point) onto the first
    support foot, plus a smooth anticipatory counter-shift toward the first
    swing foot that makes the plan consistent with a CoM at rest at t = 0
    (see ``_start_bump``; without it a from-rest preview run kicks the ZMP by
    ~7 cm in the first milliseconds). Step k occupies ``[t0 + kT, t0 + (k+1)T)``: first the single
    support phase of length ``(1 - ratio) T`` in which the swing foot lifts off,
    swings and touches down, then the double support phase of length
    ``ratio T`` in which the weight (ZMP) moves by a cubic to the foot that just
    landed. Putting the double support at the *end* of a step means the step
    boundaries are exactly the lift-off instants: with the paper's gait
    (T = 0.5 s, 5 % DS, t0 = 0.4 s) step 2 (right foot swinging, left foot
    supporting) starts at t = 1.4 s and its single support lasts until
    1.875 s, so the paper's push at t = 1.4–1.5 s acts entirely in single
    support on the left foot with the right foot swinging (as in the paper's
    Figure 7). With ``double_support_ratio = 0`` (the 6 km/h gait) the transfer
    is instantaneous: at the boundary tick the landed foot becomes the support
    foot, the ZMP reference jumps and the other foot lifts off in the same
    tick (the whole-body controller ramps contact forces itself). After the
    last step lands, both feet stay in contact and the ZMP moves (cubic) to
    the mid-feet point over ``max(ratio T, T/2)`` (at most until the end of the
    plan), then stays there for the rest of ``final_stand_s``.

ZMP reference.
    In single support the ZMP reference is at the support foot's centre (sole
    frame origin, below the ankle, plus ``zmp_offset_x_m``); in double support
    it moves to the next support foot by a cubic :math:`3s^2 - 2s^3` (zero
    slope at both ends).

CoM.
    Kajita preview control (:mod:`biped_gym.controllers.preview`) of the
    cart-table model at constant height, starting at rest at the initial CoM.

Swing foot.
    Sixth-order polynomials in the normalised swing time
    :math:`s = (t - t_{lift}) / T_{ss} \\in [0, 1]`. Height:
    :math:`z(s) = 64 h s^3 (1 - s)^3`, the sixth-order polynomial with zero
    height, velocity and acceleration at lift-off and touch-down and
    :math:`z(1/2) = h` = ``swing_height_m`` (its maximum). Horizontal:
    the sixth-order polynomial with zero velocity and acceleration at both
    ends and passing mid-way at mid-swing, whose s^6 coefficient is zero, i.e.
    :math:`10 s^3 - 15 s^4 + 6 s^5`.

Reference contact forces (eq. 5).
    Single support: the support foot carries :math:`F_z = m g`, the swing foot
    0. Double support (including the stands):
    :math:`F_R = s_L/(s_R + s_L)\\, m g`, :math:`F_L = s_R/(s_R + s_L)\\, m g`
    with :math:`s_R, s_L` the horizontal distances from the reference ZMP to
    the two foot centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from biped_gym.controllers.config import valid_swing_height_window
from biped_gym.robot import SOLE_X_MAX, SOLE_X_MIN

__all__ = [
    "GaitParams",
    "WalkPlan",
    "swing_profile",
    "swing_height_profile",
    "valid_swing_height_window",
    "cubic_blend",
    "contact_forces_eq5",
    "RIGHT",
    "LEFT",
    "DOUBLE",
]

#: Foot / support indices: right foot, left foot, both feet.
RIGHT: int = 0
LEFT: int = 1
DOUBLE: int = 2


@dataclass(frozen=True, kw_only=True)
class GaitParams:
    """Walking command and gait shape.

    Attributes:
        speed_mps: Walking speed [m/s], >= 0 (0: stand).
        step_period_s: Duration T of one step [s], in (0, 10].
        double_support_ratio: Fraction of T in double support, in [0, 0.9].
        n_steps: Number of footholds, >= 0 (0: stand); a closing step is added.
        step_width_m: Lateral distance between the foot centres [m], in (0, 1].
        swing_height_m: Swing-foot apex height above the take-off level [m],
            in [0, 0.5] (0.07 clears the unknown 4 cm stairs).
        swing_height_window: ``None``: the symmetric sixth-order height profile of
            :func:`swing_profile` (apex at mid-swing); ``(a, b)``, 0.1 <= a <= b <= 0.9:
            the foot rises over [0, a], holds its apex over [a, b] and descends over
            [b, 1] of the normalised swing time (:func:`swing_height_profile`).
        initial_stand_s: Stand before the first lift-off [s], > 0; the ZMP moves
            onto the first support foot during it.
        final_stand_s: Stand after the last step lands [s], >= 0 (padding).
        first_swing: Foot that swings first, ``"right"`` or ``"left"``.
        zmp_offset_x_m: Forward offset of the single-support ZMP target from the
            sole-frame origin [m]; must stay inside the sole
            (``SOLE_X_MIN < offset < SOLE_X_MAX``).
        swing_xy_window: Normalised swing-time window ``(a, b)``, 0 <= a < b <= 1,
            inside which the foot moves horizontally; outside it the foot only
            rises (after lift-off) or descends (before touch-down), so it neither
            scuffs nor slides on the ground.
        zmp_sweep_m: ``(start, end)`` [m]: in single support the ZMP target moves along
            the sole's x from ``zmp_offset_x_m + start`` to ``zmp_offset_x_m + end``
            (heel to toe for ``start < end``), linearly in time; double support then
            transfers it from there to the next foot's ``start``. (0, 0) (default): fixed.
        ramp_steps: Acceleration and deceleration steps ``r`` >= 0 added to the walk:
            ``n_steps + r`` footholds, the first ``r`` and the last ``r`` of them
            spaced ``L j / (r + 1)`` (j = 1..r) instead of ``L``, so the CoM speeds up
            and slows down over ``r + 1`` steps and the walk still covers ``n L``
            (it lasts ``r T`` longer). 0 (default): ``n_steps`` footholds ``L`` apart.
        swing_zmp_mass_kg: Effective mass [kg], >= 0, of a point moving with the swing
            foot whose centroidal angular-momentum rate the CoM plan compensates
            (multi-body ZMP correction): the preview control tracks the ZMP reference
            minus ``m [z̈_f (p_f - c) - (p̈_f - c̈) (z_f - z_c)] / (M g)`` (per swing
            foot, horizontal components), so that the point-mass CoM plus the swinging
            leg put the true ZMP on the reference. The reference itself (``zmp_ref``,
            the MPC's and the QP's target) is unchanged. 0 (default): the plain
            point-mass plan.

    Raises:
        ValueError: Naming the field and its allowed range.
    """

    speed_mps: float
    step_period_s: float
    double_support_ratio: float
    n_steps: int
    step_width_m: float = 0.16
    swing_height_m: float = 0.07
    swing_height_window: tuple[float, float] | None = None
    initial_stand_s: float = 0.4
    final_stand_s: float = 1.0
    first_swing: str = "right"
    zmp_offset_x_m: float = 0.0
    swing_xy_window: tuple[float, float] = (0.1, 0.9)
    ramp_steps: int = 0
    zmp_sweep_m: tuple[float, float] = (0.0, 0.0)
    swing_zmp_mass_kg: float = 0.0

    def __post_init__(self) -> None:
        def _check(name: str, ok: bool, allowed: str) -> None:
            val = getattr(self, name)
            if not ok:
                raise ValueError(f"GaitParams.{name}={val!r}: allowed {allowed}")

        def _finite(name: str) -> bool:
            v = getattr(self, name)
            return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

        _check("speed_mps", _finite("speed_mps") and 0.0 <= self.speed_mps <= 5.0, "[0, 5] m/s")
        _check(
            "step_period_s",
            _finite("step_period_s") and 0.0 < self.step_period_s <= 10.0,
            "(0, 10] s",
        )
        _check(
            "double_support_ratio",
            _finite("double_support_ratio") and 0.0 <= self.double_support_ratio <= 0.9,
            "[0, 0.9]",
        )
        _check(
            "n_steps",
            isinstance(self.n_steps, (int, np.integer))
            and not isinstance(self.n_steps, bool)
            and 0 <= self.n_steps <= 10_000,
            "an integer in [0, 10000]",
        )
        _check(
            "step_width_m",
            _finite("step_width_m") and 0.0 < self.step_width_m <= 1.0,
            "(0, 1] m",
        )
        _check(
            "swing_height_m",
            _finite("swing_height_m") and 0.0 <= self.swing_height_m <= 0.5,
            "[0, 0.5] m",
        )
        _check(
            "swing_height_window",
            valid_swing_height_window(self.swing_height_window),
            "None or (a, b) with 0.1 <= a <= b <= 0.9",
        )
        _check(
            "initial_stand_s",
            _finite("initial_stand_s") and 0.0 < self.initial_stand_s <= 60.0,
            "(0, 60] s",
        )
        _check(
            "final_stand_s",
            _finite("final_stand_s") and 0.0 <= self.final_stand_s <= 60.0,
            "[0, 60] s",
        )
        _check("first_swing", self.first_swing in ("right", "left"), "'right' or 'left'")
        win = self.swing_xy_window
        _check(
            "swing_xy_window",
            len(win) == 2 and all(np.isfinite(win)) and 0.0 <= win[0] < win[1] <= 1.0,
            "(a, b) with 0 <= a < b <= 1",
        )
        sw0, sw1 = (float(x) for x in self.zmp_sweep_m)
        _check(
            "zmp_sweep_m",
            len(self.zmp_sweep_m) == 2
            and all(
                math.isfinite(x) and SOLE_X_MIN < self.zmp_offset_x_m + x < SOLE_X_MAX
                for x in (sw0, sw1)
            ),
            f"(start, end) with zmp_offset_x_m + each inside ({SOLE_X_MIN}, {SOLE_X_MAX}) m",
        )
        _check(
            "swing_zmp_mass_kg",
            _finite("swing_zmp_mass_kg") and 0.0 <= self.swing_zmp_mass_kg <= 100.0,
            "[0, 100] kg",
        )
        _check(
            "ramp_steps",
            isinstance(self.ramp_steps, (int, np.integer))
            and not isinstance(self.ramp_steps, bool)
            and 0 <= self.ramp_steps <= 100,
            "an integer in [0, 100]",
        )
        _check(
            "zmp_offset_x_m",
            _finite("zmp_offset_x_m") and SOLE_X_MIN < self.zmp_offset_x_m < SOLE_X_MAX,
            f"({SOLE_X_MIN}, {SOLE_X_MAX}) m (inside the sole)",
        )

    @property
    def step_length_m(self) -> float:
        """Distance between consecutive footholds L = v T [m]."""
        return self.speed_mps * self.step_period_s

    @property
    def is_standing(self) -> bool:
        """True when the command is a stand (no steps or zero speed)."""
        return self.n_steps == 0 or self.speed_mps == 0.0

    @property
    def n_swings(self) -> int:
        """Swing phases: ``n_steps + ramp_steps`` footholds and the closing step (0 standing)."""
        return 0 if self.is_standing else self.n_steps + self.ramp_steps + 1

    @property
    def duration_s(self) -> float:
        """Total plan duration [s] (stands included)."""
        n = self.n_swings
        return self.initial_stand_s + n * self.step_period_s + self.final_stand_s


def cubic_blend(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic :math:`3s^2 - 2s^3` with zero slope at both ends.

    Args:
        s: Normalised time, clipped to [0, 1].

    Returns:
        ``(b, db/ds, d2b/ds2)``.
    """
    s = np.clip(s, 0.0, 1.0)
    return 3 * s**2 - 2 * s**3, 6 * s - 6 * s**2, 6 - 12 * s


def swing_profile(
    s: np.ndarray, height_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sixth-order swing polynomials in normalised time.

    Horizontal progress :math:`\\sigma(s) = 10s^3 - 15s^4 + 6s^5` (zero velocity
    and acceleration at both ends, :math:`\\sigma(1/2) = 1/2`) and height
    :math:`z(s) = 64 h s^3 (1 - s)^3` (zero position, velocity and acceleration
    at both ends, :math:`z(1/2) = h`).

    Args:
        s: Normalised swing time, clipped to [0, 1].
        height_m: Apex height h [m].

    Returns:
        ``(sigma, dsigma/ds, d2sigma/ds2, z, dz/ds, d2z/ds2)`` (z in [m]).
    """
    s = np.clip(s, 0.0, 1.0)
    sig = 10 * s**3 - 15 * s**4 + 6 * s**5
    dsig = 30 * s**2 - 60 * s**3 + 30 * s**4
    ddsig = 60 * s - 180 * s**2 + 120 * s**3
    # z = 64 h (s^3 - 3 s^4 + 3 s^5 - s^6)
    c = 64.0 * height_m
    z = c * (s**3 - 3 * s**4 + 3 * s**5 - s**6)
    dz = c * (3 * s**2 - 12 * s**3 + 15 * s**4 - 6 * s**5)
    ddz = c * (6 * s - 36 * s**2 + 60 * s**3 - 30 * s**4)
    return sig, dsig, ddsig, z, dz, ddz


def swing_height_profile(
    s: np.ndarray, height_m: float, window: tuple[float, float] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Swing-foot height in normalised time.

    ``window is None``: :math:`z(s) = 64 h s^3 (1 - s)^3` (as :func:`swing_profile`, apex
    at 1/2). ``window = (a, b)``: a quintic (minimum-jerk) rise to h over [0, a], the apex
    height h held over [a, b] and a quintic descent over [b, 1]; zero velocity and
    acceleration at lift-off, at a, at b and at touch-down. A quick rise and a late descent
    keep the foot high while it moves forward, so that it neither catches an unknown edge
    at lift-off nor stubs an unknown riser before its foothold.

    Args:
        s: Normalised swing time, clipped to [0, 1].
        height_m: Apex height h [m].
        window: ``(a, b)`` with 0 < a <= b < 1, or ``None``.

    Returns:
        ``(z, dz/ds, d2z/ds2)`` [m].
    """
    if window is None:
        _, _, _, z, dz, ddz = swing_profile(s, height_m)
        return z, dz, ddz
    a, b = float(window[0]), float(window[1])
    s = np.clip(s, 0.0, 1.0)
    up, down = s < a, s > b
    d = np.where(up, a, np.where(down, 1.0 - b, 1.0))
    u = np.where(up, s / a, np.where(down, (s - b) / (1.0 - b), 0.0))
    sig = 10 * u**3 - 15 * u**4 + 6 * u**5
    dsig = (30 * u**2 - 60 * u**3 + 30 * u**4) / d
    ddsig = (60 * u - 180 * u**2 + 120 * u**3) / d**2
    h = height_m
    z = np.where(up, h * sig, np.where(down, h * (1.0 - sig), h))
    dz = np.where(up, h * dsig, np.where(down, -h * dsig, 0.0))
    ddz = np.where(up, h * ddsig, np.where(down, -h * ddsig, 0.0))
    return z, dz, ddz


def contact_forces_eq5(
    zmp_xy: np.ndarray,
    feet_xy: np.ndarray,
    total_weight_n: float,
) -> np.ndarray:
    """Double-support vertical force split of eq. (5).

    :math:`F_R = s_L/(s_R+s_L)\\, mg`, :math:`F_L = s_R/(s_R+s_L)\\, mg`, where
    :math:`s_R, s_L` are the horizontal distances from the ZMP to the right and
    left foot centres.

    Args:
        zmp_xy: Reference ZMP [m], shape (..., 2).
        feet_xy: Foot centres [m], shape (..., 2, 2) ``[right, left]``.
        total_weight_n: :math:`m g` [N].

    Returns:
        ``[F_R, F_L]`` [N], shape (..., 2); sums to ``total_weight_n``.
    """
    s = np.linalg.norm(feet_xy - zmp_xy[..., None, :], axis=-1)  # (..., 2) [s_R, s_L]
    tot = s.sum(axis=-1, keepdims=True)
    # Both feet at the ZMP (degenerate): split evenly.
    w = np.divide(s[..., ::-1], tot, out=np.full_like(s, 0.5), where=tot > 0.0)
    return w * total_weight_n


@dataclass(frozen=True, kw_only=True)
class WalkPlan:
    """A walk sampled every ``dt`` from t = 0 to ``duration_s`` (inclusive).

    All arrays are read-only. Feet are indexed ``[right=0, left=1]``; positions
    are sole-frame origins (sole centre below the ankle) in the world frame,
    flat ground at z = 0.

    Attributes:
        params: The gait parameters.
        dt: Sample period [s].
        com_height_m: CoM height [m].
        total_mass_kg: Robot mass [kg].
        g: Gravity [m/s^2].
        t: Sample times [s], shape (n,).
        com_pos: CoM position [m], shape (n, 3) (z = com_height_m).
        com_vel: CoM velocity [m/s], shape (n, 3) (z = 0).
        com_acc: CoM acceleration [m/s^2], shape (n, 3) (z = 0).
        zmp_ref: Planned ZMP reference [m], shape (n, 2).
        zmp_com: Cart-table ZMP of the planned CoM, ``com - z_c/g com_acc`` [m],
            shape (n, 2): the ZMP that the CoM trajectory actually implies
            (equal to ``zmp_ref`` within the preview error, ~1 mm).
        foot_pos: Sole-centre positions [m], shape (n, 2, 3).
        foot_vel: Sole-centre velocities [m/s], shape (n, 2, 3).
        foot_acc: Sole-centre accelerations [m/s^2], shape (n, 2, 3).
        contact: Planned stance per foot, shape (n, 2) bool.
        force_ref_z: Reference vertical contact forces of eq. (5) [N], shape (n, 2).
        phase: Step index k during step k, -1 in the stands, shape (n,) int.
        support: ``RIGHT`` (0), ``LEFT`` (1) or ``DOUBLE`` (2) per sample, shape (n,).
        swing_s: Normalised swing time in [0, 1] during single support, -1
            otherwise, shape (n,).
        support_lo: Lower corner of the axis-aligned box around the contact
            feet's sole rectangles (the support polygon's bounding box) [m],
            shape (n, 2).
        support_hi: Upper corner of that box [m], shape (n, 2).
        footsteps: Planned footholds (sole centres, xy) [m], shape (k, 2).
        footstep_side: Foot of each footstep (``RIGHT``/``LEFT``), shape (k,).
        step_times: ``[t_start (lift-off), t_touchdown, t_end]`` per step [s],
            shape (k, 3).
        duration_s: ``t[-1]`` [s].
    """

    params: GaitParams
    dt: float
    com_height_m: float
    total_mass_kg: float
    g: float
    t: np.ndarray
    com_pos: np.ndarray
    com_vel: np.ndarray
    com_acc: np.ndarray
    zmp_ref: np.ndarray
    zmp_com: np.ndarray
    foot_pos: np.ndarray
    foot_vel: np.ndarray
    foot_acc: np.ndarray
    contact: np.ndarray
    force_ref_z: np.ndarray
    phase: np.ndarray
    support: np.ndarray
    swing_s: np.ndarray
    support_lo: np.ndarray
    support_hi: np.ndarray
    footsteps: np.ndarray
    footstep_side: np.ndarray
    step_times: np.ndarray
    duration_s: float = field(default=0.0)

    def __post_init__(self) -> None:
        for val in self.__dict__.values():
            if isinstance(val, np.ndarray):
                val.setflags(write=False)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    def index(self, t: float) -> int:
        """Sample index nearest to time ``t`` [s], clamped to ``[0, n - 1]``."""
        i = int(round(float(t) / self.dt))
        return min(max(i, 0), self.n - 1)


def __getattr__(name: str) -> Any:
    """``plan_walk`` (and ``_schedule``) moved to :mod:`biped_gym.controllers.walk_planner`;
    imported lazily here (that module imports this one)."""
    if name in ("plan_walk", "_schedule"):
        from biped_gym.controllers import walk_planner

        return getattr(walk_planner, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
