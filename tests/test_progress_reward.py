"""The env's ``progress`` reward term: the CoM's travel along x, capped at the commanded walk's,
paid as it grows; it sums over an episode to the weight times that capped distance."""

from __future__ import annotations

import numpy as np
import pytest

from biped_gym.controllers import WBCPolicy
from biped_gym.envs.biped_env import BipedWBCEnv
from biped_gym.errors import ConfigError

W = 3.0  # [1/m]


def _run(env, act):
    obs, _ = env.reset(seed=0)
    d, waist = env.unwrapped.data, env.unwrapped._waist
    x0 = float(d.subtree_com[waist][0])
    terms, rewards, t_walk, ahead = [], [], 0.0, 0.0
    k = 0
    while True:
        obs, r, term, trunc, info = env.step(act(obs, k))
        terms.append(info["reward_progress"])
        rewards.append(r - sum(v for key, v in info.items()
                               if key.startswith("reward_") and key != "reward_progress"))
        t_walk += info["command_speed_mps"] * env.unwrapped.dt
        ahead = max(ahead, float(d.subtree_com[waist][0]) - x0 - t_walk)
        k += 1
        if term or trunc:
            break
    walked = float(d.subtree_com[waist][0]) - x0
    return np.array(terms), np.array(rewards), walked, t_walk, ahead


def test_progress_sums_to_the_walked_distance_up_to_the_command():
    env = BipedWBCEnv({"duration_s": 1.6}, progress_reward_weight=W)
    pol = WBCPolicy()
    terms, rest, walked, commanded, _ = _run(
        env, lambda obs, k: pol.predict(obs[None], None, np.array([k == 0]))[0][0]
    )
    assert walked > 0.1 and commanded > 0.1  # it walked, and the command ran
    assert terms.sum() == pytest.approx(W * min(walked, commanded), abs=1e-9)
    assert np.allclose(rest, terms, atol=1e-9)  # the term is in the reward


def test_a_push_ahead_of_the_command_earns_nothing(hold_pd):
    # standing (no command): pushed forward, the CoM travels but the capped travel stays 0
    push = {"t_s": 0.1, "duration_s": 0.1, "force_n": [60.0, 0.0, 0.0]}
    env = BipedWBCEnv({"duration_s": 0.5, "command": {"n_steps": 0}, "push": [push]},
                      progress_reward_weight=W)
    hold = hold_pd(env)
    terms, _, walked, commanded, ahead = _run(env, lambda obs, k: hold())
    assert commanded == 0.0 and ahead > 0.01  # the push moved the CoM ahead
    assert terms.sum() == pytest.approx(W * min(walked, 0.0), abs=1e-12)
    assert terms.sum() <= 0.0


def test_off_by_default(hold_pd):
    env = BipedWBCEnv({"duration_s": 0.6})
    hold = hold_pd(env)
    terms = _run(env, lambda obs, k: hold())[0]
    assert not terms.any()


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "2"])
def test_a_bad_weight_names_the_key(bad):
    with pytest.raises((ConfigError, TypeError, ValueError), match="progress_reward_weight"):
        BipedWBCEnv(progress_reward_weight=bad)
