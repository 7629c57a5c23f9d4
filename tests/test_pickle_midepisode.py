"""Pickle and deep-copy mid-episode: the copy continues bit for bit like the original."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

import biped_gym  # noqa: F401  (registers BipedWBC-v0)
from biped_gym.controllers import WBCPolicy
from biped_gym.tools.evaluate import make_env
from biped_gym.wrappers import ResidualPolicy, ResidualWBC

COPIES = {"pickle": lambda x: pickle.loads(pickle.dumps(x)), "deepcopy": copy.deepcopy}


class SineAgent:
    """A deterministic stand-in for a trained agent (picklable)."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return 0.5 * np.sin(obs[..., :12]), state


def _walk(policy, env, obs, n):
    acts = []
    for _ in range(n):
        a, _ = policy.predict(obs)
        acts.append(a)
        obs, *_ = env.step(a)
    return obs, np.array(acts)


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize("kind", ["wbc", "residual_policy"])
def test_policy_copy_mid_episode_continues_identically(kind, how):
    env = make_env("flat_walk")
    obs, _ = env.reset(seed=0)
    pol = WBCPolicy() if kind == "wbc" else ResidualPolicy(SineAgent(), decimation=3)
    obs, _ = _walk(pol, env, obs, 400)
    dup = COPIES[how](pol)
    ref = []
    got = []
    for _ in range(200):  # both fed the original's observations
        a, _ = pol.predict(obs)
        got.append(dup.predict(obs)[0])
        ref.append(a)
        obs, *_ = env.step(a)
    assert np.array_equal(np.array(ref), np.array(got))
    assert dup.diagnostics()["n_ticks"] == pol.diagnostics()["n_ticks"] == 600


@pytest.mark.parametrize("how", COPIES)
def test_env_and_policy_copy_after_render_continue_identically(how):
    env = gym.make("BipedWBC-v0", scenario="flat_walk", render_mode="rgb_array")
    pol = WBCPolicy()
    obs, _ = env.reset(seed=3)
    obs, _ = _walk(pol, env, obs, 300)
    assert env.render().ndim == 3
    env2, pol2 = COPIES[how]((env, pol))
    o1, a1 = _walk(pol, env, obs, 200)
    o2, a2 = _walk(pol2, env2, obs, 200)
    assert np.array_equal(a1, a2) and np.array_equal(o1, o2)
    assert env2.render().shape == env.render().shape
    env.close()
    env2.close()


@pytest.mark.parametrize("how", COPIES)
def test_residual_wbc_copy_mid_episode_continues_identically(how):
    w = ResidualWBC(make_env("flat_walk"))
    w.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = 0.05 * rng.standard_normal((300,) + w.action_space.shape).astype(np.float32)
    for a in acts[:150]:
        w.step(a)
    w2 = COPIES[how](w)
    for a in acts[150:]:
        o1, r1, *_ = w.step(a)
        o2, r2, *_ = w2.step(a)
        assert np.array_equal(o1, o2) and r1 == r2


def test_copy_in_a_later_episode_continues_identically():
    # the copy replays only the current episode: earlier episodes must leave no state behind
    env = make_env("flat_walk")
    pol = WBCPolicy()
    obs, _ = env.reset(seed=0)
    obs, _ = _walk(pol, env, obs, 500)
    obs, _ = env.reset(seed=1)
    obs, _ = _walk(pol, env, obs, 300)
    dup = pickle.loads(pickle.dumps(pol))
    for _ in range(200):
        a, _ = pol.predict(obs)
        assert np.array_equal(a, dup.predict(obs)[0])
        obs, *_ = env.step(a)


def test_copy_after_the_observation_log_grew(monkeypatch):
    # an episode longer than the log allocated at reset: the log doubles, keeping every row
    import biped_gym.controllers.controller as ctl

    monkeypatch.setattr(ctl, "LOG_ROWS_MAX", 64)
    env = make_env("flat_walk")
    pol = WBCPolicy()
    obs, _ = env.reset(seed=0)
    obs, _ = _walk(pol, env, obs, 1100)
    assert pol.controllers[0].guard.log.shape[0] == 2048
    assert pol.controllers[0].observation_log().shape[0] == 1100
    dup = copy.deepcopy(pol)
    for _ in range(100):
        a, _ = pol.predict(obs)
        assert np.array_equal(a, dup.predict(obs)[0])
        obs, *_ = env.step(a)
