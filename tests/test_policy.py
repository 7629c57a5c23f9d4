"""WBCPolicy's SB3 contract: batching, episode_start, determinism, evaluate_policy."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import biped_gym  # noqa: F401
from biped_gym.controllers import WBCPolicy
from biped_gym.errors import ConfigError

STAND = {"duration_s": 0.3, "command": {"speed_kmh": 0.0, "n_steps": 0}}


def test_bad_config_key_is_rejected():
    with pytest.raises(ValueError, match="unknown WBCPolicy config keys"):
        WBCPolicy({"qp_solvr": "daqp"})


def test_bad_observation_shape_is_rejected():
    with pytest.raises(ValueError, match="shape"):
        WBCPolicy().predict(np.zeros(10))


def test_deterministic_and_batched():
    env = gym.make("BipedWBC-v0", scenario=STAND)
    obs, _ = env.reset(seed=3)
    p1, p2 = WBCPolicy(), WBCPolicy()
    a1, _ = p1.predict(obs)
    a2, _ = p2.predict(np.stack([obs, obs]), episode_start=np.array([True, True]))
    assert a1.shape == (12,) and a2.shape == (2, 12) and a2.dtype == np.float32
    np.testing.assert_array_equal(a1, a2[0])
    np.testing.assert_array_equal(a2[0], a2[1])
    assert np.all(np.abs(a1) <= 1.0)


def test_evaluate_policy_dummy_vec_env():
    venv = make_vec_env(
        "BipedWBC-v0", n_envs=1, env_kwargs={"scenario": STAND}, vec_env_cls=DummyVecEnv
    )
    mean, std = evaluate_policy(WBCPolicy(), venv, n_eval_episodes=2, deterministic=True)
    venv.close()
    print(f"\nevaluate_policy (DummyVecEnv, 0.3 s stand): mean return {mean:.1f} +- {std:.1f}")
    assert np.isfinite(mean) and std < 1e-6  # same start, same deterministic episode


@pytest.mark.slow
def test_evaluate_policy_subproc_vec_env():
    venv = make_vec_env(
        "biped_gym:BipedWBC-v0", n_envs=2, env_kwargs={"scenario": STAND}, vec_env_cls=SubprocVecEnv
    )
    rewards, lengths = evaluate_policy(
        WBCPolicy(), venv, n_eval_episodes=2, deterministic=True, return_episode_rewards=True
    )
    venv.close()
    assert len(rewards) == 2 and all(n == 300 for n in lengths)  # nobody fell in 0.3 s


def test_gait_rules_from_the_command():
    """Swing window and ramp steps follow the commanded gait, as documented."""
    from biped_gym.controllers.controller import ControllerConfig, WBCController

    c = WBCController(ControllerConfig())
    assert c.planner.swing_window(0.4, 0.5, 0.05) == (0.1, 0.9)  # paper gait: peak 16 m/s^2
    a, b = c.planner.swing_window(6 / 3.6, 0.3, 0.0)  # 6 km/h: 1 m per 0.3 s swing
    assert (a, b) == (0.02, 0.98)
    c2 = WBCController(ControllerConfig(gait={"swing_xy_window": (0.2, 0.7)}))
    assert c2.planner.swing_window(6 / 3.6, 0.3, 0.0) == (0.2, 0.7)
    # Heel-to-toe ZMP sweep (initial CoM 0.653 m above the soles, lowered 0.07 m):
    # none for the paper's 0.2 m steps (a0 = 1.7 m/s^2), nor the randomized walks'
    # longest 0.33 m ones (2.8), the full sole less 3 cm for 6 km/h's 0.5 m (4.2).
    z0 = 0.653
    assert c.planner.zmp_sweep(0.2, z0) == (0.0, 0.0)
    assert c.planner.zmp_sweep(2 / 3.6 * 0.6, z0) == (0.0, 0.0)
    lo, hi = c.planner.zmp_sweep(6 / 3.6 * 0.3, z0)
    assert lo == pytest.approx(-0.089) and hi == pytest.approx(0.12)
    lo, hi = c.planner.zmp_sweep(0.4, z0)  # a0 = 3.36: a partial sweep
    assert -0.089 < lo < 0.0 < hi < 0.12
    assert c2.planner.zmp_sweep(0.2, z0) == (0.0, 0.0)
    c3 = WBCController(ControllerConfig(gait={"zmp_sweep_m": (-0.05, 0.08)}))
    assert c3.planner.zmp_sweep(6 / 3.6 * 0.3, z0) == (-0.05, 0.08)
    with pytest.raises(ValueError, match=r"gait\.zmp_sweep_acc_mps2"):
        ControllerConfig(gait={"zmp_sweep_acc_mps2": (4.0, 3.0)})


def _sched(c, speed):
    """The QP gains controller ``c`` schedules for a gait of commanded ``speed`` [m/s]."""
    from biped_gym.controllers.adaptations import scheduled_gains

    q = c.cfg.qp
    return scheduled_gains(q.gains, q.slow_base_gains, q.base_gain_schedule_mps, speed)


def test_base_task_follows_the_commanded_speed():
    """Stiff base task at slow gaits (default STIFF_SLOW_BASE), Table 2's at fast ones, a
    linear blend between; ``slow_base_gains=None`` gives Table 2's everywhere."""
    from biped_gym.controllers.controller import STIFF_SLOW_BASE, ControllerConfig, WBCController
    from biped_gym.controllers.wbc import WbcGains

    assert ControllerConfig().qp.slow_base_gains == STIFF_SLOW_BASE
    table2 = WBCController(ControllerConfig(qp={"slow_base_gains": None}))
    assert _sched(table2, 0.4) is table2.cfg.qp.gains
    cfg = ControllerConfig()
    c = WBCController(cfg)
    t2 = WbcGains()
    slow = _sched(c, 0.4)  # the paper's 1.44 km/h
    assert slow.w_base == 1.5
    np.testing.assert_allclose(slow.kp_base, [10, 50, 50])
    np.testing.assert_allclose(slow.kd_base, [6.32, 14.14, 14.14])
    assert _sched(c, 0.0).w_base == 1.5  # stands
    assert _sched(c, 6 / 3.6) is cfg.qp.gains  # 6 km/h: Table 2 unchanged
    assert cfg.qp.gains.w_base == t2.w_base == 0.6
    mid = _sched(c, 0.9)  # halfway between 0.6 and 1.2 m/s
    assert mid.w_base == pytest.approx(0.5 * (1.5 + 0.6))
    np.testing.assert_allclose(mid.kd_base, 0.5 * (np.array([6.32, 14.14, 14.14]) + t2.kd_base))
    assert mid.kp_com_foot is cfg.qp.gains.kp_com_foot  # only the base task is scheduled
    # an episode at 1.44 km/h runs the QP with the slow gains (a JSON-style config works)
    env = gym.make("BipedWBC-v0", scenario="flat_walk")
    obs, _ = env.reset(seed=0)
    pol = WBCPolicy({"qp": {"slow_base_gains": [1.2, [10, 50, 50], [6.32, 14.14, 14.14]]}})
    pol.predict(obs)
    assert pol.controllers[0].qp.gains.w_base == 1.2
    assert pol.controllers[0].qp.base_gains()[0] == 1.2
    pol0 = WBCPolicy({"qp": {"slow_base_gains": None}})
    pol0.predict(obs)
    assert pol0.controllers[0].qp.gains.w_base == 0.6
    with pytest.raises(ValueError, match=r"qp\.slow_base_gains"):
        ControllerConfig(qp={"slow_base_gains": (1.0, (10.0, 50.0), (1.0, 1.0, 1.0))})
    with pytest.raises(ValueError, match=r"qp\.base_gain_schedule_mps"):
        ControllerConfig(qp={"base_gain_schedule_mps": (1.2, 0.6)})


