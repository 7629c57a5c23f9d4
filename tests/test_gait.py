"""Tests for :mod:`biped_gym.controllers.gait`."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from biped_gym.controllers.gait import (
    DOUBLE,
    LEFT,
    RIGHT,
    GaitParams,
    WalkPlan,
    contact_forces_eq5,
    swing_height_profile,
    swing_profile,
)
from biped_gym.controllers.walk_planner import plan_walk
from biped_gym.robot import SOLE_X_MAX, SOLE_X_MIN, SOLE_Y_HALF

ZC = 0.685
MASS = 40.58
G = 9.81
FEET = np.array([[-0.0218, -0.08], [-0.0218, 0.08]])
PAPER = GaitParams(speed_mps=0.4, step_period_s=0.5, double_support_ratio=0.05, n_steps=10)
FAST = GaitParams(speed_mps=6.0 / 3.6, step_period_s=0.3, double_support_ratio=0.0, n_steps=10)


@pytest.fixture(scope="module")
def paper_plan() -> WalkPlan:
    return plan_walk(
        PAPER, init_feet_xy=FEET, com_height_m=ZC, total_mass_kg=MASS, init_com_xy=[0.0136, 0.0]
    )


@pytest.fixture(scope="module")
def fast_plan() -> WalkPlan:
    return plan_walk(FAST, init_feet_xy=FEET, com_height_m=ZC, total_mass_kg=MASS)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("speed_mps", -0.1),
        ("step_period_s", 0.0),
        ("double_support_ratio", 1.0),
        ("n_steps", 2.5),
        ("n_steps", -1),
        ("step_width_m", 0.0),
        ("swing_height_m", -0.01),
        ("initial_stand_s", 0.0),
        ("final_stand_s", -1.0),
        ("first_swing", "middle"),
        ("zmp_offset_x_m", 0.2),
        ("speed_mps", float("nan")),
    ],
)
def test_invalid_params_name_the_field(field: str, value: object) -> None:
    kw = dict(speed_mps=0.4, step_period_s=0.5, double_support_ratio=0.05, n_steps=10)
    kw[field] = value
    with pytest.raises(ValueError, match=field):
        GaitParams(**kw)


def test_plan_arguments_validated() -> None:
    with pytest.raises(ValueError, match="init_feet_xy"):
        plan_walk(PAPER, init_feet_xy=np.zeros(2), com_height_m=ZC, total_mass_kg=MASS)
    with pytest.raises(ValueError, match="com_height_m"):
        plan_walk(PAPER, init_feet_xy=FEET, com_height_m=0.0, total_mass_kg=MASS)


def test_footsteps_acceleration_and_deceleration(paper_plan: WalkPlan) -> None:
    steps = paper_plan.footsteps
    assert steps.shape == (11, 2)  # 10 footholds + the closing step
    assert list(paper_plan.footstep_side) == [RIGHT, LEFT] * 5 + [RIGHT]
    x0 = FEET[:, 0].mean()
    assert steps[0, 0] == pytest.approx(x0 + 0.2)  # acceleration step: the foot moves L, not 2L
    assert np.allclose(np.diff(steps[:10, 0]), 0.2)  # L = v T = 0.2 m
    assert steps[9, 0] == pytest.approx(x0 + 2.0)  # 10 steps of 0.2 m cover 2.0 m
    assert steps[10, 0] == pytest.approx(steps[9, 0])  # closing step: feet side by side
    assert np.allclose(steps[paper_plan.footstep_side == RIGHT, 1], -0.08)
    assert np.allclose(steps[paper_plan.footstep_side == LEFT, 1], 0.08)
    # Final foot positions are the last footholds.
    assert np.allclose(paper_plan.foot_pos[-1, :, :2], steps[[10, 9]])


def test_timing_and_paper_push_window(paper_plan: WalkPlan) -> None:
    p = paper_plan
    assert p.duration_s == pytest.approx(0.4 + 11 * 0.5 + 1.0)
    assert p.t.shape == (6901,)
    assert np.allclose(p.step_times[:, 0], 0.4 + 0.5 * np.arange(11))
    assert np.allclose(p.step_times[:, 1], 0.4 + 0.5 * np.arange(11) + 0.475)
    # The paper's push (t = 1.4-1.5 s): single support on the left, right foot swinging.
    window = slice(p.index(1.4), p.index(1.5) + 1)
    assert np.all(p.support[window] == LEFT)
    assert np.all(p.contact[window] == [False, True])
    assert np.all(p.phase[window] == 2)
    assert np.all(p.foot_pos[p.index(1.401) : p.index(1.5), RIGHT, 2] > 0.0)
    # Stands.
    assert np.all(p.phase[: p.index(0.4)] == -1) and np.all(p.support[: p.index(0.4)] == DOUBLE)
    assert np.all(p.contact[p.index(5.9) :])
    # Never both feet in the air.
    assert np.all(p.contact.any(axis=1))


def test_zmp_in_support_foot_during_single_support(paper_plan: WalkPlan) -> None:
    p = paper_plan
    for side in (RIGHT, LEFT):
        ss = p.support == side
        assert ss.sum() > 1000
        assert np.allclose(p.zmp_ref[ss], p.foot_pos[ss, side, :2], atol=1e-12)
        rel = p.zmp_com[ss] - p.foot_pos[ss, side, :2]  # what the CoM plan implies
        assert np.all(rel[:, 0] > SOLE_X_MIN) and np.all(rel[:, 0] < SOLE_X_MAX)
        assert np.all(np.abs(rel[:, 1]) < SOLE_Y_HALF)
    # Whole plan: the reference stays in the support polygon's bounding box.
    assert np.all(p.zmp_ref >= p.support_lo - 1e-12)
    assert np.all(p.zmp_ref <= p.support_hi + 1e-12)
    # The initial stand starts at the initial CoM and ends on the left foot.
    assert np.allclose(p.zmp_ref[0], [0.0136, 0.0])
    assert np.allclose(p.zmp_ref[p.index(0.4)], FEET[LEFT])


def test_double_support_transfer_is_smooth_cubic(paper_plan: WalkPlan) -> None:
    p = paper_plan
    i_l, i_e = p.index(p.step_times[3, 1]), p.index(p.step_times[3, 2])
    z = p.zmp_ref[i_l : i_e + 1]
    a, b = p.foot_pos[i_l, LEFT, :2], p.foot_pos[i_l, RIGHT, :2]  # step 3: left swings
    assert np.allclose(z[0], b) and np.allclose(z[-1], a)
    frac = (z[:, 1] - b[1]) / (a[1] - b[1])
    s = np.linspace(0.0, 1.0, len(z))
    assert np.allclose(frac, 3 * s**2 - 2 * s**3)


def test_com_plan_starts_at_rest_and_ends_at_rest(paper_plan: WalkPlan) -> None:
    p = paper_plan
    assert np.allclose(p.com_pos[0], [0.0136, 0.0, ZC])
    assert np.allclose(p.com_vel[0], 0.0) and np.allclose(p.com_acc[0], 0.0)
    assert np.allclose(p.com_pos[:, 2], ZC) and np.allclose(p.com_vel[:, 2], 0.0)
    assert np.abs(p.com_vel[-1]).max() < 0.01
    assert np.allclose(p.com_pos[-1, :2], p.foot_pos[-1, :, :2].mean(axis=0), atol=5e-3)
    # Average walking speed over the steady steps is the command.
    i, j = p.index(1.4), p.index(4.4)
    assert (p.com_pos[j, 0] - p.com_pos[i, 0]) / 3.0 == pytest.approx(0.4, rel=0.02)
    # Velocity is the derivative of position.
    fd = np.gradient(p.com_pos[:, :2], p.dt, axis=0)
    assert np.abs(fd - p.com_vel[:, :2]).max() < 1e-3


def test_swing_boundary_conditions(paper_plan: WalkPlan) -> None:
    p = paper_plan
    h = PAPER.swing_height_m
    for k in range(10):
        sw = p.footstep_side[k]
        i_a, i_l = p.index(p.step_times[k, 0]), p.index(p.step_times[k, 1])
        for i in (i_a, i_l):
            assert p.foot_pos[i, sw, 2] == pytest.approx(0.0, abs=1e-12)
            assert np.allclose(p.foot_vel[i, sw], 0.0, atol=1e-9)
            assert np.allclose(p.foot_acc[i, sw], 0.0, atol=1e-9)
        assert np.allclose(p.foot_pos[i_l, sw, :2], p.footsteps[k])
        mid = (i_a + i_l) // 2 if (i_l - i_a) % 2 == 0 else None
        zmax = p.foot_pos[i_a : i_l + 1, sw, 2].max()
        assert zmax == pytest.approx(h, abs=1e-6)
        if mid is not None:
            assert p.foot_pos[mid, sw, 2] == pytest.approx(h)
        assert not p.contact[i_a, sw] and p.contact[i_l, sw]
    # Velocity/acceleration are the derivatives of position.
    fd_v = np.gradient(p.foot_pos, p.dt, axis=0)
    fd_a = np.gradient(p.foot_vel, p.dt, axis=0)
    assert np.abs(fd_v - p.foot_vel).max() < 5e-3
    assert np.abs(fd_a - p.foot_acc).max() < 0.5
    # Support foot stays put.
    ss = p.support == LEFT
    assert np.allclose(p.foot_vel[ss, LEFT], 0.0)


def test_swing_profile_polynomials() -> None:
    s = np.array([0.0, 0.5, 1.0])
    sig, dsig, ddsig, z, dz, ddz = swing_profile(s, 0.07)
    assert np.allclose(sig, [0.0, 0.5, 1.0]) and np.allclose(dsig[[0, 2]], 0)
    assert np.allclose(ddsig[[0, 2]], 0)
    assert np.allclose(z, [0.0, 0.07, 0.0]) and np.allclose(dz, 0) and np.allclose(ddz[[0, 2]], 0)
    ss = np.linspace(0, 1, 2001)
    sig, dsig, ddsig, z, dz, ddz = swing_profile(ss, 0.07)
    inner = slice(1, -1)
    assert np.allclose(np.gradient(z, ss)[inner], dz[inner], atol=1e-5)
    assert np.allclose(np.gradient(dz, ss)[inner], ddz[inner], atol=1e-3)
    assert np.allclose(np.gradient(sig, ss)[inner], dsig[inner], atol=1e-5)
    assert z.max() == pytest.approx(0.07)


def test_reference_forces_eq5(paper_plan: WalkPlan) -> None:
    p = paper_plan
    mg = MASS * G
    assert np.allclose(p.force_ref_z.sum(axis=1), mg)
    assert np.all(p.force_ref_z >= 0.0)
    ss = p.support == LEFT
    assert np.allclose(p.force_ref_z[ss], [0.0, mg])
    assert np.allclose(p.force_ref_z[~p.contact], 0.0)
    # Mid double-support: eq. (5) by hand.
    i = p.index(0.5 * (p.step_times[4, 1] + p.step_times[4, 2]))
    s_r = np.linalg.norm(p.zmp_ref[i] - p.foot_pos[i, RIGHT, :2])
    s_l = np.linalg.norm(p.zmp_ref[i] - p.foot_pos[i, LEFT, :2])
    assert p.force_ref_z[i] == pytest.approx([s_l / (s_r + s_l) * mg, s_r / (s_r + s_l) * mg])
    assert contact_forces_eq5(np.zeros(2), np.zeros((2, 2)), 10.0) == pytest.approx([5.0, 5.0])


def test_fast_gait_without_double_support(fast_plan: WalkPlan) -> None:
    p = fast_plan
    assert np.allclose(np.diff(p.footsteps[:10, 0]), 0.5)
    assert p.footsteps[0, 0] == pytest.approx(FEET[:, 0].mean() + 0.5)
    assert np.all(p.contact.any(axis=1))
    # Instantaneous transfer: one support foot per tick while walking.
    walking = (p.t >= 0.4) & (p.t < 0.4 + 9 * 0.3)
    assert np.all(p.support[walking] != DOUBLE)
    # Peak CoM speed about the command.
    assert 1.5 < p.com_vel[:, 0].max() < 2.0
    assert np.allclose(p.force_ref_z.sum(axis=1), MASS * G)


def test_standing_plan_is_constant() -> None:
    for params in (
        GaitParams(speed_mps=0.0, step_period_s=0.5, double_support_ratio=0.05, n_steps=10),
        GaitParams(speed_mps=0.4, step_period_s=0.5, double_support_ratio=0.05, n_steps=0),
    ):
        p = plan_walk(params, init_feet_xy=FEET, com_height_m=ZC, total_mass_kg=MASS)
        assert p.footsteps.shape == (0, 2)
        assert p.duration_s == pytest.approx(1.4)
        assert np.allclose(p.zmp_ref, FEET.mean(axis=0))
        assert np.allclose(p.com_pos[:, :2], FEET.mean(axis=0), atol=1e-12)
        assert np.all(p.contact) and np.all(p.phase == -1)
        assert np.allclose(p.force_ref_z, MASS * G / 2)


def test_plan_is_read_only_and_index_clamps(paper_plan: WalkPlan) -> None:
    with pytest.raises(ValueError):
        paper_plan.com_pos[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper_plan.dt = 0.1  # type: ignore[misc]
    assert paper_plan.index(-1.0) == 0
    assert paper_plan.index(1e6) == paper_plan.n - 1
    assert paper_plan.index(1.4) == 1400


def test_left_first_swing_mirrors() -> None:
    params = dataclasses.replace(PAPER, first_swing="left")
    p = plan_walk(params, init_feet_xy=FEET, com_height_m=ZC, total_mass_kg=MASS)
    assert p.footstep_side[0] == LEFT
    assert np.allclose(p.zmp_ref[p.index(0.4)], FEET[RIGHT])


def test_ramp_steps_space_the_first_and_last_footholds():
    from biped_gym.controllers.walk_planner import _schedule

    params = GaitParams(speed_mps=0.5 / 0.3, step_period_s=0.3, double_support_ratio=0.0,
                        n_steps=10, ramp_steps=2)  # fmt: skip
    steps, _ = _schedule(params, np.array([[0.0, -0.08], [0.0, 0.08]]))
    gaps = np.diff(np.concatenate([[0.0], steps[:-1, 0]]))
    np.testing.assert_allclose(gaps, 0.5 * np.array([1, 2] + [3] * 8 + [2, 1]) / 3)
    assert steps[-1, 0] == steps[-2, 0]  # the closing step lands beside the last foothold
    assert abs(steps[-1, 0] - 10 * 0.5) < 1e-12  # still n L, in r = 2 more steps
    assert params.n_swings == 13
    with pytest.raises(ValueError, match="ramp_steps"):
        GaitParams(speed_mps=0.4, step_period_s=0.5, double_support_ratio=0.0, n_steps=4,
                   ramp_steps=-1)  # fmt: skip


def test_zmp_sweep_moves_the_single_support_zmp_heel_to_toe():
    params = GaitParams(speed_mps=0.4, step_period_s=0.5, double_support_ratio=0.05,
                        n_steps=4, zmp_sweep_m=(-0.05, 0.08))  # fmt: skip
    feet = np.array([[0.0, -0.08], [0.0, 0.08]])
    plan = plan_walk(params, init_feet_xy=feet, com_height_m=0.62, total_mass_kg=40.58,
                     dt=0.001, preview_time_s=1.6, init_com_xy=np.zeros(2))  # fmt: skip
    t_lo, t_td, _ = plan.step_times[1]
    i0, i1 = plan.index(t_lo), plan.index(t_td) - 1
    sup = 1 - int(plan.footstep_side[1])
    rel = plan.zmp_ref[i0 : i1 + 1, 0] - plan.foot_pos[i0, sup, 0]
    assert rel[0] == pytest.approx(-0.05, abs=1e-9) and rel[-1] == pytest.approx(0.08, abs=1e-3)
    assert np.all(np.diff(rel) > 0)
    with pytest.raises(ValueError, match="zmp_sweep_m"):
        GaitParams(speed_mps=0.4, step_period_s=0.5, double_support_ratio=0.05, n_steps=4,
                   zmp_sweep_m=(-0.2, 0.0))  # fmt: skip


def test_swing_zmp_correction_moves_the_com_not_the_reference(paper_plan: WalkPlan) -> None:
    """With ``swing_zmp_mass_kg`` the CoM plan tracks the reference minus the swing
    point mass's ZMP shift; the reference (the MPC's and the QP's target) is unchanged."""
    m = 8.0
    params = dataclasses.replace(PAPER, swing_zmp_mass_kg=m)
    plan = plan_walk(
        params, init_feet_xy=FEET, com_height_m=ZC, total_mass_kg=MASS, init_com_xy=[0.0136, 0.0]
    )
    np.testing.assert_array_equal(plan.zmp_ref, paper_plan.zmp_ref)
    # the shift, recomputed from the first (uncorrected) plan
    swing = ~paper_plan.contact
    fp, fa = paper_plan.foot_pos, paper_plan.foot_acc
    rel = fp[:, :, :2] - paper_plan.com_pos[:, None, :2]
    acc_rel = fa[:, :, :2] - paper_plan.com_acc[:, None, :2]
    dz = fp[:, :, 2] - ZC
    shift = ((fa[:, :, 2:3] * rel - acc_rel * dz[:, :, None]) * swing[:, :, None]).sum(axis=1)
    shift *= m / (MASS * G)
    # accelerating the swing foot forward shifts the true ZMP forward, decelerating it
    # backward (8 kg x 16 m/s^2 x 0.685 m / (M g): about 0.22 m at the peaks)
    assert 0.1 < shift[:, 0].max() < 0.3 and shift[:, 0].min() < -0.1
    # the corrected CoM's cart-table ZMP follows ref - shift as the plain one follows ref
    err_plain = np.abs(paper_plan.zmp_com - paper_plan.zmp_ref).max()
    err_corr = np.abs(plan.zmp_com - (plan.zmp_ref - shift)).max()
    assert err_corr < err_plain + 0.01
    assert np.abs(plan.com_pos - paper_plan.com_pos).max() > 0.005
    with pytest.raises(ValueError, match="swing_zmp_mass_kg"):
        dataclasses.replace(PAPER, swing_zmp_mass_kg=-1.0)


