"""Gymnasium/SB3 conformance of BipedWBC-v0: API, determinism, pickling, rendering, errors."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.mujoco.utils import check_mujoco_reset_state
from gymnasium.utils.env_checker import check_env

import biped_gym  # noqa: F401  (registers the env)
from biped_gym.envs.biped_env import BipedWBCEnv
from biped_gym.envs.observation import OBS_DIM, split_obs

#: Warnings check_env may print, with why they are fine here.
ALLOWED_CHECK_ENV_WARNINGS = (
    # Sensor readings have no physical bound; Gymnasium's own MuJoCo envs do the same.
    "A Box observation space minimum value is -infinity",
    "A Box observation space maximum value is infinity",
)

STEP_INFO_KEYS = {
    "zmp", "cop_right", "cop_left", "foot_wrench_right", "foot_wrench_left", "base_rpy",
    "com", "push_force", "sim_time", "reward_tracking", "reward_alive", "reward_progress",
    "reward_ctrl", "reward_tilt",
}  # fmt: skip
METRIC_KEYS = {
    "survived", "distance_m", "mean_speed_mps", "peak_speed_mps", "max_tilt_rad",
    "min_zmp_margin_m", "foot_slip_m", "energy_j", "max_abs_foot_yaw_torque_nm", "pushes",
    "fall_reason", "sim_unstable",
}  # fmt: skip


def _check_warnings(caught):
    bad = [str(w.message) for w in caught if not any(a in str(w.message) for a in
                                                     ALLOWED_CHECK_ENV_WARNINGS)]  # fmt: skip
    assert not bad, bad


def test_gymnasium_check_env():
    env = BipedWBCEnv()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    _check_warnings(caught)


def test_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(BipedWBCEnv(scenario="randomized"), warn=True)
    _check_warnings(caught)


def test_registered_and_made_by_id():
    env = gym.make("biped_gym:BipedWBC-v0", scenario="standing", record_trace=True)
    assert env.unwrapped.dt == pytest.approx(0.001)
    assert env.metadata["render_fps"] == 50  # video frames per sim second, not 1/dt
    assert env.spec.max_episode_steps is None
    obs, _ = env.reset(seed=0)
    assert obs.shape == (OBS_DIM,) and obs.dtype == np.float64
    env2 = gym.make("BipedWBC-v0", frame_skip=2)
    assert env2.unwrapped.dt == pytest.approx(0.002)
    assert env2.metadata["render_fps"] == 50


def _rollout(env, seed, n, hold=None):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    rewards = []
    for _ in range(n):
        a = env.action_space.sample() * 0.2
        if hold is not None:
            a = np.clip(hold() + a, -1, 1)
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("scenario", ["push_walk", "randomized"])
def test_same_seed_same_trajectory_bit_for_bit(scenario, hold_pd):
    a = BipedWBCEnv(scenario=scenario)
    b = BipedWBCEnv(scenario=scenario)
    oa, ra = _rollout(a, 3, 300, hold_pd(a))
    ob, rb = _rollout(b, 3, 300, hold_pd(b))
    assert oa.shape == ob.shape and np.array_equal(oa, ob) and np.array_equal(ra, rb)
    oc, _ = _rollout(a, 4, 300, hold_pd(a))
    assert not np.array_equal(oa[:50], oc[:50])  # a different seed differs (sensor noise)


def test_randomized_resets_differ_and_repeat():
    env = BipedWBCEnv(scenario="randomized")
    env.reset(seed=11)
    draws = [env.unwrapped.scenario]
    for _ in range(5):
        env.reset()
        draws.append(env.unwrapped.scenario)
    assert len({repr(d) for d in draws}) == 6
    env.reset(seed=11)
    assert env.unwrapped.scenario == draws[0]


def test_pickle_round_trip(hold_pd):
    env = BipedWBCEnv(scenario="push_walk")
    env.reset(seed=5)
    hold = hold_pd(env)
    for _ in range(20):
        env.step(hold())
    clone = pickle.loads(pickle.dumps(env))
    hold2 = hold_pd(clone)
    for _ in range(30):
        o1, r1, *_ = env.step(hold())
        o2, r2, *_ = clone.step(hold2())
        assert np.array_equal(o1, o2) and r1 == r2


def test_mujoco_reset_state():
    env = BipedWBCEnv(scenario="randomized")
    check_mujoco_reset_state(env)


def test_reset_unaffected_by_previous_episode(hold_pd):
    used = BipedWBCEnv(scenario="flat_walk")
    used.reset(seed=1, options={"scenario": "push_walk"})
    hold = hold_pd(used)
    for _ in range(200):
        used.step(hold() * 0.5)
    fresh = BipedWBCEnv(scenario="flat_walk")
    o_used, _ = _rollout(used, 9, 100, hold_pd(used))
    o_fresh, _ = _rollout(fresh, 9, 100, hold_pd(fresh))
    assert np.array_equal(o_used, o_fresh)


def test_options_scenario_replaces_for_one_episode():
    env = BipedWBCEnv(scenario="flat_walk")
    env.reset(seed=0, options={"scenario": {"friction": 0.3, "duration_s": 0.01}})
    assert env.scenario.friction == 0.3
    env.reset(seed=0)
    assert env.scenario.name == "flat_walk" and env.scenario.friction == 0.7
    with pytest.raises(ValueError, match="unknown scenario 'nope'; valid names: "):
        env.reset(options={"scenario": "nope"})
    with pytest.raises(ValueError, match="options: unknown keys"):
        env.reset(options={"scenari": "flat_walk"})


@pytest.mark.slow
def test_subproc_vec_env_steps():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = make_vec_env(
        "biped_gym:BipedWBC-v0",
        n_envs=2,
        seed=0,
        vec_env_cls=SubprocVecEnv,
        vec_env_kwargs={"start_method": "spawn"},
        env_kwargs={"scenario": "flat_walk"},
    )
    try:
        obs = venv.reset()
        assert obs.shape == (2, OBS_DIM)
        for _ in range(5):
            obs, rew, done, infos = venv.step(np.zeros((2, 12), dtype=np.float32))
        assert obs.shape == (2, OBS_DIM) and rew.shape == (2,)
        assert np.all(split_obs(obs)["clock"][:, 0] == pytest.approx(0.005))
        assert "zmp" in infos[0]
    finally:
        venv.close()


def test_rgb_array_render_headless():
    env = BipedWBCEnv(
        scenario={"push": [{"t_s": 0.0, "duration_s": 1.0, "force_n": [100, 0, 0]}]},
        render_mode="rgb_array",
        width=160,
        height=120,
    )
    env.reset(seed=0)
    env.step(np.zeros(12))
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 10.0  # not blank
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50
    env.close()


def test_human_mode_without_display_fails_cleanly(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="needs a display"):
        BipedWBCEnv(render_mode="human").reset(seed=0)


def test_bad_inputs():
    with pytest.raises(ValueError, match="unknown scenario 'x'; valid names: .*standing"):
        BipedWBCEnv(scenario="x")
    with pytest.raises(ValueError, match="render_mode"):
        BipedWBCEnv(render_mode="rgb")
    env = BipedWBCEnv()
    env.reset(seed=0)
    for bad in (np.full(12, np.nan), np.r_[np.zeros(11), np.inf]):
        with pytest.raises(ValueError, match="non-finite"):
            env.step(bad)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(11))


def test_info_and_reward_terms(hold_pd):
    push = {"t_s": 0.1, "duration_s": 0.05, "force_n": [30, 0, 0]}
    env = BipedWBCEnv(scenario={"duration_s": 0.3, "push": [push]})
    obs, info = env.reset(seed=0)
    assert STEP_INFO_KEYS <= set(info)
    hold = hold_pd(env)
    pushed = 0
    while True:
        obs, r, term, trunc, info = env.step(hold())
        assert STEP_INFO_KEYS <= set(info)
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert len(terms) == 5 and r == pytest.approx(sum(terms), abs=1e-12)
        assert info["zmp"].shape == (2,) and info["base_rpy"].shape == (3,)
        pushed += bool(np.any(info["push_force"]))
        if term or trunc:
            break
    assert trunc and not term and pushed == 50
    assert info["sim_time"] == pytest.approx(0.3)
    em = info["episode_metrics"]
    assert METRIC_KEYS <= set(em) and em["survived"] and em["fall_reason"] is None
    (p,) = em["pushes"]
    assert p["impulse_ns"] == pytest.approx([1.5, 0.0, 0.0])
    assert p["delta_v_mps"][0] == pytest.approx(1.5 / 40.58)
    assert em["energy_j"] > 0 and em["min_zmp_margin_m"] > 0.0
    assert set(em["foot_slip_m"]) == {"right", "left"}


def test_trace_recorded():
    env = BipedWBCEnv(scenario={"duration_s": 0.05}, record_trace=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(12))
        done = term or trunc
    tr = env.trace_arrays()
    assert tr["time"].shape == (51,) and tr["com"].shape == (51, 3)
    for k in ("zmp", "base_rpy", "foot_pos_right", "foot_pos_left", "contact_right", "com_vel"):
        assert len(tr[k]) == 51


def test_fall_terminates_with_reason():
    env = BipedWBCEnv(scenario="standing")
    env.reset(seed=0)
    for _ in range(3000):
        _, _, term, trunc, info = env.step(np.zeros(12))  # limp robot collapses
        if term or trunc:
            break
    assert term and not trunc
    em = info["episode_metrics"]
    assert not em["survived"]
    reason = em["fall_reason"]
    assert reason in ("base_height", "tilt") or reason.startswith("non_foot_contact:"), reason


@pytest.mark.parametrize("how", ["velocity", "nan"])
def test_sim_blowup_terminates_without_exception(how):
    env = BipedWBCEnv()
    env.reset(seed=0)
    if how == "velocity":
        env.unwrapped.data.qvel[:] = 1e5
    else:
        env.unwrapped.data.qpos[8] = np.nan
    obs, r, term, trunc, info = env.step(np.zeros(12))
    assert term and np.all(np.isfinite(obs)) and np.isfinite(r)
    assert info["episode_metrics"]["sim_unstable"]
    assert info["episode_metrics"]["fall_reason"] == "sim_unstable"
