"""State estimator (compiled kernels) against MuJoCo's true state.

Observations are built from the true MuJoCo state (exact IMU quaternion, gyro, encoders)
and hand-made F/T wrenches, so every estimate has an exact oracle: the sole poses and
velocities from MuJoCo's sites, the base state in the odometry frame, the contact
weights and the ZMP of the wrenches.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from biped_gym import robot
from biped_gym.controllers.config import EstimatorConfig
from biped_gym.controllers.dynamics import RobotDynamics, mj_to_pin
from biped_gym.controllers.estimator import StateEstimator


@pytest.fixture(scope="module")
def setup():
    m = robot.load_model()
    sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in robot.SOLE_SITES]
    return m, mujoco.MjData(m), RobotDynamics(), sites


def _state(m, d, rng, sites, stance: int) -> None:
    """A random state whose ``stance`` sole does not move (base velocity chosen so)."""
    qpos = robot.nominal_qpos(m)
    quat = np.array([1.0, 0.0, 0.0, 0.0]) + rng.normal(0, 0.2, 4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    qpos[7:] += rng.normal(0, 0.2, m.nq - 7)
    qvel = rng.normal(0, 1.0, m.nv)
    qvel[:3] = 0.0
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(m, d)
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sites[stance], vel, 0)
    d.qvel[:3] = -vel[3:]  # cancel the stance sole's linear velocity
    mujoco.mj_forward(m, d)


def _obs(d, ft_right, ft_left, acc=(0.0, 0.0, 0.0)) -> dict[str, np.ndarray]:
    return {
        "imu_quat": d.qpos[3:7].copy(),
        "imu_gyro": d.qvel[3:6].copy(),  # free joint: angular velocity in the base frame
        "imu_acc": np.asarray(acc, float),
        "joint_pos": d.qpos[7:].copy(),
        "joint_vel": d.qvel[6:].copy(),
        "ft_right": np.asarray(ft_right, float),
        "ft_left": np.asarray(ft_left, float),
    }


def test_estimates_equal_mujoco_truth(setup):
    m, d, dyn, sites = setup
    cfg = EstimatorConfig(joint_vel_cutoff_hz=0.0, base_vel_cutoff_hz=0.0)  # no filters
    rng = np.random.default_rng(5)
    worst: dict[str, float] = {}

    def err(key: str, a, b) -> None:
        worst[key] = max(worst.get(key, 0.0), float(np.abs(np.asarray(a) - b).max()))

    for k in range(30):
        stance = k % 2
        _state(m, d, rng, sites, stance)
        fz = np.zeros(2)
        fz[stance] = 400.0
        # stance wrench with a CoP off the sole centre; the swing sole carries nothing
        w_st = np.array([3.0, -2.0, fz[stance], 0.02 * fz[stance], -0.03 * fz[stance], 0.5])
        wr = [w_st if i == stance else np.zeros(6) for i in range(2)]
        obs = _obs(d, *wr)
        est = StateEstimator(dyn, cfg)
        est.reset(obs)
        p_site = np.array([d.site_xpos[s] for s in sites])
        # the odometry frame: feet midpoint at x = y = 0, lowest sole at z = 0
        offset = np.array([*p_site[:, :2].mean(axis=0), p_site[:, 2].min()])
        q_true, v_true = mj_to_pin(d.qpos, d.qvel)
        q_true[:3] -= offset
        for i, s in enumerate(sites):
            err("sole_rot", est.sole_rot[i], d.site_xmat[s].reshape(3, 3))
            err("sole_pos", est.sole_pos[i], p_site[i] - offset)
            err("r", est._r[i], p_site[i] - d.qpos[:3])
            vel = np.zeros(6)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, s, vel, 0)
            err("u", est._u[i], vel[3:] - d.qvel[:3])
        err("base_rot", est.base_rot, d.xmat[1].reshape(3, 3))
        err("q", est.q, q_true)
        err("v", est.v, v_true)
        span = cfg.contact_force_hi - cfg.contact_force_lo
        err("contact", est.contact, np.clip((fz - cfg.contact_force_lo) / span, 0, 1))
        # the ZMP: the stance sole's CoP (-My/Fz, Mx/Fz) carried to the world by MuJoCo's site
        cop = np.array([-w_st[4] / w_st[2], w_st[3] / w_st[2], 0.0])
        rot = d.site_xmat[sites[stance]].reshape(3, 3)
        err("zmp", est.zmp, (p_site[stance] - offset + rot @ cop)[:2])
    print("max abs disagreement with MuJoCo:", {k: f"{x:.1e}" for k, x in worst.items()})
    for key, val in worst.items():
        assert val < 1e-9, (key, val)


def test_no_contact_is_ballistic_and_has_no_zmp(setup):
    m, d, dyn, sites = setup
    cfg = EstimatorConfig(joint_vel_cutoff_hz=0.0, base_vel_cutoff_hz=0.0)
    _state(m, d, np.random.default_rng(1), sites, 0)
    obs = _obs(d, [0, 0, 400.0, 0, 0, 0], [0, 0, 400.0, 0, 0, 0])
    est = StateEstimator(dyn, cfg)
    est.reset(obs)
    pos, vel = est.base_pos.copy(), est.base_vel.copy()
    est.update(_obs(d, np.zeros(6), np.zeros(6)))
    assert np.all(est.contact == 0.0) and np.all(np.isnan(est.zmp))
    vel[2] -= 9.81 * cfg.dt  # free fall: the accelerometer reads 0
    np.testing.assert_allclose(est.base_vel, vel, rtol=0, atol=1e-12)
    np.testing.assert_allclose(est.base_pos, pos + est.base_vel * cfg.dt, rtol=0, atol=1e-15)


@pytest.mark.parametrize("sigma", [0.05, 0.0])
def test_a_loaded_sole_that_moves_is_not_an_anchor(setup, sigma):
    """Both F/T read load (as a lagged sensor does just after lift-off), but the left sole
    moves: the IMU's prediction (at rest) singles out the right sole as the anchor."""
    m, d, dyn, sites = setup
    d.qpos[:] = robot.nominal_qpos(m)
    d.qvel[:] = 0.0
    left = [m.jnt_dofadr[j] for j in range(m.njnt) if m.joint(j).name.startswith("l_")
            and "shoulder" not in m.joint(j).name]  # fmt: skip
    d.qvel[left] = np.random.default_rng(2).normal(0, 1.0, len(left))
    mujoco.mj_forward(m, d)
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sites[1], vel, 0)
    assert np.linalg.norm(vel[3:]) > 0.1  # the left sole moves
    g_imu = d.xmat[1].reshape(3, 3).T @ [0.0, 0.0, 9.81]  # specific force at rest
    load = [0, 0, 400.0, 0, 0, 0]
    cfg = EstimatorConfig(sole_rest_sigma_mps=sigma)
    est = StateEstimator(dyn, cfg)
    est.reset(_obs(d, load, np.zeros(6), g_imu))  # the right sole carries the robot
    est.update(_obs(d, load, load, g_imu))  # the left F/T reads load, the sole moves
    if sigma > 0:
        np.testing.assert_allclose(est.base_vel, 0.0, atol=1e-9)  # the resting right sole's
        assert est.weight[0] == 1.0 and est.weight[1] < 1e-9
        np.testing.assert_allclose(est.anchor[1], est.sole_pos[1], atol=1e-15)  # carried along
    else:  # weighted by force alone: half the moving sole's velocity leaks in
        np.testing.assert_allclose(est.base_vel, -0.5 * est._a_bv * vel[3:], atol=1e-9)
