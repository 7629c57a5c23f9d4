"""Train residual (or pure) RL agents with Stable-Baselines3 on ``BipedWBC-v0``.

Hyperparameters live in YAML files in RL Zoo's format (``biped_gym/configs/rl/*.yaml``,
package data; :data:`RL_CONFIG_DIR`), which ``python -m rl_zoo3.train --algo ALGO --env
BipedWBC-v0 --gym-packages biped_gym --conf-file FILE`` reads unchanged. Two top-level keys:

``BipedWBC-v0`` (read by RL Zoo and by :func:`train`):

==================  ===========================================================
``policy``          SB3 policy name (``MlpPolicy``)
``n_timesteps``     agent steps to train (each = ``decimation`` control ticks)
``n_envs``          parallel envs
``normalize``       ``false`` or VecNormalize kwargs (``norm_obs``, ``norm_reward``, ...),
                    a mapping or RL Zoo's ``"dict(...)"`` text
``env_kwargs``      ``gymnasium.make`` kwargs; ``scenario`` = the training scenario
``env_wrapper``     ``[{biped_gym.wrappers.ResidualWBC: {kwargs}}]``: the
                    :class:`~biped_gym.wrappers.ResidualWBC` kwargs (``residual``:
                    ``torques``/``references``, ``base_policy``: ``wbc`` or ``null`` = pure
                    RL, ``decimation``, ``residual_scale``, ``include_base_action``,
                    ``offset_tau_s``)
``policy_kwargs``   RL Zoo's text ``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"``
                    (parsed here without ``eval``: ``dict``, literals, lists,
                    ``nn.Tanh``/``ReLU``/``ELU``/``LeakyReLU``) or a mapping
everything else     keyword arguments of the SB3 algorithm (``n_steps``, ``batch_size``,
                    ``learning_rate`` ...)
==================  ===========================================================

``biped_gym`` (:data:`PROJECT_SECTION`; RL Zoo ignores it, its own CLI flags say the same):

==================  ===========================================================
``algo``            ``ppo`` or ``sac`` (RL Zoo: ``--algo``)
``vec_env``         ``subproc`` (SubprocVecEnv) or ``dummy`` (RL Zoo: ``--vec-env``)
``eval``            ``{scenario, n_episodes, freq}`` of the EvalCallback (held-out
                    scenario; ``freq`` in agent steps, all envs together; 0 = off)
``checkpoint_freq`` agent steps between checkpoints (0 = off; RL Zoo: ``--save-freq``)
``max_wall_s``      stop training (and save) after this wall time [s] (0/absent = no limit)
==================  ===========================================================

A mapping (or a file) with the older layout, everything under ``BipedWBC-v0`` and the
wrapper's kwargs as ``wrapper_kwargs``, still loads.

Outputs of :func:`train` for ``out = models/NAME.zip``: the agent ``NAME.zip``, its
``NAME.vecnormalize.pkl`` and ``NAME.residual.json`` (metadata read by
:func:`biped_gym.tools.evaluate.load_agent_policy`: algorithm, base policy, scale,
decimation, agent observation, scenarios, timesteps, wall time, steps/s), and in
``models/NAME_run/``: ``checkpoints/`` (CheckpointCallback, with VecNormalize
statistics), ``best/`` (EvalCallback's best model + its statistics + meta),
``eval/evaluations.npz`` (with the success of each episode, ``info["is_success"]``),
``eval/wall_clock.json`` and ``tb/`` (tensorboard, when installed); and ``NAME.curve.png``
(:func:`plot_training_curve`: held-out success rate and return against agent steps and wall
time).

Seeds: the model is seeded with ``seed``; training env ``rank`` is first reset with
seed ``TRAIN_SEED_OFFSET + seed + rank`` and the EvalCallback's env with
``EVAL_SEED_OFFSET + seed``, so held-out evaluations with seeds below 10000
(``biped-gym evaluate``'s defaults) never replay a training episode's draw.
"""

from __future__ import annotations

import copy
import inspect
import json
import os
import time
from collections.abc import Callable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any


from biped_gym._optional import optional_import
from biped_gym.errors import ConfigError
from biped_gym.safe_yaml import load_yaml
from biped_gym.tools.provenance import code_version_label

