"""The exceptions biped_gym raises for bad input, one family users can catch.

Every class derives from :class:`BipedGymError`, itself a :class:`ValueError`, so code
that caught ``ValueError`` before keeps working::

    try:
        env = gymnasium.make("BipedWBC-v0", scenario=user_input)
    except biped_gym.BipedGymError as e:
        print(e)
"""

from __future__ import annotations


class BipedGymError(ValueError):
    """Base of biped_gym's errors: an input that names a key or value we cannot use."""


class ConfigError(BipedGymError):
    """A configuration value or key (controller, env, training, CLI) is not allowed.

    ``key`` is the dotted path of the offending entry (``"qp.gains.kp_base"``) or ``""``.
    """

    def __init__(self, message: str, key: str = "") -> None:
        super().__init__(message)
        self.key = key


class ScenarioError(ConfigError):
    """A scenario (name, file or mapping) is unknown or has a bad entry."""


class PolicySpecError(BipedGymError):
    """A policy spec (name, JSON config, model file or run folder) cannot be made a policy."""
