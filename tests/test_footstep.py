"""DCM footstep adjustment: the re-planned walk (unit) and the mode in closed loop."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import biped_gym  # noqa: F401
from biped_gym.controllers import WBCPolicy
from biped_gym.controllers.footstep import adjust_plan, clamp_shift, next_step
from biped_gym.controllers.gait import GaitParams
from biped_gym.controllers.walk_planner import plan_walk


@pytest.fixture(scope="module")
def plan():
    params = GaitParams(speed_mps=0.4, step_period_s=0.5, double_support_ratio=0.05, n_steps=6)
    return plan_walk(
        params, init_feet_xy=np.array([[0.0, -0.08], [0.0, 0.08]]), com_height_m=0.62,
        total_mass_kg=40.58, dt=0.001, preview_time_s=1.6, init_com_xy=np.zeros(2),
    )  # fmt: skip


def test_adjusted_plan_moves_footholds_and_keeps_references_continuous(plan):
    t_now = 1.5
    k = plan.index(t_now)
    step = next_step(plan, t_now, 0.12)
    assert step is not None and plan.step_times[step, 1] >= t_now + 0.12
    delta = np.array([0.1, 0.02])
    offset = np.array([0.01, -0.005])
    new = adjust_plan(plan, k, step, delta, offset, (0.1, 0.9))
    np.testing.assert_allclose(new.footsteps[step:], plan.footsteps[step:] + delta)
    np.testing.assert_array_equal(new.footsteps[:step], plan.footsteps[:step])
    # nothing before k changes; the CoM reference starts at the measured offset
    for name in ("foot_pos", "com_pos", "zmp_ref", "support_lo"):
        np.testing.assert_array_equal(getattr(new, name)[:k], getattr(plan, name)[:k])
        assert not getattr(new, name).flags.writeable
    np.testing.assert_allclose(new.com_pos[k, :2], plan.com_pos[k, :2] + offset)
    # the moved foot lands on the new foothold; later both feet carry the shift
    foot = int(plan.footstep_side[step])
    i_td = plan.index(plan.step_times[step, 1])
    np.testing.assert_allclose(new.foot_pos[i_td, foot, :2], plan.foot_pos[i_td, foot, :2] + delta)
    np.testing.assert_allclose(new.foot_pos[-1, :, :2], plan.foot_pos[-1, :, :2] + delta)
    np.testing.assert_allclose(new.zmp_ref[-1], plan.zmp_ref[-1] + delta)
    np.testing.assert_allclose(new.com_pos[-1, :2], plan.com_pos[-1, :2] + delta, atol=2e-3)
    # references stay continuous (no jumps beyond what 1 ms of motion gives)
    assert np.abs(np.diff(new.foot_pos[:, :, :2], axis=0)).max() < 0.02
    jumps = np.abs(np.diff(new.com_pos[:, :2], axis=0))
    np.testing.assert_allclose(
        jumps[k - 1], np.abs(plan.com_pos[k, :2] - plan.com_pos[k - 1, :2] + offset)
    )
    jumps[k - 1] = 0.0  # at k the reference starts at the measured CoM, by design
    assert jumps.max() < 0.005
    # the support boxes hold the ZMP reference wherever the plan's did
    inside = (new.zmp_ref >= new.support_lo - 1e-9) & (new.zmp_ref <= new.support_hi + 1e-9)
    inside_old = (plan.zmp_ref >= plan.support_lo - 1e-9) & (plan.zmp_ref <= plan.support_hi + 1e-9)
    assert inside[inside_old].all()
    # the new reference's DCM leads the old one by the shift discounted to now
    omega = math.sqrt(plan.g / plan.com_height_m)
    xi = lambda p: p.com_pos[k, :2] + p.com_vel[k, :2] / omega  # noqa: E731
    expect = offset * 0 + delta * math.exp(-omega * (plan.step_times[step, 1] - t_now))
    got = xi(new) - xi(plan)
    assert np.all(np.abs(got - expect) <= 0.35 * np.abs(expect) + 0.003), (got, expect)


def test_clamp_keeps_reach_and_stops_crossing(plan):
    step = 2
    foot = int(plan.footstep_side[step])
    out = clamp_shift(np.array([1.0, -1.0 if foot else 1.0]), plan, step, (0.3, 0.15), 0.1)
    assert out[0] == pytest.approx(0.3)
    y_new = plan.footsteps[step, 1] + out[1]
    y_other = plan.footsteps[step - 1, 1]
    assert abs(y_new - y_other) >= 0.1 - 1e-12


def _push_walk(force_n: float) -> dict:
    return {
        "duration_s": 7.9,
        "command": {"speed_kmh": 1.44, "step_period_s": 0.5, "double_support_ratio": 0.05,
                    "n_steps": 10},
        "sensors": "paper",
        "push": [{"t_s": 1.4, "duration_s": 0.1, "force_n": [force_n, 0.0, 0.0], "body": "waist"}],
    }  # fmt: skip


def _episode(scenario, config):
    env = gym.make("BipedWBC-v0", scenario=scenario)
    policy = WBCPolicy(config)
    obs, _ = env.reset(seed=0)
    while True:
        act, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(act)
        if term or trunc:
            break
    return info["episode_metrics"], policy.diagnostics()


@pytest.mark.slow
def test_mode_is_off_by_default_and_quiet_on_an_undisturbed_walk():
    m, diag = _episode("flat_walk", {"footstep_adjustment": True})
    assert m["survived"] and abs(m["distance_m"] - 2.0) <= 0.1
    assert diag["n_step_adjustments"] == 0
    assert WBCPolicy().config.footstep_adjustment is False


@pytest.mark.slow
def test_mode_moves_the_next_step_forward_after_a_forward_push():
    # 200 N x 0.1 s: with the swing-leg ZMP correction of the CoM plan a 150 N push
    # no longer takes the DCM error past the 6 cm threshold (no step is moved).
    m, diag = _episode(_push_walk(200.0), {"footstep_adjustment": True})
    moves = [
        (round(t, 3), s, round(dx, 3), round(dy, 3)) for t, s, dx, dy in diag["step_adjustments"]
    ]
    print(f"\n200 N x 0.1 s forward push: survived {m['survived']}, adjustments {moves}")
    assert m["survived"]
    first = diag["step_adjustments"][0]
    assert 1.4 <= first[0] <= 1.8 and first[2] > 0.02  # forward, soon after the push
