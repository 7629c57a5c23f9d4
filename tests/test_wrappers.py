"""Tests of the residual-RL wrapper (biped_gym/wrappers.py)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from biped_gym.controllers.policy import WBCPolicy
from biped_gym.evaluate import ZeroPolicy, make_env
from biped_gym.wrappers import ResidualPolicy, ResidualWBCWrapper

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

    def step(self, action):
        self.actions.append(np.array(action))
        return self.env.step(action)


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
    assert base.starts == [True, False]
    env.reset(seed=1)
    _, _, _, _, info = env.step(np.zeros(12))
    assert base.starts[-1] is True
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