#: Env id of the top-level key of an RL config file.
ENV_ID: str = "BipedWBC-v0"
#: Folder of the shipped RL configs (package data, ``biped_gym/configs/rl``).
RL_CONFIG_DIR: Path = Path(str(resources.files("biped_gym") / "configs" / "rl"))
#: Training env ``rank`` is first reset with ``TRAIN_SEED_OFFSET + seed + rank``.
TRAIN_SEED_OFFSET: int = 10_000
#: The EvalCallback env is first reset with ``EVAL_SEED_OFFSET + seed``.
EVAL_SEED_OFFSET: int = 20_000
#: Keys of a config that are not algorithm keyword arguments.
META_KEYS: tuple[str, ...] = (
    "algo",
    "policy",
    "n_timesteps",
    "n_envs",
    "vec_env",
    "normalize",
    "env_kwargs",
    "wrapper_kwargs",
    "eval",
    "checkpoint_freq",
    "max_wall_s",
)
#: Top-level section of biped-gym train's own keys (RL Zoo reads only the env id's section).
PROJECT_SECTION: str = "biped_gym"
#: Keys that may be in :data:`PROJECT_SECTION` (RL Zoo would pass them to the algorithm).
PROJECT_KEYS: tuple[str, ...] = ("algo", "vec_env", "eval", "checkpoint_freq", "max_wall_s")
#: The ``env_wrapper`` an RL config names (RL Zoo's dotted path).
WRAPPER_NAME: str = "biped_gym.wrappers.ResidualWBC"
#: RL Zoo hyperparameters that biped-gym train does not implement.
ZOO_UNSUPPORTED: tuple[str, ...] = (
    "frame_stack", "vec_env_wrapper", "callback", "monitor_kwargs", "noise_type", "noise_std",
)  # fmt: skip
ALGOS: tuple[str, ...] = ("ppo", "sac")
#: Wall time of each held-out evaluation, in ``NAME_run/eval/`` (beside evaluations.npz).
EVAL_CLOCK_FILE: str = "wall_clock.json"
VEC_ENVS: tuple[str, ...] = ("subproc", "dummy")
ACTIVATIONS: tuple[str, ...] = ("tanh", "relu", "elu", "leaky_relu")


def resolve_config(config: str | os.PathLike) -> Path:
    """A config name (``ppo_residual``: the file in :data:`RL_CONFIG_DIR`) or a path to a
    YAML file -> the YAML file; ``ValueError`` lists the names."""
    text = os.fspath(config)
    p = Path(text)
    if p.is_file():
        return p
    # a bare name ("ppo_residual" or "ppo_residual.yaml") is the packaged file
    fname = text if text.endswith((".yaml", ".yml")) else text + ".yaml"
    if os.sep not in text and "/" not in text and (RL_CONFIG_DIR / fname).is_file():
        return RL_CONFIG_DIR / fname
    names = sorted(f.stem for f in RL_CONFIG_DIR.glob("*.yaml"))
    raise ConfigError(
        f"config: unknown RL config {text!r}; allowed: a YAML path or one of {names}",
        key="config",
    )


