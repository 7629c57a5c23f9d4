"""Policy specifications of the tools: a name, a configuration, an SB3 agent or an object.

:func:`make_policy` is the one policy-from-spec helper of the tools. ``"wbc"``, a
``WBCPolicy`` configuration mapping or its JSON text go to
:func:`biped_gym.policies.wbc_policy_from_spec`; this module adds ``"zero"``
(:class:`ZeroPolicy`), Stable-Baselines3 ``.zip`` agents (with the sidecar written by
``biped-gym train``: :func:`residual_meta_path`) and objects with ``predict``.
:func:`cached_policy` keeps one policy per spec in a process (the worker processes of
the push map and the robustness sweep reuse it across episodes).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from biped_gym.errors import PolicySpecError
from biped_gym.policies import is_wbc_spec, parse_policy_config, policy_key, wbc_policy_from_spec

#: Policy specifications understood by :func:`make_policy` besides objects and SB3 zips.
POLICY_NAMES: tuple[str, ...] = ("wbc", "zero")

#: A policy specification: ``"wbc"``, ``"zero"``, an SB3 ``.zip`` path, a mapping
#: (a ``WBCPolicy`` configuration, e.g. ``{"footstep_adjustment": True}``), its JSON text,
#: or an object with ``predict`` (run in this process only).
PolicySpec = Any


@runtime_checkable
class SupportsPredict(Protocol):
    """Anything with Stable-Baselines3's ``predict`` signature."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]: ...


class ZeroPolicy:
    """A trivial policy: zero torque on every joint (the robot collapses)."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Return zeros of shape ``(n, 12)`` (or ``(12,)`` for a single observation)."""
        obs = np.asarray(observation)
        shape = (12,) if obs.ndim == 1 else (obs.shape[0], 12)
        return np.zeros(shape, dtype=np.float32), state


def make_policy(spec: PolicySpec = "wbc") -> SupportsPredict:
    """Build a policy from a specification.

    Args:
        spec: ``"wbc"`` (the paper's controller, :class:`WBCPolicy`), a :class:`WBCPolicy`
            configuration as a mapping or JSON object (e.g. ``'{"footstep_adjustment": true}'``),
            ``"zero"`` (:class:`ZeroPolicy`), a path to a Stable-Baselines3 ``.zip`` (loaded
            with :func:`load_agent_policy`: wrapped as ``ResidualPolicy`` when the sidecar
            of :func:`residual_meta_path` exists), or an object with ``predict``
            (returned as is). ``None`` means ``"wbc"``.

    Raises:
        PolicySpecError: Anything else, naming what is allowed.
    """
    if spec is None:
        spec = "wbc"
    if is_wbc_spec(spec):
        return wbc_policy_from_spec(spec)  # type: ignore[no-any-return]
    if not isinstance(spec, (str, os.PathLike)):
        if callable(getattr(spec, "predict", None)):
            return spec  # type: ignore[no-any-return]
        raise PolicySpecError(
            f"policy must have a predict(observation, state, episode_start, deterministic) "
            f"method, got {type(spec).__name__}; or pass one of {list(POLICY_NAMES)} "
            "or a path to an SB3 .zip"
        )
    text = os.fspath(spec)
    if text == "zero":
        return ZeroPolicy()
    path = Path(text)
    if path.suffix == ".zip" or path.with_suffix(".zip").is_file():
        zpath = path if path.suffix == ".zip" else path.with_suffix(".zip")
        if not zpath.is_file():
            raise PolicySpecError(f"policy file {str(zpath)!r} does not exist")
        return load_agent_policy(zpath)
    raise PolicySpecError(
        f"unknown policy {text!r}; allowed: {', '.join(POLICY_NAMES)}, a JSON WBCPolicy "
        "config or a path to an SB3 .zip"
    )


_POLICY_CACHE: dict[str, Any] = {}


def cached_policy(spec: PolicySpec) -> Any:
    """:func:`make_policy` once per spec and process (an object with ``predict`` as is)."""
    if not isinstance(spec, (str, os.PathLike, Mapping)):
        return spec
    key = policy_key(spec)
    if key not in _POLICY_CACHE:
        _POLICY_CACHE[key] = make_policy(spec)
    return _POLICY_CACHE[key]


def parse_policy_spec(text: str) -> PolicySpec:
    """Command-line text as a spec: a JSON object is a ``WBCPolicy`` config, else the text.

    Raises:
        PolicySpecError: Malformed JSON, or JSON that is not an object.
    """
    t = text.strip()
    return parse_policy_config(t) if t.startswith("{") else t


#: SB3 algorithms a trained agent's sidecar may name (``"algo"``).
AGENT_ALGOS: tuple[str, ...] = ("ppo", "sac")


def read_agent_meta(zip_path: str | os.PathLike) -> dict[str, Any] | None:
    """The sidecar metadata of a trained agent (:func:`residual_meta_path`), or ``None``."""
    meta = residual_meta_path(zip_path)
    if not meta.is_file():
        return None
    try:
        info = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PolicySpecError(
            f"{meta}: not a readable sidecar (a JSON object written by biped-gym train): {exc}"
        ) from None
    if not isinstance(info, dict):
        raise PolicySpecError(f"{meta}: the sidecar must be a JSON object, got {info!r:.80}")
    if "residual_scale" not in info:
        raise PolicySpecError(f"{meta}: the sidecar lacks 'residual_scale' (see biped-gym train)")
    return info


