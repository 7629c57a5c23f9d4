"""Evaluation harness: run any SB3-style policy on ``BipedWBC-v0`` scenarios.

A *policy* is anything with Stable-Baselines3's
``predict(observation, state=None, episode_start=None, deterministic=True)``
method: :class:`~biped_gym.controllers.policy.WBCPolicy`, a loaded SB3 model, or
a hand-written object. It receives observations only (a batch of one, as SB3's
``evaluate_policy`` passes them), never ``info``.

Example:
    >>> from biped_gym.evaluate import evaluate
    >>> rows = evaluate("wbc", "flat_walk", episodes=1, seed=0)
    >>> rows[0]["survived"], rows[0]["distance_m"]

Each episode gives one *row*: a flat ``dict`` with the scenario, seed, step
count, wall time, return and every key of the env's ``info["episode_metrics"]``.
With ``record=True`` a row also carries ``"trace"`` (per-step arrays taken from
``info`` and the simulator, see :data:`TRACE_KEYS`) and, when the policy has a
``diagnostics()`` method (``WBCPolicy``), ``"diagnostics"`` (its per-tick arrays).
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from biped_gym.errors import ConfigError, PolicySpecError

#: Policy specifications understood by :func:`make_policy` besides objects and SB3 zips.
POLICY_NAMES: tuple[str, ...] = ("wbc", "zero")

#: Per-step trace fields recorded with ``record=True``: name -> description [unit].
TRACE_KEYS: dict[str, str] = {
    "t": "simulation time [s]",
    "com": "CoM position, world frame (simulator truth) [m]",
    "com_vel": "CoM velocity, world frame (simulator truth) [m/s]",
    "zmp": "measured ZMP from the ankle F/T sensors, world frame [m] (NaN in flight)",
    "base_rpy": "waist roll, pitch, yaw [rad]",
    "push_force": "external force acting on the robot, world frame [N]",
    "foot_yaw_torque": "true yaw torque Mz of the right and left sole wrench [N*m]",
    "sole_pos": "right and left sole origin positions, world frame [m]",
    "reward": "step reward [-]",
}

#: Keys of a row that are not episode metrics of the env.
ROW_META_KEYS: tuple[str, ...] = (
    "scenario",
    "policy",
    "episode",
    "seed",
    "n_steps",
    "sim_time_s",
    "wall_s",
    "return",
)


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


def parse_policy_config(text: str) -> dict[str, Any]:
    """A ``WBCPolicy`` configuration from its JSON text (an object).

    Raises:
        ValueError: Malformed JSON, or JSON that is not an object.
    """
    try:
        cfg = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PolicySpecError(f"policy config {text!r} is not valid JSON: {exc}") from None
    if not isinstance(cfg, dict):
        raise PolicySpecError(f"policy config {text!r} must be a JSON object")
    return cfg


def make_policy(spec: str | os.PathLike | SupportsPredict | None = "wbc") -> SupportsPredict:
    """Build a policy from a specification.

    Args:
        spec: ``"wbc"`` (the paper's controller, :class:`WBCPolicy`), a JSON object
            (a :class:`WBCPolicy` configuration, e.g. ``'{"footstep_adjustment": true}'``),
            ``"zero"`` (:class:`ZeroPolicy`), a path to a Stable-Baselines3 ``.zip`` (loaded
            with :func:`load_agent_policy`: wrapped as ``ResidualPolicy`` when the sidecar
            of :func:`residual_meta_path` exists), or an object with ``predict``.

    Raises:
        ValueError: Anything else, naming what is allowed.
    """
    if spec is None:
        spec = "wbc"
    if not isinstance(spec, (str, os.PathLike)):
        if callable(getattr(spec, "predict", None)):
            return spec  # type: ignore[return-value]
        raise PolicySpecError(
            f"policy must have a predict(observation, state, episode_start, deterministic) "
            f"method, got {type(spec).__name__}; or pass one of {list(POLICY_NAMES)} "
            "or a path to an SB3 .zip"
        )
    text = os.fspath(spec)
    if text == "wbc":
        from biped_gym.controllers.policy import WBCPolicy

        return WBCPolicy()
    if text.lstrip().startswith("{"):
        from biped_gym.controllers.policy import WBCPolicy

        return WBCPolicy(parse_policy_config(text))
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


#: SB3 algorithms a trained agent's sidecar may name (``"algo"``).
AGENT_ALGOS: tuple[str, ...] = ("ppo", "sac")


def read_agent_meta(zip_path: str | os.PathLike) -> dict[str, Any] | None:
    """The sidecar metadata of a trained agent (:func:`residual_meta_path`), or ``None``."""
    meta = residual_meta_path(zip_path)
    if not meta.is_file():
        return None
    return json.loads(meta.read_text())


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
    agent = Algo.load(str(zpath), device="cpu")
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
        with vn_path.open("rb") as fh:
            norm = pickle.load(fh)  # VecNormalize without its venv: normalize_obs() works
        norm.training = False
    return ResidualPolicy(
        agent,
        base_policy=info.get("base_policy", "wbc"),
        residual_scale=info["residual_scale"],
        decimation=int(info.get("decimation", 1)),
        include_base_action=bool(info.get("include_base_action", False)),
        obs_normalizer=norm,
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


def scenario_label(scenario: Any) -> str:
    """A short printable name of a scenario (name, file stem or ``"custom"``)."""
    if scenario is None:
        return "default"
    if isinstance(scenario, Mapping):
        return str(scenario.get("name", "custom"))
    if isinstance(scenario, (str, os.PathLike)):
        text = os.fspath(scenario)
        return Path(text).stem if text.endswith((".yaml", ".yml")) else text
    return str(getattr(scenario, "name", "custom"))


def _as_action(action: Any) -> np.ndarray:
    a = np.asarray(action, dtype=np.float32)
    if a.ndim == 2:
        a = a[0]
    if a.shape != (12,):
        raise ValueError(f"policy returned an action of shape {np.shape(action)}; expected (1, 12)")
    return a


def _vec(info: Mapping[str, Any], key: str, n: int) -> np.ndarray:
    v = info.get(key)
    if v is None:
        return np.full(n, math.nan)
    arr = np.asarray(v, dtype=np.float64).reshape(-1)
    if arr.size < n:
        return np.full(n, math.nan)
    return arr[:n]


def _jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays (recursively) to plain Python for JSON."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    return value


class _TraceRecorder:
    """Collects per-step arrays from ``info`` and the simulator (the harness, not the policy)."""

    def __init__(self, env: Any) -> None:
        self.rows: dict[str, list[np.ndarray]] = {k: [] for k in TRACE_KEYS}
        self._site_ids: list[int] | None = None
        try:
            import mujoco

            from biped_gym.robot import SOLE_SITES

            model = env.unwrapped.model
            ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in SOLE_SITES]
            if min(ids) >= 0:
                self._site_ids = ids
        except Exception:  # noqa: BLE001 - a trace without sole positions is still useful
            self._site_ids = None
        self.env = env

    def add(self, info: Mapping[str, Any], reward: float) -> None:
        r = self.rows
        r["t"].append(np.array([float(info.get("sim_time", math.nan))]))
        r["com"].append(_vec(info, "com", 3))
        r["com_vel"].append(_vec(info, "com_vel", 3))
        r["zmp"].append(_vec(info, "zmp", 2))
        r["base_rpy"].append(_vec(info, "base_rpy", 3))
        pf = info.get("push_force")
        r["push_force"].append(np.zeros(3) if pf is None else _vec(info, "push_force", 3))
        yaw = [
            _vec(info, k + "_true" if k + "_true" in info else k, 6)[5]
            for k in ("foot_wrench_right", "foot_wrench_left")
        ]
        r["foot_yaw_torque"].append(np.array(yaw))
        if self._site_ids is not None:
            xpos = self.env.unwrapped.data.site_xpos
            r["sole_pos"].append(np.concatenate([xpos[i] for i in self._site_ids]))
        else:
            r["sole_pos"].append(np.full(6, math.nan))
        r["reward"].append(np.array([reward]))

    def arrays(self) -> dict[str, np.ndarray]:
        out = {}
        for k, v in self.rows.items():
            a = np.array(v) if v else np.zeros((0, 1))
            if a.ndim == 2 and a.shape[1] == 1:
                a = a[:, 0]
            if k in ("foot_yaw_torque",) and a.ndim == 2:
                a = a.reshape(-1, 2)
            if k == "sole_pos" and a.ndim == 2:
                a = a.reshape(-1, 2, 3)
            out[k] = a
        return out


def _copy_diagnostics(policy: Any) -> dict[str, Any] | None:
    fn = getattr(policy, "diagnostics", None)
    if not callable(fn):
        return None
    try:
        d = fn(0)
    except Exception:  # noqa: BLE001 - diagnostics are optional extras
        return None
    out: dict[str, Any] = {}
    for k, v in d.items():
        out[k] = np.array(v, copy=True) if isinstance(v, np.ndarray) else v
    return out


def run_episode(
    env: Any,
    policy: SupportsPredict,
    seed: int,
    *,
    record: bool = False,
    max_steps: int | None = None,
    step_callback: Callable[[Any, Mapping[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run one episode and return its row (see the module docstring).

    Args:
        env: A ``BipedWBC-v0`` env (any wrapper stack).
        policy: Object with SB3's ``predict``; called as
            ``predict(obs[None], state, episode_start=np.array([first]), deterministic=True)``.
        seed: Seed of ``env.reset``.
        record: Also return the per-step ``trace`` and the policy's ``diagnostics``.
        max_steps: Stop after this many steps (``None``: until terminated/truncated).
        step_callback: Called as ``step_callback(env, info)`` after every step
            (e.g. to render frames).
    """
    t_wall = time.perf_counter()
    obs, info = env.reset(seed=int(seed))
    rec = _TraceRecorder(env) if record else None
    state: Any = None
    first = True
    total = 0.0
    n = 0
    metrics: Mapping[str, Any] = {}
    while True:
        action, state = policy.predict(
            np.asarray(obs)[None], state, episode_start=np.array([first]), deterministic=True
        )
        first = False
        obs, reward, terminated, truncated, info = env.step(_as_action(action))
        total += float(reward)
        n += 1
        if rec is not None:
            rec.add(info, float(reward))
        if step_callback is not None:
            step_callback(env, info)
        if terminated or truncated:
            metrics = info.get("episode_metrics", {}) or {}
            break
        if max_steps is not None and n >= max_steps:
            metrics = info.get("episode_metrics", {}) or {}
            break
    row: dict[str, Any] = {
        "episode": 0,
        "seed": int(seed),
        "n_steps": n,
        "sim_time_s": float(info.get("sim_time", n * float(getattr(env.unwrapped, "dt", 0.001)))),
        "wall_s": time.perf_counter() - t_wall,
        "return": total,
        "terminated": bool(terminated),
    }
    for k, v in metrics.items():
        row.setdefault(k, v)
    cmd = getattr(getattr(env.unwrapped, "scenario", None), "command", None)
    if cmd is not None:
        row["planned_steps"] = int(cmd.n_steps)
        row["step_period_s"] = float(cmd.step_period_s)
        row["planned_distance_m"] = float(cmd.n_steps * cmd.step_length_m)
    diag = _copy_diagnostics(policy)
    if diag is not None:
        counters = (
            "n_qp_failures",
            "n_mpc_failures",
            "n_step_adjustments",
            "n_base_relax",
            "n_uneven",
        )
        for k in (*counters, "n_ticks"):
            if k in diag:
                row[k] = int(diag[k])
        if "timing_s_per_tick" in diag:
            row["timing_us_per_tick"] = {k: 1e6 * v for k, v in diag["timing_s_per_tick"].items()}
    if rec is not None:
        row["trace"] = rec.arrays()
        if diag is not None:
            row["diagnostics"] = diag
    return row


def make_env(scenario: Any = None, **kwargs: Any) -> Any:
    """``gymnasium.make("BipedWBC-v0", scenario=scenario, **kwargs)`` (registers the env)."""
    import gymnasium as gym

    import biped_gym  # noqa: F401 - registers BipedWBC-v0

    return gym.make("biped_gym:BipedWBC-v0", scenario=scenario, **kwargs)


def evaluate(
    policy: str | os.PathLike | SupportsPredict | None,
    scenario: Any = None,
    episodes: int = 1,
    seed: int = 0,
    *,
    record: bool = False,
    max_steps: int | None = None,
    progress: bool = False,
    env_kwargs: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Evaluate a policy on one scenario for several episodes.

    Episode ``i`` is reset with seed ``seed + i``, so results are deterministic
    per seed (randomized scenarios draw from the env's ``np_random``).

    Args:
        policy: An object with SB3's ``predict``, or a spec for :func:`make_policy`
            (``"wbc"``, ``"zero"``, a path to an SB3 ``.zip``).
        scenario: Scenario name, YAML path or mapping (see ``biped_gym.envs.scenario``).
        episodes: Number of episodes (>= 1).
        seed: Seed of the first episode.
        record: Keep per-step traces and policy diagnostics in the rows.
        max_steps: Cap on steps per episode (``None``: the scenario's duration).
        progress: Show a tqdm progress bar over episodes.
        env_kwargs: Extra keyword arguments of ``gymnasium.make``.

    Returns:
        One row (``dict``) per episode: scenario, policy, episode, seed, n_steps,
        sim_time_s [s], wall_s [s], return, and ``info["episode_metrics"]``.

    Raises:
        ValueError: Bad ``episodes``/``seed``, unknown policy or invalid scenario.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ConfigError(f"episodes must be an integer >= 1, got {episodes!r}", key="episodes")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be an integer >= 0, got {seed!r}", key="seed")
    if max_steps is not None and (not isinstance(max_steps, (int, np.integer)) or max_steps < 1):
        raise ConfigError(
            f"max_steps must be None or an integer >= 1, got {max_steps!r}",
            key="max_steps",
        )
    pol = make_policy(policy)
    env = make_env(scenario, **dict(env_kwargs or {}))
    rows: list[dict[str, Any]] = []
    it: Iterable[int] = range(int(episodes))
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(it, desc=scenario_label(scenario), unit="ep")
    try:
        for i in it:
            row = run_episode(env, pol, int(seed) + i, record=record, max_steps=max_steps)
            row["episode"] = i
            row = {"scenario": scenario_label(scenario), "policy": policy_label(policy), **row}
            rows.append(row)
    finally:
        env.close()
    return rows


# --------------------------------------------------------------------------- head-to-head

#: Fraction of the planned walking distance a successful episode must cover.
SUCCESS_DISTANCE_FRACTION: float = 0.9


def episode_success(row: Mapping[str, Any]) -> bool:
    """Success of one episode: no fall, and >= 90 % of the planned distance walked."""
    planned = float(row.get("planned_distance_m", 0.0) or 0.0)
    dist = float(row.get("distance_m", math.nan))
    return bool(row.get("survived")) and (
        planned <= 0.0 or dist >= SUCCESS_DISTANCE_FRACTION * planned
    )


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


def summarize(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Success/survival counts and means of distance [m], max tilt [rad] and energy [J].

    ``energy_j`` is the env's ``episode_metrics["energy_j"]``: sum over control ticks of
    ``sum_j |tau_j * qdot_j| * dt`` (mechanical work of the 12 joint motors, no regeneration).
    """

    def mean(key: str) -> float:
        v = [float(r.get(key, math.nan)) for r in rows]
        v = [x for x in v if math.isfinite(x)]
        return float(np.mean(v)) if v else math.nan

    n = len(rows)
    succ = sum(episode_success(r) for r in rows)
    surv = sum(bool(r.get("survived")) for r in rows)
    return {
        "episodes": n,
        "success": succ,
        "success_rate": succ / n if n else math.nan,
        "survived": surv,
        "survival_rate": surv / n if n else math.nan,
        "distance_m": mean("distance_m"),
        "max_tilt_rad": mean("max_tilt_rad"),
        "energy_j": mean("energy_j"),
        "seeds": [int(r.get("seed", -1)) for r in rows],
    }


def _h2h_job(args: tuple[Any, Any, int]) -> dict[str, Any]:
    spec, scenario, seed = args
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    return evaluate(spec, scenario, episodes=1, seed=seed)[0]


def head_to_head(
    policies: Sequence[Any],
    scenarios: Sequence[Any],
    episodes: int = 50,
    seed: int = 0,
    *,
    workers: int = 1,
    progress: bool = True,
) -> dict[str, dict[str, dict[str, Any]]]:
    """Evaluate several policies on the same scenarios and seeds.

    Args:
        policies: Policy specs (``"wbc"``, agent ``.zip`` paths, objects); each is
            labelled by :func:`agent_kind` (a duplicate label gets its file name).
        scenarios: Scenario names/files/mappings.
        episodes: Episodes per scenario and policy; seeds ``seed .. seed+episodes-1``.
        seed: First seed.
        workers: Processes (string specs only; objects run in this process).
        progress: tqdm bar over episodes.

    Returns:
        ``{scenario label: {policy label: summarize(rows) + {"rows": rows}}}``.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ConfigError(f"episodes must be an integer >= 1, got {episodes!r}", key="episodes")
    labels: list[str] = []
    for p in policies:
        lab = agent_kind(p)
        if lab in labels or lab == "agent":
            lab = f"{lab} ({Path(os.fspath(p)).stem})" if isinstance(p, (str, os.PathLike)) else lab
        labels.append(lab)
    jobs = [
        (i, p, s, int(seed) + k)
        for s in scenarios
        for i, p in enumerate(policies)
        for k in range(int(episodes))
    ]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(jobs), desc="head-to-head", unit="ep")
    results: dict[tuple[str, int], list[dict[str, Any]]] = {}
    picklable = all(isinstance(p, (str, os.PathLike)) for p in policies)
    if workers > 1 and picklable and len(jobs) > 1:
        import multiprocessing as mp

        ctx = mp.get_context("fork" if os.name != "nt" else "spawn")
        with ctx.Pool(min(workers, len(jobs))) as pool:
            outs = pool.imap(_h2h_job, [(p, s, sd) for _, p, s, sd in jobs])
            for (i, _, s, _), row in zip(jobs, outs, strict=True):
                results.setdefault((scenario_label(s), i), []).append(row)
                if bar is not None:
                    bar.update(1)
    else:
        built = [make_policy(p) for p in policies]
        for i, _, s, sd in jobs:
            row = evaluate(built[i], s, episodes=1, seed=sd)[0]
            results.setdefault((scenario_label(s), i), []).append(row)
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for s in scenarios:
        sl = scenario_label(s)
        for i, lab in enumerate(labels):
            rows = results.get((sl, i), [])
            for r in rows:
                r["policy"] = lab
            out.setdefault(sl, {})[lab] = {**summarize(rows), "rows": rows}
    return out


def format_head_to_head(res: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> str:
    """Markdown table of :func:`head_to_head`: one line per scenario and policy."""
    head = (
        "| scenario | policy | episodes | success | survived | distance [m] "
        "| max tilt [rad] | energy [J] |"
    )
    lines = [head, "|---|---|---:|---:|---:|---:|---:|---:|"]
    for sl, per in res.items():
        for lab, s in per.items():
            n = s["episodes"]
            lines.append(
                f"| {sl} | {lab} | {n} | {s['success']}/{n} ({100 * s['success_rate']:.0f} %) "
                f"| {s['survived']}/{n} | {s['distance_m']:.2f} | {s['max_tilt_rad']:.3f} "
                f"| {s['energy_j']:.0f} |"
            )
    return "\n".join(lines)


# --------------------------------------------------------------------------- result files


def _flat_scalars(row: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in row.items():
        if k in ("trace", "diagnostics"):
            continue
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flat_scalars(v, prefix=f"{key}."))
        elif isinstance(v, (list, tuple, np.ndarray)):
            out[key] = json.dumps(_jsonable(v))
        else:
            out[key] = _jsonable(v)
    return out


def rows_for_json(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows without traces/diagnostics, converted to plain JSON types (NaN -> null)."""
    return [
        _jsonable({k: v for k, v in r.items() if k not in ("trace", "diagnostics")}) for r in rows
    ]


def write_results(rows: Sequence[Mapping[str, Any]], out_dir: str | os.PathLike) -> dict[str, Path]:
    """Write ``results.json`` and ``results.csv`` (one line per episode) to ``out_dir``.

    Nested metrics are flattened with dotted names in the CSV; lists (e.g.
    ``pushes``) are stored as JSON text. Returns ``{"json": path, "csv": path}``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jpath = out / "results.json"
    jpath.write_text(json.dumps(rows_for_json(rows), indent=2))
    flat = [_flat_scalars(r) for r in rows]
    cols: list[str] = []
    for key in ROW_META_KEYS:
        if any(key in f for f in flat):
            cols.append(key)
    for f in flat:
        for k in f:
            if k not in cols:
                cols.append(k)
    cpath = out / "results.csv"
    with cpath.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for f in flat:
            w.writerow({k: ("" if f.get(k) is None else f.get(k)) for k in cols})
    return {"json": jpath, "csv": cpath}


__all__ = [
    "AGENT_ALGOS",
    "POLICY_NAMES",
    "SUCCESS_DISTANCE_FRACTION",
    "agent_kind",
    "episode_success",
    "format_head_to_head",
    "head_to_head",
    "summarize",
    "TRACE_KEYS",
    "SupportsPredict",
    "ZeroPolicy",
    "evaluate",
    "make_env",
    "load_agent_policy",
    "make_policy",
    "read_agent_meta",
    "residual_meta_path",
    "vecnormalize_path",
    "rows_for_json",
    "run_episode",
    "write_results",
]
