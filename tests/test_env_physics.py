"""Physics checks of BipedWBC-v0: wrench balance, push impulse, friction, model error, sensors."""

from __future__ import annotations

import numpy as np
import pytest

from biped_gym.envs.biped_env import BipedWBCEnv
from biped_gym.envs.metrics import convex_hull, support_margin

G = 9.81


def _stand(env, hold, n):
    info = None
    for _ in range(n):
        _, _, term, trunc, info = env.step(hold())
        assert not (term or trunc)
    return info


def test_ft_sum_is_weight_and_zmp_under_com(hold_pd):
    env = BipedWBCEnv(scenario="standing")
    env.reset(seed=0)
    hold = hold_pd(env)
    _stand(env, hold, 800)
    fz, zmp, com = [], [], []
    for _ in range(200):
        _, _, _, _, info = env.step(hold())
        fz.append(info["foot_wrench_right"][2] + info["foot_wrench_left"][2])
        zmp.append(info["zmp"])
        com.append(info["com"][:2])
    mg = env.robot_mass * -env.model.opt.gravity[2]
    assert env.robot_mass == pytest.approx(40.58)
    assert np.mean(fz) == pytest.approx(mg, rel=0.01)
    assert np.all(np.array(fz) > 0)
    # static balance: the measured ZMP is the CoM's ground projection
    np.testing.assert_allclose(np.mean(zmp, axis=0), np.mean(com, axis=0), atol=0.005)
    # each foot carries about half the weight
    assert info["foot_wrench_right"][2] == pytest.approx(mg / 2, rel=0.1)
    assert np.all(np.isfinite(info["cop_right"]))


def test_push_impulse_changes_momentum_by_f_times_t_airborne(hold_pd):
    """Zero gravity, lifted 1 m off the ground: only the push changes total momentum.

    The joints are held by a soft test PD (internal forces) so the limbs do not
    flail; what remains is the O(dt) momentum drift of the semi-implicit Euler
    step of an articulated body (about 1e-4 relative here).
    """
    force = np.array([400.0, -20.0, 300.0])
    push = {"t_s": 0.01, "duration_s": 0.1, "force_n": force.tolist()}
    env = BipedWBCEnv(scenario={"push": [push], "duration_s": 1.0})
    env.reset(seed=0)
    m, d = env.model, env.data
    m.opt.gravity[:] = 0.0
    d.qpos[2] += 1.0
    hold = hold_pd(env, kp=200.0, kd=20.0)
    mass = env.robot_mass
    _, _, _, _, info = env.step(np.zeros(12))
    assert env.data.ncon == 0
    p0 = mass * info["com_vel"]
    for _ in range(150):
        _, _, term, _, info = env.step(hold())
        assert not term
    p1 = mass * info["com_vel"]
    np.testing.assert_allclose(p1 - p0, force * 0.1, rtol=2e-3, atol=2e-3)
    (rec,) = env._episode_metrics(None)["pushes"]
    assert rec["impulse_ns"] == pytest.approx(force * 0.1)
    assert rec["delta_v_mps"] == pytest.approx(force * 0.1 / mass)


def test_push_impulse_balance_standing(hold_pd):
    """Standing with gravity: dp = (F_push + F_ground + m g) dt summed over the steps."""
    force = np.array([60.0, 20.0, 40.0])
    push = {"t_s": 0.5, "duration_s": 0.1, "force_n": force.tolist()}
    env = BipedWBCEnv(scenario={"push": [push], "duration_s": 2.0})
    env.reset(seed=0)
    hold = hold_pd(env)
    info = _stand(env, hold, 450)
    mass = env.robot_mass
    g = env.model.opt.gravity.copy()
    p0 = mass * info["com_vel"]
    impulse = np.zeros(3)
    for _ in range(250):
        _, _, _, _, info = env.step(hold())
        f = np.zeros(3)
        for site, key in zip(env._ix.sole_sites, ("right", "left"), strict=True):
            r = env.data.site_xmat[site].reshape(3, 3)
            f += r @ info[f"foot_wrench_{key}_true"][:3]
        impulse += (f + mass * g + info["push_force"]) * env.dt
    p1 = mass * info["com_vel"]
    # weight impulse over the window is ~100 N*s, the push 6/2/4 N*s; balance to 0.01 N*s
    np.testing.assert_allclose(p1 - p0, impulse, atol=0.01)
    assert np.abs(p1 - p0).max() > 0.5  # the push really moved the robot
    em_push = env._push.windows[0][4]
    assert em_push.impulse_ns == pytest.approx(tuple(force * 0.1))


@pytest.mark.parametrize("mu", [0.7, 0.25])
def test_contact_friction_equals_configured_mu(mu, hold_pd):
    env = BipedWBCEnv(scenario=f"friction_{mu}".replace(".", "p"))
    env.reset(seed=0)
    _stand(env, hold_pd(env), 50)
    d = env.data
    assert d.ncon >= 4
    np.testing.assert_array_equal(d.contact.friction[: d.ncon, 0], mu)
    np.testing.assert_array_equal(d.contact.friction[: d.ncon, 1], mu)