def vecnormalize_path(zip_path: str | os.PathLike) -> Path:
    """``VecNormalize`` statistics saved beside an agent: ``<name>.vecnormalize.pkl``."""
    p = Path(zip_path)
    return p.with_name(p.stem + ".vecnormalize.pkl")


def load_agent_policy(zip_path: str | os.PathLike) -> SupportsPredict:
    """Load an SB3 ``.zip`` as a 1 kHz policy for :func:`evaluate`.

    With the sidecar written by ``biped-gym train`` (:func:`residual_meta_path`) the
    agent is wrapped as :class:`~biped_gym.wrappers.ResidualPolicy` with the
    training's base policy (``"wbc"`` or none: pure RL), ``residual_scale``,
    ``decimation``, agent observation and ``VecNormalize`` statistics
    (:func:`vecnormalize_path`). Without a sidecar it is a bare ``PPO`` agent acting
    on the env's observation at every tick.
    """
    zpath = Path(zip_path)
    info = read_agent_meta(zpath)
    algo = str((info or {}).get("algo", "ppo")).lower()
    if algo not in AGENT_ALGOS:
        raise PolicySpecError(
            f"{residual_meta_path(zpath)}: algo {algo!r}; allowed: {AGENT_ALGOS}"
        )
    from biped_gym._optional import optional_import

    with optional_import("rl"):
        from stable_baselines3 import PPO, SAC
    Algo = SAC if algo == "sac" else PPO
    try:
        agent = Algo.load(str(zpath), device="cpu")
    except Exception as exc:  # SB3 raises AssertionError, KeyError, zipfile errors ...
        raise PolicySpecError(
            f"{zpath}: not a Stable-Baselines3 {Algo.__name__} model (.zip saved by "
            f"model.save / biped-gym train): {type(exc).__name__}: {exc}"
        ) from None
    if info is None:
        return agent
    from biped_gym.wrappers import ResidualPolicy

    norm = None
    vn_name = info.get("vecnormalize")
    if vn_name:
        import pickle

        vn_path = zpath.with_name(str(vn_name))
        if not vn_path.is_file():
            raise PolicySpecError(
                f"VecNormalize statistics {str(vn_path)!r} (named in meta) missing"
            )
        try:  # a pickle: load only files from a trusted source (README)
            with vn_path.open("rb") as fh:
                norm = pickle.load(fh)  # VecNormalize without its venv: normalize_obs() works
        except Exception as exc:
            raise PolicySpecError(
                f"{vn_path}: not a VecNormalize statistics pickle (VecNormalize.save): "
                f"{type(exc).__name__}: {exc}"
            ) from None
        if not callable(getattr(norm, "normalize_obs", None)):
            raise PolicySpecError(
                f"{vn_path}: holds a {type(norm).__name__}, not VecNormalize statistics"
            )
        norm.training = False
    return ResidualPolicy(
        agent,
        base_policy=info.get("base_policy", "wbc"),
        residual_scale=info["residual_scale"],
        decimation=int(info.get("decimation", 1)),
        include_base_action=bool(info.get("include_base_action", False)),
        obs_normalizer=norm,
        residual=info.get("residual", "torques"),
        **({} if info.get("offset_tau_s") is None else {"offset_tau_s": info["offset_tau_s"]}),
    )


def residual_meta_path(zip_path: str | os.PathLike) -> Path:
    """Sidecar JSON (``<name>.residual.json``) that describes an agent trained by ``train``.

    ``biped-gym train`` writes it (algorithm, base policy or ``null`` for pure RL,
    ``residual_scale``, ``decimation``, ``include_base_action``, the ``VecNormalize``
    file, training/evaluation scenarios, timesteps, wall time); :func:`make_policy`
    then evaluates ``base + residual_scale * agent`` as the training wrapper did.
    """
    p = Path(zip_path)
    return p.with_name(p.stem + ".residual.json")


def policy_label(spec: Any) -> str:
    """A short printable name of a policy specification."""
    if isinstance(spec, (str, os.PathLike)):
        return os.fspath(spec)
    return type(spec).__name__


def policy_spec_label(spec: PolicySpec) -> Any:
    """How a report records a spec: a mapping as ``{"WBCPolicy": config}``, a name or path
    as text, an object by its type name."""
    if isinstance(spec, Mapping):
        return {"WBCPolicy": dict(spec)}
    if isinstance(spec, (str, os.PathLike)):
        return os.fspath(spec)
    return type(spec).__name__


def agent_kind(spec: Any) -> str:
    """``"WBC alone"``, ``"residual"``, ``"pure RL"`` or ``"agent"`` for a policy spec."""
    if isinstance(spec, (str, os.PathLike)):
        text = os.fspath(spec)
        if text == "wbc":
            return "WBC alone"
        if text.endswith(".zip"):
            meta = read_agent_meta(text)
            if meta is None:
                return "agent"
            return "pure RL" if meta.get("base_policy") is None else "residual"
    return policy_label(spec)


__all__ = [
    "AGENT_ALGOS",
    "POLICY_NAMES",
    "PolicySpec",
    "SupportsPredict",
    "ZeroPolicy",
    "agent_kind",
    "cached_policy",
    "load_agent_policy",
    "make_policy",
    "parse_policy_config",
    "parse_policy_spec",
    "policy_key",
    "policy_label",
    "policy_spec_label",
    "read_agent_meta",
    "residual_meta_path",
    "vecnormalize_path",
]
