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


def test_every_colliding_foot_geom_hangs_below_the_ft_sensor():
    """The ankle F/T sensor (site in the sole body) must see every force the ground puts on
    a foot: each foot geom that can collide belongs to the sole body. The foot's collision
    box used to hang from the foot body, above the sensor; on the stairs its contact with a
    riser edge then carried up to the whole body weight unmeasured."""
    m = build_model(FlatTerrain())
    for foot, sole in (("r_foot", "r_sole"), ("l_foot", "l_sole")):
        fid, sid = m.body(foot).id, m.body(sole).id
        colliding = [
            g
            for g in range(m.ngeom)
            if m.geom_bodyid[g] in (fid, sid) and (m.geom_contype[g] or m.geom_conaffinity[g])
        ]
        assert len(colliding) == 5, foot  # four corner spheres and the box
        assert all(m.geom_bodyid[g] == sid for g in colliding), foot


@pytest.mark.slow
def test_ft_sensor_measures_a_foot_standing_on_a_stair_edge():
    """Closed loop on the stairs (the left foot straddles each riser): while the foot's box
    rests on a riser edge, the F/T force equals the sum of the contact forces on the foot."""
    import gymnasium as gym

    import biped_gym  # noqa: F401
    from biped_gym.controllers import WBCPolicy

    env = gym.make("BipedWBC-v0", scenario="stairs")
    obs, _ = env.reset(seed=0)
    pol = WBCPolicy()
    m, d = env.unwrapped.model, env.unwrapped.data
    bodies = (m.body("l_foot").id, m.body("l_sole").id)
    box, site = m.geom("l_foot_geom").id, m.site("l_ft").id
    adr = m.sensor("l_ft_force").adr[0]
    f6 = np.zeros(6)
    errors = []
    for _ in range(2500):
        act, _ = pol.predict(obs)
        obs, *_ = env.step(act)
        total, on_box = np.zeros(3), 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if b1 not in bodies and b2 not in bodies:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            f = c.frame.reshape(3, 3).T @ f6[:3]  # on geom2, world frame
            total += f if b2 in bodies else -f
            if box in (c.geom1, c.geom2):
                on_box += f6[0]
        if on_box > 50.0:
            sensed = d.site_xmat[site].reshape(3, 3) @ d.sensordata[adr : adr + 3]
            errors.append(np.linalg.norm(sensed + total))  # the sensor reads the reaction
    print(f"\n{len(errors)} ticks with > 50 N on the box; median error {np.median(errors):.3f} N")
    assert len(errors) > 100
    assert np.median(errors) < 1.0
    assert np.mean(np.array(errors) < 5.0) > 0.95