def load_rl_config(config: str | os.PathLike | Mapping[str, Any]) -> dict[str, Any]:
    """Load and validate an RL config (see the module docstring); returns the inner mapping.

    Raises:
        ValueError: Unknown file, missing env key, bad ``algo``/``vec_env``/``n_envs``/
            ``n_timesteps``, or algorithm keywords the SB3 class does not take.
    """
    if isinstance(config, Mapping):
        raw: Any = copy.deepcopy(dict(config))
        src = "config"
    else:
        path = resolve_config(config)
        raw = load_yaml(path)
        src = str(path)
    project: Any = {}
    if isinstance(raw, Mapping) and ENV_ID in raw:
        extra = sorted(str(k) for k in raw if k not in (ENV_ID, PROJECT_SECTION))
        if extra:
            raise ConfigError(
                f"{src}: unknown top-level keys {extra}; allowed: {ENV_ID!r} (RL Zoo's "
                f"hyperparameters) and {PROJECT_SECTION!r} (biped-gym train's own keys)"
            )
        project = raw.get(PROJECT_SECTION) or {}
        raw = raw[ENV_ID]
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{src}: expected a mapping under the key {ENV_ID!r}")
    if not isinstance(project, Mapping):
        raise ConfigError(
            f"{src}: {PROJECT_SECTION} must be a mapping, got {project!r}", key=PROJECT_SECTION
        )
    cfg = dict(raw)
    bad = sorted(str(k) for k in project if k not in PROJECT_KEYS)
    if bad:
        raise ConfigError(
            f"{src}: unknown keys {bad} in {PROJECT_SECTION}; allowed: {list(PROJECT_KEYS)}",
            key=PROJECT_SECTION,
        )
    both = sorted(str(k) for k in project if k in cfg)
    if both:
        raise ConfigError(
            f"{src}: {both} both under {ENV_ID} and under {PROJECT_SECTION}; give each once",
            key=both[0],
        )
    cfg.update(project)
    _from_rl_zoo(cfg, src)
    algo = str(cfg.get("algo", "ppo")).lower()
    if algo not in ALGOS:
        raise ConfigError(f"{src}: algo {cfg.get('algo')!r}; allowed: {list(ALGOS)}", key="algo")
    cfg["algo"] = algo
    cfg.setdefault("policy", "MlpPolicy")
    for key, default in (("n_timesteps", 10_000), ("n_envs", 1)):
        v = cfg.setdefault(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or int(v) != v or v < 1:
            raise ConfigError(f"{src}: {key} must be an integer >= 1, got {v!r}", key=key)
        cfg[key] = int(v)
    vec = cfg.setdefault("vec_env", "subproc" if cfg["n_envs"] > 1 else "dummy")
    if vec not in VEC_ENVS:
        raise ConfigError(f"{src}: vec_env {vec!r}; allowed: {list(VEC_ENVS)}", key="vec_env")
    norm = cfg.setdefault("normalize", False)
    if norm is True:
        cfg["normalize"] = {}
    elif norm is not False and not isinstance(norm, Mapping):
        raise ConfigError(
            f"{src}: normalize must be true, false or a mapping, got {norm!r}", key="normalize"
        )
    cfg["env_kwargs"] = dict(cfg.get("env_kwargs") or {})
    cfg["wrapper_kwargs"] = dict(cfg.get("wrapper_kwargs") or {})
    cfg["eval"] = dict(cfg.get("eval") or {})
    bad_eval = set(cfg["eval"]) - {"scenario", "n_episodes", "freq"}
    if bad_eval:
        raise ConfigError(
            f"{src}: unknown eval keys {sorted(bad_eval)}; allowed: scenario, n_episodes, freq"
        )
    cfg["checkpoint_freq"] = int(cfg.get("checkpoint_freq", 0) or 0)
    mw = cfg.get("max_wall_s", 0) or 0
    if isinstance(mw, bool) or not isinstance(mw, (int, float)) or mw < 0:
        raise ConfigError(
            f"{src}: max_wall_s must be a number of seconds >= 0, got {mw!r}",
            key="max_wall_s",
        )
    cfg["max_wall_s"] = float(mw)
    algo_cls = _algo_class(algo)
    allowed = set(inspect.signature(algo_cls.__init__).parameters) - {"self", "policy", "env"}
    unknown = sorted(k for k in cfg if k not in META_KEYS and k not in allowed)
    if unknown:
        raise ConfigError(
            f"{src}: unknown keys {unknown} for {algo.upper()}; allowed: {sorted(META_KEYS)} "
            f"and the {algo_cls.__name__} arguments {sorted(allowed)}"
        )
    return cfg


def _literal(text: str, key: str) -> Any:
    """An RL Zoo string value (``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"``) parsed
    without ``eval``: ``dict(...)`` calls, literals, lists, and ``nn.<Name>`` (kept as
    the text ``"nn.<Name>"``, resolved by :func:`_policy_kwargs`)."""
    import ast

    def conv(node: ast.AST) -> Any:
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = conv(node.operand)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, (ast.List, ast.Tuple)):
            return [conv(e) for e in node.elts]
        if isinstance(node, ast.Dict) and all(k is not None for k in node.keys):
            return {conv(k): conv(v) for k, v in zip(node.keys, node.values, strict=True)}  # type: ignore[arg-type]
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id == "dict"
            and not node.args
            and all(kw.arg is not None for kw in node.keywords)
        ):
            return {kw.arg: conv(kw.value) for kw in node.keywords}
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id == "nn"
        ):
            return f"nn.{node.attr}"
        raise ConfigError(
            f"{key}: {ast.unparse(node)!r} in {text!r} is not supported; allowed: dict(...), "
            "numbers, strings, lists, true/false/None and nn.<activation>",
            key=key,
        )

    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ConfigError(f"{key}: not a Python expression: {text!r} ({exc.msg})", key=key) from None
    return conv(tree.body)


