"""Tests of the residual-RL wrapper (biped_gym/wrappers.py)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from biped_gym.controllers.policy import WBCPolicy
from biped_gym.tools.evaluate import ZeroPolicy, make_env
from biped_gym.wrappers import AGENT_OBS_FIELDS, ResidualPolicy, ResidualWBC, ResidualWBCWrapper

from residual_agents import LinearAgent, policy_rollout, wrapper_rollout

SHORT = {"duration_s": 0.2, "command": {"n_steps": 0, "speed_kmh": 0.0}}


class Const:
    def __init__(self, value: float) -> None:
        self.value = value
        self.starts: list[bool] = []

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.starts.append(bool(np.asarray(episode_start).reshape(-1)[0]))
        return np.full((np.asarray(observation).shape[0], 12), self.value, np.float32), state


class Spy(gym.Wrapper):
    def __init__(self, env):
        super().__init__(env)
        self.actions: list[np.ndarray] = []
        self.rewards: list[float] = []
        self.obs: list[np.ndarray] = []

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.obs.append(np.array(obs))
        return obs, info

    def step(self, action):
        self.actions.append(np.array(action))
        out = self.env.step(action)
        self.rewards.append(float(out[1]))
        self.obs.append(np.array(out[0]))
        return out


class Ramp:
    """Base policy whose action is the tick count / 100 (checks which tick's action is used)."""

    def __init__(self) -> None:
        self.n = 0
        self.starts: list[bool] = []

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        start = bool(np.asarray(episode_start).reshape(-1)[0])
        self.starts.append(start)
        if start:
            self.n = 0
        out = np.full((np.asarray(observation).shape[0], 12), self.n / 100.0, np.float32)
        self.n += 1
        return out, state


def test_action_is_clipped_sum_and_spaces_unchanged():
    spy = Spy(make_env(SHORT))
    base = Const(0.95)
    env = ResidualWBCWrapper(spy, base_policy=base, residual_scale=0.1)
    assert env.observation_space == spy.observation_space
    assert env.action_space.shape == (12,)
    env.reset(seed=0)
    env.step(np.ones(12))
    env.step(-np.ones(12))
    np.testing.assert_allclose(spy.actions[0], 1.0)
    np.testing.assert_allclose(spy.actions[1], 0.85, atol=1e-6)
    # the base action of each new observation is computed once, eagerly (reset + each tick)
    assert base.starts == [True, False, False]
    env.reset(seed=1)
    _, _, _, _, info = env.step(np.zeros(12))
    assert base.starts[-2] is True  # reset restarts the base policy
    assert "residual_action" in info
    env.close()


def test_zero_residual_equals_base_policy():
    a = ResidualWBCWrapper(make_env(SHORT), base_policy=WBCPolicy(), residual_scale=0.2)
    b = make_env(SHORT)
    pol = WBCPolicy()
    oa, _ = a.reset(seed=0)
    ob, _ = b.reset(seed=0)
    first = True
    for _ in range(50):
        act, _ = pol.predict(ob[None], None, episode_start=np.array([first]))
        first = False
        ob, *_ = b.step(act[0])
        oa, *_ = a.step(np.zeros(12))
    np.testing.assert_allclose(oa, ob)


def test_bad_inputs():
    env = make_env(SHORT)
    with pytest.raises(ValueError, match="residual_scale"):
        ResidualWBCWrapper(env, base_policy=ZeroPolicy(), residual_scale=0.0)
    with pytest.raises(ValueError, match="predict"):
        ResidualWBCWrapper(env, base_policy=object())
    w = ResidualWBCWrapper(env, base_policy=ZeroPolicy())
    with pytest.raises(RuntimeError, match="reset"):
        w.step(np.zeros(12))
    w.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        w.step(np.full(12, np.nan))


def test_residual_policy_combines():
    pol = ResidualPolicy(Const(1.0), base_policy=Const(0.5), residual_scale=0.25)
    act, _ = pol.predict(np.zeros((2, 56)), episode_start=np.array([True, True]))
    assert act.shape == (2, 12)
    np.testing.assert_allclose(act, 0.75)


# --------------------------------------------------------------------------- ResidualWBC


WALK = {"duration_s": 0.25, "command": {"n_steps": 2, "speed_kmh": 1.44}}


def test_decimation_runs_ticks_sums_rewards_and_builds_agent_obs():
    spy = Spy(make_env(SHORT))  # 0.2 s = 200 ticks
    base = Ramp()
    env = ResidualWBC(spy, base_policy=base, decimation=20, residual_scale=0.5)
    assert env.observation_space.shape == (56 + 12,)
    assert sum(n for _, n in AGENT_OBS_FIELDS) == 68
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[:56], spy.obs[0])
    np.testing.assert_allclose(obs[56:], 0.0)  # base action of tick 0
    a = np.linspace(-1.0, 1.0, 12)
    obs, reward, term, trunc, info = env.step(a)
    assert info["n_ticks"] == env.n_ticks == 20 and len(spy.actions) == 20
    assert reward == pytest.approx(sum(spy.rewards))
    for k, applied in enumerate(spy.actions):  # clip(base_k + s * residual) at every tick
        np.testing.assert_allclose(applied, np.clip(k / 100.0 + 0.5 * a, -1, 1), atol=1e-6)
    np.testing.assert_array_equal(obs[:56], spy.obs[-1])  # observation of tick 20
    np.testing.assert_allclose(obs[56:], 0.2, atol=1e-6)  # and the base action tick 20 gets
    np.testing.assert_allclose(info["base_action"], 0.19, atol=1e-6)
    np.testing.assert_array_equal(info["residual_action"], a.astype(np.float32))
    env.close()


