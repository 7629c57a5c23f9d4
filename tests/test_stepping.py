"""The reactive stepping planner: the step QP on LIPM cases, the re-plan, the closed loop."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import biped_gym  # noqa: F401
from biped_gym.controllers import WBCPolicy
from biped_gym.controllers.dcm_step import StepQp, capture_time_bounds
from biped_gym.controllers.planner import SWING_PEAK_ACC_FACTOR
from biped_gym.controllers.stepping import (
    GAIT_ERROR_BINS,
    _quintic,
    gait_error_update,
    lipm_com,
    step_check,
    swing_reach_box,
    swing_time_needed,
)

OMEGA = math.sqrt(9.81 / 0.55)
FREE = (np.full(2, -1.0), np.full(2, 1.0))


#: Stairs the plan does not know, their risers where the footholds fall (ideal sensors: the
#: paper's F/T lags 50 ms): the left toe stands 1 cm short of the second riser.
_RISER_WALK = {
    "name": "trip", "command": {"speed_kmh": 1.3955, "step_period_s": 0.4628,
                                "double_support_ratio": 0.0242, "n_steps": 9},
    "terrain": {"kind": "stairs", "step_height_m": 0.0416, "tread_m": 0.303, "n_up": 3,
                "n_down": 1, "start_x_m": 0.5759},
    "friction": 0.96, "sensors": "ideal",
}  # fmt: skip


def _qp(w_time: float = 1e-6) -> StepQp:
    return StepQp(w_step=1.0, w_next=1.0, w_time=w_time, w_capture=1e4, w_cop=0.1)


def test_capture_step_matches_the_capture_point_formula():
    # One step, no next step (sigma 0), fixed time: the capture point of Koolen et al.,
    # u = p0 + (xi - p0) exp(omega T), gives du = e exp(omega T) for an error e.
    t_rem = 0.3
    tau = math.exp(OMEGA * t_rem)
    d = np.array([0.05, 0.02])  # planned DCM ahead of the CoP
    e = np.array([0.03, -0.01])
    sol = _qp().solve(d, e, tau, (tau, tau), 0.0, FREE, None, OMEGA)
    assert sol.ok
    np.testing.assert_allclose(sol.du1, e * tau, atol=2e-4)
    np.testing.assert_allclose(sol.du2, 0.0, atol=1e-12)
    assert sol.remaining_s == pytest.approx(t_rem, abs=1e-9)
    assert sol.residual_m < 1e-3


def test_no_error_keeps_the_plan():
    tau = math.exp(OMEGA * 0.4)
    sol = _qp(1.0).solve(np.array([0.04, 0.01]), np.zeros(2), tau, (1.0, 20.0), 0.13, FREE,
                         FREE, OMEGA)  # fmt: skip
    assert sol.ok
    np.testing.assert_allclose(np.r_[sol.du1, sol.du2], 0.0, atol=1e-9)
    assert sol.remaining_s == pytest.approx(0.4, abs=1e-9)


def test_a_forward_error_is_captured_by_an_earlier_and_longer_step_within_its_bounds():
    # e tau = 0.2 m and a foothold box of 0.1 m: with the DCM ahead of the CoP a shorter
    # step lets the error grow less, so the QP lands earlier and a little further; the
    # capture condition holds and every bound does.
    tau = math.exp(OMEGA * 0.4)
    d, e = np.array([0.05, 0.0]), np.array([0.2 / tau, 0.0])
    box = (np.array([-0.1, -0.1]), np.array([0.1, 0.1]))
    tb = capture_time_bounds(OMEGA, 0.1, 0.6)
    sigma = 0.13
    sol = StepQp(1.0, 1.0, 1e-3, 1e4, 0.1).solve(d, e, tau, tb, sigma, box, FREE, OMEGA)
    assert sol.ok and sol.residual_m < 1e-3
    assert 0.0 < sol.du1[0] <= 0.1 + 1e-9 and abs(sol.du1[1]) < 1e-6
    assert 0.1 - 1e-9 <= sol.remaining_s < 0.4
    tau_new = math.exp(OMEGA * sol.remaining_s)
    lhs = (d + e) * tau_new - d * tau
    np.testing.assert_allclose(lhs, (1 - sigma) * sol.du1 + sigma * sol.du2, atol=1e-3)


def test_the_ankle_takes_a_small_error_and_the_step_the_rest():
    # Fixed time, no next step: the CoP offset dp cancels e tau / (tau - 1); with the sole
    # allowing 0.05 m, an error needing more saturates dp and the step takes the rest,
    # du1 = e tau - (tau - 1) 0.05.
    tau = math.exp(OMEGA * 0.3)
    cop = (np.full(2, -0.05), np.full(2, 0.05))
    small = np.array([0.02 * (tau - 1) / tau, 0.0])
    sol = _qp().solve(np.zeros(2), small, tau, (tau, tau), 0.0, FREE, None, OMEGA, cop)
    assert sol.ok and sol.residual_m < 1e-3
    assert sol.dp[0] == pytest.approx(0.02, abs=2e-3) and abs(sol.du1[0]) < 2e-3
    big = np.array([0.1, 0.0])
    sol = _qp().solve(np.zeros(2), big, tau, (tau, tau), 0.0, FREE, None, OMEGA, cop)
    assert sol.ok and sol.residual_m < 1e-3 and sol.dp[0] == pytest.approx(0.05, abs=1e-6)
    assert sol.du1[0] == pytest.approx(0.1 * tau - (tau - 1) * 0.05, abs=2e-3)


def test_infeasible_capture_reports_its_residual_and_does_not_raise():
    tau = math.exp(OMEGA * 0.3)
    box = (np.full(2, -0.05), np.full(2, 0.05))
    sol = _qp().solve(np.zeros(2), np.array([0.5, 0.0]), tau, (tau, tau), 0.0, box, None, OMEGA)
    assert sol.ok and sol.du1[0] == pytest.approx(0.05, abs=1e-6)
    assert sol.residual_m == pytest.approx(0.5 * tau - 0.05, rel=1e-3)
    bad = _qp().solve(np.full(2, np.nan), np.zeros(2), tau, (tau, tau), 0.0, box, None, OMEGA)
    assert not bad.ok and np.all(bad.du1 == 0.0)


def test_a_closing_step_moves_with_the_foothold_it_lands_beside():
    # follow: the next foothold changes by du1 + du2, so the capture row is
    # du1 + sigma du2 = e tau; least |du1|^2 + |du2|^2 gives du1 = e tau / (1 + sigma^2),
    # du2 = sigma du1 (without follow: (1 - sigma) du1 + sigma du2 = e tau). The next
    # step's box bounds du2 alone.
    tau, sigma = math.exp(OMEGA * 0.3), 0.3
    e = np.array([0.05, -0.02])
    d = np.array([0.04, 0.01])
    sol = _qp().solve(d, e, tau, (tau, tau), sigma, FREE, FREE, OMEGA, None, True)
    assert sol.ok
    np.testing.assert_allclose(sol.du1, e * tau / (1 + sigma**2), atol=1e-3)
    np.testing.assert_allclose(sol.du2, sigma * sol.du1, atol=1e-3)
    apart = _qp().solve(d, e, tau, (tau, tau), sigma, FREE, FREE, OMEGA)
    np.testing.assert_allclose((1 - sigma) * apart.du1 + sigma * apart.du2, e * tau, atol=1e-3)
    tight = (np.full(2, -1e-3), np.full(2, 1e-3))
    sol = _qp().solve(d, e, tau, (tau, tau), sigma, FREE, tight, OMEGA, None, True)
    assert np.all(np.abs(sol.du2) <= 1e-3 + 1e-9)
    np.testing.assert_allclose(sol.du1 + sigma * sol.du2, e * tau, atol=1e-3)


@pytest.mark.parametrize(
    ("xi", "when", "expected"),
    [((0.10, 0.0), 1.0, -1), ((0.13, 0.0), 1.0, -2), ((-0.08, 0.0), 1.0, -1),
     ((-0.10, 0.0), 1.0, -2), ((0.0, 0.075), 1.0, -1), ((0.0, 0.085), 1.0, -2),
     ((0.0, -0.085), 1.0, -2), ((0.13, 0.0), 0.4, -1), ((0.0, 0.0), 0.4, -1)],
)  # fmt: skip
def test_standing_a_step_is_asked_for_when_the_dcm_leaves_the_cops_reach(xi, when, expected):
    # No step left (a walk's last step ended at 0.5 s): -2 when the DCM leaves the soles'
    # box less cop_margin_m fore and aft (0.15 - 0.03 ahead, -0.119 + 0.03 behind) or the
    # outer feet's centre lines sideways (0.08); -1 inside it, and while the last step's
    # transfer still runs (t = 0.4 s).
    om, k = 4.0, 0
    par = np.array([om, 1.0, 0.1, 0.1, 0.07, 0.04, 0.5, 0.03])  # alpha 1: xi_f = xi
    times, sides = np.array([[0.1, 0.3, 0.5]]), np.array([0])
    soles = np.array([[0.0, -0.08, 0.0], [0.0, 0.08, 0.0]])
    com, vel = np.array([0.0, 0.0, 0.55]), np.array([xi[0] * om, xi[1] * om, 0.0])
    plan_com, plan_vel = np.zeros((1, 3)), np.zeros((1, 3))
    feet = soles[None, :, :].copy()
    z2 = np.zeros(2)
    j = step_check(k, when, com, vel, soles, par, True, np.zeros(2), times, sides, plan_com,
                   plan_vel, feet, z2, -1, False, np.zeros((GAIT_ERROR_BINS, 2)),
                   np.array([-1.0, 0.0, 0.0, 0.0]), np.zeros(2), np.zeros(2))  # fmt: skip
    assert j == expected


@pytest.mark.slow
@pytest.mark.parametrize(("direction_deg", "impulse_ns"), [(0.0, 25.0), (90.0, 20.0)])
def test_a_push_while_standing_is_recovered_by_stepping(direction_deg, impulse_ns):
    # Standing, pushed after the plan's 1.4 s have run out: the paper's controller falls
    # (it recovers about 15 N·s standing); with stepping the planner adds a step and a
    # closing step (the plan grows), and the robot stands again on both feet.
    from biped_gym.tools.push_map import base_scenario_mapping, push_scenario

    base = base_scenario_mapping("standing")
    base["duration_s"] = 4.0
    scen = push_scenario(base, direction_deg, impulse_ns, 2.0)
    m_p, _, _ = _episode(scen, {})
    assert not m_p["survived"]
    m, diag, ctrl = _episode(scen, {"footstep_adjustment": True})
    assert m["survived"]
    assert diag["n_stand_recoveries"] >= 1 and ctrl.plan.n > 1401
    est = ctrl.est
    assert np.all(est.wrench[:, 2] > 50.0)  # both soles carry weight
    assert np.hypot(*ctrl.dyn.com_vel[:2]) < 0.05  # at rest
    plan = ctrl.plan
    assert np.all(np.diff(plan.step_times[:, 1]) > 0)
    steps, sides = plan.footsteps, plan.footstep_side
    gap = (steps[-1, 1] - steps[-2, 1]) * (1 if sides[-1] == 1 else -1)
    assert gap >= ctrl.cfg.footstep.width_m[0] - 1e-9  # the closing step does not cross


def test_lipm_com_is_the_bounded_pendulum():
    # Constant ZMP p: the bounded solution from c0 has its DCM on p, c(t) = p + (c0 - p)
    # exp(-omega t), velocity -omega (c - p), acceleration omega^2 (c - p).
    dt, m = 0.001, 2000
    p = np.array([0.1, -0.05])
    zmp = np.tile(p, (m, 1))
    c0 = np.array([0.2, 0.0])
    pos, vel, acc = (np.empty((m, 2)) for _ in range(3))
    lipm_com(zmp, c0, OMEGA, dt, pos, vel, acc)
    t = np.arange(m)[:, None] * dt
    np.testing.assert_allclose(pos, p + (c0 - p) * np.exp(-OMEGA * t), atol=1e-12)
    np.testing.assert_allclose(vel, -OMEGA * (pos - p), atol=1e-12)
    np.testing.assert_allclose(acc, OMEGA**2 * (pos - p), atol=1e-12)


def _run_gait_error(errors, speeds, times, sides, dt=0.001, learn=None):
    """Feed gait_error_update per tick; returns dev per tick and the learned lag."""
    base = np.zeros((GAIT_ERROR_BINS, 2))
    visit = np.array([-1.0, 0.0, 0.0, 0.0])
    dev = np.zeros(2)
    out = np.zeros_like(errors)
    for i, (e, v) in enumerate(zip(errors, speeds, strict=True)):
        t = i * dt
        j = int(np.searchsorted(times[:, 1], t, side="right"))
        ok = True if learn is None else bool(learn[i])
        gait_error_update(t, j, e, v, times, sides, 0.5, ok, base, visit, dev)
        out[i] = dev
    return out, base


def _walk_times(n, period):
    lift = 0.4 + period * np.arange(n)
    return np.c_[lift, lift + period, lift + period], (np.arange(n) + 1) % 2


def test_the_walks_own_lag_is_learned_and_a_push_is_not():
    # A closed loop that lags its plan by the same pattern every step (x, and y mirrored
    # with the swing side), scaled by the speed, which ramps from 1 to 1.7 m/s: after a few
    # steps the deviation is a few percent of the pattern. A 0.1 m jump in the error (a
    # push) shows in full, and when it is not learned from (a re-plan) it stays in full.
    period, n, dt = 0.3, 12, 0.001
    times, sides = _walk_times(n, period)
    t = np.arange(int((0.4 + period * (n - 1)) / dt)) * dt
    speed = np.clip(1.0 + 0.7 * (t - 0.4) / 1.5, 1.0, 1.7)
    j = np.searchsorted(times[:, 1], t, side="right").clip(0, n - 1)
    ph = ((t - 0.4) % period) / period
    sgn = np.where(sides[j] == 1, 1.0, -1.0)
    lag = np.c_[-0.07 * np.sin(2 * np.pi * ph), 0.02 * np.cos(2 * np.pi * ph) * sgn]
    err = speed[:, None] * lag
    dev, base = _run_gait_error(err, speed, times, sides)
    late = t > 0.4 + 6 * period
    assert np.abs(err[late]).max() > 0.1
    assert np.abs(dev[late]).max() < 0.1 * np.abs(err[late]).max()
    np.testing.assert_allclose(base[:, 0].min(), -0.07, atol=0.01)  # the lag [s]
    push = err.copy()
    i0 = int(np.argmax(late))
    push[i0:, 0] += 0.1
    learn = np.ones(len(t), bool)
    learn[i0:] = False
    dev_p, _ = _run_gait_error(push, speed, times, sides, learn=learn)
    dev_q, _ = _run_gait_error(err, speed, times, sides, learn=learn)
    np.testing.assert_allclose(dev_p[i0:, 0] - dev_q[i0:, 0], 0.1, atol=1e-12)
    # standing (speed 0) teaches nothing and subtracts nothing
    dev_s, base_s = _run_gait_error(err, np.zeros(len(t)), times, sides)
    np.testing.assert_array_equal(dev_s, err)
    assert not base_s.any()


@pytest.mark.slow
def test_stepping_leaves_the_fast_walk_with_model_error_to_the_paper_controller():
    # 6 km/h with +-15 % mass error: the closed loop lags its plan by up to 0.15 m each
    # step and its feet land off the plan. Neither is a push: no re-plan and no stride
    # added. (The episode is not the paper controller's tick for tick: with stepping on the
    # ZMP reference follows the feet where they landed; 4.954 m against 4.950.)
    m_s, diag, _ = _episode("fast_walk_model_error", {"footstep_adjustment": True})
    assert m_s["survived"] and m_s["distance_m"] >= 4.5  # of 5 m
    assert diag["n_step_adjustments"] == 0 and diag["n_walk_extensions"] == 0


@pytest.mark.slow
def test_a_slipping_fast_walk_lands_on_time_where_its_swing_can_reach():
    # 6 km/h on mu = 0.25 (seed 4): a lateral slip is re-planned late in a 0.3 s swing. Landing
    # later (the swing's time floor alone) let the DCM run ahead and the walk fell after 20
    # re-plans; the on-time solve within the swing's reach keeps it walking.
    from biped_gym.controllers.stepping import SteppingPlanner

    kept = []

    def solve(self, *args, **kwargs):
        sol = SteppingPlanner._solve(self, *args, **kwargs)
        reach = kwargs.get("reach")
        if reach is not None and sol.ok:
            u = self._buf["footsteps"][args[0]] + sol.du1
            kept.append((bool(np.all(u >= reach[0] - 1e-9) and np.all(u <= reach[1] + 1e-9)),
                         abs(sol.remaining_s - reach[2]) < 1e-9))  # fmt: skip
        return sol

    env = gym.make("BipedWBC-v0", scenario="friction_0p25")
    info = _run_patched(env, WBCPolicy({"footstep_adjustment": True}), _solve=solve, seed=4)
    m = info["episode_metrics"]
    assert m["survived"] and m["feet_distance_m"] >= 0.9 * 5.0
    assert kept and all(inside and on_time for inside, on_time in kept)
    late = _run_patched(gym.make("BipedWBC-v0", scenario="friction_0p25"),
                        WBCPolicy({"footstep_adjustment": True}),
                        _swing_reach=lambda self, k, j, t, rem: None, seed=4)  # fmt: skip
    assert not late["episode_metrics"]["survived"]


def _run_patched(env, policy, seed=0, **methods):
    """One episode (``seed``) with the stepping planner's ``methods`` replaced by these
    functions (bound once the first tick has built the controller); the last ``info``."""
    obs, _ = env.reset(seed=seed)
    while True:
        act, _ = policy.predict(obs)
        planner = policy.controllers[0].planner
        for name, fn in methods.items():
            if name not in vars(planner):
                setattr(planner, name, fn.__get__(planner))
        obs, _, term, trunc, info = env.step(act)
        if term or trunc:
            return info


def _episode(scenario, config):
    env = gym.make("BipedWBC-v0", scenario=scenario)
    policy = WBCPolicy(config)
    obs, _ = env.reset(seed=0)
    while True:
        act, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(act)
        if term or trunc:
            break
    return info["episode_metrics"], policy.diagnostics(), policy.controllers[0]


@pytest.mark.slow
def test_stepping_is_off_by_default_and_quiet_on_an_undisturbed_walk():
    m, diag, _ = _episode("flat_walk", {"footstep_adjustment": True})
    assert m["survived"] and abs(m["distance_m"] - 2.0) <= 0.1
    assert diag["n_step_adjustments"] == 0 and diag["n_walk_extensions"] == 0
    assert diag["n_obstacle_lifts"] == 0
    assert WBCPolicy().config.footstep_adjustment is False


@pytest.mark.slow
def test_a_walk_pushed_short_adds_a_stride_and_finishes_its_distance():
    # 22.5 N·s back-right at mid-swing of step 2: the capture steps move the walk back and
    # the later footholds keep that offset, so its last foothold stands short of its 2 m;
    # a stride more (two steps of the gait) before the closing step, while it is still
    # more than half a stride short, finishes it (two strides here, 2.08 m).
    from biped_gym.tools.push_map import cell_scenario
    from biped_gym.tools.rollout import walked_distance

    m, diag, ctrl = _episode(cell_scenario(225.0, 22.5, 0.5), {"footstep_adjustment": True})
    n_ext = diag["n_walk_extensions"]
    assert m["survived"] and n_ext >= 1
    # the walk's 10 steps, two per stride, the closing step
    assert len(ctrl.plan.footsteps) == 11 + 2 * n_ext
    assert "feet_distance_m" in m and walked_distance(m) >= 1.8


@pytest.mark.slow
def test_a_swing_foot_that_meets_a_riser_is_lifted_over_it():
    # The left toe meets the second riser's face 0.09 s after its lift-off and, with the
    # swing going on as planned, pivots on its edge. Lifted by the swing height from where it
    # met the riser, it steps over. Without the lift the walk falls where the later footholds
    # return toward the plan (return_per_step_m 0.05, the eleventh version's default); with
    # the default it recovers from the trip by re-plans and walks 1.55 m.
    scen = _RISER_WALK
    from biped_gym.tools.rollout import walked_distance

    m, diag, _ = _episode(scen, {"footstep_adjustment": True})
    assert m["survived"] and diag["n_obstacle_lifts"] == 1
    assert walked_distance(m) >= 0.9 * 9 * 1.3955 / 3.6 * 0.4628
    m, diag, _ = _episode(scen, {"footstep_adjustment": True, "footstep.obstacle_lift": False,
                                 "footstep.return_per_step_m": 0.05})  # fmt: skip
    assert not m["survived"] and diag["n_obstacle_lifts"] == 0


@pytest.mark.slow
def test_a_forward_push_moves_the_swing_foot_forward_within_reach():
    # 35 N·s: past what the paper's controller walks at this phase (25 N·s)
    scen = {
        "name": "push_fwd", "command": {"speed_kmh": 1.44, "step_period_s": 0.5,
                                        "double_support_ratio": 0.05, "n_steps": 10},
        "push": [{"t_s": 1.4, "duration_s": 0.1, "force_n": [350.0, 0.0, 0.0], "body": "waist"}],
    }  # fmt: skip
    _, diag, ctrl = _episode(scen, {"footstep_adjustment": True})
    adj = diag["step_adjustments"]
    first = adj[0]
    assert 1.4 <= first[0] <= 1.6  # during or just after the push
    moved = sum(dx for _, step, dx, _ in adj if step == first[1])
    assert moved > 0.05  # the swinging foot lands further forward
    plan, fs = ctrl.plan, ctrl.cfg.footstep
    steps, sides = plan.footsteps, plan.footstep_side
    for i in range(1, len(steps)):  # no crossing, within the width range of the other foot
        gap = (steps[i, 1] - steps[i - 1, 1]) * (1 if sides[i] == 1 else -1)
        assert fs.width_m[0] - 1e-9 <= gap <= fs.width_m[1] + 1e-9
    assert np.all(np.diff(plan.step_times[:, 1]) > 0)  # touch-downs stay in order


@pytest.mark.slow
@pytest.mark.parametrize(
    ("direction_deg", "impulse_ns", "phase", "replans"),
    [(0.0, 17.5, 0.0, False), (90.0, 10.0, 0.5, True), (180.0, 12.5, 0.0, True),
     (270.0, 10.0, 0.0, True)],
)  # fmt: skip
def test_one_push_per_direction_is_walked_with_stepping(direction_deg, impulse_ns, phase, replans):
    # At or below the stepping map's limits (docs/push_map.md, sixth version: 40, 12.5,
    # 30 and 17.5 N·s in these cells): the walk finishes (no fall, >= 90 % of its 2 m),
    # every touch-down in order and the feet never crossing. The sideways and backward
    # pushes are recovered with re-plans; the forward one stays inside the trigger box
    # (0.1 m), left to the paper's controller.
    from biped_gym.tools.push_map import cell_scenario

    scen = cell_scenario(direction_deg, impulse_ns, phase)
    m, diag, ctrl = _episode(scen, {"footstep_adjustment": True})
    assert m["survived"] and m["distance_m"] >= 1.8
    assert (diag["n_step_adjustments"] >= 1) == replans
    plan = ctrl.plan
    assert np.all(np.diff(plan.step_times[:, 1]) > 0)
    steps, sides = plan.footsteps, plan.footstep_side
    for i in range(1, len(steps)):
        assert (steps[i, 1] - steps[i - 1, 1]) * (1 if sides[i] == 1 else -1) > 0


def test_the_relaxed_base_tasks_roll_gains_are_scheduled_and_only_with_stepping():
    # footstep.relaxed_roll_gains: the base task a push relaxes to keeps them at slow gaits,
    # blends to Table 2's over qp.base_gain_schedule_mps, and is Table 2's without stepping
    # or with the key None (the default).
    from biped_gym.controllers.config import ControllerConfig
    from biped_gym.controllers.controller import WBCController

    table2 = ControllerConfig().qp.gains
    key = {"footstep": {"relaxed_roll_gains": (50.0, 14.1)}}
    on = WBCController(ControllerConfig(footstep_adjustment=True, **key))
    slow, mid, fast = (on._relaxed_gains(v) for v in (0.4, 0.9, 1.67))
    assert (slow.kp_base.tolist(), slow.kd_base.tolist()) == ([50.0, 50.0, 50.0], [14.1, 5.5, 5.5])
    assert mid.kp_base[0] == pytest.approx(30.0) and mid.kd_base[0] == pytest.approx(8.65)
    assert fast.kp_base.tolist() == table2.kp_base.tolist()
    assert fast.kd_base.tolist() == table2.kd_base.tolist()
    assert slow.w_base == table2.w_base
    for cfg in (ControllerConfig(**key), ControllerConfig(footstep_adjustment=True)):
        ctrl = WBCController(cfg)
        assert ctrl._relaxed_gains(0.4) is ctrl._gains


@pytest.mark.slow
def test_a_side_push_is_walked_with_the_torso_stiff_in_roll():
    # 17.5 N·s to the left at a quarter of step 2's swing: with Table 2's roll gains in the
    # relaxed base task (kp 10 [1/s^2], the default) the torso rolls with the push and the
    # walk falls; with footstep.relaxed_roll_gains (50, 14.1) the steps recover it (ninth
    # version: it walks up to 22.5 N·s there).
    from biped_gym.tools.push_map import cell_scenario

    scen = cell_scenario(90.0, 17.5, 0.25)
    stiff = {"footstep_adjustment": True, "footstep.relaxed_roll_gains": [50.0, 14.1]}
    m, diag, _ = _episode(scen, stiff)
    assert m["survived"] and m["distance_m"] >= 1.8 and diag["n_step_adjustments"] >= 1
    m0, _, _ = _episode(scen, {"footstep_adjustment": True})
    assert not m0["survived"]


@pytest.mark.slow
def test_a_walks_steps_answer_a_share_of_the_error():
    # 17.5 N·s to the left late in the swing of step 2: answering the whole error
    # (error_share 1), the capture steps overshoot what the ankle and hip strategies leave,
    # and the walk falls; at the default share (0.7) it is walked (5-20 N·s there). On the 88
    # side cells share 1 walks 52 and falls in 34, 0.7 54 and 33 (twelfth version; ninth:
    # 50 / 35 and 54 / 33).
    from biped_gym.tools.push_map import cell_scenario

    scen = cell_scenario(90.0, 17.5, 0.75)
    m, diag, _ = _episode(scen, {"footstep_adjustment": True})
    assert m["survived"] and m["distance_m"] >= 1.8 and diag["n_step_adjustments"] >= 1
    m_all, _, _ = _episode(scen, {"footstep_adjustment": True, "footstep.error_share": 1.0})
    assert not m_all["survived"]


def test_swing_time_needed_keeps_the_quintic_within_the_budget():
    # From rest: the rest-to-rest quintic's peak is 10/sqrt(3) D / T^2 (the planner's rule).
    z = np.zeros(2)
    dur = swing_time_needed(z, z, z, np.array([0.3, 0.0]), 60.0)
    assert dur == pytest.approx(math.sqrt(SWING_PEAK_ACC_FACTOR * 0.3 / 60.0), rel=2e-3)
    # In flight, moving away from the new goal: the quintic of that duration peaks at the
    # budget (sampled finely), and a shorter one exceeds it.
    p0, v0, a0, goal = np.array([0.1, 0.0]), np.array([1.0, 0.2]), np.array([5.0, 0.0]), np.zeros(2)
    dur = swing_time_needed(p0, v0, a0, goal, 60.0)

    def peak(d: float) -> float:
        tt = np.linspace(0.0, d, 4001)
        return max(np.abs(np.polyval(np.polyder(_quintic(p0[ax], v0[ax], a0[ax], goal[ax], d), 2),
                                     tt)).max() for ax in range(2))  # fmt: skip

    assert peak(dur) == pytest.approx(60.0, rel=0.01)
    assert peak(0.9 * dur) > 60.0



def test_a_fast_walks_own_swing_is_not_too_slow_to_land_on_time():
    # The 6 km/h walk's swings move 1 m in 0.29 s, a peak of 70 m/s^2 over the gait's
    # 60 m/s^2 budget: along its own plan, each swing must still reach its foothold by its
    # touch-down, or every re-plan of the walk (a slip on low friction) delays the step.
    env = gym.make("BipedWBC-v0", scenario="friction_0p7")
    policy = WBCPolicy({"footstep_adjustment": True})
    obs, _ = env.reset(seed=0)
    policy.predict(obs)
    planner = policy.controllers[0].planner
    plan = planner.plan
    times, steps = plan.step_times, plan.footsteps
    late = []
    for j in range(2, len(steps) - 2):  # the walk at full speed
        for t in np.arange(times[j, 0] + 0.01, times[j, 1] - 0.1, 0.01):
            k = plan.index(float(t))
            need = planner._swing_remaining_s(k, j, float(t), steps[j])
            late.append(need - (times[j, 1] - t))
    assert len(late) > 50
    assert max(late) < 2e-3


@pytest.mark.slow
@pytest.mark.parametrize(("scenario", "impulse"), [("push_walk", None), ("cell", 40.0)])
def test_a_replanned_swing_is_not_too_slow_for_its_own_foothold(scenario, impulse):
    # In flight, the plan's swing already lands on its foothold at its touch-down: that
    # foothold never needs more time. Re-targets end on the budget's edge and, sampled on the
    # plan's ticks, peak a few percent over it; read against the budget alone the planned
    # foothold of the 40 N·s forward push needed 49 ms more than the swing had.
    from biped_gym.controllers.stepping import SteppingPlanner
    from biped_gym.tools.push_map import cell_scenario

    late = []

    def remaining(self, k, j, t, goal):
        need = SteppingPlanner._swing_remaining_s(self, k, j, t, goal)
        times = self._buf["step_times"]
        if times[j, 0] <= t and np.array_equal(goal, self._buf["footsteps"][j]):
            late.append(need - (float(times[j, 1]) - t))
        return need

    scen = "push_walk" if impulse is None else cell_scenario(0.0, impulse, 0.0)
    env = gym.make("BipedWBC-v0", scenario=scen)
    info = _run_patched(env, WBCPolicy({"footstep_adjustment": True}),
                        _swing_remaining_s=remaining)  # fmt: skip
    assert info["episode_metrics"]["survived"]
    assert len(late) >= 40  # in-flight re-plan checks
    assert max(late) < 1e-3


def test_swing_reach_box_is_where_the_quintic_stays_within_the_budget():
    # In flight, 0.15 s left: goals on the box's edges peak at the budget, goals 1 cm
    # beyond exceed it; a foot at 3 m/s cannot come to rest anywhere within 0.05 s.
    p0, v0, a0 = np.array([0.1, 0.0]), np.array([1.5, 0.2]), np.array([-20.0, 0.0])
    lo, hi = np.zeros(2), np.zeros(2)
    dur = 0.15
    assert swing_reach_box(p0, v0, a0, 60.0, dur, lo, hi)
    assert np.all(lo < hi)

    def peak(goal: np.ndarray) -> float:
        tt = np.linspace(0.0, dur, 4001)
        return max(np.abs(np.polyval(np.polyder(_quintic(p0[ax], v0[ax], a0[ax], goal[ax], dur), 2),
                                     tt)).max() for ax in range(2))  # fmt: skip

    mid = 0.5 * (lo + hi)
    for ax in range(2):
        for edge, out in ((lo, -0.01), (hi, 0.01)):
            g = mid.copy()
            g[ax] = edge[ax]
            assert peak(g) == pytest.approx(60.0, rel=0.01)
            g[ax] += out
            assert peak(g) > 60.0
    z = np.zeros(2)
    assert not swing_reach_box(z, np.array([3.0, 0.0]), z, 60.0, 0.05, lo, hi)


@pytest.mark.slow
def test_in_flight_replans_keep_the_cop_they_solved_for():
    # Each in-flight re-plan solves for a CoP offset dp from the CoP the plan holds at k
    # (p0, earlier re-plans' offsets included), so p0 + dp should be held to the touch-down.
    from biped_gym.controllers.stepping import SteppingPlanner

    env = gym.make("BipedWBC-v0", scenario="push_walk")  # the paper's push, in flight
    policy = WBCPolicy({"footstep_adjustment": True})
    checked = []

    def replan(self, k, t, j, sol):
        p0 = self._buf["zmp_ref"][k].copy()  # in flight, the CoP the solve held
        SteppingPlanner._replan(self, k, t, j, sol)
        times = self._buf["step_times"]
        if times[j, 0] <= t:  # in flight: the CoP is held from k to the touch-down
            i_td = self.plan.index(float(times[j, 1]))
            held = self._buf["zmp_ref"][k:i_td]
            checked.append(float(np.abs(held - (p0 + sol.dp)).max()))

    _run_patched(env, policy, _replan=replan)
    assert len(checked) >= 3  # several in-flight re-plans, consecutive ones of one step too
    assert max(checked) < 1e-12


@pytest.mark.slow
def test_a_replan_keeps_the_references_continuous():
    # A re-plan re-solves the CoM from the plan's own CoM at its sample (not the measured
    # one) and leaves the MPC's offsets alone: the CoM reference the QP tracks does not jump.
    from biped_gym.controllers.stepping import SteppingPlanner
    from biped_gym.tools.push_map import cell_scenario

    scen = cell_scenario(270.0, 12.5, 0.0)
    env = gym.make("BipedWBC-v0", scenario=scen)
    policy = WBCPolicy({"footstep_adjustment": True})
    jumps, moved = [], []

    def replan(self, k, t, j, sol):
        mpc = policy.controllers[0].mpc
        before = self._buf["com_pos"][k].copy()
        dx = mpc._dx.copy()
        SteppingPlanner._replan(self, k, t, j, sol)
        jumps.append(float(np.abs(self._buf["com_pos"][k] - before).max()))
        moved.append(float(np.abs(mpc._dx - dx).max()))

    info = _run_patched(env, policy, _replan=replan)
    assert info["episode_metrics"]["survived"]
    assert len(jumps) >= 1
    assert max(jumps) == 0.0 and max(moved) == 0.0


@pytest.mark.slow
def test_a_lifted_swing_starts_from_its_reference_and_lands_on_its_foothold():
    # The swing re-planned over the riser continues from the reference the QP was tracking
    # (position and velocity), rises by the swing height, and still lands at its foothold
    # and time.
    from biped_gym.controllers.stepping import SteppingPlanner

    scen = _RISER_WALK
    env = gym.make("BipedWBC-v0", scenario=scen)
    policy = WBCPolicy({"footstep_adjustment": True})
    seen = []

    def check(self, k, t, dyn):
        a = self._arr
        before = a.foot_pos[k].copy(), a.foot_vel[k].copy()
        n = self.n_obstacle_lifts
        SteppingPlanner._check_obstacle(self, k, t, dyn)
        if self.n_obstacle_lifts > n:
            j = self._lifted
            sw = int(self.plan.footstep_side[j])
            i_l = self.plan.index(float(self._buf["step_times"][j, 1]))
            z = a.foot_pos[k : i_l + 1, sw, 2]
            seen.append((
                float(abs(a.foot_pos[k, sw, 2] - before[0][sw, 2])),
                float(abs(a.foot_vel[k, sw, 2] - before[1][sw, 2])),
                float(z.max() - before[0][sw, 2]),
                float(np.abs(a.foot_pos[i_l, sw, :2] - self._buf["footsteps"][j]).max()),
                float(abs(z[-1])),
            ))  # fmt: skip

    replanned = []

    def replan(self, k, t, j, sol):  # a later re-plan of the lifted step keeps its height
        lifted = self._lifted
        times = self._buf["step_times"]
        flying = lifted >= 0 and times[lifted, 0] <= t < times[lifted, 1]
        sw = int(self.plan.footstep_side[lifted]) if flying else 0
        before = self._arr.foot_pos[k, sw, 2], self._arr.foot_vel[k, sw, 2]
        SteppingPlanner._replan(self, k, t, j, sol)
        if flying:
            replanned.append(max(abs(self._arr.foot_pos[k, sw, 2] - before[0]),
                                 abs(self._arr.foot_vel[k, sw, 2] - before[1])))  # fmt: skip

    _run_patched(env, policy, _check_obstacle=check, _replan=replan)
    assert len(seen) == 1
    assert len(replanned) >= 1 and max(replanned) < 1e-9
    dz0, dvz0, rise, miss_xy, z_end = seen[0]
    assert dz0 < 1e-12 and dvz0 < 1e-9  # continuous in height and vertical speed
    h = policy.controllers[0].cfg.gait.swing_height_m
    assert abs(rise - h) < 1e-9  # up by the swing height from where it met the riser
    assert miss_xy < 1e-12 and z_end < 1e-12  # down on its foothold at its touch-down
