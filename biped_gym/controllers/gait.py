"""Footsteps, ZMP reference, swing-foot trajectories and reference forces (paper §2.1).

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

from biped_gym.controllers.preview import PreviewController
from biped_gym.robot import SOLE_X_MAX, SOLE_X_MIN, SOLE_Y_HALF

__all__ = [
    "GaitParams",
    "WalkPlan",
    "plan_walk",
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


def valid_swing_height_window(window: Any) -> bool:
    """``None``, or ``(a, b)`` with 0.1 <= a <= b <= 0.9 (see :func:`swing_height_profile`)."""
    if window is None:
        return True
    try:
        a, b = (float(x) for x in window)
    except (TypeError, ValueError):
        return False
    return 0.1 <= a <= b <= 0.9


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


def _schedule(params: GaitParams, feet_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Footholds (k, 2) and swing sides (k,) of a walk.

    ``n_steps`` footholds ``L, 2L, ..., nL`` ahead of the start (each one step
    length L ahead of the previous foothold), then a closing step that puts the
    trailing foot beside the last one, so the CoM travels ``n L`` (the paper's
    10 steps of 0.2 m cover 2.0 m). The first swing moves its foot by L, half
    the 2L of a regular swing (acceleration step), and so does the closing
    swing (deceleration step).
    """
    n = params.n_swings
    length = params.step_length_m
    centre = feet_xy.mean(axis=0)
    lat = np.array([centre[1] - params.step_width_m / 2, centre[1] + params.step_width_m / 2])
    first = RIGHT if params.first_swing == "right" else LEFT
    sides = np.array([(first + k) % 2 for k in range(n)], dtype=int)
    steps = np.zeros((n, 2))
    cur = feet_xy.copy()
    r = params.ramp_steps
    n_foot = n - 1  # footholds before the closing step
    x = centre[0]
    for k in range(n):
        sw = sides[k]
        sup = 1 - sw
        if k == n - 1:
            x = cur[sup, 0]
        else:
            j = k + 1  # foothold number 1..n_foot
            x += length * min(1.0, j / (r + 1), (n_foot + 1 - j) / (r + 1))
        steps[k] = (x, lat[sw])
        cur[sw] = steps[k]
    return steps, sides


def _start_bump(zmp: np.ndarray, com0: np.ndarray, i_b: int, dt: float, omega: float) -> None:
    """Add a smooth counter-shift to the initial-stand ZMP so a rest start is consistent.

    A CoM at rest at ``com0`` at t = 0 has its divergent component of motion
    (DCM) :math:`\\xi = x + \\dot x / \\omega` equal to ``com0``; a bounded LIPM
    solution requires :math:`\\xi(0) = \\omega \\int_0^\\infty e^{-\\omega t} p(t)\\,dt`.
    The plain cubic from ``com0`` to the first support foot violates that (the
    CoM would have to be moving already), and a preview run from rest then
    kicks the ZMP by ~7 cm within a few ms. Adding
    :math:`a\\,16 s^2 (1 - s)^2`, :math:`s = t / t_0`, on the stand, with ``a``
    solving the condition per axis, gives the anticipatory shift a human
    makes (the ZMP first moves toward the swing-foot side, which starts the CoM
    toward the support foot); the ZMP stays smooth (zero slope at both ends of
    the stand) and the preview tracks it to ~1 mm. In place.

    Args:
        zmp: ZMP reference [m], shape (n, 2); modified on ``[0, i_b]``.
        com0: Initial CoM [m], shape (2,).
        i_b: Last tick of the initial stand.
        dt: Sample period [s].
        omega: LIPM natural frequency :math:`\\sqrt{g / z_c}` [1/s].
    """
    n = zmp.shape[0]
    t = np.arange(n) * dt
    # Exact weights of a piecewise-constant p: int_{t_k}^{t_k+dt} omega e^{-omega t} dt.
    w = np.exp(-omega * t) * (1.0 - math.exp(-omega * dt))
    tail = math.exp(-omega * n * dt)  # reference held at its last value beyond the plan
    dcm = w @ zmp + tail * zmp[-1]
    sb = t[: i_b + 1] / (i_b * dt)
    bump = 16.0 * sb**2 * (1.0 - sb) ** 2
    gain = float(w[: i_b + 1] @ bump)
    amp = (com0 - dcm) / gain
    zmp[: i_b + 1] += bump[:, None] * amp