def test_episode_end_inside_window_ends_the_agent_step():
    spy = Spy(make_env({**SHORT, "duration_s": 0.05}))  # 50 ticks
    env = ResidualWBC(spy, base_policy=ZeroPolicy(), decimation=20)
    env.reset(seed=0)
    ticks, done = [], False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(12))
        ticks.append(info["n_ticks"])
        done = term or trunc
    assert ticks == [20, 20, 10] and trunc and not term
    assert "episode_metrics" in info
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(12))
    env.close()


def test_pure_rl_mode():
    spy = Spy(make_env(SHORT))
    env = ResidualWBC(spy, base_policy=None, decimation=5)
    assert env.residual_scale == 1.0 and not env.include_base_action
    assert env.observation_space.shape == (56,)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (56,)
    env.step(np.full(12, 2.0))  # clipped to 1
    env.step(np.full(12, -0.3))
    np.testing.assert_allclose(spy.actions[0], 1.0)
    np.testing.assert_allclose(spy.actions[5], -0.3, atol=1e-6)
    assert len(spy.actions) == 10
    half = ResidualWBC(make_env(SHORT), base_policy=None, residual_scale=0.5)
    assert half.residual_scale == 0.5
    env.close()
    half.close()


def test_base_policy_from_a_config_mapping():
    """A mapping is a WBCPolicy configuration: how a saved agent pins the base it was
    trained on; the shipped residual agent pins its base to the controller it was trained
    on (the uneven-ground CoP range off)."""
    env = ResidualWBC(make_env(SHORT), base_policy={"adaptations.ankle_settle.free_s": 0.0})
    assert isinstance(env.base_policy, WBCPolicy)
    assert env.base_policy.config.adaptations.ankle_settle.free_s == 0.0
    assert env.base_policy_spec == {"adaptations.ankle_settle.free_s": 0.0}
    assert ResidualWBC(make_env(SHORT)).base_policy_spec == "wbc"
    env.close()
    import json
    from pathlib import Path

    from biped_gym.controllers.controller import ControllerConfig
    from biped_gym.tools.evaluate import make_policy

    models = Path(__file__).resolve().parents[1] / "models"
    meta = json.loads((models / "residual_ppo_push.residual.json").read_text())
    # trained before the uneven-ground CoP range existed: its base has it off, the rest default
    assert meta["base_policy"] == {"adaptations.uneven_cop.cop_x_m": None}
    agent = make_policy(str(models / "residual_ppo_push.zip"))
    cfg, default = agent.base_policy.config, ControllerConfig()
    assert cfg.adaptations.uneven_cop.cop_x_m is None
    assert default.adaptations.uneven_cop.cop_x_m is not None
    for name in ("adaptations.ankle_settle.free_s", "qp.slow_base_gains",
                 "adaptations.base_relax.tilt_deg", "qp.limits.mu"):  # fmt: skip
        a, b = cfg, default
        for part in name.split("."):
            a, b = getattr(a, part), getattr(b, part)
        assert a == b, name
    # a sidecar written with the earlier flat keys still loads (with a DeprecationWarning)
    with pytest.warns(DeprecationWarning, match="adaptations.uneven_cop.cop_x_m"):
        old = WBCPolicy({"uneven_cop_x_m": None})
    assert old.config.adaptations.uneven_cop.cop_x_m is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"decimation": 0}, "decimation.*integer >= 1"),
        ({"decimation": 2.5}, "decimation"),
        ({"decimation": True}, "decimation"),
        ({"residual_scale": 0.0}, r"residual_scale.*\(0, 1\]"),
        ({"residual_scale": 1.5}, "residual_scale"),
        ({"residual_scale": "big"}, "residual_scale"),
        ({"residual_scale": [0.1] * 11}, "list of 12"),
        ({"residual_scale": [0.1] * 11 + [0.0]}, "residual_scale"),
        ({"base_policy": object()}, "base_policy.*predict"),
        ({"base_policy": "pid"}, "base_policy.*'wbc', a WBCPolicy config mapping, None"),
        ({"base_policy": {"no_such_key": 1}}, "no_such_key"),
        ({"include_base_action": "yes"}, "include_base_action"),
    ],
)
def test_bad_arguments_name_argument_and_allowed_values(kwargs, match):
    env = make_env(SHORT)
    with pytest.raises(ValueError, match=match):
        ResidualWBC(env, **kwargs)
    env.close()


