"""Robustness sweep: success rate of a policy on a randomized scenario, failures by cause.

:func:`run_sweep` runs episodes with seeds ``seed .. seed + episodes - 1`` of a
scenario whose values are drawn at each reset (default ``randomized``: pushes,
terrain kind and parameters, friction, model error, sensor noise; see
``biped_gym/configs/scenarios/randomized.yaml``). Every episode gets a fresh environment,
so an episode depends only on its seed (and the policy), not on the worker that
ran it or on the number of workers.

What was drawn is read from the environment itself after the episode:
``env.unwrapped.scenario`` is the concrete :class:`~biped_gym.envs.scenario.ScenarioInstance`
the env sampled at ``reset(seed=...)`` (the env's ``episode_metrics`` report only
the scenario name, terrain kind and friction). Each record holds the command, the
terrain kind and parameters, the pushes (start, duration, force, impulse), the
friction, the model-error bounds and the sensor preset.

Success is :func:`biped_gym.tools.evaluate.episode_success`: no fall and ≥ 90 % of the
planned distance walked. A failure's *cause* is the env's ``fall_reason``
(``base_height``, ``tilt``, ``non_foot_contact`` — the geom that touched is kept
in ``fall_detail`` — or ``sim_unstable``), or ``short_distance`` when the robot
did not fall but walked less than 90 % of the plan. A fall whose time lies within
:data:`PUSH_ATTRIBUTION_S` after a push onset is also flagged ``after_push``.

Example:
    >>> from biped_gym.tools.robustness import run_sweep, summarize_sweep
    >>> records = run_sweep("wbc", "randomized", episodes=100, workers=2)
    >>> summarize_sweep(records)["success_rate"]
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from biped_gym.envs.sensors import PAPER_SENSORS, SensorConfig
from biped_gym.errors import ConfigError
from biped_gym.tools.outputs import atomic_write_text
from biped_gym.tools.parallel import check_backend, parallel_map
from biped_gym.tools.policy_spec import cached_policy, policy_spec_label
from biped_gym.tools.provenance import code_version
from biped_gym.tools.results import jsonable, table_lines
from biped_gym.tools.rollout import (
    CONTROLLER_COUNTERS,
    episode_success,
    make_env,
    run_episode,
    scenario_label,
    walked_distance,
)

#: A fall this long [s] after a push onset is flagged ``after_push``.
PUSH_ATTRIBUTION_S: float = 1.0
#: Horizontal push impulse bins [N·s] of the breakdown (upper edges; last is open).
IMPULSE_BINS_NS: tuple[float, ...] = (10.0, 20.0)
#: Friction bins of the breakdown (upper edges; last is open).
FRICTION_BINS: tuple[float, ...] = (0.5, 0.75)
#: Failure causes, in the order of the tables.
CAUSES: tuple[str, ...] = (
    "base_height",
    "tilt",
    "non_foot_contact",
    "sim_unstable",
    "short_distance",
)


def sensors_kind(cfg: SensorConfig) -> str:
    """``"ideal"``, ``"paper"`` or ``"paper+noise"`` (any other setting) for a sensor config."""
    if cfg.is_ideal:
        return "ideal"
    if cfg == SensorConfig(**PAPER_SENSORS):
        return "paper"
    return "paper+noise" if cfg.ft_lag_s == PAPER_SENSORS["ft_lag_s"] else "custom"


def drawn_scenario(inst: Any) -> dict[str, Any]:
    """JSON-ready summary of a drawn :class:`ScenarioInstance` (units in the key names)."""
    cmd = inst.command
    terrain = {f.name: getattr(inst.terrain, f.name) for f in fields(inst.terrain)}
    pushes = []
    for p in inst.pushes:
        imp = p.impulse_ns
        pushes.append(
            {
                "t_s": float(p.t_s),
                "duration_s": float(p.duration_s),
                "force_n": [float(x) for x in p.force_n],
                "impulse_ns": [float(x) for x in imp],
                "horizontal_impulse_ns": float(math.hypot(imp[0], imp[1])),
                "body": p.body,
            }
        )
    return {
        "speed_kmh": float(cmd.speed_kmh),
        "step_period_s": float(cmd.step_period_s),
        "double_support_ratio": float(cmd.double_support_ratio),
        "n_steps": int(cmd.n_steps),
        "duration_s": float(inst.duration_s),
        "terrain": inst.terrain.kind,
        "terrain_params": terrain,
        "pushes": pushes,
        "n_pushes": len(pushes),
        "max_push_impulse_ns": max((p["horizontal_impulse_ns"] for p in pushes), default=0.0),
        "friction": float(inst.friction),
        "mass_pct": float(inst.model_error.mass_pct),
        "inertia_pct": float(inst.model_error.inertia_pct),
        "sensors": sensors_kind(inst.sensors),
        "sensor_config": asdict(inst.sensors),
    }


def failure_cause(row: Mapping[str, Any]) -> str | None:
    """``None`` for a success, else one of :data:`CAUSES` (see the module docstring)."""
    if episode_success(row):
        return None
    reason = row.get("fall_reason")
    if not row.get("survived") and reason:
        reason = str(reason)
        return "non_foot_contact" if reason.startswith("non_foot_contact") else reason
    return "short_distance"


def run_one(policy: Any, scenario: Any, seed: int) -> dict[str, Any]:
    """One episode of ``scenario`` with reset seed ``seed``, in a fresh env.

    Returns:
        A record: ``seed``, ``success``, ``cause``, ``fall_reason``, ``fall_detail``,
        ``after_push``, ``sim_time_s``, ``distance_m`` (the CoM's travel),
        ``feet_distance_m`` (the soles', :func:`~biped_gym.tools.rollout.walked_distance`),
        ``planned_distance_m``, ``max_tilt_rad``, ``wall_s``, ``counters`` (the controller's
        episode counters, :data:`~biped_gym.tools.rollout.CONTROLLER_COUNTERS`, those it
        reports) and ``drawn`` (:func:`drawn_scenario`).
    """
    pol = cached_policy(policy)
    env = make_env(scenario)
    try:
        row = run_episode(env, pol, int(seed))
        drawn = drawn_scenario(env.unwrapped.scenario)
    finally:
        env.close()
    cause = failure_cause(row)
    t_end = float(row.get("sim_time_s", math.nan))
    after_push = bool(
        cause is not None
        and not row.get("survived")
        and any(0.0 <= t_end - p["t_s"] <= PUSH_ATTRIBUTION_S for p in drawn["pushes"])
    )
    reason = row.get("fall_reason")
    return {
        "seed": int(seed),
        "success": cause is None,
        "cause": cause,
        "fall_reason": reason,
        "fall_detail": reason.split(":", 1)[1] if reason and ":" in str(reason) else None,
        "after_push": after_push,
        "sim_time_s": t_end,
        "distance_m": float(row.get("distance_m", math.nan)),
        "feet_distance_m": walked_distance(row),
        "planned_distance_m": float(row.get("planned_distance_m", math.nan)),
        "max_tilt_rad": float(row.get("max_tilt_rad", math.nan)),
        "wall_s": float(row.get("wall_s", math.nan)),
        "counters": {k: int(row[k]) for k in CONTROLLER_COUNTERS if k in row},
        "drawn": drawn,
    }


def _job(args: tuple[Any, Any, int]) -> dict[str, Any]:
    return run_one(*args)


def run_sweep(
    policy: Any = "wbc",
    scenario: Any = "randomized",
    episodes: int = 100,
    seed: int = 0,
    *,
    workers: int = 2,
    progress: bool = True,
    skip: Iterable[int] = (),
    on_record: Callable[[dict[str, Any]], None] | None = None,
    backend: str = "process",
    address: str | None = None,
) -> list[dict[str, Any]]:
    """Run ``episodes`` seeded episodes; records sorted by seed (see :func:`run_one`);
    seeds in ``skip`` are not run, ``on_record`` sees each record as it finishes.

    Args:
        policy: ``"wbc"``, ``"zero"``, an SB3 ``.zip`` path, a ``WBCPolicy`` config
            mapping, or an object with ``predict`` (then run in this process).
        scenario: Scenario name, YAML path or mapping (normally a randomized one).
        episodes: Number of episodes (≥ 1); seeds ``seed .. seed + episodes - 1``.
        seed: First seed (≥ 0).
        workers: Worker processes (≥ 1); results do not depend on it.
        progress: Show a tqdm bar.
        backend: ``"process"`` or ``"ray"`` (see :func:`~biped_gym.tools.parallel.parallel_map`);
            a policy object runs in this process whatever the backend.
        address: The Ray cluster with ``backend="ray"`` (``None``: a local instance).

    Raises:
        ValueError: Bad ``episodes``, ``seed``, ``workers``, ``backend`` or ``address``, or
            an invalid scenario.
    """
    for name, v, lo in (("episodes", episodes, 1), ("seed", seed, 0), ("workers", workers, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ConfigError(f"{name} must be an integer >= {lo}, got {v!r}", key=name)
    from biped_gym.envs.scenario import load_scenario

    check_backend(backend, address)
    load_scenario(scenario)  # validate before starting workers
    done = set(skip)
    args = [(policy, scenario, s) for s in range(seed, seed + episodes) if s not in done]
    picklable = isinstance(policy, (str, os.PathLike, Mapping))
    out = parallel_map(
        _job,
        args,
        workers=workers if picklable else 1,
        progress=progress,
        desc=f"robustness {scenario_label(scenario)}",
        unit="ep",
        on_result=on_record,
        backend=backend if picklable else "process",
        address=address if picklable else None,
    )
    out.sort(key=lambda r: r["seed"])
    return out


def _bin(value: float, edges: Sequence[float], unit: str = "") -> tuple[int, str]:
    """``(bin index, label)`` of ``value`` for the upper bin ``edges``."""
    lo = None
    for i, e in enumerate(edges):
        if value < e:
            return i + 1, (f"< {e:g}{unit}" if lo is None else f"{lo:g}–{e:g}{unit}")
        lo = e
    return len(edges) + 1, f"≥ {edges[-1]:g}{unit}"


def _groups(records: Sequence[Mapping[str, Any]]) -> dict[str, dict[tuple[int, str], list]]:
    """Records grouped by each drawn factor: ``{factor: {(rank, value): [records]}}``."""
    g: dict[str, dict[tuple[int, str], list]] = {
        "terrain": {},
        "pushes": {},
        "push_impulse": {},
        "friction": {},
        "sensors": {},
        "model_error": {},
    }
    for r in records:
        d = r["drawn"]
        imp = d["max_push_impulse_ns"]
        fr = _bin(d["friction"], FRICTION_BINS)
        keys = {
            "terrain": (0, d["terrain"]),
            "pushes": (0, str(d["n_pushes"])),
            "push_impulse": (0, "none")
            if d["n_pushes"] == 0
            else _bin(imp, IMPULSE_BINS_NS, " N·s"),
            "friction": (fr[0], "μ " + fr[1]),
            "sensors": (0, d["sensors"]),
            "model_error": _bin(max(d["mass_pct"], d["inertia_pct"]), (5.0, 10.0), " %"),
        }
        for k, v in keys.items():
            g[k].setdefault(v, []).append(r)
    return g


def summarize_sweep(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Success rate, failures by cause, and success by each drawn factor.

    Returns:
        ``episodes``, ``success``, ``success_rate``, ``failures``, ``failure_causes``
        (``{cause: count}``, causes that occurred, in :data:`CAUSES` order),
        ``after_push`` (falls within :data:`PUSH_ATTRIBUTION_S` of a push onset),
        ``by`` (``{factor: {value: {episodes, success, success_rate, causes}}}``) and
        ``failed_seeds``.
    """
    if not records:
        raise ConfigError("records: empty sweep")
    n = len(records)
    succ = sum(1 for r in records if r["success"])
    causes: dict[str, int] = {}
    for c in CAUSES:
        k = sum(1 for r in records if r["cause"] == c)
        if k:
            causes[c] = k
    for r in records:  # any cause not in CAUSES (a new fall reason of the env)
        c = r["cause"]
        if c is not None and c not in causes:
            causes[c] = sum(1 for x in records if x["cause"] == c)
    by: dict[str, dict[str, Any]] = {}
    for factor, groups in _groups(records).items():
        by[factor] = {}
        for rank_value in sorted(groups):
            rs = groups[rank_value]
            value = rank_value[1]
            s = sum(1 for r in rs if r["success"])
            cs: dict[str, int] = {}
            for r in rs:
                if r["cause"] is not None:
                    cs[r["cause"]] = cs.get(r["cause"], 0) + 1
            by[factor][value] = {
                "episodes": len(rs),
                "success": s,
                "success_rate": s / len(rs),
                "causes": cs,
            }
    return {
        "episodes": n,
        "success": succ,
        "success_rate": succ / n,
        "failures": n - succ,
        "failure_causes": causes,
        "after_push": sum(1 for r in records if r.get("after_push")),
        "by": by,
        "failed_seeds": [r["seed"] for r in records if not r["success"]],
        "non_foot_contact_geoms": sorted(
            {r["fall_detail"] for r in records if r.get("fall_detail")}
        ),
    }


def format_sweep_table(summary: Mapping[str, Any], markdown: bool = False) -> str:
    """Success by drawn factor (rows) with failures by cause (columns)."""
    causes = list(summary["failure_causes"])
    head = ["factor", "value", "episodes", "success", "rate", *causes]
    body = [
        [
            "all",
            "",
            str(summary["episodes"]),
            str(summary["success"]),
            f"{100 * summary['success_rate']:.0f} %",
            *[str(summary["failure_causes"][c]) for c in causes],
        ]
    ]
    for factor, groups in summary["by"].items():
        for value, g in groups.items():
            body.append(
                [
                    factor,
                    value,
                    str(g["episodes"]),
                    str(g["success"]),
                    f"{100 * g['success_rate']:.0f} %",
                    *[str(g["causes"].get(c, 0)) for c in causes],
                ]
            )
    lines = table_lines(head, body, markdown)
    if markdown:
        return "\n".join(lines)
    falls = summary["failures"] - summary["failure_causes"].get("short_distance", 0)
    lines.append(
        f"success = no fall and ≥ 90 % of the planned distance; {summary['after_push']} of "
        f"the {falls} falls came ≤ {PUSH_ATTRIBUTION_S:g} s after a push onset"
    )
    return "\n".join(lines)


#: Columns of the per-episode CSV.
CSV_COLUMNS: tuple[str, ...] = (
    "seed",
    "success",
    "cause",
    "fall_reason",
    "after_push",
    "sim_time_s",
    "distance_m",
    "planned_distance_m",
    "max_tilt_rad",
    "terrain",
    "n_pushes",
    "max_push_impulse_ns",
    "friction",
    "mass_pct",
    "inertia_pct",
    "sensors",
    "speed_kmh",
    "step_period_s",
    "n_steps",
    "wall_s",
)


def write_sweep(
    records: Sequence[Mapping[str, Any]],
    out: str | os.PathLike,
    *,
    meta: Mapping[str, Any] | None = None,
    plot: bool = True,
) -> dict[str, Path]:
    """Write ``robustness.json`` (meta, summary, records), ``robustness.csv``,
    ``robustness.md`` and ``robustness.png`` to ``out``; returns the paths."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    summary = summarize_sweep(records)
    paths = {
        "json": folder / "robustness.json",
        "csv": folder / "robustness.csv",
        "md": folder / "robustness.md",
    }
    doc = {"meta": dict(meta or {}), "summary": summary, "records": list(records)}
    atomic_write_text(paths["json"], json.dumps(jsonable(doc), indent=2, allow_nan=False))
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(CSV_COLUMNS)
    for r in records:
        flat = {**r["drawn"], **{k: v for k, v in r.items() if k != "drawn"}}
        w.writerow(["" if flat.get(k) is None else flat[k] for k in CSV_COLUMNS])
    atomic_write_text(paths["csv"], buf.getvalue())
    atomic_write_text(paths["md"], format_sweep_table(summary, markdown=True) + "\n")
    if plot:
        from biped_gym.tools.plots import plot_robustness

        paths["png"] = plot_robustness(summary, folder / "robustness.png")
    return paths


def sweep_and_write(
    policy: Any = "wbc",
    scenario: Any = "randomized",
    episodes: int = 100,
    seed: int = 0,
    *,
    out: str | os.PathLike = "reports/robustness",
    workers: int = 2,
    progress: bool = True,
    plot: bool = True,
    resume: bool = False,
    backend: str = "process",
    address: str | None = None,
) -> tuple[dict[str, Any], dict[str, Path]]:
    """:func:`run_sweep` + :func:`write_sweep`; returns ``(summary, paths)``. Each record is
    appended to ``out/episodes.jsonl`` as it finishes; ``resume`` keeps those of an
    interrupted sweep (same settings) and runs the rest. ``backend``/``address``: see
    :func:`run_sweep`."""
    from biped_gym.tools.outputs import EPISODES_FILE, EpisodeLog, check_resume

    t0 = time.perf_counter()
    check_backend(backend, address)
    run = {"policy": str(policy_spec_label(policy)), "scenario": str(scenario_label(scenario)),
           "episodes": episodes, "seed": seed}  # fmt: skip
    kept = check_resume(Path(out), run, resume)
    with EpisodeLog(Path(out) / EPISODES_FILE) as log:
        new = run_sweep(
            policy, scenario, episodes, seed, workers=workers, progress=progress,
            skip=[r["seed"] for r in kept],
            on_record=lambda r: log.append(jsonable(r, keep_nonfinite=True)),
            backend=backend, address=address,
        )  # fmt: skip
    records = sorted(kept + new, key=lambda r: r["seed"])
    wall = time.perf_counter() - t0
    meta = {
        "policy": policy_spec_label(policy),
        "code": code_version(),
        "scenario": scenario_label(scenario),
        "episodes": episodes,
        "seeds": [seed, seed + episodes - 1],
        "workers": workers,
        "backend": backend,
        "wall_s": wall,
    }
    paths = write_sweep(records, out, meta=meta, plot=plot)
    return summarize_sweep(records), paths


__all__ = [
    "CAUSES",
    "drawn_scenario",
    "failure_cause",
    "format_sweep_table",
    "run_one",
    "run_sweep",
    "sensors_kind",
    "summarize_sweep",
    "sweep_and_write",
    "write_sweep",
]