def test_model_error_scales_masses_by_drawn_factors(hold_pd):
    env = BipedWBCEnv(scenario="fast_walk_model_error")
    env.reset(seed=2)
    bodies = env._ix.robot_bodies
    fm = env._mass_factors[bodies]
    fi = env._inertia_factors[bodies]
    assert np.all((fm >= 0.85) & (fm <= 1.15)) and np.all((fi >= 0.85) & (fi <= 1.15))
    assert len(set(fm.tolist())) > 5
    nominal = env._nominal_mass[bodies]
    assert env.robot_mass == pytest.approx(float(np.sum(nominal * fm)), rel=1e-12)
    assert env.robot_mass != pytest.approx(40.58, abs=1e-3)
    np.testing.assert_allclose(
        env.model.body_inertia[bodies], env._nominal_inertia[bodies] * fi[:, None]
    )
    # the simulated weight is the perturbed one
    hold = hold_pd(env)
    _stand(env, hold, 800)
    fz = []
    for _ in range(100):
        _, _, _, _, info = env.step(hold())
        fz.append(info["foot_wrench_right_true"][2] + info["foot_wrench_left_true"][2])
    assert np.mean(fz) == pytest.approx(env.robot_mass * G, rel=0.01)
    # another draw differs; a scenario without model error restores the nominal robot
    env.reset(seed=3)
    assert not np.array_equal(env._mass_factors[bodies], fm)
    env.reset(seed=3, options={"scenario": "fast_walk"})
    assert env.robot_mass == pytest.approx(40.58, abs=1e-9)
    # ... also after the perturbed model was swapped out for another terrain and back
    env.reset(seed=4)
    env.reset(seed=4, options={"scenario": "stairs"})
    env.reset(seed=4, options={"scenario": "fast_walk"})
    assert env.robot_mass == pytest.approx(40.58, abs=1e-9)
    assert set(env.model_error_factors.values()) == {(1.0, 1.0)}


def test_ft_lag_is_first_order_low_pass(hold_pd):
    lag = 0.05
    push = {"t_s": 0.2, "duration_s": 0.1, "force_n": [0.0, 0.0, -200.0]}
    env = BipedWBCEnv(scenario={"sensors": {"ft_lag_s": lag}, "push": [push], "duration_s": 1})
    _, info = env.reset(seed=0)
    hold = hold_pd(env)
    alpha = env.dt / (lag + env.dt)
    y = info["foot_wrench_right_true"].copy()
    assert np.array_equal(info["foot_wrench_right"], y)
    for _ in range(500):
        _, _, _, _, info = env.step(hold())
        y += alpha * (info["foot_wrench_right_true"] - y)
        np.testing.assert_allclose(info["foot_wrench_right"], y, rtol=1e-12, atol=1e-9)


def test_paper_sensor_noise_is_applied(hold_pd):
    env = BipedWBCEnv(scenario={"sensors": {"gyro_std_rad_s": 0.01, "joint_pos_std_rad": 0.001}})
    env.reset(seed=0)
    hold = hold_pd(env)
    err_gyro, err_q = [], []
    gyro_id = env.model.sensor("imu_gyro").id
    adr = env.model.sensor_adr[gyro_id]
    for _ in range(400):
        obs, *_ = env.step(hold())
        err_gyro.append(obs[4:7] - env.data.sensordata[adr : adr + 3])
        err_q.append(obs[13:25] - env.data.qpos[7:19])
    assert np.std(err_gyro) == pytest.approx(0.01, rel=0.15)
    assert np.std(err_q) == pytest.approx(0.001, rel=0.15)


def test_imu_reads_gravity_and_quaternion_upright(hold_pd):
    env = BipedWBCEnv(scenario="standing")
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs[0:4], [1, 0, 0, 0], atol=1e-9)
    hold = hold_pd(env)
    for _ in range(500):
        obs, *_ = env.step(hold())
    assert obs[7 + 2] == pytest.approx(G, rel=0.02)  # specific force on the IMU z axis
    np.testing.assert_allclose(obs[10:13], 0.0, atol=0.02)  # base velocity estimate


def test_polygon_helpers():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]])
    assert len(convex_hull(square)) == 4
    assert support_margin(np.array([0.5, 0.4]), square) == pytest.approx(0.4)
    assert support_margin(np.array([1.5, 0.5]), square) == pytest.approx(-0.5)
    assert support_margin(np.array([0.5, 0.1]), np.array([[0, 0], [1, 0]])) == pytest.approx(-0.1)


def test_push_schedule_windows_are_whole_physics_steps():
    """A push from t to t + T acts on steps round(t/dt) .. round(t/dt) + round(T/dt) - 1."""
    from biped_gym.envs.pushes import PushSchedule
    from biped_gym.envs.scenario import Push

    env = BipedWBCEnv()
    m = env.model
    push = Push(t_s=0.0104, duration_s=0.0026, force_n=(10.0, -2.0, 1.0))
    sched = PushSchedule(m, [push, Push(t_s=0.012, duration_s=0.0001, force_n=(1.0, 0, 0))])
    ((b0, k0, k1, f, p), (b1, k2, k3, _, _)) = sched.windows
    assert (k0, k1, k2, k3) == (10, 13, 12, 13)  # rounded to steps; at least one step
    assert b0 == b1 == env._waist and sched.bodies == [env._waist] and p is push
    xfrc = np.zeros((m.nbody, 6))
    for k in range(20):
        sched.apply(xfrc, k)
        expect = (f if 10 <= k < 13 else 0.0) + (np.array([1.0, 0, 0]) if k == 12 else 0.0)
        np.testing.assert_array_equal(xfrc[env._waist, :3], expect)
        np.testing.assert_array_equal(sched.force, expect)
    assert sched.steps == [3, 1]
    (rec, _) = sched.records(0.001, 40.0)
    assert rec["duration_s"] == pytest.approx(0.003)
    assert rec["impulse_ns"] == pytest.approx([0.03, -0.006, 0.003])
    empty = PushSchedule()
    empty.apply(xfrc, 11)  # no pushes: xfrc_applied untouched
    np.testing.assert_array_equal(xfrc[env._waist, :3], [0.0, 0.0, 0.0])