@pytest.mark.parametrize("window", [(0.35, 0.35), (0.65, 0.65), (0.3, 0.65), (0.1, 0.9)])
def test_swing_height_profile_with_a_held_apex(window: tuple[float, float]) -> None:
    """Rise over [0, a], apex h held over [a, b], descent over [b, 1]: zero height,
    velocity and acceleration at lift-off and touch-down; velocity and acceleration
    continuous (finite differences agree)."""
    h = 0.07
    a, b = window
    s = np.linspace(0.0, 1.0, 20001)
    z, dz, ddz = swing_height_profile(s, h, window)
    assert z.max() == pytest.approx(h, abs=1e-12)
    np.testing.assert_allclose(z[(s >= a) & (s <= b)], h, rtol=0, atol=1e-12)
    assert np.all(z <= h) and np.all(z[(s < a - 0.01) | (s > b + 0.01)] < h)
    for arr in (z, dz, ddz):
        assert abs(arr[0]) < 1e-12 and abs(arr[-1]) < 1e-9
    ds = s[1] - s[0]
    np.testing.assert_allclose(np.gradient(z, ds)[1:-1], dz[1:-1], atol=1e-5)
    # the jerk jumps where the segments meet: a central difference there is off by up to
    # the largest jerk 60 h / d^3 times ds
    d_min = min(a, 1.0 - b)
    np.testing.assert_allclose(
        np.gradient(dz, ds)[2:-2], ddz[2:-2], atol=2.0 * 60.0 * h / d_min**3 * ds
    )
    # None is the symmetric sixth-order profile, bit for bit
    _, _, _, z6, _, _ = swing_profile(s, h)
    np.testing.assert_array_equal(swing_height_profile(s, h, None)[0], z6)
    if b > 0.5:  # a late descent keeps the foot higher late in the swing
        assert np.all(z[s >= 0.7] >= z6[s >= 0.7] - 1e-12)
    with pytest.raises(ValueError, match="swing_height_window"):
        GaitParams(speed_mps=0.4, step_period_s=0.5, double_support_ratio=0.05, n_steps=4,
                   swing_height_window=(0.6, 0.5))  # fmt: skip
    from biped_gym.controllers.controller import ControllerConfig

    with pytest.raises(ValueError, match=r"gait\.swing_height_window"):
        ControllerConfig(gait={"swing_height_window": (0.05, 0.5)})
    with pytest.raises(ValueError, match=r"gait\.swing_height_window"):
        ControllerConfig(gait={"swing_height_window": "late"})


