"""Building a :class:`~biped_gym.controllers.gait.WalkPlan` (paper §2.1, offline).

:func:`plan_walk` samples footsteps, ZMP reference, CoM (Kajita preview control),
swing-foot trajectories and eq. 5's reference forces every ``dt``; the choices it makes
(timing, ZMP, swing profiles) are described in :mod:`biped_gym.controllers.gait`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from biped_gym.controllers.gait import (
    DOUBLE,
    LEFT,
    RIGHT,
    GaitParams,
    WalkPlan,
    cubic_blend,
    swing_height_profile,
    swing_profile,
)
from biped_gym.controllers.preview import PreviewController
from biped_gym.robot import SOLE_X_MAX, SOLE_X_MIN, SOLE_Y_HALF

__all__ = [
    "STANDARD_GRAVITY_MPS2",
    "PlanArrays",
    "plan_walk",
    "reference_forces",
    "support_box",
    "swing_zmp_shift",
    "write_support",
    "write_swing",
    "write_transfer",
]

#: Gravity the plan (LIPM, preview control, eq. 5 forces) assumes [m/s^2].
STANDARD_GRAVITY_MPS2 = 9.81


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



class PlanArrays(NamedTuple):
    """The per-sample tables a step writes (writable; see :class:`WalkPlan`)."""

    foot_pos: np.ndarray  # (n, 2, 3)
    foot_vel: np.ndarray
    foot_acc: np.ndarray
    contact: np.ndarray  # (n, 2) bool
    zmp: np.ndarray  # (n, 2)
    phase: np.ndarray  # (n,) int
    support: np.ndarray  # (n,) int
    swing_s: np.ndarray  # (n,)


def write_support(
    a: PlanArrays,
    params: GaitParams,
    k: int,
    sw: int,
    i_a: int,
    i_l: int,
    i_e: int,
    cur: np.ndarray,
) -> None:
    """Step ``k`` of foot ``sw`` over ``[i_a, i_e)``: single support on the other foot over
    ``[i_a, i_l)`` (the contact, the ZMP on the support foot with its sweep)."""
    sup = 1 - sw
    off = np.array([params.zmp_offset_x_m, 0.0])
    a.phase[i_a:i_e] = k
    a.support[i_a:i_l] = sup
    a.contact[i_a:i_l, sw] = False
    a.zmp[i_a:i_l] = cur[sup] + off
    sweep0, sweep1 = params.zmp_sweep_m
    if sweep0 != 0.0 or sweep1 != 0.0:
        u = np.arange(i_l - i_a) / max(i_l - i_a, 1)
        a.zmp[i_a:i_l, 0] += sweep0 + (sweep1 - sweep0) * u


def write_swing(
    a: PlanArrays,
    params: GaitParams,
    sw: int,
    i_a: int,
    i_l: int,
    start: np.ndarray,
    goal: np.ndarray,
    dt: float,
    until: int | None = None,
) -> None:
    """Foot ``sw``'s swing from ``start`` (lift-off at ``i_a``) to ``goal`` (touch-down at
    ``i_l``), then standing on ``goal`` to ``until`` (default: the end of the tables; a plan
    whose next swing of this foot rewrites the rest stops there, so it costs O(step), not
    O(plan)); ``swing_s`` on ``[i_a, i_l)``."""
    ts = (i_l - i_a) * dt
    idx = np.arange(i_a, i_l + 1)
    sn = (idx - i_a) * dt / ts
    a.swing_s[i_a:i_l] = sn[:-1]
    z, dz, ddz = swing_height_profile(sn, params.swing_height_m, params.swing_height_window)
    # Horizontal motion inside [a, b] of the swing: the foot leaves the ground
    # before it moves forward and stops moving before it lands (no scuffing).
    a_xy, b_xy = params.swing_xy_window
    w_xy = b_xy - a_xy
    sig, dsig, ddsig, _, _, _ = swing_profile((sn - a_xy) / w_xy, params.swing_height_m)
    inside = (sn >= a_xy) & (sn <= b_xy)
    dsig = dsig * inside / w_xy
    ddsig = ddsig * inside / w_xy**2
    delta = goal - start
    fp, fv, fa = a.foot_pos, a.foot_vel, a.foot_acc
    fp[idx, sw, :2] = start + sig[:, None] * delta
    fv[idx, sw, :2] = (dsig / ts)[:, None] * delta
    fa[idx, sw, :2] = (ddsig / ts**2)[:, None] * delta
    fp[idx, sw, 2] = z
    fv[idx, sw, 2] = dz / ts
    fa[idx, sw, 2] = ddz / ts**2
    fp[i_l:until, sw, :2] = goal
    fp[i_l:until, sw, 2] = 0.0


def write_transfer(
    a: PlanArrays,
    params: GaitParams,
    sw: int,
    i_l: int,
    i_g: int,
    cur: np.ndarray,
    last: bool,
    until: int | None = None,
) -> None:
    """Double support after foot ``sw`` lands at ``i_l`` (feet ``cur``): the ZMP moves to
    the landed foot by ``i_g`` (to mid-feet after the ``last`` step) and stays there, to
    ``until`` (default: the end of the tables; see :func:`write_swing`)."""
    sup = 1 - sw
    off = np.array([params.zmp_offset_x_m, 0.0])
    sw_end = np.array([params.zmp_sweep_m[1], 0.0])
    sw_start = np.array([params.zmp_sweep_m[0], 0.0])
    if not last:
        start, goal = cur[sup] + off + sw_end, cur[sw] + off + sw_start
    else:
        start, goal = cur[sup] + off + sw_end, cur.mean(axis=0)
    if i_g > i_l:
        sd = (np.arange(i_l, i_g + 1) - i_l) / (i_g - i_l)
        bd, _, _ = cubic_blend(sd)
        a.zmp[i_l : i_g + 1] = start + (goal - start) * bd[:, None]
    a.zmp[i_g:until] = goal


def swing_zmp_shift(
    foot_pos: np.ndarray,
    foot_acc: np.ndarray,
    contact: np.ndarray,
    com_xy: np.ndarray,
    com_acc_xy: np.ndarray,
    com_height_m: float,
    mass_ratio: float,
) -> np.ndarray:
    """The ZMP shift (m, 2) of swing-foot point masses about the CoM (see
    ``GaitParams.swing_zmp_mass_kg``); ``mass_ratio`` = swing mass / (total mass x g):
    per swing foot ``z̈_f (p_f - c) - (p̈_f - c̈) (z_f - z_c)``, summed, times the ratio."""
    out = np.empty((contact.shape[0], 2))
    _swing_zmp_shift(foot_pos, foot_acc, contact, com_xy, com_acc_xy, com_height_m,
                     mass_ratio, out)  # fmt: skip
    return out


@njit(cache=True, nogil=True)
def _swing_zmp_shift(
    fp: np.ndarray,
    fa: np.ndarray,
    contact: np.ndarray,
    com: np.ndarray,
    com_acc: np.ndarray,
    zc: float,
    ratio: float,
    out: np.ndarray,
) -> None:
    """:func:`swing_zmp_shift` sample by sample (no (m, 2, 2) temporaries; the same
    roundings: a stance foot's term times 0, the feet's terms added to 0 in order)."""
    for i in range(contact.shape[0]):
        for a in range(2):
            tot = 0.0
            for f in range(2):
                rel = fp[i, f, a] - com[i, a]
                acc_rel = fa[i, f, a] - com_acc[i, a]
                dz = fp[i, f, 2] - zc
                tot += (fa[i, f, 2] * rel - acc_rel * dz) * (0.0 if contact[i, f] else 1.0)
            out[i, a] = tot * ratio


def reference_forces(
    zmp: np.ndarray, feet_xy: np.ndarray, support: np.ndarray, off: np.ndarray, weight: float
) -> np.ndarray:
    """Reference normal forces (m, 2) [N]: eq. 5 (``gait.contact_forces_eq5``) in double
    support, the whole ``weight`` on the support foot in single support."""
    force = np.empty((support.shape[0], 2))
    _reference_forces(zmp, feet_xy, support, np.asarray(off, dtype=float), float(weight), force)
    return force


@njit(cache=True, nogil=True)
def _reference_forces(
    zmp: np.ndarray,
    feet: np.ndarray,
    support: np.ndarray,
    off: np.ndarray,
    weight: float,
    out: np.ndarray,
) -> None:
    """:func:`reference_forces` sample by sample, with eq. 5's roundings
    (``gait.contact_forces_eq5``: distances ``sqrt(dx² + dy²)``, an even split at tot = 0)."""
    for i in range(support.shape[0]):
        sup = support[i]
        if sup != DOUBLE:
            out[i, 0] = weight if sup == 0 else 0.0
            out[i, 1] = weight if sup == 1 else 0.0
            continue
        dx0 = (feet[i, 0, 0] + off[0]) - zmp[i, 0]
        dy0 = (feet[i, 0, 1] + off[1]) - zmp[i, 1]
        dx1 = (feet[i, 1, 0] + off[0]) - zmp[i, 0]
        dy1 = (feet[i, 1, 1] + off[1]) - zmp[i, 1]
        s0 = np.sqrt(dx0 * dx0 + dy0 * dy0)
        s1 = np.sqrt(dx1 * dx1 + dy1 * dy1)
        tot = s0 + s1
        w0, w1 = (s1 / tot, s0 / tot) if tot > 0.0 else (0.5, 0.5)
        out[i, 0] = w0 * weight
        out[i, 1] = w1 * weight


def support_box(feet_xy: np.ndarray, contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Corners ``(lo, hi)`` (m, 2) of the box around the contact feet's sole rectangles
    (±inf where neither foot is in contact)."""
    lo, hi = np.empty((contact.shape[0], 2)), np.empty((contact.shape[0], 2))
    _support_box(feet_xy, contact, lo, hi)
    return lo, hi


