"""What the ``biped-gym`` sub-commands do, as functions (:mod:`biped_gym.tools.cli` parses).

Each ``run_*`` function takes plain arguments, prints its table and writes its report.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from biped_gym.errors import ConfigError
from biped_gym.tools.outputs import atomic_write_text
from biped_gym.tools.bench import run_bench  # biped-gym bench: the harness itself


# --------------------------------------------------------------------------- evaluate


def _scenario_rows(
    rows: dict[str, list[dict[str, Any]]], covered: set[str]
) -> list[tuple[Any, Any]]:
    """Generic table rows for scenarios that no selected experiment fully covers."""
    from biped_gym.tools.experiments import Experiment, Outcome, default_experiments
    from biped_gym.tools.rollout import episode_success, walked_distance

    claims: dict[str, str] = {}
    for e in default_experiments():
        for r in e.runs:
            from biped_gym.tools.evaluate import scenario_label

            claims.setdefault(scenario_label(r.scenario), e.claim)
    out = []
    for label, rs in rows.items():
        if label in covered:
            continue
        surv = sum(bool(r.get("survived")) for r in rs)
        dist = [walked_distance(r) for r in rs]
        planned = float(rs[0].get("planned_distance_m", 0.0) or 0.0)
        walks = [episode_success(r, planned) for r in rs]
        tilt = max(float(r.get("max_tilt_rad", float("nan"))) for r in rs)
        measured = (
            f"{surv}/{len(rs)} survived; distance "
            + "/".join(f"{d:.2f}" for d in dist)
            + f" of {planned:.2f} m; max tilt {tilt:.3f} rad"
        )
        exp = Experiment(label, claims.get(label, "-"), "survived, ≥ 90 % of planned", (), None)  # type: ignore[arg-type]
        out.append((exp, Outcome(measured, all(walks), {"survived": surv, "distance_m": dist})))
    return out


def run_evaluate(
    scenarios: Sequence[str] = (),
    *,
    episodes: int = 1,
    seed: int = 0,
    out: str | os.PathLike = "reports/baseline",
    policy: Any = "wbc",
    experiments: Sequence[str] | None = None,
    workers: int = 2,
    plots: bool = True,
    progress: bool = True,
    stream: Any = None,
    overwrite: bool = False,
    resume: bool = False,
    backend: str = "process",
    address: str | None = None,
) -> dict[str, Any]:
    """The main job: run experiments/scenarios, print the table, write the report folder.

    Each finished episode is appended to ``OUT/episodes.jsonl`` at once, so Ctrl-C or a crash
    keeps it; ``resume`` skips the episodes found there (same settings only), ``overwrite``
    replaces an earlier report. The final files are written atomically.

    Args:
        scenarios: Scenario names/files; empty = every experiment of the paper.
        episodes: Episodes per scenario (seeds ``seed .. seed+episodes-1``; an
            experiment that needs more seeds keeps them).
        seed: First seed.
        out: Report folder (results.json/csv, experiments.json, table.md/txt, PNGs).
        policy: ``"wbc"``, ``"zero"``, an SB3 ``.zip`` path, or an object with ``predict``.
        experiments: Names (prefixes) of experiments to run; default all.
        workers: Parallel worker processes (a policy object runs in this process).
        plots: Write the PNG figures.
        progress: Show a progress bar.
        stream: Where to print the table (default stdout).
        overwrite: Replace the earlier report in ``out``.
        resume: Keep the finished episodes of an interrupted run in ``out``; run the rest.
        backend: ``"process"`` or ``"ray"`` (:func:`~biped_gym.tools.parallel.parallel_map`).
        address: The Ray cluster with ``backend="ray"`` (``None``: a local instance).

    Returns:
        ``{"table": str, "outcomes": [...], "rows": {...}, "files": [...], "wall_s": float}``.
    """
    from biped_gym.tools.evaluate import _jsonable, make_policy, scenario_label, write_results
    from biped_gym.tools.experiments import (
        fig3_simulation,
        format_table,
        jobs_for,
        measure_all,
        run_jobs,
        select_experiments,
        verdict,
    )

    from biped_gym.tools.outputs import (
        EPISODES_FILE,
        EpisodeLog,
        check_out_dir,
        check_resume,
        load_trace,
        save_trace,
    )
    from biped_gym.tools.parallel import check_backend
    from biped_gym.tools.results import jsonable

    t0 = time.perf_counter()
    stream = stream or sys.stdout
    outp = check_out_dir(out, overwrite=overwrite, resume=resume)  # before any episode
    check_backend(backend, address)
    if not isinstance(policy, (str, os.PathLike)) or os.fspath(policy) not in ("wbc", "zero"):
        make_policy(policy)  # validate early, with a clear message
    if scenarios:
        from biped_gym.envs.scenario import load_scenario

        for s in scenarios:
            load_scenario(s)  # raises ValueError naming the valid scenarios
        jobs = [(s, seed + i) for s in scenarios for i in range(episodes)]
        labels = {scenario_label(s) for s in scenarios}
        chosen = [
            e
            for e in select_experiments(experiments)
            if e.runs and all(scenario_label(r.scenario) in labels for r in e.runs)
        ]
    else:
        chosen = select_experiments(experiments)
        jobs = []
        for s, sd in jobs_for(chosen):
            n = max(1, episodes)
            for i in range(n):
                if (s, seed + sd + i) not in jobs:
                    jobs.append((s, seed + sd + i))
    run = {
        "policy": os.fspath(policy) if isinstance(policy, (str, os.PathLike)) else repr(policy),
        "scenarios": [str(s) for s in scenarios],
        "experiments": list(experiments) if experiments else None,
        "episodes": episodes,
        "seed": seed,
    }
    kept = check_resume(outp, run, resume)
    done = {(r["scenario"], r["seed"]) for r in kept}
    todo = [(s, sd) for s, sd in jobs if (scenario_label(s), sd) not in done]
    if kept:
        print(f"resuming: {len(kept)} finished episodes kept, {len(todo)} to run", file=stream)
    n_done = [len(kept)]
    with EpisodeLog(outp / EPISODES_FILE) as log:

        def on_row(label: str, row: dict[str, Any]) -> None:
            rec = {k: v for k, v in row.items() if k not in ("trace", "diagnostics")}
            if "trace" in row:  # the measures need it (and the diagnostics): kept beside the log
                rec.update(save_trace(outp, n_done[0], row["trace"], row.get("diagnostics")))
            log.append(jsonable({**rec, "scenario": label}, keep_nonfinite=True))
            n_done[0] += 1

        try:
            rows = (
                run_jobs(todo, policy, workers=workers, progress=progress, on_row=on_row,
                         backend=backend, address=address)
                if todo
                else {}
            )
        except KeyboardInterrupt:
            print(f"interrupted: {n_done[0]} finished episodes kept in {log.path}; "
                  "run again with --resume to finish the rest", file=stream)  # fmt: skip
            raise
    for r in kept:  # the kept episodes beside the new ones, by seed
        if "trace_file" in r:
            r.update(load_trace(outp, r.pop("trace_file"), r.pop("diagnostics_meta", None)))
        rows.setdefault(r["scenario"], []).append(r)
    for rs in rows.values():
        rs.sort(key=lambda r: r["seed"])
        for i, r in enumerate(rs):  # numbered by seed, as run_jobs numbers them
            r["episode"] = i
    results = measure_all(chosen, rows)
    covered = {scenario_label(r.scenario) for e in chosen for r in e.runs}
    results += _scenario_rows(rows, covered)
    table = format_table(results)
    print(table, file=stream)
    all_rows = [r for rs in rows.values() for r in rs]
    files = list(write_results(all_rows, outp).values()) if all_rows else []
    exp_json = [
        {
            "experiment": e.name,
            "claim": e.claim,
            "criterion": e.criterion,
            "measured": o.measured,
            "verdict": verdict(o.passed),
            "values": o.values,
        }
        for e, o in results
    ]
    from biped_gym.tools.provenance import provenance

    atomic_write_text(outp / "experiments.json", json.dumps(_jsonable(exp_json), indent=2))
    atomic_write_text(outp / "provenance.json", json.dumps(provenance(), indent=2))
    atomic_write_text(outp / "table.md", format_table(results, markdown=True) + "\n")
    atomic_write_text(outp / "table.txt", table + "\n")
    files += [outp / x for x in ("experiments.json", "provenance.json", "table.md", "table.txt")]
    if plots:
        from biped_gym.tools.plots import plot_report

        fig3 = fig3_simulation() if any(e.figure == "fig3" for e in chosen) else None
        files += plot_report(rows, outp, fig3=fig3)
    wall = time.perf_counter() - t0
    print(f"report written to {outp}/ ({len(files)} files) in {wall:.0f} s", file=stream)
    return {"table": table, "outcomes": results, "rows": rows, "files": files, "wall_s": wall}


# --------------------------------------------------------------------------- head-to-head


def is_agent_zip(spec: Any) -> bool:
    """True for a path to an agent ``.zip`` saved by ``biped-gym train`` (with its sidecar),
    or to an RL Zoo run folder of ``BipedWBC-v0`` (``rl_zoo3.train``'s ``logs/ppo/BipedWBC-v0_1``)."""
    from biped_gym.tools.evaluate import residual_meta_path
    from biped_gym.tools.policy_spec import ZOO_ENV_ID

    if not isinstance(spec, (str, os.PathLike)):
        return False
    if Path(spec).is_dir():
        return (Path(spec) / ZOO_ENV_ID / "config.yml").is_file()
    if not os.fspath(spec).endswith(".zip"):
        return False
    return residual_meta_path(spec).is_file()


def agent_base_spec(meta: Mapping[str, Any] | None) -> str:
    """The policy spec of the base an agent was trained on (its sidecar's ``base_policy``):
    ``"wbc"``, a ``WBCPolicy`` config as JSON text, or ``"wbc"`` for pure RL (no base: it
    is compared with WBC alone)."""
    base = (meta or {}).get("base_policy")
    if base is None:
        return "wbc"
    if isinstance(base, Mapping):
        return json.dumps(dict(base), sort_keys=True)
    return str(base)


def run_head_to_head(
    agents: Sequence[str | os.PathLike],
    scenarios: Sequence[Any] = (),
    *,
    episodes: int = 50,
    seed: int = 0,
    out: str | os.PathLike = "reports/rl",
    workers: int = 1,
    progress: bool = True,
    stream: Any = None,
    overwrite: bool = False,
    resume: bool = False,
    backend: str = "process",
    address: str | None = None,
) -> dict[str, Any]:
    """Trained agents (residual / pure RL) against their bases on the same scenarios and
    seeds: WBC alone, the base each agent was trained on (its sidecar's ``base_policy``) and
    the agents; each agent is paired by seed with its base (pure RL with WBC alone), each
    other base with WBC alone.

    Prints and writes (``<out>/head_to_head.md`` / ``.json``, per-episode
    ``results.json``/``.csv``) one line per scenario and policy: success rate
    (no fall and >= 90 % of the planned distance), survival, mean distance [m],
    mean max tilt [rad] and mean energy [J] (``episode_metrics["energy_j"]``,
    sum of ``|tau * qdot| * dt``). Each finished episode is appended to
    ``<out>/episodes.jsonl`` at once (kept on Ctrl-C or a crash); ``resume`` skips those
    (same settings only), ``overwrite`` replaces an earlier report.

    Args:
        agents: Agent ``.zip`` files written by ``biped-gym train``.
        scenarios: Scenarios; empty = the first agent's held-out ``eval_scenario``.
        episodes: Episodes per scenario and policy (seeds ``seed ..``).
        seed: First seed (training never resets with seeds < 10000).
        out: Report folder.
        workers: Processes.
        progress: Progress bar.
        stream: Where to print (default stdout).
        overwrite: Replace an earlier report in ``out``.
        resume: Keep the finished episodes of an interrupted run in ``out``; run the rest.
        backend: ``"process"`` or ``"ray"`` (:func:`~biped_gym.tools.parallel.parallel_map`).
        address: The Ray cluster with ``backend="ray"`` (``None``: a local instance).
    """
    from biped_gym.tools.evaluate import (
        _jsonable,
        format_head_to_head,
        head_to_head,
        read_agent_meta,
        write_results,
    )
    from biped_gym.tools.outputs import EPISODES_FILE, EpisodeLog, check_out_dir, check_resume
    from biped_gym.tools.parallel import check_backend
    from biped_gym.tools.rollout import scenario_label

    stream = stream or sys.stdout
    t0 = time.perf_counter()
    outp = check_out_dir(out, overwrite=overwrite, resume=resume)  # before any episode
    check_backend(backend, address)
    for a in agents:
        if not is_agent_zip(a):
            raise ConfigError(
                f"policy {os.fspath(a)!r}: not an agent saved by 'biped-gym train' "
                "(a .zip with its .residual.json beside it) nor an RL Zoo run folder"
            )
    scen = list(scenarios)
    if not scen:
        ev = (read_agent_meta(agents[0]) or {}).get("eval_scenario")
        if ev is None:
            raise ConfigError("no scenario given and the agent's meta names no eval_scenario")
        scen = [ev]
    from biped_gym.envs.scenario import load_scenario

    for s in scen:
        load_scenario(s)
    # each agent is paired with the base it was trained on (its sidecar's), pure RL with
    # WBC alone; a base other than WBC alone runs too, paired with WBC alone
    base_of = {os.fspath(a): agent_base_spec(read_agent_meta(a)) for a in agents}
    bases = list(dict.fromkeys(["wbc", *base_of.values()]))
    policies = [*bases, *base_of]
    run = {"policies": policies, "scenarios": [scenario_label(s) for s in scen],
           "episodes": episodes, "seed": seed}  # fmt: skip
    kept = check_resume(outp, run, resume)
    if kept:
        print(f"resuming: {len(kept)} finished episodes kept", file=stream)
    n_done = [len(kept)]
    with EpisodeLog(outp / EPISODES_FILE) as log:

        def on_row(row: dict[str, Any]) -> None:
            log.append(_jsonable(row, keep_nonfinite=True))
            n_done[0] += 1

        try:
            res = head_to_head(policies, scen, episodes=episodes, seed=seed, workers=workers,
                               progress=progress, done=kept, on_row=on_row,
                               backend=backend, address=address)  # fmt: skip
        except KeyboardInterrupt:
            print(f"interrupted: {n_done[0]} finished episodes kept in {log.path}; "
                  "run again with --resume to finish the rest", file=stream)  # fmt: skip
            raise
    from biped_gym.tools.head_to_head import format_paired, paired_success, policy_labels

    lab_of = dict(zip(policies, policy_labels(policies), strict=True))
    pair_with = {lab_of[p]: lab_of[base_of.get(p, "wbc")] for p in policies[1:]}
    table = format_head_to_head(res)
    paired = format_paired(res, pair_with)
    if paired:
        table = f"{table}\n\nPaired by seed (success):\n\n{paired}"
    wall = time.perf_counter() - t0
    print(table, file=stream)
    rows = [r for per in res.values() for s in per.values() for r in s["rows"]]
    files = list(write_results(rows, outp).values())
    summary = {
        sl: {lab: {k: v for k, v in s.items() if k != "rows"} for lab, s in per.items()}
        for sl, per in res.items()
    }
    meta = {
        "agents": [os.fspath(a) for a in agents],
        "seed": seed,
        "episodes": episodes,
        "wall_s": wall,
        "summary": summary,
        "paired": {  # each policy against its base (pair_with), paired by seed
            sl: {lab: {"base": pair_with[lab],
                       **paired_success(per[pair_with[lab]]["rows"], s["rows"])}
                 for lab, s in per.items() if lab in pair_with}
            for sl, per in res.items()
        },  # fmt: skip
    }
    atomic_write_text(outp / "head_to_head.json", json.dumps(_jsonable(meta), indent=2))
    atomic_write_text(outp / "head_to_head.md", table + "\n")
    files += [outp / "head_to_head.json", outp / "head_to_head.md"]
    print(f"report written to {outp}/ ({len(files)} files) in {wall:.0f} s", file=stream)
    return {"table": table, "results": res, "files": files, "wall_s": wall}


# --------------------------------------------------------------------------- train


def run_train(
    scenario: Any = None,
    *,
    config: Any = "ppo_residual",
    timesteps: int | None = None,
    residual_scale: float | None = None,
    seed: int = 0,
    n_envs: int | None = None,
    out: str | os.PathLike = "models/residual_ppo.zip",
    resume: str | os.PathLike | None = None,
    max_wall_s: float | None = None,
    tensorboard: bool = True,
    progress: bool = True,
) -> Path:
    """Train an SB3 agent through ``ResidualWBC`` (see :func:`biped_gym.tools.train.train`).

    Args:
        scenario: Override of the config's training scenario (``None``: the config's).
        config: Packaged RL config name (``biped_gym/configs/rl/``), YAML path or mapping.
        timesteps: Agent steps (``None``: the config's ``n_timesteps``).
        residual_scale: Override of the config's ``residual_scale``.
        seed: Seed.
        n_envs: Override of ``n_envs``.
        out: Output ``.zip``; ``<name>.vecnormalize.pkl``, ``<name>.residual.json``
            and ``<name>_run/`` (checkpoints, best model, eval log, tensorboard) beside it.
        resume: Continue from this ``.zip``.
        max_wall_s: Stop (and save) after this wall time [s].
        tensorboard: Write tensorboard logs.
        progress: Show the progress bar.

    Returns:
        Path of the saved ``.zip``; ``biped-gym evaluate --policy <zip>`` evaluates it.
    """
    from biped_gym.tools.train import train

    return train(
        config,
        timesteps=timesteps,
        out=out,
        seed=seed,
        n_envs=n_envs,
        scenario=scenario,
        residual_scale=residual_scale,
        resume=resume,
        max_wall_s=max_wall_s,
        tensorboard=tensorboard,
        progress=progress,
    )


# --------------------------------------------------------------------------- beyond the paper


def run_pushmap(
    policy: str = "wbc",
    *,
    label: str = "paper-faithful",
    compare: str | None = None,
    compare_label: str | None = None,
    footstep_adjustment: bool = False,
    config: Any = None,
    workers: int = 2,
    out: str | os.PathLike = "reports/push_map",
    plot: str | os.PathLike | None = None,
    progress: bool = True,
    overwrite: bool = False,
    resume: bool = False,
    backend: str = "process",
    address: str | None = None,
    grid: Any = "default",
) -> dict[str, Any]:
    """``biped-gym pushmap``: map ``policy`` (and ``compare``), print the table, write the report.

    Args:
        policy: Policy spec text (``"wbc"``, ``"zero"``, a ``.zip``, a JSON config).
        label: Name of the first map.
        compare: A second policy (same forms), mapped beside the first.
        compare_label: Its name (default ``"footstep adjustment"`` or ``"compare"``).
        footstep_adjustment: Shorthand for ``compare='{"footstep_adjustment": true}'``.
        config: A :class:`~biped_gym.tools.push_map.PushMapConfig` (default: the documented one).
        workers: Worker processes.
        out: Report folder.
        plot: Polar plot path (default ``out/push_map.png``).
        progress: Progress bar.
        overwrite: Replace an earlier report in ``out``.
        resume: Replay the finished episodes of an interrupted map in ``out``; run the rest.
        backend: ``"process"`` or ``"ray"`` (:func:`~biped_gym.tools.parallel.parallel_map`).
        address: The Ray cluster with ``backend="ray"`` (``None``: a local instance).
        grid: ``"default"`` (the config as given), ``"fine"`` or a YAML grid
            (:func:`~biped_gym.tools.push_map.load_grid`): its keys replace the config's
            and its ``modes`` the policies; one map per (speed, swing foot), each in a
            sub-folder of ``out`` when there are several.

    Returns:
        ``{label: map}`` (with several maps ``{"<sub-folder>/<label>": map}``).
    """
    from biped_gym.tools import push_map
    from biped_gym.tools.outputs import check_out_dir
    from biped_gym.tools.parallel import check_backend
    from biped_gym.tools.policy_spec import parse_policy_spec

    check_out_dir(out, overwrite=overwrite, resume=resume)  # before any episode
    check_backend(backend, address)
    policies: dict[str, Any] = {label: parse_policy_spec(policy)}
    if footstep_adjustment:
        if compare is not None:
            raise ConfigError(
                "--footstep-adjustment and --compare: give only one", key="--compare"
            )
        compare = '{"footstep_adjustment": true}'
        compare_label = compare_label or "footstep adjustment"
    if compare is not None:
        second = compare_label or "compare"
        if second in policies:
            raise ConfigError(
                f"--compare-label {second!r} equals --label; give another name",
                key="--compare-label",
            )
        policies[second] = parse_policy_spec(compare)
    # every map of the grid checked before the first episode
    runs = push_map.grid_runs(
        push_map.load_grid(grid), config or push_map.PushMapConfig(), policies
    )
    if plot is not None and len(runs) > 1:
        raise ConfigError(
            "--plot: a grid of several maps writes one plot per sub-folder; give no --plot",
            key="--plot",
        )
    out_all: dict[str, Any] = {}
    for name, cfg, pols in runs:
        if name:
            print(f"== {name}")
        maps, paths = push_map.push_maps_to_folder(
            pols, cfg, Path(out) / name, workers=workers, progress=progress, plot_path=plot,
            overwrite=overwrite, resume=resume, backend=backend, address=address,
        )  # fmt: skip
        print(push_map.format_push_map_table(maps))
        for label, m in maps.items():
            print(
                f"{label}: {m['n_episodes']} episodes; unpushed walk "
                f"{'ok' if m['unpushed']['success'] else 'FAILS'}"
            )
            out_all[f"{name}/{label}" if name else label] = m
        first = next(iter(maps.values()))
        print(f"wall time {first['wall_s']:.0f} s with {first['workers']} worker(s)")
        print("wrote " + ", ".join(str(p) for p in paths.values()))
    return out_all


def run_robustness(
    policy: str = "wbc",
    scenario: Any = "randomized",
    episodes: int = 100,
    seed: int = 0,
    *,
    out: str | os.PathLike = "reports/robustness",
    workers: int = 2,
    plot: bool = True,
    progress: bool = True,
    resume: bool = False,
    backend: str = "process",
    address: str | None = None,
) -> dict[str, Any]:
    """``biped-gym robustness``: the sweep, its table and report (returns the summary);
    ``resume`` keeps the finished episodes of an interrupted sweep in ``out``; ``backend``
    and ``address``: see :func:`~biped_gym.tools.parallel.parallel_map`."""
    from biped_gym.tools import robustness
    from biped_gym.tools.policy_spec import parse_policy_spec

    summary, paths = robustness.sweep_and_write(
        parse_policy_spec(policy),
        scenario,
        episodes,
        seed,
        out=out,
        workers=workers,
        progress=progress,
        plot=plot,
        resume=resume,
        backend=backend,
        address=address,
    )
    print(robustness.format_sweep_table(summary))
    meta = json.loads(paths["json"].read_text())["meta"]
    print(
        f"success {summary['success']}/{summary['episodes']} "
        f"({100 * summary['success_rate']:.0f} %); wall time {meta['wall_s']:.0f} s "
        f"with {meta['workers']} worker(s)"
    )
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return summary


__all__ = [
    "agent_base_spec",
    "is_agent_zip",
    "run_bench",
    "run_evaluate",
    "run_head_to_head",
    "run_pushmap",
    "run_robustness",
    "run_train",
]
