"""Footstep adjustment from the divergent component of motion (DCM).

Not in the paper: its discussion names footstep re-planning as the way to
disturbances larger than the ankle and hip strategies can absorb, and this is
an optional mode of :class:`~biped_gym.controllers.controller.WBCController`
(``ControllerConfig.footstep_adjustment``, off for the paper's experiments).

With the linear inverted pendulum (natural frequency ``omega = sqrt(g/z_c)``)
the DCM ``xi = c + c_dot / omega`` obeys ``xi_dot = omega (xi - p)``. An error
``e = xi - xi_ref`` measured at time ``t`` grows to ``e exp(omega (t_td - t))``
by the next touch-down ``t_td``; moving that foothold (and every later one) by
``delta = e exp(omega (t_td - t))`` moves the ZMP under the DCM, which stops the
growth: the CoM then converges onto the shifted plan. :func:`adjust_plan`
rewrites the remaining plan accordingly:

* feet: the swing foot's remaining horizontal motion gets a min-jerk detour to
  the new foothold, the other foot gets the same shift during its next swing,
  and every later foothold is shifted by ``delta``;
* ZMP reference and support boxes: shifted with the feet (the double-support
  transfer after the touch-down blends from the old to the new foothold);
* CoM reference: the bounded LIPM response to the ZMP shift, starting from the
  measured CoM offset, so the reference is continuous in position and bounded.

The shift is clamped (reach) and the lateral placement never crosses the
stance foot; what the clamp leaves is taken by the next step.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from biped_gym.controllers.gait import WalkPlan
from biped_gym.robot import SOLE_X_MAX, SOLE_X_MIN, SOLE_Y_HALF


def _min_jerk(t: np.ndarray, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Min-jerk blend 0 -> 1 over ``[t0, t1]`` and its first two time derivatives."""
    dur = max(t1 - t0, 1e-6)
    s = np.clip((t - t0) / dur, 0.0, 1.0)
    inside = (t > t0) & (t < t1)
    pos = 10 * s**3 - 15 * s**4 + 6 * s**5
    vel = np.where(inside, (30 * s**2 - 60 * s**3 + 30 * s**4) / dur, 0.0)
    acc = np.where(inside, (60 * s - 180 * s**2 + 120 * s**3) / dur**2, 0.0)
    return pos, vel, acc


def next_step(plan: WalkPlan, t: float, min_time_s: float) -> int | None:
    """Index of the first step that touches down at least ``min_time_s`` after ``t``."""
    td = plan.step_times[:, 1]
    idx = np.flatnonzero(td >= t + min_time_s)
    return int(idx[0]) if len(idx) else None