@njit(cache=True, nogil=True)
def _support_box(feet: np.ndarray, contact: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    """:func:`support_box` sample by sample (a NaN corner stays NaN, as numpy's min/max)."""
    lo_off = (SOLE_X_MIN, -SOLE_Y_HALF)
    hi_off = (SOLE_X_MAX, SOLE_Y_HALF)
    for i in range(contact.shape[0]):
        for a in range(2):
            mn, mx = np.inf, -np.inf
            for f in range(2):
                if contact[i, f]:
                    v = feet[i, f, a] + lo_off[a]
                    w = feet[i, f, a] + hi_off[a]
                    if v < mn or v != v:  # once NaN, nothing is smaller
                        mn = v
                    if w > mx or w != w:
                        mx = w
            lo[i, a], hi[i, a] = mn, mx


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
    g: float = STANDARD_GRAVITY_MPS2,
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

    arr = PlanArrays(foot_pos, foot_vel, foot_acc, contact, zmp, phase, support, swing_s)
    cur = feet0.copy()
    for k in range(n_steps):
        i_a = tick(t0 + k * T)
        i_l = tick(t0 + k * T + (1.0 - ratio) * T)
        i_e = tick(t0 + (k + 1) * T)
        step_times[k] = (i_a * dt, i_l * dt, i_e * dt)
        last = k == n_steps - 1
        i_g = tick(step_times[k, 1] + max(ratio * T, 0.5 * T)) if last else i_e
        # the holds after a step end where later steps rewrite the tables (linear cost): the
        # foot's stand at its next lift-off (step k + 2), the ZMP's at the next step's end
        foot_until = tick(t0 + (k + 2) * T) if k + 2 < n_steps else None
        zmp_until = None if last else tick(t0 + (k + 2) * T) + 1
        write_support(arr, params, k, int(sides[k]), i_a, i_l, i_e, cur)
        write_swing(
            arr, params, int(sides[k]), i_a, i_l, cur[sides[k]], steps[k], dt, foot_until
        )
        cur[sides[k]] = steps[k]
        write_transfer(arr, params, int(sides[k]), i_l, i_g, cur, last, zmp_until)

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
        del vel, zmp_com  # (the first pass's tables go before the second's are made)
        shift = swing_zmp_shift(
            foot_pos, foot_acc, contact, pos, acc, com_height_m, m_sw / (total_mass_kg * g)
        )
        del pos, acc
        pos, vel, acc, zmp_com = pc.run(zmp - shift, x0=x0)
        del shift
    # the CoM tables: the plan's xy, a constant height (filled in place, no temporaries)
    com_pos, com_vel, com_acc = np.empty((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    com_pos[:, :2], com_pos[:, 2] = pos, com_height_m
    com_vel[:, :2], com_acc[:, :2] = vel, acc
    del pos, vel, acc

    force = reference_forces(zmp, foot_pos[:, :, :2], support, off, total_mass_kg * g)
    lo, hi = support_box(foot_pos[:, :, :2], contact)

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
