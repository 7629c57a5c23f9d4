"""The one robot model: mass, names, sensors, contact geometry."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from biped_gym import robot
from biped_gym.envs.biped_env import build_model
from biped_gym.envs.terrain import FlatTerrain


def test_total_mass_is_paper_value():
    m = robot.load_model()
    waist = m.body(robot.BASE_BODY).id
    assert m.body_subtreemass[waist] == pytest.approx(40.58, abs=1e-9)


def test_env_model_keeps_robot_mass_and_names():
    m = build_model(FlatTerrain())
    assert m.body_subtreemass[m.body(robot.BASE_BODY).id] == pytest.approx(40.58, abs=1e-9)
    for j in robot.JOINT_NAMES:
        assert m.joint(j).id >= 0
    for s in ("imu_quat", "imu_gyro", "imu_acc", "imu_vel", "r_ft_force", "l_ft_torque"):
        assert m.sensor(s).id >= 0


def test_torque_limits_follow_actuators():
    m = robot.load_model()
    tau = robot.torque_limits(m)
    assert tau.shape == (12,)
    assert np.all(tau > 0)
    assert tau[robot.JOINT_NAMES.index("r_knee")] == 250.0


def test_nominal_stance_touches_ground_flat():
    m = build_model(FlatTerrain())
    d = mujoco.MjData(m)
    d.qpos[:] = robot.nominal_qpos(m, 0.0)
    mujoco.mj_kinematics(m, d)
    for names in robot.FOOT_GEOMS:
        for g in names:
            gid = m.geom(g).id
            assert d.geom_xpos[gid, 2] - m.geom_size[gid, 0] == pytest.approx(0.0, abs=1e-9)


def test_nominal_stance_centres_the_soles_at_the_origin():
    """The sole centres start at x = 0, y = +-W/2: the origin of the controller's odometry,
    so that scenario coordinates (stairs edges, slope starts) are where the plan expects
    them (the base at x = 0 once put the soles 2.9 cm behind the origin)."""
    m = build_model(FlatTerrain())
    d = mujoco.MjData(m)
    d.qpos[:] = robot.nominal_qpos(m, 0.0)
    mujoco.mj_kinematics(m, d)
    r, left = (d.site(n).xpos for n in robot.SOLE_SITES)
    assert r[0] == pytest.approx(0.0, abs=1e-12) and left[0] == pytest.approx(0.0, abs=1e-12)
    assert r[1] == pytest.approx(-0.08, abs=1e-9) and left[1] == pytest.approx(0.08, abs=1e-9)
    assert d.qpos[0] > 0.02  # the base is ahead of the soles in the nominal crouch