def adjust_plan(
    plan: WalkPlan,
    k: int,
    step: int,
    delta: np.ndarray,
    com_offset: np.ndarray,
    swing_window: tuple[float, float],
) -> WalkPlan:
    """A copy of ``plan`` with footholds from ``step`` on moved by ``delta`` [m] (xy).

    Args:
        plan: The current plan (not modified).
        k: Current sample index.
        step: Index of the step whose touch-down is moved (and all later ones).
        delta: Foothold shift (2,) [m].
        com_offset: Measured minus planned CoM xy at ``k`` [m] (start of the response; its
            velocity is the bounded LIPM response's, see below).
        swing_window: The gait's horizontal swing window ``(a, b)`` (normalised).

    Returns:
        The adjusted plan (new read-only arrays; unchanged samples are copied).
    """
    t = plan.t
    tk = float(t[k])
    a_w, b_w = swing_window
    sides = plan.footstep_side
    times = plan.step_times
    foot = int(sides[step])
    other = 1 - foot
    n_steps = len(sides)
    # Shift profiles per foot: the moved foot during the rest of this swing, the
    # other foot during its next swing.
    t_lo, t_td, t_end = (float(x) for x in times[step])
    t_a = max(tk, t_lo + a_w * (t_td - t_lo))
    t_b = max(t_a + 0.02, t_lo + b_w * (t_td - t_lo))
    prof: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # per foot
    prof[foot] = _min_jerk(t, t_a, min(t_b, t_td))
    later = [j for j in range(step + 1, n_steps) if sides[j] == other]
    if later:
        lo2, td2, _ = (float(x) for x in times[later[0]])
        prof[other] = _min_jerk(t, lo2 + a_w * (td2 - lo2), lo2 + b_w * (td2 - lo2))
    else:  # no later step of the other foot: it stays where it is
        z = np.zeros_like(t)
        prof[other] = (z, z, z)

    sl = slice(k, None)
    foot_pos = plan.foot_pos.copy()
    foot_vel = plan.foot_vel.copy()
    foot_acc = plan.foot_acc.copy()
    for i in range(2):
        p, v, a = prof[i]
        foot_pos[sl, i, :2] += p[sl, None] * delta
        foot_vel[sl, i, :2] += v[sl, None] * delta
        foot_acc[sl, i, :2] += a[sl, None] * delta
    # ZMP: blends to the new foothold over the double support after the touch-down
    # (instantly without double support), as the plan's own transfer does.
    w_zmp = _min_jerk(t, t_td, t_end)[0] if t_end > t_td else (t >= t_td).astype(float)
    dp = w_zmp[:, None] * delta
    zmp = plan.zmp_ref.copy()
    zmp[sl] += dp[sl]
    # Support boxes from the moved feet.
    lo_f = foot_pos[:, :, :2] + np.array([SOLE_X_MIN, -SOLE_Y_HALF])
    hi_f = foot_pos[:, :, :2] + np.array([SOLE_X_MAX, SOLE_Y_HALF])
    lo = np.where(plan.contact[:, :, None], lo_f, np.inf).min(axis=1)
    hi = np.where(plan.contact[:, :, None], hi_f, -np.inf).max(axis=1)
    # CoM: LIPM response to the ZMP shift dp, from the measured offset at k; the
    # bounded solution's DCM is omega * int exp(-omega s) dp(t + s) ds.
    omega = math.sqrt(plan.g / plan.com_height_m)
    dt = plan.dt
    rest = dp[k:]
    m = len(rest)
    decay = math.exp(-omega * dt)
    wts = 1.0 - decay  # exact weights of a piecewise-constant dp over one sample
    xi = np.empty((m, 2))
    acc = rest[-1].copy()  # held beyond the plan's end
    for j in range(m - 1, -1, -1):
        acc = decay * acc + wts * rest[j]
        xi[j] = acc
    dc = np.empty((m, 2))
    dv = np.empty((m, 2))
    # Start at the measured CoM offset, with the velocity of the bounded response (its
    # DCM is the one the shift supports); the part of the measured DCM error the shift
    # does not cover (clamp, gain < 1) is left to the feedback and to later steps.
    dc[0] = com_offset
    dv[0] = omega * (xi[0] - dc[0])
    for j in range(1, m):
        # c_dot = omega (xi - c), exact over one sample with xi held
        dc[j] = xi[j - 1] + (dc[j - 1] - xi[j - 1]) * decay
        dv[j] = omega * (xi[j] - dc[j])
    da = omega * omega * (dc - rest)
    com_pos = plan.com_pos.copy()
    com_vel = plan.com_vel.copy()
    com_acc = plan.com_acc.copy()
    com_pos[k:, :2] += dc
    com_vel[k:, :2] += dv
    com_acc[k:, :2] += da
    footsteps = plan.footsteps.copy()
    footsteps[step:] += delta
    arrays = {
        "foot_pos": foot_pos,
        "foot_vel": foot_vel,
        "foot_acc": foot_acc,
        "zmp_ref": zmp,
        "support_lo": lo,
        "support_hi": hi,
        "com_pos": com_pos,
        "com_vel": com_vel,
        "com_acc": com_acc,
        "footsteps": footsteps,
    }
    for arr in arrays.values():
        arr.setflags(write=False)
    return dataclasses.replace(plan, **arrays)


def clamp_shift(
    delta: np.ndarray,
    plan: WalkPlan,
    step: int,
    max_shift_m: tuple[float, float],
    min_width_m: float,
) -> np.ndarray:
    """Clamp a foothold shift to the reach box and keep the feet from crossing.

    Args:
        delta: Desired shift (2,) [m].
        plan: The plan (for the footholds and the sides).
        step: The step being moved.
        max_shift_m: Largest |dx|, |dy| [m].
        min_width_m: Smallest lateral distance kept to the other foot's foothold [m].
    """
    out = np.clip(delta, -np.asarray(max_shift_m), np.asarray(max_shift_m))
    sides = plan.footstep_side
    foot = int(sides[step])
    prev = [j for j in range(step) if sides[j] != foot]
    # the other foot's foothold while this one lands (its last placed foothold)
    y_other = float(plan.footsteps[prev[-1], 1]) if prev else float(plan.foot_pos[0, 1 - foot, 1])
    y_new = float(plan.footsteps[step, 1]) + out[1]
    if foot == 0:  # right foot stays right of the left one
        y_new = min(y_new, y_other - min_width_m)
    else:
        y_new = max(y_new, y_other + min_width_m)
    out[1] = y_new - float(plan.footsteps[step, 1])
    return out