def _from_rl_zoo(cfg: dict[str, Any], src: str) -> None:
    """RL Zoo's spellings -> ours, in place: ``env_wrapper`` (ResidualWBC and its kwargs) ->
    ``wrapper_kwargs``; string ``policy_kwargs`` / ``normalize`` -> mappings."""
    for key in ("policy_kwargs", "normalize"):
        if isinstance(cfg.get(key), str):
            cfg[key] = _literal(cfg[key], key)
    unsupported = sorted(k for k in ZOO_UNSUPPORTED if k in cfg)
    if unsupported:
        raise ConfigError(
            f"{src}: RL Zoo keys {unsupported} are not supported by biped-gym train",
            key=unsupported[0],
        )
    if "env_wrapper" not in cfg:
        return
    if "wrapper_kwargs" in cfg:
        raise ConfigError(
            f"{src}: give env_wrapper (RL Zoo) or wrapper_kwargs, not both", key="env_wrapper"
        )
    wrap = cfg.pop("env_wrapper")
    entries = wrap if isinstance(wrap, list) else [wrap]
    allowed = f"[{{{WRAPPER_NAME}: {{kwargs}}}}] or {WRAPPER_NAME!r}"
    if len(entries) != 1:
        raise ConfigError(
            f"{src}: env_wrapper must name one wrapper, {allowed}; got {wrap!r}",
            key="env_wrapper",
        )
    entry = entries[0]
    name: Any = entry if isinstance(entry, str) else None
    kwargs: Any = {} if isinstance(entry, str) else None
    if isinstance(entry, Mapping) and len(entry) == 1:
        name, kwargs = next(iter(entry.items()))
    if name != WRAPPER_NAME or not isinstance(kwargs or {}, Mapping):
        raise ConfigError(
            f"{src}: env_wrapper must be {allowed}; got {wrap!r}", key="env_wrapper"
        )
    cfg["wrapper_kwargs"] = dict(kwargs or {})


def _algo_class(algo: str) -> Any:
    with optional_import("rl"):
        from stable_baselines3 import PPO, SAC
    return SAC if algo == "sac" else PPO


def _policy_kwargs(pk: Mapping[str, Any] | None) -> dict[str, Any]:
    out = dict(pk or {})
    act = out.get("activation_fn")
    if isinstance(act, str):
        with optional_import("rl"):
            import torch.nn as nn

        table = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
        key = act.lower().removeprefix("nn.")
        if key not in table:
            raise ConfigError(
                f"policy_kwargs.activation_fn {act!r}; allowed: {list(ACTIVATIONS)}",
                key="policy_kwargs.activation_fn",
            )
        out["activation_fn"] = table[key]
    return out


