"""A ``WBCPolicy`` from a specification: ``"wbc"``, a configuration mapping or its JSON text.

The one place where a policy *spec* becomes a controller. It sits below
:mod:`biped_gym.wrappers` (whose base policy is such a spec) and the tools
(:func:`biped_gym.tools.policy_spec.make_policy` adds ``"zero"``, SB3 ``.zip`` files
and objects with ``predict``), above :mod:`biped_gym.controllers`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from typing import Any

from biped_gym.errors import BipedGymError, ConfigError, PolicySpecError

#: The name of the paper's controller as a policy spec.
WBC_NAME = "wbc"


def parse_policy_config(text: str) -> dict[str, Any]:
    """A ``WBCPolicy`` configuration from its JSON text (an object).

    Raises:
        PolicySpecError: Malformed JSON, or JSON that is not an object.
    """
    try:
        cfg = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PolicySpecError(f"policy config {text!r} is not valid JSON: {exc}") from None
    if not isinstance(cfg, dict):
        raise PolicySpecError(f"policy config {text!r} must be a JSON object")
    return cfg


def is_wbc_spec(spec: Any) -> bool:
    """``"wbc"``, a configuration mapping, or JSON text of one (``'{"mpc_R": 1e-4}'``)."""
    if isinstance(spec, Mapping):
        return True
    if isinstance(spec, str):
        return spec == WBC_NAME or spec.lstrip().startswith("{")
    return False


def wbc_policy_from_spec(spec: str | Mapping[str, Any] = WBC_NAME) -> Any:
    """A new :class:`~biped_gym.controllers.policy.WBCPolicy` from a spec (:func:`is_wbc_spec`).

    Raises:
        PolicySpecError: Not such a spec, bad JSON, or a configuration the controller
            rejects (its message names the key and the allowed ones).
    """
    from biped_gym.controllers.policy import WBCPolicy

    if isinstance(spec, Mapping):
        cfg: dict[str, Any] | None = dict(spec)
    elif isinstance(spec, str) and spec == WBC_NAME:
        cfg = None
    elif isinstance(spec, str) and spec.lstrip().startswith("{"):
        cfg = parse_policy_config(spec)
    else:
        raise PolicySpecError(
            f"not a WBCPolicy spec: {spec!r}; allowed: 'wbc', a configuration mapping or its JSON"
        )
    if cfg is None:
        return WBCPolicy()
    try:
        return WBCPolicy(cfg)
    except BipedGymError:
        raise
    except ValueError as exc:
        raise PolicySpecError(str(exc)) from exc


def policy_key(spec: Any) -> str:
    """A hashable key of a spec (equal configurations give equal keys), for caches."""
    if isinstance(spec, Mapping):
        return "cfg:" + json.dumps(dict(spec), sort_keys=True, default=str)
    if isinstance(spec, (str, os.PathLike)):
        return "str:" + os.fspath(spec)
    return f"obj:{id(spec)}"


__all__ = ["WBC_NAME", "is_wbc_spec", "parse_policy_config", "policy_key", "wbc_policy_from_spec"]


def check_control_period(policy: Any, env: Any) -> None:
    """A ``WBCPolicy`` (or a policy over one, ``base_policy``) must tick at the env's
    period ``dt``: a ``ConfigError`` (key ``dt``) before any episode runs otherwise."""
    cfg = getattr(policy, "config", None)
    if not hasattr(cfg, "dt"):
        cfg = getattr(getattr(policy, "base_policy", None), "config", None)
    dt_pol = getattr(cfg, "dt", None)
    dt_env = getattr(getattr(env, "unwrapped", env), "dt", None)
    if isinstance(dt_pol, float) and isinstance(dt_env, float) and abs(dt_pol - dt_env) > 1e-12:
        raise ConfigError(
            f"dt: the controller's period {dt_pol} s differs from the env's {dt_env} s "
            "(sim_timestep × frame_skip); allowed: equal periods",
            key="dt",
        )
