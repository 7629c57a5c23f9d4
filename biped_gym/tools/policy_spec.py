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
    if path.is_dir():
        return load_zoo_run(path)
    if path.suffix == ".zip" and zoo_config_path(path) is not None and read_agent_meta(path) is None:
        return load_zoo_run(path.parent, path)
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
    """The sidecar metadata of a trained agent (:func:`residual_meta_path`), or ``None``;
    for an RL Zoo run folder, :func:`zoo_run_meta`."""
    if Path(zip_path).is_dir():
        return zoo_run_meta(zip_path)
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


#: Env id of the RL Zoo runs :func:`load_zoo_run` reads.
ZOO_ENV_ID: str = "BipedWBC-v0"


def zoo_config_path(zip_path: str | os.PathLike) -> Path | None:
    """``<run>/BipedWBC-v0/config.yml`` of an RL Zoo run folder holding ``zip_path``, or ``None``."""
    p = Path(zip_path).parent / ZOO_ENV_ID / "config.yml"
    return p if p.is_file() else None


def _read_zoo_yaml(path: Path) -> dict[str, Any]:
    """RL Zoo's ``config.yml`` / ``args.yml``: an OrderedDict dumped by PyYAML (its
    ``!!python/object/apply:collections.OrderedDict`` tag read as a list of pairs; no other
    Python tag is accepted)."""
    import yaml

    class _ZooLoader(yaml.SafeLoader):
        pass

    def _odict(loader: Any, node: Any) -> dict[str, Any]:
        pairs = loader.construct_sequence(node.value[0], deep=True) if node.value else []
        return {k: v for k, v in pairs}

    _ZooLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _odict)
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=_ZooLoader)  # noqa: S506
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise PolicySpecError(f"{path}: not a readable RL Zoo file: {exc}") from None
    if not isinstance(data, dict):
        raise PolicySpecError(f"{path}: expected a mapping (RL Zoo's saved hyperparameters)")
    return data


def load_zoo_run(run_dir: str | os.PathLike, zip_path: str | os.PathLike | None = None) -> SupportsPredict:
    """An agent trained by ``python -m rl_zoo3.train --env BipedWBC-v0 ... --conf-file
    biped_gym/configs/rl/X.yaml`` as a 1 kHz policy: its run folder (``logs/ppo/BipedWBC-v0_1``,
    or a ``.zip`` in it: default the final ``BipedWBC-v0.zip``) holds the model, the
    ``BipedWBC-v0/config.yml`` hyperparameters (the ``env_wrapper`` ResidualWBC and its
    kwargs: the base, residual mode, scale, decimation) and ``vecnormalize.pkl``; ``args.yml``
    names the algorithm. The result is the :class:`~biped_gym.wrappers.ResidualPolicy` that
    :func:`load_agent_policy` builds from our own sidecar.

    Raises:
        PolicySpecError: Not an RL Zoo run of BipedWBC-v0 with a ResidualWBC env_wrapper.
    """
    run = Path(run_dir)
    meta = zoo_run_meta(run)  # raises for a folder that is not an RL Zoo run
    zpath = Path(zip_path) if zip_path is not None else run / f"{ZOO_ENV_ID}.zip"
    if not zpath.is_file():
        raise PolicySpecError(f"{run}: no model {zpath.name} (the run did not finish?)")
    return _agent_from_meta(zpath, meta)


def zoo_run_meta(run_dir: str | os.PathLike) -> dict[str, Any]:
    """The sidecar-like metadata of an RL Zoo run folder (see :func:`load_zoo_run`):
    algo, base_policy, residual, residual_scale, decimation, include_base_action,
    offset_tau_s, vecnormalize (a path), train_scenario and eval_scenario (the run's
    ``--eval-env-kwargs`` scenario, else its training scenario)."""
    run = Path(run_dir)
    cfg_path = run / ZOO_ENV_ID / "config.yml"
    if not cfg_path.is_file():
        raise PolicySpecError(
            f"policy folder {str(run)!r}: not an RL Zoo run of {ZOO_ENV_ID} (no "
            f"{ZOO_ENV_ID}/config.yml); allowed: such a folder or an SB3 .zip"
        )
    cfg = _read_zoo_yaml(cfg_path)
    args_path = run / ZOO_ENV_ID / "args.yml"
    args = _read_zoo_yaml(args_path) if args_path.is_file() else {}
    algo = str(args.get("algo", "ppo"))
    from biped_gym.tools.train import WRAPPER_NAME, _from_rl_zoo

    try:
        _from_rl_zoo(cfg, str(cfg_path))
    except ValueError as exc:
        raise PolicySpecError(str(exc)) from None
    if "wrapper_kwargs" not in cfg:
        raise PolicySpecError(f"{cfg_path}: no env_wrapper {WRAPPER_NAME}; only such runs load")
    kw = dict(cfg["wrapper_kwargs"])
    base = kw.get("base_policy", "wbc")
    residual = kw.get("residual", "torques")
    scale = kw.get("residual_scale")
    if scale is None and residual == "torques":
        from biped_gym.wrappers import default_residual_scale

        scale = default_residual_scale(base)
    vn = run / ZOO_ENV_ID / "vecnormalize.pkl"
    train_scen = (cfg.get("env_kwargs") or {}).get("scenario")
    eval_kw = args.get("eval_env_kwargs") or {}
    return {
        "algo": algo,
        "base_policy": base,
        "residual": residual,
        "residual_scale": scale,
        "decimation": int(kw.get("decimation", 20)),
        "include_base_action": bool(kw.get("include_base_action", True)),
        "offset_tau_s": kw.get("offset_tau_s"),
        "vecnormalize": str(vn) if vn.is_file() else None,
        "train_scenario": train_scen,
        "eval_scenario": eval_kw.get("scenario", train_scen) if isinstance(eval_kw, dict) else train_scen,
        "source": "rl_zoo3",
    }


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
    return _agent_from_meta(zpath, read_agent_meta(zpath))


def _agent_from_meta(zpath: Path, info: dict[str, Any] | None) -> SupportsPredict:
    """The agent ``zpath`` wrapped as its metadata ``info`` says (``None``: bare)."""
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

        vn_path = zpath.parent / str(vn_name)  # a name beside the zip, or a path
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
        if text.endswith(".zip") or Path(text).is_dir():
            meta = read_agent_meta(text)
            if meta is None:
                return "agent"
            if meta.get("base_policy") is None:
                return "pure RL"
            kind = meta.get("residual")
            return f"residual ({kind})" if kind in ("references", "steps") else "residual"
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
    "load_zoo_run",
    "zoo_run_meta",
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
