"""Tests of the evaluation harness (biped_gym/evaluate.py)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import biped_gym
from biped_gym.tools.evaluate import (
    TRACE_KEYS,
    ZeroPolicy,
    evaluate,
    make_policy,
    rows_for_json,
    write_results,
)

SHORT = {"name": "short", "duration_s": 0.05, "command": {"n_steps": 0, "speed_kmh": 0.0}}


class SpyPolicy:
    """Records what predict() receives; returns zeros."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        self.calls.append((np.array(observation), state, np.array(episode_start), deterministic))
        return np.zeros((observation.shape[0], 12), dtype=np.float32), state


def test_public_entry_point():
    import importlib
    import types

    import biped_gym.tools.evaluate as ev

    # the package attribute is the submodule (the function used to shadow it)
    assert isinstance(ev, types.ModuleType) and ev is biped_gym.tools.evaluate
    assert importlib.import_module("biped_gym.tools.evaluate") is ev
    assert ev.evaluate is evaluate and callable(evaluate)


def test_any_predict_object_gets_sb3_style_calls():
    spy = SpyPolicy()
    rows = evaluate(spy, SHORT, episodes=2, seed=3)
    assert [r["seed"] for r in rows] == [3, 4]
    assert [r["episode"] for r in rows] == [0, 1]
    assert rows[0]["scenario"] == "short" and rows[0]["policy"] == "SpyPolicy"
    obs, _, start, det = spy.calls[0]
    assert obs.shape == (1, 56) and start.tolist() == [True] and det is True
    assert spy.calls[1][2].tolist() == [False]
    n0 = rows[0]["n_steps"]
    assert spy.calls[n0][2].tolist() == [True]  # second episode starts again
    for key in ("survived", "distance_m", "sim_time_s", "wall_s", "return", "planned_distance_m"):
        assert key in rows[0]


def test_record_trace_shapes():
    row = evaluate(ZeroPolicy(), SHORT, record=True)[0]
    tr = row["trace"]
    assert set(tr) == set(TRACE_KEYS)
    n = row["n_steps"]
    assert tr["com"].shape == (n, 3) and tr["base_rpy"].shape == (n, 3)
    assert tr["foot_yaw_torque"].shape == (n, 2) and tr["sole_pos"].shape == (n, 2, 3)
    assert np.all(np.diff(tr["t"]) > 0)


def test_deterministic_per_seed():
    a = evaluate("zero", SHORT, seed=5, record=True)[0]
    b = evaluate("zero", SHORT, seed=5, record=True)[0]
    np.testing.assert_array_equal(a["trace"]["com"], b["trace"]["com"])


