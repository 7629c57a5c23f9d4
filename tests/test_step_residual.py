"""Tests of the step residual: ResidualWBC(env, residual="steps") on the stepping planner."""

from __future__ import annotations

import numpy as np
import pytest

from biped_gym.controllers.policy import WBCPolicy
from biped_gym.errors import ConfigError
from biped_gym.tools.evaluate import make_env
from biped_gym.wrappers import (
    STEP_FIELDS,
    STEP_OBS_FIELDS,
    STEP_RANGES,
    ResidualPolicy,
    ResidualWBC,
)

from residual_agents import LinearAgent, ZeroAgent, policy_rollout, wrapper_rollout

STEPPING = {"footstep_adjustment": True}
WALK = {"duration_s": 0.6, "command": {"n_steps": 4, "speed_kmh": 1.44}}
N_STEP = len(STEP_FIELDS)


def _run(scenario, seed, target=None, n=None, config=STEPPING):
    """The stepping controller (``config``) on ``scenario`` with step offsets ``target``
    held from the first tick: (actions, last info, the controller)."""
    env = make_env(scenario)
    pol = WBCPolicy(config)
    if target is not None:
        pol.set_step_offsets(np.array(target))
    obs, _ = env.reset(seed=seed)
    acts, first, info = [], True, {}
    while n is None or len(acts) < n:
        a, _ = pol.predict(obs[None], None, episode_start=np.array([first]))
        first = False
        acts.append(a[0].copy())
        obs, _, term, trunc, info = env.step(a[0])
        if term or trunc:
            break
    env.close()
    return np.array(acts), info, pol.controllers[0]


