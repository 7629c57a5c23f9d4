"""The env's ``info_level``: ``"light"`` leaves the per-step arrays out of ``info`` and
changes nothing else (observations, rewards, episode ends, the episode metrics, the trace)."""

from __future__ import annotations

import numpy as np
import pytest

from biped_gym.envs.biped_env import INFO_LEVELS, BipedWBCEnv
from biped_gym.errors import ConfigError

LIGHT_KEYS = {
    "sim_time",
    "command_speed_mps",
    "reward_tracking",
    "reward_alive",
    "reward_progress",
    "reward_ctrl",
    "reward_tilt",
}
#: A short pushed walk: a push while stepping, noise and lags of the paper's sensors.
SCENARIO = {
    "duration_s": 0.4,
    "sensors": "paper",
    "push": {"t_s": 0.1, "force_n": [150.0, 30.0, 0.0], "duration_s": 0.05},
}


@pytest.mark.parametrize("bad", ["Full", "none", "", None, 1, True])
def test_a_bad_info_level_names_the_key_and_the_values(bad):
    with pytest.raises(ConfigError) as err:
        BipedWBCEnv(info_level=bad)
    assert err.value.key == "info_level"
    for value in INFO_LEVELS:
        assert repr(value) in str(err.value)


def _episode(info_level: str, record_trace: bool = False):
    env = BipedWBCEnv(SCENARIO, info_level=info_level, record_trace=record_trace)
    obs, info0 = env.reset(seed=3)
    rng = np.random.default_rng(0)
    rows, infos = [obs], [info0]
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(rng.uniform(-0.3, 0.3, 12).astype(np.float32))
        rows.append(np.append(obs, [r, term, trunc]))
        infos.append(info)
        done = term or trunc
    trace = env.trace_arrays() if record_trace else {}
    return np.concatenate(rows), infos, trace


def test_light_info_changes_nothing_but_the_info():
    full_rows, full, _ = _episode("full")
    light_rows, light, _ = _episode("light")
    np.testing.assert_array_equal(full_rows, light_rows)  # obs, rewards, ends bit for bit
    assert len(full) == len(light)
    for f, g in zip(full, light, strict=True):
        assert set(g) - {"episode_metrics"} == LIGHT_KEYS
        assert set(f) > set(g) - {"episode_metrics"}
        for k in LIGHT_KEYS:
            assert f[k] == g[k], k
    assert full[-1]["episode_metrics"] == light[-1]["episode_metrics"]
    assert full[-1]["episode_metrics"]["pushes"]  # the push was applied


def test_light_info_keeps_the_trace():
    _, _, full = _episode("full", record_trace=True)
    _, _, light = _episode("light", record_trace=True)
    assert full.keys() == light.keys()
    for k in full:
        np.testing.assert_array_equal(full[k], light[k], err_msg=k)  # NaN ZMPs equal too
