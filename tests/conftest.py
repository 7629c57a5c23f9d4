"""Shared test helpers. Rendering is headless (EGL)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from biped_gym import robot  # noqa: E402


class HoldPD:
    """Test-only joint PD that holds the nominal stance (never part of the env).

    Acts on the true MuJoCo state of the env, so it is independent of sensor noise.
    """

    def __init__(self, env, kp: float = 2000.0, kd: float = 60.0) -> None:
        u = env.unwrapped
        self.u = u
        self.kp, self.kd = kp, kd
        self.q_ref = robot.nominal_joint_positions()
        self.tau_max = robot.torque_limits(u.model)
        jids = [u.model.joint(j).id for j in robot.JOINT_NAMES]
        self.qadr = np.array([u.model.jnt_qposadr[j] for j in jids])
        self.dadr = np.array([u.model.jnt_dofadr[j] for j in jids])

    def __call__(self) -> np.ndarray:
        d = self.u.data
        tau = self.kp * (self.q_ref - d.qpos[self.qadr]) - self.kd * d.qvel[self.dadr]
        return np.clip(tau / self.tau_max, -1.0, 1.0)


@pytest.fixture
def hold_pd():
    return HoldPD