def test_plan_walk_still_resolves_from_gait():
    """plan_walk lives in walk_planner.py; the old import path keeps working."""
    from biped_gym.controllers import gait, walk_planner

    assert gait.plan_walk is walk_planner.plan_walk
    with pytest.raises(AttributeError):
        _ = gait.no_such_name


@pytest.mark.parametrize(
    "params",
    [
        PAPER,
        FAST,
        dataclasses.replace(PAPER, ramp_steps=2, first_swing="left", swing_zmp_mass_kg=2.0),
        dataclasses.replace(PAPER, double_support_ratio=0.5, n_steps=3, final_stand_s=0.0),
        dataclasses.replace(PAPER, n_steps=1, zmp_sweep_m=(-0.02, 0.03)),
    ],
)
def test_holds_written_up_to_the_next_rewrite_give_the_same_plan(params, monkeypatch) -> None:
    # plan_walk writes a foot's stand and the ZMP's hold only up to where a later step
    # rewrites them (linear cost); holding them to the end of the tables (as the stepping
    # planner's re-plan does) gives the same plan, bit for bit
    from biped_gym.controllers import walk_planner as wp

    def plan():
        return plan_walk(params, init_feet_xy=FEET, com_height_m=ZC, total_mass_kg=MASS)

    got = plan()
    swing, transfer = wp.write_swing, wp.write_transfer
    monkeypatch.setattr(wp, "write_swing", lambda *a: swing(*a[:8]))
    monkeypatch.setattr(wp, "write_transfer", lambda *a: transfer(*a[:7]))
    want = plan()
    for f in dataclasses.fields(WalkPlan):
        x, y = getattr(want, f.name), getattr(got, f.name)
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y), f.name


