"""Bad input raises biped_gym's own exception family, still a ValueError."""

from __future__ import annotations

import pytest

import biped_gym
from biped_gym.envs.scenario import load_scenario
from biped_gym.errors import ConfigError, PolicySpecError, ScenarioError
from biped_gym.tools.evaluate import evaluate, make_policy


def test_bad_scenario_key_names_the_key():
    with pytest.raises(biped_gym.BipedGymError) as info:
        load_scenario({"command": {"speed_kmh": 1.44, "bogus": 1}})
    assert isinstance(info.value, ValueError) and isinstance(info.value, ScenarioError)
    assert info.value.key == "command.bogus"
    assert "command.bogus: unknown key; allowed keys:" in str(info.value)


def test_unknown_scenario_name():
    with pytest.raises(ValueError, match="unknown scenario 'no_such'") as info:
        load_scenario("no_such")
    assert isinstance(info.value, biped_gym.ScenarioError) and info.value.key == "scenario"


@pytest.mark.parametrize("spec", ["no_such_policy", '{"mpc_R": ', "[1, 2]", 42])
def test_bad_policy_spec(spec):
    with pytest.raises(biped_gym.BipedGymError) as info:
        make_policy(spec)
    assert isinstance(info.value, ValueError) and isinstance(info.value, PolicySpecError)


def test_bad_config_values():
    with pytest.raises(biped_gym.BipedGymError) as info:
        evaluate("wbc", "flat_walk", episodes=0)
    assert isinstance(info.value, ValueError) and isinstance(info.value, ConfigError)
    assert info.value.key == "episodes"


def test_bad_cli_value_exits_2(capsys):
    from biped_gym.tools.cli import main

    # pushmap's grid must divide the range: ConfigError, reported by the CLI as an error
    assert main(["pushmap", "--resolution", "3", "--no-progress"]) == 2
    assert "resolution_ns" in capsys.readouterr().err


def test_push_map_config_error_names_the_key():
    from biped_gym.tools.push_map import PushMapConfig

    with pytest.raises(biped_gym.BipedGymError) as info:
        PushMapConfig(phases=(1.5,))
    assert isinstance(info.value, ValueError) and info.value.key == "phases"


def test_wrapper_bad_argument():
    from biped_gym.tools.evaluate import make_env
    from biped_gym.wrappers import ResidualWBC

    env = make_env("standing")
    try:
        with pytest.raises(biped_gym.ConfigError) as info:
            ResidualWBC(env, decimation=0)
        assert info.value.key == "decimation" and isinstance(info.value, ValueError)
        with pytest.raises(biped_gym.PolicySpecError):
            ResidualWBC(env, base_policy="nope")
    finally:
        env.close()
