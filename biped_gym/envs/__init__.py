"""Environment half of biped_gym: ``BipedWBC-v0``, scenarios, terrain, sensors, observation."""

from biped_gym.envs.biped_env import BipedWBCEnv, build_model
from biped_gym.envs.observation import OBS_DIM, OBS_FIELDS, obs_slice, obs_slices, split_obs
from biped_gym.envs.scenario import Scenario, ScenarioInstance, list_scenarios, load_scenario

__all__ = [
    "OBS_DIM",
    "OBS_FIELDS",
    "BipedWBCEnv",
    "Scenario",
    "ScenarioInstance",
    "build_model",
    "list_scenarios",
    "load_scenario",
    "obs_slice",
    "obs_slices",
    "split_obs",
]