def test_plan_kernels_match_their_numpy_formulas() -> None:
    # support_box, reference_forces and swing_zmp_shift run sample by sample; they round as
    # the numpy formulas do (NaN, ±inf and signed zeros included)
    from biped_gym.controllers.walk_planner import reference_forces, support_box, swing_zmp_shift

    rng = np.random.default_rng(3)
    for _ in range(20):
        m = int(rng.integers(1, 300))

        def arr(*shape):
            a = np.round(rng.normal(0, 1, shape), 1)
            mask = rng.random(shape) < 0.05
            a[mask] = rng.choice([0.0, -0.0, np.nan, np.inf, -np.inf], mask.sum())
            return a

        fp, fa, com, cacc, zmp = arr(m, 2, 3), arr(m, 2, 3), arr(m, 2), arr(m, 2), arr(m, 2)
        contact = rng.random((m, 2)) < 0.6
        support = rng.integers(0, 3, m)
        fxy, off = fp[:, :, :2], np.array([0.01, 0.0])
        with np.errstate(all="ignore"):
            lo_f = fxy + np.array([SOLE_X_MIN, -SOLE_Y_HALF])
            hi_f = fxy + np.array([SOLE_X_MAX, SOLE_Y_HALF])
            lo = np.where(contact[:, :, None], lo_f, np.inf).min(axis=1)
            hi = np.where(contact[:, :, None], hi_f, -np.inf).max(axis=1)
            force = contact_forces_eq5(zmp, fxy + off, 300.0)
            single = support != DOUBLE
            force[single] = 0.0
            force[np.nonzero(single)[0], support[single]] = 300.0
            rel = fp[:, :, :2] - com[:, None, :]
            acc_rel = fa[:, :, :2] - cacc[:, None, :]
            dz = fp[:, :, 2] - 0.68
            sh = fa[:, :, 2:3] * rel - acc_rel * dz[:, :, None]
            shift = (sh * ~contact[:, :, None]).sum(axis=1) * 0.002
            got = (*support_box(fxy, contact), reference_forces(zmp, fxy, support, off, 300.0),
                   swing_zmp_shift(fp, fa, contact, com, cacc, 0.68, 0.002))  # fmt: skip
        for w, g in zip((lo, hi, force, shift), got, strict=True):
            assert np.array_equal(w, g, equal_nan=True)
            num = ~np.isnan(w)  # (a NaN's sign bit means nothing)
            assert np.array_equal(np.signbit(w[num]), np.signbit(g[num]))
