"""Compiled (Numba) kernel of ``BipedWBCEnv.step``'s info, reward and metrics.

One call per step computes the base roll/pitch/yaw and tilt, the measured and
true ZMP, both feet's CoP, the control cost, the foot contacts (and the first
non-foot contact) and folds the step into the episode metrics (peak speed,
tilts, ZMP support margins, energy, foot yaw torque, foot slip). It writes into
preallocated arrays and allocates nothing. The support polygon's kernels are in
:mod:`biped_gym.envs.metrics`.

The reward's tracking and tilt terms stay in Python: ``x ** 2`` there is the C
library's ``pow``, which is not always ``x * x`` (LLVM would rewrite ``pow(x, 2.0)``
to ``x * x``). ``tests/test_env_fast.py`` checks the values against MuJoCo's state:
the rotation rebuilt from roll, pitch and yaw, zero horizontal moment about the ZMP and
each CoP, the support margins against scipy's convex hull.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from biped_gym.envs.metrics import FZ_MIN_N, hull, hull_margin, sum12

# --- out: per-step values
O_ROLL, O_PITCH, O_YAW, O_TILT = 0, 1, 2, 3
O_ZMP = 4  # x, y (measured, F/T)
O_ZMP_TRUE = 6  # x, y (true contact wrenches)
O_COP_R = 8  # x, y in the right sole frame
O_COP_L = 10
O_R_CTRL = 13  # (12, 14: unused)
O_CONTACT_R, O_CONTACT_L = 15, 16
O_BAD_GEOM = 17  # first non-foot robot geom touching the terrain, -1 if none
O_N_PAIRS = 18  # contact spheres touching the terrain
N_OUT = 19

# --- par: per-step inputs and constants
P_VX, P_VCMD = 0, 1  # forward CoM speed, commanded speed [m/s]
P_CTRL_W = 4  # control-cost weight (2, 3, 5: unused)
P_ALPHA_V, P_DT = 6, 7  # peak-speed filter coefficient, control period [s]
N_PAR = 8

# --- mt: episode metrics, then the foot-slip state
M_PEAK_SPEED, M_PEAK_SPEED_RAW = 0, 1
M_MAX_TILT, M_MAX_ROLL, M_MAX_PITCH = 2, 3, 4
M_MIN_MARGIN, M_MIN_MARGIN_TRUE = 5, 6
M_ENERGY, M_MAX_YAW_TORQUE = 7, 8
M_V_FILT = 9
M_SLIP_R, M_SLIP_L = 10, 11
M_SLIP_X = 12  # 8 sphere x [m] in the touched body's frame at the previous step
M_SLIP_Y = 20  # 8 sphere y
N_MT = 28

# --- ids: sole sites, then the 8 contact-sphere geoms (right 0-3, left 4-7)
I_SOLE_R, I_SOLE_L, I_SPHERES = 0, 1, 2
N_IDS = 10

N_WORK = 84

# --- lut columns (one row per geom)
L_TERRAIN, L_SPHERE, L_NONFOOT, L_BODY = 0, 1, 2, 3


def init_metrics(mt: np.ndarray, slip_body: np.ndarray) -> None:
    """Episode start: the metrics' initial values (``mt`` (N_MT,), ``slip_body`` (8,))."""
    mt[:] = 0.0
    mt[M_PEAK_SPEED] = -math.inf
    mt[M_PEAK_SPEED_RAW] = -math.inf
    mt[M_MIN_MARGIN] = math.inf
    mt[M_MIN_MARGIN_TRUE] = math.inf
    slip_body[:] = -1


