"""Head-to-head: several policies on the same scenarios and seeds, summarized."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from biped_gym.errors import ConfigError
from biped_gym.tools.parallel import parallel_map
from biped_gym.tools.policy_spec import agent_kind, make_policy
from biped_gym.tools.rollout import episode_success, evaluate, scenario_label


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
    picklable = all(isinstance(p, (str, os.PathLike)) for p in policies)
    if workers > 1 and picklable:  # each worker builds its policies from the specs
        ep_rows = parallel_map(
            _h2h_job,
            [(p, s, sd) for _, p, s, sd in jobs],
            workers=workers,
            progress=progress,
            desc="head-to-head",
            unit="ep",
        )
    else:  # in this process, each policy built once
        built = [make_policy(p) for p in policies]
        ep_rows = parallel_map(
            lambda job: evaluate(built[job[0]], job[2], episodes=1, seed=job[3])[0],
            jobs,
            progress=progress,
            desc="head-to-head",
            unit="ep",
        )
    results: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for (i, _, s, _), row in zip(jobs, ep_rows, strict=True):
        results.setdefault((scenario_label(s), i), []).append(row)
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


__all__ = ["format_head_to_head", "head_to_head", "summarize"]
