"""biped_gym: Gymnasium environment and whole-body MPC/QP baseline for biped push recovery.

Importing the package registers ``BipedWBC-v0`` (also reachable as
``gymnasium.make("biped_gym:BipedWBC-v0")``). ``biped_gym.evaluate`` is the evaluation
module; its entry point is ``from biped_gym.evaluate import evaluate``.
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

ENV_ID = "BipedWBC-v0"

if ENV_ID not in registry:
    # No max_episode_steps: the env truncates itself at the scenario's duration_s.
    register(id=ENV_ID, entry_point="biped_gym.envs.biped_env:BipedWBCEnv")

# The submodule itself (not its function, which used to shadow it), imported as before.
from biped_gym import evaluate as evaluate  # noqa: E402
from biped_gym.errors import BipedGymError, ConfigError, PolicySpecError, ScenarioError  # noqa: E402

__all__ = [
    "ENV_ID",
    "BipedGymError",
    "ConfigError",
    "PolicySpecError",
    "ScenarioError",
    "__version__",
    "evaluate",
]