def test_results_files(tmp_path):
    rows = evaluate(ZeroPolicy(), SHORT, episodes=2)
    paths = write_results(rows, tmp_path)
    data = json.loads(paths["json"].read_text())
    assert len(data) == 2 and data[1]["seed"] == 1
    with paths["csv"].open() as fh:
        lines = list(csv.DictReader(fh))
    assert len(lines) == 2
    assert lines[0]["scenario"] == "short" and "distance_m" in lines[0]
    assert "foot_slip_m.right" in lines[0]
    json.dumps(rows_for_json(rows))  # plain JSON types only


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"episodes": 0}, "episodes"),
        ({"episodes": 1.5}, "episodes"),
        ({"seed": -1}, "seed"),
        ({"max_steps": 0}, "max_steps"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        evaluate("zero", SHORT, **kwargs)


def test_bad_policy_and_scenario(tmp_path):
    with pytest.raises(ValueError, match="allowed: wbc, zero"):
        make_policy("nonsense")
    with pytest.raises(ValueError, match="predict"):
        make_policy(object())
    with pytest.raises(ValueError, match="does not exist"):
        make_policy(str(tmp_path / "missing.zip"))
    with pytest.raises(ValueError, match="unknown scenario"):
        evaluate("zero", "no_such_scenario")
    with pytest.raises(ValueError, match="not valid JSON"):
        make_policy('{"mpc_R": }')
    with pytest.raises(ValueError, match="footstep_adjustmen"):
        make_policy('{"footstep_adjustmen": true}')  # a misspelt config key


def test_json_policy_spec_is_a_wbc_config():
    from biped_gym.controllers import WBCPolicy

    pol = make_policy('{"footstep_adjustment": true, "slow_base_gains": null}')
    assert isinstance(pol, WBCPolicy) and pol.config.footstep_adjustment is True
    rows = evaluate('{"footstep_adjustment": true}', {"duration_s": 0.05}, episodes=1, seed=0)
    assert rows[0]["survived"]


def test_bad_action_shape():
    class Bad:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros((1, 3)), state

    with pytest.raises(ValueError, match="shape"):
        evaluate(Bad(), SHORT)


def test_wbc_policy_short_standing():
    scen = {"duration_s": 0.3, "command": {"n_steps": 0, "speed_kmh": 0.0}}
    row = evaluate("wbc", scen, record=True)[0]
    assert row["survived"]
    assert row["n_qp_failures"] == 0
    assert set(row["timing_us_per_tick"]) >= {"estimation", "mpc", "qp_solve"}
    assert row["diagnostics"]["com_ref"].shape[1] == 3


def _slow_square(x):
    import time

    time.sleep(0.02 * (5 - x % 5))  # later items finish first in a pool
    return x * x


def test_parallel_map_same_results_in_input_order_for_any_workers():
    from biped_gym import ConfigError
    from biped_gym.tools.parallel import parallel_map

    items = list(range(12))
    want = [x * x for x in items]
    assert parallel_map(_slow_square, items) == want
    assert parallel_map(_slow_square, items, workers=3) == want
    assert parallel_map(_slow_square, [], workers=2) == []
    with pytest.raises(ConfigError, match="workers"):
        parallel_map(_slow_square, items, workers=0)
    with pytest.raises(ConfigError, match="backend"):
        parallel_map(_slow_square, items, backend="dask")


def test_one_policy_from_spec_helper():
    from biped_gym.controllers.policy import WBCPolicy
    from biped_gym.policies import parse_policy_config, wbc_policy_from_spec
    from biped_gym.tools.policy_spec import cached_policy, make_policy

    for spec in ("wbc", {"mpc_R": 1e-4}, '{"mpc_R": 1e-4}'):
        assert isinstance(make_policy(spec), WBCPolicy)
        assert isinstance(wbc_policy_from_spec(spec), WBCPolicy)
    assert parse_policy_config('{"mpc_R": 1e-4}') == {"mpc_R": 1e-4}
    assert cached_policy({"mpc_R": 1e-4}) is cached_policy({"mpc_R": 1e-4})
    obj = make_policy("zero")
    assert cached_policy(obj) is obj


def test_success_counts_the_feet_travel_the_plan_counts():
    """An unpushed 0.125 m walk (``randomized`` seed 29) that stands on its planned footholds
    succeeds: its soles' midpoint travels the plan's distance, while its CoM travels 4.7 cm
    less (the reset pose has the CoM ahead of the ankles, the plan ends with it over them),
    which is 38 % short of the plan."""
    from biped_gym.controllers import WBCPolicy
    from biped_gym.tools.rollout import episode_success, walked_distance

    (row,) = evaluate(WBCPolicy(), "randomized", episodes=1, seed=29)
    planned = row["planned_distance_m"]
    assert 0.1 < planned < 0.15 and row["survived"]
    assert abs(row["feet_distance_m"] - planned) < 0.01
    assert row["distance_m"] < 0.9 * planned - 0.02  # the CoM's travel: short of 90 %
    assert walked_distance(row) == row["feet_distance_m"] and episode_success(row)
    # a record without the feet's travel (written before it) is scored on the CoM's
    old = {k: v for k, v in row.items() if k != "feet_distance_m"}
    assert walked_distance(old) == row["distance_m"] and not episode_success(old)
    moved = {**row, "feet_distance_m": 0.85 * planned}
    assert not episode_success(moved) and episode_success(moved, planned=0.0)