@njit(cache=True, nogil=True)
def step_info(
    waist_xmat: np.ndarray,
    zmp_in: np.ndarray,
    zmp_out: np.ndarray,
    site_xpos: np.ndarray,
    geom_xpos: np.ndarray,
    xpos: np.ndarray,
    xmat: np.ndarray,
    contact_geom: np.ndarray,
    lut: np.ndarray,
    ids: np.ndarray,
    act: np.ndarray,
    qd: np.ndarray,
    tau_max: np.ndarray,
    par: np.ndarray,
    out: np.ndarray,
    mt: np.ndarray,
    slip_body: np.ndarray,
    work: np.ndarray,
    update_metrics: bool,
) -> None:
    """One step's info values into ``out`` and, if ``update_metrics``, the metrics ``mt``.

    Args:
        waist_xmat: Base rotation (9,), row-major.
        zmp_in: Sole-frame wrenches (24,): [measured, true] x [right, left] x [force,
            moment] x xyz [N, N*m].
        zmp_out: The same rotated to the world frame (24,).
        site_xpos, geom_xpos, xpos: MuJoCo positions (n, 3) [m]; ``xmat`` (nbody, 9).
        contact_geom: ``data.contact.geom`` (ncon, 2).
        lut: Per geom: is terrain, contact-sphere index (-1: none), non-foot robot
            geom, body id (ngeom, 4).
        ids: Sole sites and contact-sphere geoms (N_IDS,).
        act: Clipped action (12,); ``qd`` joint velocities (12,) [rad/s];
            ``tau_max`` torque limits (12,) [N*m].
        par: Per-step inputs (N_PAR,), see ``P_*``.
        out: Results (N_OUT,), see ``O_*``.
        mt: Metrics and slip state (N_MT,), see ``M_*``; ``slip_body`` (8,) the body
            each sphere touched at the previous step (-1: none).
        work: Scratch (N_WORK,).
        update_metrics: False at reset (the info only).
    """
    # base orientation: rpy_from_matrix and the tilt angle
    r00, r10 = waist_xmat[0], waist_xmat[3]
    r20, r21, r22 = waist_xmat[6], waist_xmat[7], waist_xmat[8]
    roll = math.atan2(r21, r22)
    x = -r20
    x = x if x < 1.0 else 1.0
    pitch = math.asin(x if x > -1.0 else -1.0)
    out[O_ROLL] = roll
    out[O_PITCH] = pitch
    out[O_YAW] = math.atan2(r10, r00)
    x = r22 if r22 < 1.0 else 1.0
    tilt = math.acos(x if x > -1.0 else -1.0)
    out[O_TILT] = tilt

    # ZMPs: zmp_from_world_wrenches, measured (k = 0) and true (k = 1)
    sr, sl = ids[I_SOLE_R], ids[I_SOLE_L]
    pr0, pr1, pr2 = site_xpos[sr, 0], site_xpos[sr, 1], site_xpos[sr, 2]
    pl0, pl1, pl2 = site_xpos[sl, 0], site_xpos[sl, 1], site_xpos[sl, 2]
    for k in range(2):
        o = 12 * k
        fr0, fr1, fr2 = zmp_out[o], zmp_out[o + 1], zmp_out[o + 2]
        mr0, mr1 = zmp_out[o + 3], zmp_out[o + 4]
        fl0, fl1, fl2 = zmp_out[o + 6], zmp_out[o + 7], zmp_out[o + 8]
        ml0, ml1 = zmp_out[o + 9], zmp_out[o + 10]
        fx = 0.0 + fr0 + fl0
        fy = 0.0 + fr1 + fl1
        fz = 0.0 + fr2 + fl2
        mx = 0.0 + (mr0 + pr1 * fr2 - pr2 * fr1) + (ml0 + pl1 * fl2 - pl2 * fl1)
        my = 0.0 + (mr1 + pr2 * fr0 - pr0 * fr2) + (ml1 + pl2 * fl0 - pl0 * fl2)
        # max(f, 0.0): f unless 0.0 > f (Python's rule, NaN kept)
        wz = 0.0 + (0.0 if 0.0 > fr2 else fr2) * pr2 + (0.0 if 0.0 > fl2 else fl2) * pl2
        if not fz >= FZ_MIN_N:
            zx = zy = math.nan
        else:
            pz = wz / fz
            zx = (pz * fx - my) / fz
            zy = (pz * fy + mx) / fz
        out[O_ZMP + 2 * k] = zx
        out[O_ZMP + 2 * k + 1] = zy

    # CoP per foot (cop_in_sole of the measured wrenches)
    for side in range(2):
        o = 6 * side
        fz, mx, my = zmp_in[o + 2], zmp_in[o + 3], zmp_in[o + 4]
        c = O_COP_R + 2 * side
        if fz >= FZ_MIN_N:
            out[c] = -my / fz
            out[c + 1] = mx / fz
        else:
            out[c] = math.nan
            out[c + 1] = math.nan

    # the control cost (the tracking and tilt terms use pow(x, 2): the caller's)
    s = sum12(
        act[0] * act[0], act[1] * act[1], act[2] * act[2], act[3] * act[3],
        act[4] * act[4], act[5] * act[5], act[6] * act[6], act[7] * act[7],
        act[8] * act[8], act[9] * act[9], act[10] * act[10], act[11] * act[11],
    )  # fmt: skip
    out[O_R_CTRL] = -par[P_CTRL_W] * (s / 12.0)

    # contacts: sphere mask, (sphere, terrain geom) pairs in first-contact order, bad geom
    pair_s = work[0:8]
    pair_b = work[8:16]
    mask_r = False
    mask_l = False
    n_pairs = 0
    bad = -1
    seen = 0  # bit s: sphere s already paired
    for i in range(contact_geom.shape[0]):
        g1, g2 = contact_geom[i, 0], contact_geom[i, 1]
        if lut[g1, L_TERRAIN]:
            ter, other = g1, g2
        elif lut[g2, L_TERRAIN]:
            ter, other = g2, g1
        else:
            continue
        sp = lut[other, L_SPHERE]
        if sp >= 0:
            if not (seen >> sp) & 1:
                seen |= 1 << sp
                pair_s[n_pairs] = sp
                pair_b[n_pairs] = lut[ter, L_BODY]
                n_pairs += 1
                if sp < 4:
                    mask_r = True
                else:
                    mask_l = True
        elif lut[other, L_NONFOOT] and bad < 0:
            bad = other
    out[O_CONTACT_R] = 1.0 if mask_r else 0.0
    out[O_CONTACT_L] = 1.0 if mask_l else 0.0
    out[O_BAD_GEOM] = bad
    out[O_N_PAIRS] = n_pairs
    if not update_metrics:
        return

    # --- episode metrics (== BipedWBCEnv._update_metrics of the plain code)
    vx = par[P_VX]
    vf = mt[M_V_FILT] + par[P_ALPHA_V] * (vx - mt[M_V_FILT])
    mt[M_V_FILT] = vf
    if vf > mt[M_PEAK_SPEED]:
        mt[M_PEAK_SPEED] = vf
    if vx > mt[M_PEAK_SPEED_RAW]:
        mt[M_PEAK_SPEED_RAW] = vx
    if tilt > mt[M_MAX_TILT]:
        mt[M_MAX_TILT] = tilt
    x = abs(roll)
    if x > mt[M_MAX_ROLL]:
        mt[M_MAX_ROLL] = x
    x = abs(pitch)
    if x > mt[M_MAX_PITCH]:
        mt[M_MAX_PITCH] = x
    en = work[16:28]
    for j in range(12):
        en[j] = abs(act[j] * tau_max[j] * qd[j])
    mt[M_ENERGY] += (
        sum12(en[0], en[1], en[2], en[3], en[4], en[5], en[6], en[7], en[8], en[9], en[10], en[11])
        * par[P_DT]
    )
    x = abs(zmp_in[12 + 5])  # true right Mz
    if x > mt[M_MAX_YAW_TORQUE]:
        mt[M_MAX_YAW_TORQUE] = x
    x = abs(zmp_in[12 + 11])  # true left Mz
    if x > mt[M_MAX_YAW_TORQUE]:
        mt[M_MAX_YAW_TORQUE] = x
    if n_pairs == 0:
        for s8 in range(8):
            slip_body[s8] = -1
        return

    # foot slip: tangential travel of contact spheres in the touched body's frame
    moved_r = 0.0
    moved_l = 0.0
    n_r = 0
    n_l = 0
    body = work[28:36]
    for s8 in range(8):
        body[s8] = -1.0
    ptx = work[36:44]
    pty = work[44:52]
    for i in range(n_pairs):
        sp = int(pair_s[i])
        b = int(pair_b[i])
        g = ids[I_SPHERES + sp]
        px, py, pz = geom_xpos[g, 0], geom_xpos[g, 1], geom_xpos[g, 2]
        ptx[i] = px
        pty[i] = py
        if b == 0:
            lx, ly = px, py
        else:
            dx0, dx1, dx2 = px - xpos[b, 0], py - xpos[b, 1], pz - xpos[b, 2]
            lx = xmat[b, 0] * dx0 + xmat[b, 3] * dx1 + xmat[b, 6] * dx2
            ly = xmat[b, 1] * dx0 + xmat[b, 4] * dx1 + xmat[b, 7] * dx2
        if slip_body[sp] == b:
            h = math.hypot(lx - mt[M_SLIP_X + sp], ly - mt[M_SLIP_Y + sp])
            if sp < 4:
                moved_r += h
                n_r += 1
            else:
                moved_l += h
                n_l += 1
        body[sp] = b
        mt[M_SLIP_X + sp] = lx
        mt[M_SLIP_Y + sp] = ly
    if n_r:
        mt[M_SLIP_R] += moved_r / n_r
    if n_l:
        mt[M_SLIP_L] += moved_l / n_l
    for s8 in range(8):
        slip_body[s8] = int(body[s8])

    # support margins of the measured and the true ZMP (contact-sphere centres)
    hx = work[52:68]
    hy = work[68:84]
    nh = hull(ptx, pty, n_pairs, hx, hy)
    for k in range(2):
        zx, zy = out[O_ZMP + 2 * k], out[O_ZMP + 2 * k + 1]
        if not (math.isfinite(zx) and math.isfinite(zy)):
            continue
        x = hull_margin(zx, zy, hx, hy, nh)
        if x < mt[M_MIN_MARGIN + k]:
            mt[M_MIN_MARGIN + k] = x


