"""Residual-RL wrapper: the RL agent corrects the paper's controller.

``ResidualWBCWrapper`` runs a base policy (``WBCPolicy`` by default) inside the
env: each step the applied action is

.. math::  a = \\mathrm{clip}(a_{base}(o) + s \\cdot a_{RL}, -1, 1)

with ``s = residual_scale``. The base policy sees the same observation as the
agent (observations only, never ``info``); the observation space is unchanged.
With ``a_RL = 0`` the wrapped env behaves exactly like the base controller,
which makes it a good starting point for PPO (the policy's initial mean is ~0).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class ResidualWBCWrapper(gym.Wrapper):
    """Add a scaled RL action to a base policy's action.

    Args:
        env: A ``BipedWBC-v0`` env.
        base_policy: Object with SB3's ``predict`` (``None``: a new ``WBCPolicy``).
        residual_scale: Scale ``s`` of the RL action, in (0, 1] (normalized torque units).

    Attributes:
        last_base_action: The base policy's last action (12,).
    """

    def __init__(self, env: gym.Env, base_policy: Any = None, residual_scale: float = 0.1) -> None:
        super().__init__(env)
        if not (isinstance(residual_scale, (int, float)) and 0.0 < residual_scale <= 1.0):
            raise ValueError(f"residual_scale must be a number in (0, 1], got {residual_scale!r}")
        if base_policy is None:
            from biped_gym.controllers.policy import WBCPolicy

            base_policy = WBCPolicy()
        if not callable(getattr(base_policy, "predict", None)):
            raise ValueError(
                f"base_policy must have a predict() method, got {type(base_policy).__name__}"
            )
        self.base_policy = base_policy
        self.residual_scale = float(residual_scale)
        self.action_space = gym.spaces.Box(-1.0, 1.0, env.action_space.shape, np.float32)
        self._obs: np.ndarray | None = None
        self._start = True
        self._state: Any = None
        self.last_base_action = np.zeros(env.action_space.shape, dtype=np.float32)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the env; the base policy restarts at the next step."""
        obs, info = self.env.reset(**kwargs)
        self._obs = np.asarray(obs)
        self._start = True
        self._state = None
        return obs, info

    def base_action(self) -> np.ndarray:
        """The base policy's action for the current observation (12,)."""
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        act, self._state = self.base_policy.predict(
            self._obs[None], self._state, episode_start=np.array([self._start]), deterministic=True
        )
        self._start = False
        return np.asarray(act, dtype=np.float32).reshape(-1)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``clip(base + scale * action)``; ``info["residual_action"]`` is the RL part."""
        a_rl = np.asarray(action, dtype=np.float32).reshape(self.action_space.shape)
        if not np.all(np.isfinite(a_rl)):
            raise ValueError("action must be finite")
        base = self.base_action()
        self.last_base_action = base
        total = np.clip(base + self.residual_scale * np.clip(a_rl, -1.0, 1.0), -1.0, 1.0)
        obs, reward, terminated, truncated, info = self.env.step(total.astype(np.float32))
        self._obs = np.asarray(obs)
        info["residual_action"] = a_rl
        return obs, reward, terminated, truncated, info


class ResidualPolicy:
    """Evaluate a trained residual agent as one SB3-style policy: base + scale * agent.

    Args:
        agent: The trained SB3 model (or anything with ``predict``).
        base_policy: The base policy (``None``: a new ``WBCPolicy``).
        residual_scale: Scale used during training.
    """

    def __init__(self, agent: Any, base_policy: Any = None, residual_scale: float = 0.1) -> None:
        if base_policy is None:
            from biped_gym.controllers.policy import WBCPolicy

            base_policy = WBCPolicy()
        self.agent = agent
        self.base_policy = base_policy
        self.residual_scale = float(residual_scale)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """``clip(base(obs) + scale * agent(obs), -1, 1)``, batched like SB3."""
        base, _ = self.base_policy.predict(observation, None, episode_start, deterministic)
        res, state = self.agent.predict(observation, state, episode_start, deterministic)
        out = np.clip(np.asarray(base) + self.residual_scale * np.asarray(res), -1.0, 1.0)
        return out.astype(np.float32), state

    def diagnostics(self, index: int = 0) -> dict[str, Any]:
        """The base policy's diagnostics (``WBCPolicy``); ``AttributeError`` if it has none."""
        return self.base_policy.diagnostics(index)


__all__ = ["ResidualPolicy", "ResidualWBCWrapper"]