def test_bad_actions():
    env = ResidualWBC(make_env(SHORT), base_policy=ZeroPolicy(), decimation=2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(12))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(12, np.inf))
    with pytest.raises(ValueError, match="12 elements"):
        env.step(np.zeros(3))
    env.close()


def test_passes_gymnasium_and_sb3_env_checkers():
    pytest.importorskip("stable_baselines3")
    import warnings

    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    for base in (ZeroPolicy(), None):
        env = ResidualWBC(make_env(SHORT), base_policy=base, decimation=10)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the env's observation bounds are infinite
            gym_check(env, skip_render_check=True)
            sb3_check(env, warn=False, skip_render_check=True)
        env.close()


def test_same_seed_same_trajectory_and_policy_reproduces_wrapper():
    """WBC base: same seed + actions -> same trajectory; ResidualPolicy on the bare env
    (agent every `decimation` ticks, action held) reproduces the wrapper exactly."""
    agent = LinearAgent(68, 12, gain=0.05)
    finals, ticks = [], []
    for _ in range(2):
        env = ResidualWBC(make_env(WALK), decimation=10, residual_scale=0.3)
        traj, n_ticks = wrapper_rollout(env, agent, 3)
        finals.append(traj)
        ticks.append(n_ticks)
    np.testing.assert_array_equal(finals[0], finals[1])
    assert ticks[0] == ticks[1] > 200
    assert np.all(np.isfinite(finals[0]))
    pol = ResidualPolicy(
        agent, base_policy=WBCPolicy(), residual_scale=0.3, decimation=10, include_base_action=True
    )
    obs, n = policy_rollout(pol, WALK, 3)
    assert n == ticks[0]  # the same episode, to the tick (it may end in a fall: 235 of 250)
    np.testing.assert_allclose(obs, finals[0][-1][:56], rtol=0, atol=1e-12)


def test_per_joint_residual_scale():
    spy = Spy(make_env(SHORT))
    scale = [0.2] * 3 + [0.05] * 2 + [0.2] * 3 + [0.05] * 2 + [0.2] * 2
    env = ResidualWBC(spy, base_policy=ZeroPolicy(), decimation=2, residual_scale=scale)
    env.reset(seed=0)
    env.step(np.ones(12))
    np.testing.assert_allclose(spy.actions[0], scale, atol=1e-6)
    pol = ResidualPolicy(Const(1.0), base_policy=Const(0.5), residual_scale=scale)
    act, _ = pol.predict(np.zeros((1, 56)), episode_start=np.array([True]))
    np.testing.assert_allclose(act[0], 0.5 + np.asarray(scale), atol=1e-6)
    env.close()