@njit(cache=True, nogil=True)
def prep_action(
    a: np.ndarray, act_to_joint: np.ndarray, ctrl_scale: np.ndarray, ctrl: np.ndarray
) -> bool:
    """Clip the action ``a`` (12,) to [-1, 1] in place and write ``ctrl[i] =
    a[act_to_joint[i]] * ctrl_scale[i]`` [N*m]; False (nothing written) if an entry of
    ``a`` is not finite."""
    for i in range(a.size):
        if not math.isfinite(a[i]):
            return False
    for i in range(a.size):
        x = a[i]
        x = x if x <= 1.0 else 1.0  # == np.minimum(a, 1.0), np.maximum(a, -1.0)
        a[i] = x if x >= -1.0 else -1.0
    for i in range(ctrl.size):
        ctrl[i] = a[act_to_joint[i]] * ctrl_scale[i]
    return True


@njit(cache=True, nogil=True)
def stability(
    warning: np.ndarray,
    warn_idx: np.ndarray,
    warn0: np.ndarray,
    qvel: np.ndarray,
    qpos: np.ndarray,
    max_speed: float,
) -> int:
    """0: stable; 1: a MuJoCo warning counter of ``warn_idx`` moved from ``warn0``, or some
    ``|qvel| >= max_speed`` (or NaN); 2: undecided, ``sum(qpos**2) >= 1e300`` (the caller
    checks that numpy's sum of ``qpos`` is finite)."""
    for j in range(warn_idx.size):
        if warning[warn_idx[j]] != warn0[j]:
            return 1
    s = 0.0
    for x in qvel:
        s += x * x
    if not s < 0.99 * max_speed * max_speed:  # else every |v| < max_speed, certainly
        for x in qvel:
            if not abs(x) < max_speed:  # also NaN
                return 1
    s = 0.0
    for x in qpos:
        s += x * x
    return 0 if s < 1.0e300 else 2
