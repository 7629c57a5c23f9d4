"""Stand-in agents and the two rollouts the residual-RL tests compare: ResidualWBC with an
agent, and ResidualPolicy (the same agent as one 1 kHz policy) on the bare env."""

from __future__ import annotations

import numpy as np

from biped_gym.tools.evaluate import make_env


class LinearAgent:
    """A deterministic stand-in for a trained agent: tanh(W @ obs), ``n_out`` outputs."""

    def __init__(self, dim: int, n_out: int, seed: int = 0, gain: float = 0.3) -> None:
        self.w = np.random.default_rng(seed).normal(0.0, gain, (n_out, dim))

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        o = np.asarray(observation, dtype=np.float64)
        return np.tanh(o.reshape(-1, o.shape[-1]) @ self.w.T).astype(np.float32), state


class ZeroAgent:
    """An agent whose action is always zero (``n_out`` outputs)."""

    def __init__(self, n_out: int) -> None:
        self.n_out = n_out

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((np.asarray(observation).shape[0], self.n_out), np.float32), state


def wrapper_rollout(env, agent, seed: int) -> tuple[np.ndarray, int]:
    """One episode of ``agent`` on the wrapper ``env`` (closed after): the agent
    observations from the reset on, and the control ticks run."""
    obs, _ = env.reset(seed=seed)
    traj, n, done = [obs], 0, False
    while not done:
        act, _ = agent.predict(obs[None])
        obs, _, term, trunc, info = env.step(act[0])
        traj.append(obs)
        n += info["n_ticks"]
        done = term or trunc
    env.close()
    return np.array(traj), n


def policy_rollout(policy, scenario, seed: int) -> tuple[np.ndarray, int]:
    """One episode of the 1 kHz ``policy`` on the bare env of ``scenario``: the last
    observation and the ticks run."""
    bare = make_env(scenario)
    obs, _ = bare.reset(seed=seed)
    first, n, done = True, 0, False
    while not done:
        act, _ = policy.predict(obs[None], None, episode_start=np.array([first]))
        first = False
        obs, _, term, trunc, _ = bare.step(act[0])
        n += 1
        done = term or trunc
    bare.close()
    return obs, n