def _walk_base_gains(scenario, ticks, config=None):
    """Run WBCPolicy ``ticks`` ticks; the QP's packed base gains per tick and the policy."""
    env = gym.make("BipedWBC-v0", scenario=scenario)
    obs, _ = env.reset(seed=0)
    pol = WBCPolicy(config)
    out = np.zeros((ticks, 7))
    for k in range(ticks):
        act, _ = pol.predict(obs)
        out[k] = pol.controllers[0].qp.base_gains()
        obs, _, term, trunc, _ = env.step(act)
        assert not (term or trunc), k
    return out, pol


@pytest.mark.slow
def test_base_task_yields_to_a_push_and_stiffens_again():
    """The stiff slow-gait base task stays on through an undisturbed walk; a push (sensed
    by the IMU, not told) switches it to Table 2's within the attack time, and it returns
    to the stiff one after the hold and return times."""
    from biped_gym.controllers.controller import STIFF_SLOW_BASE
    from biped_gym.controllers.wbc import WbcGains

    w, kp, kd = STIFF_SLOW_BASE
    stiff = np.r_[w, kp, kd]
    g = WbcGains()
    soft = np.r_[g.w_base, g.kp_base, g.kd_base]
    calm, pol = _walk_base_gains("flat_walk", 3000)
    np.testing.assert_array_equal(calm, np.tile(stiff, (3000, 1)))
    assert pol.diagnostics()["n_base_relax"] == 0
    push = {
        "duration_s": 4.0,
        "push": [{"t_s": 1.4, "duration_s": 0.1, "force_n": [150.0, 0.0, 0.0], "body": "waist"}],
    }
    gains, pol = _walk_base_gains(push, 3900)
    np.testing.assert_array_equal(gains[:1400], np.tile(stiff, (1400, 1)))
    relaxed = np.flatnonzero(np.all(gains == soft, axis=1))
    assert len(relaxed) > 0 and relaxed[0] < 1400 + 60, relaxed[:3]  # within 60 ms
    assert pol.diagnostics()["n_base_relax"] >= 1
    np.testing.assert_allclose(gains[-1], stiff, rtol=0, atol=1e-12)  # stiff again at 3.9 s
    for name, bad in (("tilt_deg", -1.0), ("hold_s", 0.0), ("keep_factor", 0.5)):
        with pytest.raises(ConfigError, match=rf"adaptations\.base_relax\.{name}"):
            WBCPolicy({"adaptations": {"base_relax": {name: bad}}})