def make_wrapped_env(
    scenario: Any,
    wrapper_kwargs: Mapping[str, Any] | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> Any:
    """``ResidualWBC(gymnasium.make("BipedWBC-v0", scenario=...), **wrapper_kwargs)``."""
    from biped_gym.tools.evaluate import make_env
    from biped_gym.wrappers import ResidualWBC

    kw = dict(env_kwargs or {})
    kw.pop("scenario", None)
    return ResidualWBC(make_env(scenario, **kw), **dict(wrapper_kwargs or {}))


class _EnvFactory:
    """Picklable env constructor for SubprocVecEnv (one torch thread per process)."""

    def __init__(self, scenario: Any, wrapper_kwargs: Mapping[str, Any], env_kwargs: Any) -> None:
        self.scenario = scenario
        self.wrapper_kwargs = dict(wrapper_kwargs)
        self.env_kwargs = dict(env_kwargs or {})

    def __call__(self) -> Any:
        try:
            import torch

            torch.set_num_threads(1)
        except ImportError:  # pragma: no cover - torch comes with SB3
            pass
        with optional_import("rl"):
            from stable_baselines3.common.monitor import Monitor

        return Monitor(make_wrapped_env(self.scenario, self.wrapper_kwargs, self.env_kwargs))


def _make_vec(cfg: Mapping[str, Any], scenario: Any, n_envs: int, kind: str) -> Any:
    with optional_import("rl"):
        from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns: list[Callable[[], Any]] = [
        _EnvFactory(scenario, cfg["wrapper_kwargs"], cfg["env_kwargs"]) for _ in range(n_envs)
    ]
    if kind == "subproc" and n_envs > 1:
        return SubprocVecEnv(fns)
    return DummyVecEnv(fns)


def _find_vecnormalize(zip_path: Path) -> Path | None:
    """VecNormalize statistics of an agent or a CheckpointCallback checkpoint."""
    from biped_gym.tools.evaluate import vecnormalize_path

    cands = [vecnormalize_path(zip_path)]
    stem = zip_path.stem
    if stem.endswith("_steps"):  # NAME_<n>_steps.zip -> NAME_vecnormalize_<n>_steps.pkl
        head, n, _ = stem.rsplit("_", 2)
        cands.append(zip_path.with_name(f"{head}_vecnormalize_{n}_steps.pkl"))
    return next((c for c in cands if c.is_file()), None)


def _agent_meta(cfg: Mapping[str, Any], wrapper: Any, vn_name: str | None) -> dict[str, Any]:
    from biped_gym.wrappers import scale_to_json

    base = wrapper.base_policy
    spec = getattr(wrapper, "base_policy_spec", "wbc")
    return {
        "format": 2,
        "algo": cfg["algo"],
        # the base the agent was trained on: "wbc" (the default WBCPolicy of the recorded
        # code version) or a WBCPolicy config mapping
        "base_policy": None if base is None else (spec if isinstance(spec, dict) else "wbc"),
        # "torques" (added joint torques) or "references" (offsets on the base's references)
        "residual": getattr(wrapper, "residual", "torques"),
        "residual_scale": scale_to_json(wrapper.residual_scale),
        "offset_tau_s": getattr(wrapper, "offset_tau_s", None),
        "decimation": wrapper.decimation,
        "include_base_action": wrapper.include_base_action,
        "agent_obs_dim": int(wrapper.observation_space.shape[0]),
        "vecnormalize": vn_name,
        "train_scenario": _scen_text(cfg["env_kwargs"].get("scenario")),
        "eval_scenario": _scen_text(cfg["eval"].get("scenario")),
    }


def _scen_text(s: Any) -> Any:
    if s is None or isinstance(s, (str, os.PathLike)):
        return None if s is None else os.fspath(s)
    return dict(s)


def curve_path(zip_path: str | os.PathLike) -> Path:
    """The training curve PNG that :func:`train` writes beside an agent: ``NAME.curve.png``."""
    p = Path(zip_path)
    return p.with_name(p.stem + ".curve.png")


def save_agent(model: Any, out: str | os.PathLike, meta: Mapping[str, Any]) -> Path:
    """Save ``model`` as ``out`` (.zip) with its VecNormalize statistics and metadata sidecar."""
    from biped_gym.tools.evaluate import residual_meta_path, vecnormalize_path

    outp = Path(out)
    if outp.suffix != ".zip":
        outp = outp.with_suffix(".zip")
    outp.parent.mkdir(parents=True, exist_ok=True)
    model.save(outp)
    meta = dict(meta)
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vn.save(str(vecnormalize_path(outp)))
        meta["vecnormalize"] = vecnormalize_path(outp).name
    else:
        meta["vecnormalize"] = None
    residual_meta_path(outp).write_text(json.dumps(meta, indent=2))
    return outp


def _callbacks(cfg: Mapping[str, Any], run_dir: Path, name: str, meta: dict, seed: int) -> list:
    with optional_import("rl"):
        from stable_baselines3.common.callbacks import (
            BaseCallback,
            CheckpointCallback,
            EvalCallback,
        )
        from stable_baselines3.common.vec_env import VecNormalize

    n_envs = cfg["n_envs"]
    cbs: list = []
    if cfg["max_wall_s"] > 0:
        limit = float(cfg["max_wall_s"])

        class _WallClock(BaseCallback):
            """Stop ``learn`` once ``max_wall_s`` of wall time has passed."""

            def _on_training_start(self) -> None:
                self.t0 = time.perf_counter()

            def _on_step(self) -> bool:
                if time.perf_counter() - self.t0 > limit:
                    print(f"max_wall_s = {limit:.0f} s reached at {self.num_timesteps} steps")
                    return False
                return True

        cbs.append(_WallClock())
    if cfg["checkpoint_freq"] > 0:
        cbs.append(
            CheckpointCallback(
                save_freq=max(cfg["checkpoint_freq"] // n_envs, 1),
                save_path=str(run_dir / "checkpoints"),
                name_prefix=name,
                save_vecnormalize=True,
            )
        )
    ev = cfg["eval"]
    if ev.get("scenario") is not None and int(ev.get("freq", 0) or 0) > 0:
        eval_env = _make_vec(cfg, ev["scenario"], 1, "dummy")
        if cfg["normalize"] is not False:
            kw = {k: v for k, v in dict(cfg["normalize"]).items() if k != "norm_reward"}
            eval_env = VecNormalize(eval_env, training=False, norm_reward=False, **kw)
        eval_env.seed(EVAL_SEED_OFFSET + seed)
        best_dir = run_dir / "best"

        class _SaveBest(BaseCallback):
            """On a new best evaluation: save VecNormalize statistics and meta beside it."""

            def _on_step(self) -> bool:
                save_agent(self.model, best_dir / "best_model.zip", meta)
                return True

        t0 = time.perf_counter()
        clock_path = run_dir / "eval" / EVAL_CLOCK_FILE
        clock: list[list[float]] = []
        if clock_path.is_file():  # a resumed run: its earlier evaluations stay
            clock = json.loads(clock_path.read_text())["evaluations"]
        w0 = clock[-1][1] if clock else 0.0

        class _EvalClock(BaseCallback):
            """After each evaluation: (agent steps, wall time [s]) to eval/wall_clock.json."""

            def _on_step(self) -> bool:
                clock.append([int(self.num_timesteps), w0 + time.perf_counter() - t0])
                clock_path.parent.mkdir(parents=True, exist_ok=True)
                clock_path.write_text(json.dumps({"evaluations": clock}))
                return True

        cbs.append(
            EvalCallback(
                eval_env,
                n_eval_episodes=int(ev.get("n_episodes", 5)),
                eval_freq=max(int(ev["freq"]) // n_envs, 1),
                log_path=str(run_dir / "eval"),
                best_model_save_path=None,
                deterministic=True,
                callback_on_new_best=_SaveBest(),
                callback_after_eval=_EvalClock(),
                verbose=1,
            )
        )
    return cbs


def plot_training_curve(run_dir: str | os.PathLike, out_png: str | os.PathLike) -> Path | None:
    """The held-out evaluations of a training run as a PNG: success rate and mean return
    against agent steps (top) and wall time (bottom). Reads ``eval/evaluations.npz`` (SB3's
    EvalCallback; success from ``info["is_success"]``) and ``eval/wall_clock.json``;
    returns ``None`` (no file) when the run made no evaluation."""
    import numpy as np

    run = Path(run_dir)
    npz = run / "eval" / "evaluations.npz"
    if not npz.is_file():
        return None
    data = np.load(npz)
    steps = np.asarray(data["timesteps"], dtype=float)
    if steps.size == 0:
        return None
    ret = np.asarray(data["results"], dtype=float)
    succ = np.asarray(data["successes"], dtype=float) if "successes" in data.files else None
    clock_path = run / "eval" / EVAL_CLOCK_FILE
    wall = None
    if clock_path.is_file():
        rows = json.loads(clock_path.read_text())["evaluations"]
        by_step = {int(a): float(b) for a, b in rows}
        if all(int(x) in by_step for x in steps):
            wall = np.array([by_step[int(x)] for x in steps]) / 60.0
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = [(steps, "agent steps")] + ([(wall, "wall time [min]")] if wall is not None else [])
    fig, axes = plt.subplots(len(xs), 1, figsize=(7, 3.2 * len(xs)), squeeze=False)
    n_ep = ret.shape[1] if ret.ndim == 2 else 1
    for ax, (x, label) in zip(axes[:, 0], xs, strict=True):
        mean = ret.mean(axis=1) if ret.ndim == 2 else ret
        ax.plot(x, mean, "o-", color="tab:blue", label="mean return")
        if ret.ndim == 2:
            ax.fill_between(x, ret.min(axis=1), ret.max(axis=1), color="tab:blue", alpha=0.15)
        ax.set_xlabel(label)
        ax.set_ylabel("return (held-out)", color="tab:blue")
        if succ is not None:
            ax2 = ax.twinx()
            ax2.plot(x, 100.0 * succ.mean(axis=1), "s--", color="tab:red", label="success")
            ax2.set_ylim(-5, 105)
            ax2.set_ylabel("success [%]", color="tab:red")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(f"{run.name}: held-out evaluations ({n_ep} episodes each)")
    fig.tight_layout()
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def train(
    config: str | os.PathLike | Mapping[str, Any] = "ppo_residual",
    *,
    timesteps: int | None = None,
    out: str | os.PathLike = "models/residual_ppo.zip",
    seed: int = 0,
    n_envs: int | None = None,
    scenario: Any = None,
    residual_scale: float | None = None,
    resume: str | os.PathLike | None = None,
    max_wall_s: float | None = None,
    tensorboard: bool = True,
    progress: bool = True,
    verbose: int = 0,
) -> Path:
    """Train an SB3 agent through :class:`~biped_gym.wrappers.ResidualWBC` and save it.

    Args:
        config: RL config name (a file in :data:`RL_CONFIG_DIR`), YAML path or mapping.
        timesteps: Override ``n_timesteps`` (agent steps). With ``resume`` it is the
            total, counting the checkpoint's steps.
        out: Output ``.zip`` (see the module docstring for the files written).
        seed: Seed of the model and (offset) of the envs.
        n_envs: Override ``n_envs``.
        scenario: Override the training scenario (``env_kwargs.scenario``).
        residual_scale: Override ``wrapper_kwargs.residual_scale``.
        resume: Continue from an agent/checkpoint ``.zip`` (its VecNormalize
            statistics are loaded when found beside it).
        max_wall_s: Override ``max_wall_s``: stop (and save) after this wall time [s].
        tensorboard: Log to ``<out stem>_run/tb`` (needs the ``tensorboard`` package).
        progress: SB3's progress bar (needs ``tqdm`` and ``rich``).
        verbose: SB3 verbosity.

    Returns:
        Path of the saved ``.zip``.

    Raises:
        ValueError: Bad config, arguments or resume file.
    """
    with optional_import("rl"):
        import torch
        from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    cfg = load_rl_config(config)
    if timesteps is not None:
        if isinstance(timesteps, bool) or int(timesteps) != timesteps or timesteps < 1:
            raise ConfigError(
                f"timesteps: must be an integer >= 1, got {timesteps!r}",
                key="timesteps",
            )
        cfg["n_timesteps"] = int(timesteps)
    if n_envs is not None:
        if isinstance(n_envs, bool) or int(n_envs) != n_envs or n_envs < 1:
            raise ConfigError(f"n_envs: must be an integer >= 1, got {n_envs!r}", key="n_envs")
        cfg["n_envs"] = int(n_envs)
    if scenario is not None:
        cfg["env_kwargs"]["scenario"] = scenario
    if residual_scale is not None:
        cfg["wrapper_kwargs"]["residual_scale"] = residual_scale
    if max_wall_s is not None:
        if isinstance(max_wall_s, bool) or not max_wall_s >= 0:
            raise ConfigError(
                f"max_wall_s: must be a number of seconds >= 0, got {max_wall_s!r}",
                key="max_wall_s",
            )
        cfg["max_wall_s"] = float(max_wall_s)
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ConfigError(f"seed: must be an integer >= 0, got {seed!r}", key="seed")
    total = cfg["n_timesteps"]
    nenv = cfg["n_envs"]
    algo_cls = _algo_class(cfg["algo"])
    algo_kw = {k: v for k, v in cfg.items() if k not in META_KEYS}
    algo_kw["policy_kwargs"] = _policy_kwargs(algo_kw.get("policy_kwargs"))
    if cfg["algo"] == "ppo":  # a short run still makes one update: n_steps*n_envs <= timesteps
        n_steps = int(algo_kw.get("n_steps", 2048))
        n_steps = max(2, min(n_steps, -(-total // nenv)))
        algo_kw["n_steps"] = n_steps
        algo_kw["batch_size"] = min(int(algo_kw.get("batch_size", 64)), n_steps * nenv)
    elif cfg["algo"] == "sac":
        algo_kw["learning_starts"] = min(int(algo_kw.get("learning_starts", 100)), total // 2)

    for k in ("n_steps", "batch_size", "learning_starts"):
        if k in algo_kw:
            cfg[k] = algo_kw[k]  # the values used (recorded in the agent's meta)
    outp = Path(out)
    if outp.suffix != ".zip":
        outp = outp.with_suffix(".zip")
    run_dir = outp.with_name(outp.stem + "_run")  # made once training starts (no empty one)
    tb_dir: str | None = None
    if tensorboard:
        try:
            import tensorboard as _tb  # noqa: F401

            tb_dir = str(run_dir / "tb")
        except ImportError:
            print("tensorboard is not installed: no tensorboard logs (install biped_gym[rl])")

    venv = _make_vec(cfg, cfg["env_kwargs"].get("scenario"), nenv, cfg["vec_env"])
    probe = make_wrapped_env(cfg["env_kwargs"].get("scenario"), cfg["wrapper_kwargs"])
    meta = _agent_meta(cfg, probe, None)
    probe.close()
    try:
        if resume is not None:
            rpath = Path(resume)
            if not rpath.is_file():
                raise ConfigError(
                    f"resume: checkpoint {str(rpath)!r} does not exist", key="resume"
                )
            vn_path = _find_vecnormalize(rpath)
            if cfg["normalize"] is not False:
                if vn_path is None:
                    raise ConfigError(
                        f"resume: no VecNormalize statistics found beside {str(rpath)!r}",
                        key="resume",
                    )
                venv = VecNormalize.load(str(vn_path), venv)
                venv.training = True
            model = algo_cls.load(
                str(rpath), env=venv, device="cpu", tensorboard_log=tb_dir, seed=seed
            )
            reset = False
        else:
            if cfg["normalize"] is not False:
                venv = VecNormalize(venv, **dict(cfg["normalize"]))
            model = algo_cls(
                cfg["policy"],
                venv,
                seed=seed,
                device="cpu",
                verbose=verbose,
                tensorboard_log=tb_dir,
                **algo_kw,
            )
            reset = True
        venv.seed(TRAIN_SEED_OFFSET + seed)  # after the model's own env.seed(seed)
        remaining = total - (0 if reset else int(model.num_timesteps))
        if remaining < 1:
            raise ConfigError(
                f"timesteps: the checkpoint already has {model.num_timesteps} steps >= {total}",
                key="timesteps",
            )
        use_bar = progress
        if use_bar:
            try:
                import rich  # noqa: F401
                import tqdm  # noqa: F401
            except ImportError:
                use_bar = False
        run_dir.mkdir(parents=True, exist_ok=True)
        cbs = _callbacks(cfg, run_dir, outp.stem, meta, seed)
        version = code_version_label()  # the source the agent trains with (not the one at save time)
        t0 = time.perf_counter()
        n0 = int(model.num_timesteps)
        try:
            model.learn(
                total_timesteps=remaining,
                callback=cbs,
                progress_bar=use_bar,
                reset_num_timesteps=reset,
                tb_log_name=outp.stem,
            )
        except KeyboardInterrupt:  # keep a loadable last checkpoint, then stop
            last = run_dir / f"{outp.stem}_interrupted.zip"
            save_agent(model, last, {**meta, "timesteps": int(model.num_timesteps)})
            print(f"interrupted at {model.num_timesteps} agent steps: saved {last} "
                  f"(continue with --resume {last})")  # fmt: skip
            raise
        wall = time.perf_counter() - t0
        steps = int(model.num_timesteps) - n0
        meta.update(
            {
                "timesteps": int(model.num_timesteps),
                "control_ticks_per_step": meta["decimation"],
                "seed": int(seed),
                "n_envs": nenv,
                "wall_s_this_run": wall,
                "steps_per_s_this_run": steps / wall if wall > 0 else None,
                "resumed_from": None if resume is None else os.fspath(resume),
                "code_version": version,
                "config": {k: v for k, v in cfg.items()},
            }
        )
        meta = json.loads(json.dumps(meta, default=str))
        saved = save_agent(model, outp, meta)
    finally:
        venv.close()
        try:  # the curve so far, also after an interruption
            curve = plot_training_curve(run_dir, curve_path(outp))
            if curve is not None:
                print(f"training curve: {curve}")
        except Exception as exc:  # noqa: BLE001 - a plot must not lose the trained agent
            print(f"no training curve: {type(exc).__name__}: {exc}")
    print(
        f"saved {cfg['algo'].upper()} agent ({meta['timesteps']} agent steps, "
        f"{steps} this run in {wall:.0f} s = {steps / max(wall, 1e-9):.1f} steps/s) to {saved}"
    )
    return saved


__all__ = [
    "ENV_ID",
    "EVAL_SEED_OFFSET",
    "RL_CONFIG_DIR",
    "TRAIN_SEED_OFFSET",
    "curve_path",
    "load_rl_config",
    "plot_training_curve",
    "make_wrapped_env",
    "resolve_config",
    "save_agent",
    "train",
]
