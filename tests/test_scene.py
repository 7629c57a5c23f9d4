"""biped_gym/assets/scene.xml: the robot on the env's ground with a ``home`` keyframe."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from biped_gym import robot
from biped_gym.envs.biped_env import BipedWBCEnv


def _home():
    m = mujoco.MjModel.from_xml_path(str(robot.SCENE_PATH))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    return m, d


def test_home_keyframe_stands_on_the_floor():
    m, d = _home()
    # the keyframe is the env's nominal stance (update scene.xml if that ever changes)
    assert np.array_equal(d.qpos, robot.nominal_qpos(robot.load_model()))
    assert not d.qvel.any() and not d.ctrl.any()
    # all 8 sole spheres touch the floor, nothing else does
    floor = m.geom("terrain_ground").id
    spheres = {m.geom(g).id for pair in robot.FOOT_GEOMS for g in pair[:4]}
    pairs = {(int(c.geom1), int(c.geom2)) for c in d.contact[: d.ncon]}
    assert d.ncon == 8 and {g for p in pairs for g in p} == spheres | {floor}
    assert all(floor in p for p in pairs)
    assert np.max(np.abs(d.contact.dist[: d.ncon])) < 1e-9
    for site in robot.SOLE_SITES:  # soles flat at z = 0, centred around x = 0
        assert d.site(site).xpos[2] == pytest.approx(0.0, abs=1e-9)
        assert np.allclose(d.site(site).xmat.reshape(3, 3), np.eye(3), atol=1e-9)
    mid = np.mean([d.site(s).xpos[:2] for s in robot.SOLE_SITES], axis=0)
    assert np.allclose(mid, 0.0, atol=1e-9)
    assert d.qpos[2] == pytest.approx(0.732, abs=1e-3)  # base height of the stance [m]


def test_scene_is_the_env_physics_bit_for_bit():
    # zero torque from the home keyframe == the env from reset with zero actions
    m, d = _home()
    env = BipedWBCEnv()  # flat ground, default friction 0.7, no push
    env.reset(seed=0)
    assert np.array_equal(env.data.qpos, d.qpos)
    z0 = float(d.qpos[2])
    for _ in range(300):  # until the fall ends the episode (stepping on would raise)
        _, _, term, trunc, _ = env.step(np.zeros(12))
        mujoco.mj_step(m, d)
        if term or trunc:
            break
    assert np.array_equal(env.data.qpos, d.qpos) and np.array_equal(env.data.qvel, d.qvel)
    assert d.qpos[2] < z0 - 0.05  # it does fold without a controller: the test saw real motion
    env.close()


def test_pinocchio_loads_the_robot_and_the_home_pose_is_on_the_floor():
    pin = pytest.importorskip("pinocchio")
    # Pinocchio's MJCF parser does not follow <include>: users load biped.xml itself
    pm = pin.buildModelFromMJCF(str(robot.MODEL_PATH))
    assert pm.nq == 19 and pm.nv == 18
    _, d = _home()
    q = np.concatenate(
        [d.qpos[:3], d.qpos[4:7], d.qpos[3:4], d.qpos[7:]]
    )  # quat w,x,y,z -> x,y,z,w
    pd = pm.createData()
    pin.framesForwardKinematics(pm, pd, q)
    for site in robot.SOLE_SITES:
        p = pd.oMf[pm.getFrameId(site)].translation
        assert np.allclose(p, d.site(site).xpos, atol=1e-9)