@pytest.mark.slow
def test_ankle_torques_are_bounded_right_after_a_touch_down():
    """For touchdown_ankle_free_s after a foot's contact begins, its two ankle torques are
    bounded to touchdown_ankle_torque_frac of their limits in the QP; then restored."""
    from biped_gym.controllers.controller import ControllerConfig

    cfg = ControllerConfig().adaptations.ankle_settle
    assert cfg.free_s == 0.06 and cfg.torque_frac == 0.05
    env = gym.make("BipedWBC-v0", scenario="flat_walk")
    obs, _ = env.reset(seed=0)
    pol = WBCPolicy()
    seen_free = {0: [], 1: []}
    others = [j for j in range(12) if j not in (3, 4, 8, 9)]
    for _ in range(2000):  # the first touch-downs of both feet
        act, _ = pol.predict(obs)
        ctrl = pol.controllers[0]
        lim, tmax = ctrl.qp.torque_limits, ctrl.qp.tau_max
        for i, (a, b) in enumerate(((3, 4), (8, 9))):
            free = lim[a] < tmax[a]
            seen_free[i].append(free)
            if free:
                assert lim[a] == 0.05 * tmax[a] and lim[b] == 0.05 * tmax[b]
                assert ctrl.ref.contact[i] > 0.0
            else:
                assert lim[a] == tmax[a] and lim[b] == tmax[b]
        np.testing.assert_array_equal(lim[others], tmax[others])
        obs, *_ = env.step(act)
    for i in (0, 1):
        edges = np.diff(np.r_[0, np.array(seen_free[i], int), 0])
        runs = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
        assert len(runs) >= 1, i  # the foot touched down at least once in 2 s
        assert np.all(runs <= 61), runs  # each window lasts 0.06 s (60 ticks)
    with pytest.raises(ConfigError, match=r"adaptations\.ankle_settle\.torque_frac"):
        ControllerConfig(adaptations={"ankle_settle": {"torque_frac": 1.5}})
    with pytest.raises(ConfigError, match=r"adaptations\.ankle_settle\.free_s"):
        ControllerConfig(adaptations={"ankle_settle": {"free_s": -0.1}})


@pytest.mark.slow
def test_predict_does_not_grow_memory_per_tick():
    """tracemalloc over 1,000 walking ticks: no per-tick growth (a leak) in WBCPolicy.predict."""
    import tracemalloc

    env = gym.make("BipedWBC-v0", scenario="flat_walk")
    obs, _ = env.reset(seed=0)
    policy = WBCPolicy()
    observations = []
    for _ in range(1300):
        act, _ = policy.predict(obs)
        observations.append(obs.copy())
        obs, *_ = env.step(act)
    replay = WBCPolicy()
    for o in observations[:300]:
        replay.predict(o)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for o in observations[300:]:
            replay.predict(o)
        growth = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    print(f"\npredict: net growth {growth / 1000:.1f} B per tick over 1,000 ticks")
    assert growth / 1000 < 20.0


def test_diagnostics_rows_grow_as_the_episode_reaches_them(monkeypatch):
    # a reset allocates DIAG_ROWS rows (a long plan's cost grows as it runs); more come by
    # doubling, the rows kept: the same actions and diagnostics as with all rows at once
    from biped_gym.controllers import controller
    from biped_gym.tools.evaluate import make_env

    def run(rows):
        monkeypatch.setattr(controller, "DIAG_ROWS", rows)
        env = make_env("flat_walk")
        obs, _ = env.reset(seed=0)
        pol, acts = WBCPolicy(), []
        for _ in range(300):
            a, _ = pol.predict(obs)
            acts.append(a)
            obs, *_ = env.step(a)
        env.close()
        return np.array(acts), pol.diagnostics()

    ref_a, ref_d = run(1 << 13)
    got_a, got_d = run(64)
    assert np.array_equal(ref_a, got_a)
    assert len(ref_d["t"]) == 6901 and 300 <= len(got_d["t"]) <= 512
    for k in ("t", "com_ref", "zmp_meas", "mpc_dx", "qp_ok", "qp_iter"):
        assert np.array_equal(ref_d[k][:300], got_d[k][:300]), k