def plan_walk(
    params: GaitParams,
    *,
    init_feet_xy: np.ndarray,
    com_height_m: float,
    total_mass_kg: float,
    dt: float = 0.001,
    preview_time_s: float = 1.6,
    init_com_xy: np.ndarray | None = None,
    g: float = 9.81,
) -> WalkPlan:
    """Plan a straight walk on flat ground (paper §2.1).

    Args:
        params: Gait parameters.
        init_feet_xy: Initial sole centres in world xy [m], shape (2, 2)
            ``[right, left]``.
        com_height_m: Constant CoM height above the ground [m].
        total_mass_kg: Robot mass m [kg] (for eq. 5).
        dt: Sample period [s].
        preview_time_s: Preview window of the pattern generator [s].
        init_com_xy: Initial CoM xy [m] (at rest); default mid-feet. The ZMP
            reference starts there.
        g: Gravity [m/s^2].

    Returns:
        The :class:`WalkPlan`.

    Raises:
        ValueError: For bad shapes or non-positive ``dt``/``com_height_m``/
            ``total_mass_kg``/``g``.
    """
    feet0 = np.array(init_feet_xy, dtype=float)
    if feet0.shape != (2, 2) or not np.all(np.isfinite(feet0)):
        raise ValueError(f"plan_walk: init_feet_xy must be a finite (2, 2) array, got {feet0!r}")
    for name, val in (
        ("dt", dt),
        ("com_height_m", com_height_m),
        ("total_mass_kg", total_mass_kg),
        ("g", g),
        ("preview_time_s", preview_time_s),
    ):
        if not math.isfinite(val) or val <= 0.0:
            raise ValueError(f"plan_walk: {name}={val!r} must be finite and > 0")
    mid = feet0.mean(axis=0)
    com0 = mid.copy() if init_com_xy is None else np.array(init_com_xy, dtype=float).reshape(2)
    if not np.all(np.isfinite(com0)):
        raise ValueError(f"plan_walk: init_com_xy must be finite, got {init_com_xy!r}")

    standing = params.is_standing
    n_steps = params.n_swings
    T = params.step_period_s
    ratio = params.double_support_ratio
    t0 = params.initial_stand_s
    total = params.duration_s
    n = int(round(total / dt)) + 1
    t = np.arange(n) * dt

    def tick(time_s: float) -> int:
        return min(int(round(time_s / dt)), n - 1)

    if standing:
        steps = np.zeros((0, 2))
        sides = np.zeros(0, dtype=int)
    else:
        steps, sides = _schedule(params, feet0)

    off = np.array([params.zmp_offset_x_m, 0.0])
    foot_pos = np.zeros((n, 2, 3))
    foot_vel = np.zeros((n, 2, 3))
    foot_acc = np.zeros((n, 2, 3))
    foot_pos[:, :, :2] = feet0
    contact = np.ones((n, 2), dtype=bool)
    zmp = np.empty((n, 2))
    phase = np.full(n, -1, dtype=int)
    support = np.full(n, DOUBLE, dtype=int)
    swing_s = np.full(n, -1.0)
    step_times = np.zeros((n_steps, 3))

    # Initial stand: ZMP from the initial CoM to the first support foot (or to
    # mid-feet when standing).
    i_t0 = tick(t0)
    if standing:
        target0 = com0  # a stand keeps the measured CoM (no drift to mid-feet)
    else:
        target0 = feet0[1 - sides[0]] + off + (params.zmp_sweep_m[0], 0.0)
    s = t[: i_t0 + 1] / (i_t0 * dt) if i_t0 > 0 else np.ones(1)
    b, _, _ = cubic_blend(s)
    zmp[: i_t0 + 1] = com0 + (target0 - com0) * b[:, None]
    zmp[i_t0 + 1 :] = target0

    cur = feet0.copy()
    for k in range(n_steps):
        sw = sides[k]
        sup = 1 - sw
        i_a = tick(t0 + k * T)
        i_l = tick(t0 + k * T + (1.0 - ratio) * T)
        i_e = tick(t0 + (k + 1) * T)
        step_times[k] = (i_a * dt, i_l * dt, i_e * dt)
        # Single support [i_a, i_l): swing foot in the air.
        phase[i_a:i_e] = k
        support[i_a:i_l] = sup
        contact[i_a:i_l, sw] = False
        zmp[i_a:i_l] = cur[sup] + off
        sweep0, sweep1 = params.zmp_sweep_m
        if sweep0 != 0.0 or sweep1 != 0.0:
            u = np.arange(i_l - i_a) / max(i_l - i_a, 1)
            zmp[i_a:i_l, 0] += sweep0 + (sweep1 - sweep0) * u
        ts = (i_l - i_a) * dt
        idx = np.arange(i_a, i_l + 1)
        sn = (idx - i_a) * dt / ts
        sw_swing_s = sn[:-1]
        swing_s[i_a:i_l] = sw_swing_s
        z, dz, ddz = swing_height_profile(sn, params.swing_height_m, params.swing_height_window)
        # Horizontal motion inside [a, b] of the swing: the foot leaves the ground
        # before it moves forward and stops moving before it lands (no scuffing).
        a_xy, b_xy = params.swing_xy_window
        w_xy = b_xy - a_xy
        sig, dsig, ddsig, _, _, _ = swing_profile((sn - a_xy) / w_xy, params.swing_height_m)
        inside = (sn >= a_xy) & (sn <= b_xy)
        dsig = dsig * inside / w_xy
        ddsig = ddsig * inside / w_xy**2
        delta = steps[k] - cur[sw]
        foot_pos[idx, sw, :2] = cur[sw] + sig[:, None] * delta
        foot_vel[idx, sw, :2] = (dsig / ts)[:, None] * delta
        foot_acc[idx, sw, :2] = (ddsig / ts**2)[:, None] * delta
        foot_pos[idx, sw, 2] = z
        foot_vel[idx, sw, 2] = dz / ts
        foot_acc[idx, sw, 2] = ddz / ts**2
        foot_pos[i_l:, sw, :2] = steps[k]
        foot_pos[i_l:, sw, 2] = 0.0
        cur[sw] = steps[k]
        # Double support [i_l, i_e): ZMP to the landed foot (or mid-feet at the end).
        sw_end = np.array([params.zmp_sweep_m[1], 0.0])
        sw_start = np.array([params.zmp_sweep_m[0], 0.0])
        if k < n_steps - 1:
            start, goal, i_g = cur[sup] + off + sw_end, cur[sw] + off + sw_start, i_e
        else:
            start, goal = cur[sup] + off + sw_end, cur.mean(axis=0)
            i_g = tick(step_times[k, 1] + max(ratio * T, 0.5 * T))
        if i_g > i_l:
            sd = (np.arange(i_l, i_g + 1) - i_l) / (i_g - i_l)
            bd, _, _ = cubic_blend(sd)
            zmp[i_l : i_g + 1] = start + (goal - start) * bd[:, None]
        zmp[i_g:] = goal

    # Make the initial stand consistent with starting at rest (see _start_bump),
    # then the CoM by preview control from rest at the initial CoM.
    if i_t0 > 0:
        _start_bump(zmp, com0, i_t0, dt, math.sqrt(g / com_height_m))
    pc = PreviewController(dt, com_height_m, g=g, preview_time_s=preview_time_s)
    x0 = np.zeros((3, 2))
    x0[0] = com0
    pos, vel, acc, zmp_com = pc.run(zmp, x0=x0)
    m_sw = params.swing_zmp_mass_kg
    if m_sw > 0.0 and not standing:
        # Multi-body ZMP correction (see GaitParams.swing_zmp_mass_kg): ZMP shift of the
        # swing-foot point mass about the planned CoM, from the first pass's CoM; the
        # second pass plans the CoM against the reference minus that shift.
        swing = ~contact  # (n, 2)
        rel = foot_pos[:, :, :2] - pos[:, None, :]
        acc_rel = foot_acc[:, :, :2] - acc[:, None, :]
        dz = foot_pos[:, :, 2] - com_height_m
        shift = foot_acc[:, :, 2:3] * rel - acc_rel * dz[:, :, None]
        shift = (shift * swing[:, :, None]).sum(axis=1) * (m_sw / (total_mass_kg * g))
        pos, vel, acc, zmp_com = pc.run(zmp - shift, x0=x0)
    com_pos = np.column_stack((pos, np.full(n, com_height_m)))
    com_vel = np.column_stack((vel, np.zeros(n)))
    com_acc = np.column_stack((acc, np.zeros(n)))

    # Reference forces (eq. 5).
    weight = total_mass_kg * g
    force = contact_forces_eq5(zmp, foot_pos[:, :, :2] + off, weight)
    single = support != DOUBLE
    force[single] = 0.0
    rows = np.nonzero(single)[0]
    force[rows, support[rows]] = weight

    # Support polygon bounding box.
    lo_f = foot_pos[:, :, :2] + np.array([SOLE_X_MIN, -SOLE_Y_HALF])
    hi_f = foot_pos[:, :, :2] + np.array([SOLE_X_MAX, SOLE_Y_HALF])
    big = np.inf
    lo = np.where(contact[:, :, None], lo_f, big).min(axis=1)
    hi = np.where(contact[:, :, None], hi_f, -big).max(axis=1)

    return WalkPlan(
        params=params,
        dt=float(dt),
        com_height_m=float(com_height_m),
        total_mass_kg=float(total_mass_kg),
        g=float(g),
        t=t,
        com_pos=com_pos,
        com_vel=com_vel,
        com_acc=com_acc,
        zmp_ref=zmp,
        zmp_com=zmp_com,
        foot_pos=foot_pos,
        foot_vel=foot_vel,
        foot_acc=foot_acc,
        contact=contact,
        force_ref_z=force,
        phase=phase,
        support=support,
        swing_s=swing_s,
        support_lo=lo,
        support_hi=hi,
        footsteps=steps,
        footstep_side=sides,
        step_times=step_times,
        duration_s=float(t[-1]),
    )
