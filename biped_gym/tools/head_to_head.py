"""Head-to-head: several policies on the same scenarios and seeds, summarized."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from biped_gym.errors import ConfigError
from biped_gym.tools.parallel import check_backend, parallel_map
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


def _h2h_job(args: tuple[Any, Any, int, str]) -> dict[str, Any]:
    spec, scenario, seed, label = args
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    return {**evaluate(spec, scenario, episodes=1, seed=seed)[0], "policy": label}


def row_key(row: Mapping[str, Any]) -> tuple[str, str, int]:
    """An episode's key: (scenario label, policy label, seed)."""
    return (str(row["scenario"]), str(row["policy"]), int(row["seed"]))


def policy_labels(policies: Sequence[Any]) -> list[str]:
    """Each policy's table label (:func:`agent_kind`; a duplicate gets its file name)."""
    labels: list[str] = []
    for p in policies:
        lab = agent_kind(p)
        if lab in labels or lab == "agent":
            lab = f"{lab} ({Path(os.fspath(p)).stem})" if isinstance(p, (str, os.PathLike)) else lab
        labels.append(lab)
    return labels


def head_to_head(
    policies: Sequence[Any],
    scenarios: Sequence[Any],
    episodes: int = 50,
    seed: int = 0,
    *,
    workers: int = 1,
    progress: bool = True,
    done: Sequence[Mapping[str, Any]] = (),
    on_row: Callable[[dict[str, Any]], None] | None = None,
    backend: str = "process",
    address: str | None = None,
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
        done: Rows of finished episodes (``--resume``): those episodes are not run again.
        on_row: Called with each new row as it finishes (in this process), e.g. to log it.
        backend: ``"process"`` or ``"ray"`` (string specs only), see
            :func:`~biped_gym.tools.parallel.parallel_map`.
        address: The Ray cluster with ``backend="ray"`` (``None``: a local instance).

    Returns:
        ``{scenario label: {policy label: summarize(rows) + {"rows": rows}}}``.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ConfigError(f"episodes must be an integer >= 1, got {episodes!r}", key="episodes")
    labels = policy_labels(policies)
    kept = {row_key(r): dict(r) for r in done}
    jobs = [
        (i, p, s, int(seed) + k)
        for s in scenarios
        for i, p in enumerate(policies)
        for k in range(int(episodes))
        if (scenario_label(s), labels[i], int(seed) + k) not in kept
    ]
    check_backend(backend, address)
    picklable = all(isinstance(p, (str, os.PathLike)) for p in policies)
    # each worker builds its policies from the specs
    if (workers > 1 or backend == "ray") and picklable:
        ep_rows = parallel_map(
            _h2h_job,
            [(p, s, sd, labels[i]) for i, p, s, sd in jobs],
            workers=workers,
            progress=progress,
            desc="head-to-head",
            unit="ep",
            on_result=on_row,
            backend=backend,
            address=address,
        )
    else:  # in this process, each policy built once
        built = [make_policy(p) for p in policies]
        ep_rows = parallel_map(
            lambda job: {**evaluate(built[job[0]], job[2], episodes=1, seed=job[3])[0],
                         "policy": labels[job[0]]},  # fmt: skip
            jobs,
            progress=progress,
            desc="head-to-head",
            unit="ep",
            on_result=on_row,
        )
    results: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in [*kept.values(), *ep_rows]:
        results.setdefault((str(row["scenario"]), str(row["policy"])), []).append(row)
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for s in scenarios:
        sl = scenario_label(s)
        for lab in labels:
            rows = sorted(results.get((sl, lab), []), key=lambda r: int(r["seed"]))
            out.setdefault(sl, {})[lab] = {**summarize(rows), "rows": rows}
    return out


def mcnemar_exact_p(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value of ``b`` and ``c`` discordant pairs: the binomial
    test of ``min(b, c)`` successes in ``b + c`` trials at 1/2 (1.0 when there are none)."""
    n = int(b) + int(c)
    if n == 0:
        return 1.0
    k = min(int(b), int(c))
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def paired_success(
    base_rows: Sequence[Mapping[str, Any]], rows: Sequence[Mapping[str, Any]]
) -> dict[str, Any]:
    """Success paired by seed: ``both``, ``only_base``, ``only_other``, ``neither`` (seeds
    in both lists only) and the exact McNemar p of the discordant pairs."""
    a = {int(r["seed"]): episode_success(r) for r in base_rows}
    b = {int(r["seed"]): episode_success(r) for r in rows}
    seeds = sorted(set(a) & set(b))
    n11 = sum(a[s] and b[s] for s in seeds)
    n10 = sum(a[s] and not b[s] for s in seeds)
    n01 = sum(b[s] and not a[s] for s in seeds)
    return {
        "pairs": len(seeds),
        "both": n11,
        "only_base": n10,
        "only_other": n01,
        "neither": len(seeds) - n11 - n10 - n01,
        "mcnemar_p": mcnemar_exact_p(n10, n01),
    }


def format_paired(
    res: Mapping[str, Mapping[str, Mapping[str, Any]]],
    pair_with: Mapping[str, str] | None = None,
) -> str:
    """Each policy against its base, paired by seed: ``pair_with[label]`` (a label of the
    same scenario), by default the scenario's first policy (WBC alone)."""
    lines = []
    for sl, per in res.items():
        labs = list(per)
        if len(labs) < 2:
            continue
        for lab in labs[1:]:
            base = (pair_with or {}).get(lab, labs[0])
            p = paired_success(per[base]["rows"], per[lab]["rows"])
            lines.append(
                f"{sl}: {lab} vs {base}, {p['pairs']} pairs: both {p['both']}, only {base} "
                f"{p['only_base']}, only {lab} {p['only_other']}, neither {p['neither']}; "
                f"exact McNemar p = {p['mcnemar_p']:.3g}"
            )
    return "\n".join(lines)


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


__all__ = [
    "format_head_to_head",
    "format_paired",
    "head_to_head",
    "mcnemar_exact_p",
    "paired_success",
    "policy_labels",
    "row_key",
    "summarize",
]