def test_spaces_and_observation_layout():
    env = ResidualWBC(make_env(WALK), residual="steps", base_policy=STEPPING, decimation=20)
    assert env.action_space.shape == (N_STEP,)
    assert env.observation_space.shape == (sum(n for _, n in STEP_OBS_FIELDS),) == (76,)
    np.testing.assert_array_equal(env.residual_scale, STEP_RANGES)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (76,)
    np.testing.assert_array_equal(obs[56:], 0.0)  # no base action, offset or planner state yet
    obs, _, _, _, info = env.step(np.zeros(N_STEP))
    assert info["n_ticks"] == 20
    np.testing.assert_array_equal(obs[68:71], 0.0)  # nothing applied
    state = obs[71:]  # the DCM error, the time to the touch-down, the foothold less the CoM
    assert 0.0 < state[2] < 1.0
    assert 0.0 < state[3] < 0.5 and abs(state[4]) < 0.2  # the first foothold, ahead
    # one step of the action moves the next touch-down by its range (within the bounds)
    obs, _, _, _, info = env.step(np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(info["reference_offsets"], [STEP_RANGES[0], 0.0, 0.0])
    np.testing.assert_allclose(obs[68:71], [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(obs[56:68], info["base_action"])
    env.close()


def test_zero_action_is_bit_identical_to_the_stepping_controller():
    base_acts, _, _ = _run(WALK, 2)
    spy_actions = []
    env = ResidualWBC(make_env(WALK), residual="steps", base_policy=STEPPING, decimation=20)
    inner_step = env.env.step

    def spy(a):
        spy_actions.append(np.array(a))
        return inner_step(a)

    env.env.step = spy
    env.reset(seed=2)
    done = False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(N_STEP))
        done = term or trunc
    assert len(spy_actions) == len(base_acts) == 600
    np.testing.assert_array_equal(np.array(spy_actions), base_acts)
    np.testing.assert_array_equal(info["reference_offsets"], 0.0)
    env.close()
    pol = ResidualPolicy(ZeroAgent(N_STEP), base_policy=STEPPING, residual="steps", decimation=20,
                         include_base_action=True, residual_scale=None)  # fmt: skip
    bare = make_env(WALK)
    obs, _ = bare.reset(seed=2)
    acts, first = [], True
    for _ in range(600):
        a, _ = pol.predict(obs[None], None, episode_start=np.array([first]))
        first = False
        acts.append(a[0])
        obs, *_ = bare.step(a[0])
    np.testing.assert_array_equal(np.array(acts), base_acts)
    bare.close()


@pytest.mark.slow
def test_a_held_foothold_offset_lands_each_step_that_much_further():
    # The paper's flat walk (10 steps of 0.2 m): 5 cm more on every next touch-down, each
    # later one back to the plan, so the feet end 5 cm further, and the walk does not fall.
    _, base, _ = _run("flat_walk", 0)
    _, moved, ctrl = _run("flat_walk", 0, [0.05, 0.0, 0.0])
    mb, mm = base["episode_metrics"], moved["episode_metrics"]
    assert mb["survived"] and mm["survived"]
    assert mm["feet_distance_m"] - mb["feet_distance_m"] == pytest.approx(0.05, abs=0.015)
    planner = ctrl.planner
    assert planner.n_offset_replans == 10  # the closing step is not moved
    steps = planner.plan.footsteps
    np.testing.assert_allclose(np.diff(steps[:10, 0]), 0.2, atol=1e-9)
    assert steps[0, 0] == pytest.approx(0.25, abs=1e-9)


@pytest.mark.slow
def test_a_held_time_offset_lands_each_step_later():
    _, base, c0 = _run("flat_walk", 0)
    _, moved, c1 = _run("flat_walk", 0, [0.0, 0.0, 0.04])
    assert base["episode_metrics"]["survived"] and moved["episode_metrics"]["survived"]
    t0, t1 = c0.planner.plan.step_times[:, 1], c1.planner.plan.step_times[:, 1]
    # each of the 10 walking steps lands 40 ms later than the one before it did; the
    # planner's own re-plans of the slower walk (two here, of 0.01 m) may add a little
    later = np.diff(t1 - t0)[:9]
    assert t1[0] - t0[0] == pytest.approx(0.04, abs=1e-9)
    assert later.min() >= 0.04 - 1e-3 and later.max() <= 0.06
    assert c1.planner.n_offset_replans == 10


@pytest.mark.slow
def test_offsets_when_disturbed_act_only_after_the_planner_answers_a_disturbance():
    gated = {"footstep_adjustment": True, "footstep": {"offsets_when_disturbed": True}}
    # the flat walk is not disturbed: a held offset changes nothing, bit for bit
    a0, _, c0 = _run("flat_walk", 0)
    a1, _, c1 = _run("flat_walk", 0, [0.05, 0.0, 0.0], config=gated)
    assert c0.planner.n_step_adjustments == 0
    np.testing.assert_array_equal(a0, a1)
    assert c1.planner.n_offset_replans == 0
    # pushed (35 N·s forward): the same up to the planner's first re-plan, moved after it
    push = {
        "name": "push_fwd", "command": {"speed_kmh": 1.44, "step_period_s": 0.5,
                                        "double_support_ratio": 0.05, "n_steps": 10},
        "push": [{"t_s": 1.4, "duration_s": 0.1, "force_n": [350.0, 0.0, 0.0], "body": "waist"}],
    }  # fmt: skip
    b0, _, d0 = _run(push, 0)
    b1, _, d1 = _run(push, 0, [0.05, 0.0, 0.0], config=gated)
    t_first = d0.planner.step_adjustments[0][0]
    assert 1.4 < t_first < 1.6
    assert d1.planner.step_adjustments[0][0] == t_first
    # the offset is applied from the tick after that re-plan on
    differ = np.flatnonzero(np.any(b0 != b1, axis=1))
    assert differ[0] == int(round(t_first / 0.001)) + 1
    assert d1.planner.n_offset_replans >= 1


def test_offsets_stay_within_the_step_bounds():
    pol = WBCPolicy(STEPPING)
    env = make_env(WALK)
    obs, _ = env.reset(seed=0)
    pol.set_step_offsets(np.array([5.0, 0.0, -5.0]))  # far beyond the stance box, too soon
    pol.predict(obs[None], None, episode_start=np.array([True]))
    planner = pol.controllers[0].planner
    fs = planner.fs
    steps, times = planner.plan.footsteps, planner.plan.step_times
    left0 = planner._feet0[1]  # the first step (right foot) from the left foot
    assert steps[0, 0] - left0[0] == pytest.approx(fs.reach_x_m[1], abs=1e-9)
    assert times[0, 1] - times[0, 0] >= fs.min_swing_s - 1e-9
    np.testing.assert_allclose(pol.step_offsets(0)[:1], steps[0, 0] - 0.2, atol=1e-9)
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"residual": "steps"}, "base_policy.*footstep_adjustment"),
        ({"residual": "steps", "base_policy": None}, "base_policy.*'wbc'"),
        ({"residual": "steps", "base_policy": STEPPING, "residual_scale": [0.1, 0.1]},
         "residual_scale.*step_dx"),
        ({"residual": "steps", "base_policy": STEPPING, "residual_scale": [0.1, 0.1, 0.5]},
         "residual_scale.*step_dt"),
    ],
)  # fmt: skip
def test_bad_arguments_name_the_key_and_allowed_values(kwargs, match):
    env = make_env(WALK)
    with pytest.raises(ConfigError, match=match):
        ResidualWBC(env, **kwargs)
    env.close()


def test_step_offsets_need_the_stepping_planner_and_three_numbers():
    with pytest.raises(ConfigError, match="footstep_adjustment"):
        WBCPolicy().set_step_offsets(np.zeros(3))
    with pytest.raises(ValueError, match="3 finite numbers"):
        WBCPolicy(STEPPING).set_step_offsets(np.array([0.1, np.nan, 0.0]))
    env = ResidualWBC(make_env(WALK), residual="steps", base_policy=STEPPING)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="3 elements"):
        env.step(np.zeros(4))
    env.close()


def test_same_seed_same_trajectory_and_policy_reproduces_wrapper():
    agent = LinearAgent(76, N_STEP)
    trajs, ticks = [], []
    for _ in range(2):
        env = ResidualWBC(make_env(WALK), residual="steps", base_policy=STEPPING, decimation=20)
        traj, n = wrapper_rollout(env, agent, 3)
        trajs.append(traj)
        ticks.append(n)
    np.testing.assert_array_equal(trajs[0], trajs[1])
    assert ticks[0] == ticks[1] == 600
    assert np.abs(trajs[0][:, 68:71]).max() > 0.1  # the agent did move the steps
    pol = ResidualPolicy(agent, base_policy=STEPPING, residual="steps", residual_scale=None,
                         decimation=20, include_base_action=True)  # fmt: skip
    obs, n = policy_rollout(pol, WALK, 3)
    assert n == ticks[0]
    np.testing.assert_array_equal(obs, trajs[0][-1][:56])
