"""Console script ``biped-gym``: ``evaluate``, ``train``, ``bench`` and ``render``.

Examples::

    biped-gym evaluate                          # every experiment of the paper, WBCPolicy
    biped-gym evaluate push_walk --episodes 3   # one scenario, 3 seeds
    biped-gym evaluate --policy models/residual_ppo.zip --out reports/rl
    biped-gym train --config ppo_residual --timesteps 2048 --out models/residual_ppo.zip
    biped-gym bench --steps 2000
    biped-gym render push_walk --out reports/render/push_walk.mp4
    biped-gym pushmap --out reports/push_map    # push-recovery map (beyond the paper)
    biped-gym robustness --episodes 100         # randomized sweep, failures by cause
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from biped_gym._optional import MissingExtraError
from biped_gym.errors import ConfigError

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must precede `import mujoco`

#: QP solvers timed by ``biped-gym bench``.
BENCH_SOLVERS: tuple[str, ...] = ("daqp", "piqp")
#: Sections of ``biped-gym bench`` (see :mod:`biped_gym.bench`).
BENCH_SECTIONS: tuple[str, ...] = ("controller", "env", "residual", "alloc")
#: Controller stages of ``WBCPolicy.diagnostics()["tick_time_s"]`` (``TIMING_KEYS`` order).
BENCH_KEYS: tuple[str, ...] = ("estimation", "planner", "mpc", "qp_build", "qp_solve")


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def _nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return v


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Appends ``(default: ...)`` to every option's help, unless the help already says
    what its default is (options whose ``None`` default means "computed", e.g. "the config's")."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if "(default" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


def _policy_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--policy",
        default="wbc",
        help="'wbc' (the paper's controller), a JSON WBCPolicy config such as "
        "'{\"footstep_adjustment\": true}', 'zero', or a path to an SB3 .zip; "
        "with evaluate, an agent saved by 'train' gives the head-to-head table "
        "(WBC alone vs the agent, on the agent's eval scenario unless scenarios are given)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``biped-gym`` (exposed for tests and docs)."""
    from biped_gym import __version__

    parser = argparse.ArgumentParser(
        prog="biped-gym",
        description="BipedWBC-v0: evaluate, train, bench and render.",
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(
        dest="command", metavar="{evaluate,train,bench,render,readme-table,pushmap,robustness}"
    )

    ev = sub.add_parser(
        "evaluate",
        help="run the paper's experiments (default) or given scenarios; print the table",
        description="With no scenario: run every experiment of the paper and print "
        "experiment | paper's claim | our measured figure | pass/fail.",
    )
    ev.add_argument("scenarios", nargs="*", help="scenario names or YAML files (default: all)")
    ev.add_argument("--episodes", type=_positive_int, default=1, help="episodes per scenario")
    ev.add_argument("--seed", type=_nonneg_int, default=0, help="seed of the first episode")
    ev.add_argument("--out", default="reports/baseline", help="report folder")
    _policy_arg(ev)
    ev.add_argument(
        "--experiments",
        nargs="+",
        default=None,
        help="only these experiments (name prefixes) (default: all)",
    )
    ev.add_argument("--workers", type=_positive_int, default=2, help="parallel processes")
    ev.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    ev.add_argument(
        "--compare",
        nargs="+",
        default=None,
        metavar="ZIP",
        help="head-to-head: more trained agents (e.g. a pure-RL one) beside --policy and WBC",
    )
    ev.add_argument("--no-progress", action="store_true", help="no progress bar")

    tr = sub.add_parser(
        "train",
        help="train a residual (or pure) RL agent with SB3 PPO/SAC (biped_gym/configs/rl)",
        description="Train through biped_gym.wrappers.ResidualWBC with the hyperparameters "
        "of an RL-Zoo-style YAML: a packaged config (ppo_residual, sac_residual, ppo_pure; "
        "biped_gym/configs/rl/) or a path.",
    )
    tr.add_argument("--config", default="ppo_residual", help="packaged RL config name or YAML path")
    tr.add_argument("--scenario", default=None, help="training scenario (default: the config's)")
    tr.add_argument(
        "--timesteps",
        type=_positive_int,
        default=None,
        help="agent steps, with --resume the total (default: the config's n_timesteps)",
    )
    tr.add_argument(
        "--residual-scale",
        type=float,
        default=None,
        help="scale of the RL action (default: the config's residual_scale)",
    )
    tr.add_argument(
        "--n-envs", type=_positive_int, default=None, help="parallel envs (default: the config's)"
    )
    tr.add_argument("--seed", type=_nonneg_int, default=0, help="seed of the run")
    tr.add_argument("--out", default="models/residual_ppo.zip", help="output .zip")
    tr.add_argument("--resume", default=None, help="continue from this agent/checkpoint .zip")
    tr.add_argument(
        "--max-wall-s",
        type=float,
        default=None,
        help="stop and save after this wall time [s] (default: the config's max_wall_s)",
    )
    tr.add_argument("--no-tensorboard", action="store_true", help="no tensorboard logs")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")

    be = sub.add_parser(
        "bench",
        help="speed: controller split per QP solver, env steps/s, residual agent, allocations",
        description="Per-tick timing split of WBCPolicy for each QP solver (closed loop), "
        "BipedWBC-v0 and Humanoid-v5 steps/s, ResidualWBC agent steps/s (1 and 2 "
        "subprocess envs), tracemalloc allocations per tick and peak memory.",
    )
    be.add_argument("--scenario", default="flat_walk", help="scenario of every run")
    be.add_argument(
        "--steps",
        type=_positive_int,
        default=None,
        help="closed-loop ticks per solver (default: 2000, 60 with --quick)",
    )
    be.add_argument(
        "--solvers",
        nargs="+",
        default=list(BENCH_SOLVERS),
        choices=list(BENCH_SOLVERS),
        help="QP solvers to time",
    )
    be.add_argument("--quick", action="store_true", help="tiny sizes (a smoke test)")
    be.add_argument(
        "--cpu",
        type=_nonneg_int,
        default=None,
        help="pin to this core, os.sched_setaffinity (default: not pinned)",
    )
    be.add_argument(
        "--sections",
        nargs="+",
        default=list(BENCH_SECTIONS),
        choices=list(BENCH_SECTIONS),
        help="sections to run",
    )
    be.add_argument(
        "--env-steps",
        type=_positive_int,
        default=None,
        help="steps of each env-alone run (default: 20000, 300 with --quick)",
    )
    be.add_argument(
        "--json", default=None, help="also write the numbers to this JSON file (default: none)"
    )

    re_ = sub.add_parser("render", help="MP4 + GIF + PNG strip of an episode (headless)")
    re_.add_argument("scenario", nargs="?", default="push_walk", help="scenario name or YAML")
    _policy_arg(re_)
    re_.add_argument(
        "--out",
        default=None,
        help="output .mp4 or .gif (default: reports/render/<scenario>.mp4)",
    )
    re_.add_argument(
        "--strip", default=None, help="PNG strip path, '' to skip (default: OUT_strip.png)"
    )
    re_.add_argument("--gif", default=None, help="GIF path, '' to skip (default: OUT.gif)")
    re_.add_argument("--seed", type=_nonneg_int, default=0, help="reset seed")
    re_.add_argument(
        "--fps", type=_positive_int, default=30, help="video frames per second of sim time"
    )
    re_.add_argument("--width", type=_positive_int, default=640, help="frame width [px]")
    re_.add_argument("--height", type=_positive_int, default=480, help="frame height [px]")
    re_.add_argument(
        "--max-steps",
        type=_positive_int,
        default=None,
        help="cap on control steps (default: the whole episode)",
    )
    re_.add_argument("--no-progress", action="store_true", help="no progress bar")

    rt = sub.add_parser(
        "readme-table",
        help="write the results table of a main-job report into the README",
        description="Replace the block between <!-- results:begin --> and "
        "<!-- results:end --> of the README with the report's experiment table.",
    )
    rt.add_argument("--report", default="reports/baseline", help="report folder of the main job")
    rt.add_argument("--readme", default="README.md", help="README to update")

    from biped_gym import push_map, robustness  # beyond the paper: pushmap, robustness

    push_map.add_cli_parser(sub)
    robustness.add_cli_parser(sub)
    for p in sub.choices.values():  # every sub-command's --help shows the defaults
        p.formatter_class = HelpFormatter
    return parser


# --------------------------------------------------------------------------- evaluate


def _scenario_rows(
    rows: dict[str, list[dict[str, Any]]], covered: set[str]
) -> list[tuple[Any, Any]]:
    """Generic table rows for scenarios that no selected experiment fully covers."""
    from biped_gym.experiments import Experiment, Outcome, default_experiments

    claims: dict[str, str] = {}
    for e in default_experiments():
        for r in e.runs:
            from biped_gym.evaluate import scenario_label

            claims.setdefault(scenario_label(r.scenario), e.claim)
    out = []
    for label, rs in rows.items():
        if label in covered:
            continue
        surv = sum(bool(r.get("survived")) for r in rs)
        dist = [float(r.get("distance_m", float("nan"))) for r in rs]
        planned = float(rs[0].get("planned_distance_m", 0.0) or 0.0)
        walks = [
            bool(r.get("survived")) and (planned <= 0 or d >= 0.9 * planned)
            for r, d in zip(rs, dist, strict=True)
        ]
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
) -> dict[str, Any]:
    """The main job: run experiments/scenarios, print the table, write the report folder.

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

    Returns:
        ``{"table": str, "outcomes": [...], "rows": {...}, "files": [...], "wall_s": float}``.
    """
    from biped_gym.evaluate import _jsonable, make_policy, scenario_label, write_results
    from biped_gym.experiments import (
        fig3_simulation,
        format_table,
        jobs_for,
        measure_all,
        run_jobs,
        select_experiments,
        verdict,
    )

    t0 = time.perf_counter()
    stream = stream or sys.stdout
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
    rows = run_jobs(jobs, policy, workers=workers, progress=progress) if jobs else {}
    results = measure_all(chosen, rows)
    covered = {scenario_label(r.scenario) for e in chosen for r in e.runs}
    results += _scenario_rows(rows, covered)
    table = format_table(results)
    print(table, file=stream)
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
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
    from biped_gym.provenance import provenance

    (outp / "experiments.json").write_text(json.dumps(_jsonable(exp_json), indent=2))
    (outp / "provenance.json").write_text(json.dumps(provenance(), indent=2))
    (outp / "table.md").write_text(format_table(results, markdown=True) + "\n")
    (outp / "table.txt").write_text(table + "\n")
    files += [outp / x for x in ("experiments.json", "provenance.json", "table.md", "table.txt")]
    if plots:
        from biped_gym.plots import plot_report

        fig3 = fig3_simulation() if any(e.figure == "fig3" for e in chosen) else None
        files += plot_report(rows, outp, fig3=fig3)
    wall = time.perf_counter() - t0
    print(f"report written to {outp}/ ({len(files)} files) in {wall:.0f} s", file=stream)
    return {"table": table, "outcomes": results, "rows": rows, "files": files, "wall_s": wall}


# --------------------------------------------------------------------------- head-to-head


def is_agent_zip(spec: Any) -> bool:
    """True for a path to an agent ``.zip`` saved by ``biped-gym train`` (with its sidecar)."""
    from biped_gym.evaluate import residual_meta_path

    if not isinstance(spec, (str, os.PathLike)) or not os.fspath(spec).endswith(".zip"):
        return False
    return residual_meta_path(spec).is_file()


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
) -> dict[str, Any]:
    """WBC alone vs trained agents (residual / pure RL) on the same scenarios and seeds.

    Prints and writes (``<out>/head_to_head.md`` / ``.json``, per-episode
    ``results.json``/``.csv``) one line per scenario and policy: success rate
    (no fall and >= 90 % of the planned distance), survival, mean distance [m],
    mean max tilt [rad] and mean energy [J] (``episode_metrics["energy_j"]``,
    sum of ``|tau * qdot| * dt``).

    Args:
        agents: Agent ``.zip`` files written by ``biped-gym train``.
        scenarios: Scenarios; empty = the first agent's held-out ``eval_scenario``.
        episodes: Episodes per scenario and policy (seeds ``seed ..``).
        seed: First seed (training never resets with seeds < 10000).
        out: Report folder.
        workers: Processes.
        progress: Progress bar.
        stream: Where to print (default stdout).
    """
    from biped_gym.evaluate import (
        _jsonable,
        format_head_to_head,
        head_to_head,
        read_agent_meta,
        write_results,
    )

    stream = stream or sys.stdout
    t0 = time.perf_counter()
    for a in agents:
        if not is_agent_zip(a):
            raise ConfigError(
                f"policy {os.fspath(a)!r}: not an agent saved by 'biped-gym train' "
                "(a .zip with its .residual.json beside it)"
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
    res = head_to_head(
        ["wbc", *[os.fspath(a) for a in agents]],
        scen,
        episodes=episodes,
        seed=seed,
        workers=workers,
        progress=progress,
    )
    table = format_head_to_head(res)
    wall = time.perf_counter() - t0
    print(table, file=stream)
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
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
    }
    (outp / "head_to_head.json").write_text(json.dumps(_jsonable(meta), indent=2))
    (outp / "head_to_head.md").write_text(table + "\n")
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
    """Train an SB3 agent through ``ResidualWBC`` (see :func:`biped_gym.train.train`).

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
    from biped_gym.train import train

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


# --------------------------------------------------------------------------- bench


def run_bench(
    scenario: Any = "flat_walk",
    *,
    steps: int | None = None,
    solvers: Sequence[str] = BENCH_SOLVERS,
    quick: bool = False,
    cpu: int | None = None,
    sections: Sequence[str] = BENCH_SECTIONS,
    env_steps: int | None = None,
    stream: Any = None,
) -> dict[str, Any]:
    """Speed benchmark: see :func:`biped_gym.bench.run_bench` (arguments and result).

    Prints one table per section: the controller's per-tick split for each QP
    solver in a manual closed loop (median/p90/max [µs], real-time factor), env
    steps/s (BipedWBC-v0 and Humanoid-v5), residual agent steps/s with 1 and 2
    subprocess envs, tracemalloc bytes per tick, peak memory.
    """
    from biped_gym import bench

    return bench.run_bench(
        scenario,
        steps=steps,
        solvers=solvers,
        quick=quick,
        cpu=cpu,
        sections=sections,
        env_steps=env_steps,
        stream=stream,
    )


# --------------------------------------------------------------------------- main


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``biped-gym``; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        if args.command == "evaluate" and (is_agent_zip(args.policy) or args.compare):
            agents = ([] if args.policy == "wbc" else [args.policy]) + list(args.compare or [])
            run_head_to_head(
                agents,
                args.scenarios,
                episodes=args.episodes,
                seed=args.seed,
                out=args.out if args.out != "reports/baseline" else "reports/rl",
                workers=args.workers,
                progress=not args.no_progress,
            )
        elif args.command == "evaluate":
            run_evaluate(
                args.scenarios,
                episodes=args.episodes,
                seed=args.seed,
                out=args.out,
                policy=args.policy,
                experiments=args.experiments,
                workers=args.workers,
                plots=not args.no_plots,
                progress=not args.no_progress,
            )
        elif args.command == "train":
            run_train(
                args.scenario,
                config=args.config,
                timesteps=args.timesteps,
                residual_scale=args.residual_scale,
                seed=args.seed,
                n_envs=args.n_envs,
                out=args.out,
                resume=args.resume,
                max_wall_s=args.max_wall_s,
                tensorboard=not args.no_tensorboard,
                progress=not args.no_progress,
            )
        elif args.command == "bench":
            res = run_bench(
                args.scenario,
                steps=args.steps,
                solvers=args.solvers,
                quick=args.quick,
                cpu=args.cpu,
                sections=args.sections,
                env_steps=args.env_steps,
            )
            if args.json:
                Path(args.json).parent.mkdir(parents=True, exist_ok=True)
                Path(args.json).write_text(json.dumps(res, indent=2))
        elif args.command == "render":
            from biped_gym.evaluate import scenario_label
            from biped_gym.video import render_episode

            out = args.out or f"reports/render/{scenario_label(args.scenario)}.mp4"
            res = render_episode(
                args.policy,
                args.scenario,
                out,
                seed=args.seed,
                fps=args.fps,
                width=args.width,
                height=args.height,
                strip=args.strip,
                gif=args.gif,
                max_steps=args.max_steps,
                progress=not args.no_progress,
            )
            print(
                f"wrote {res['video']} ({res['n_frames']} frames)"
                + (f", {res['gif']}" if res["gif"] else "")
                + (f", {res['strip']}" if res["strip"] else "")
            )
        elif args.command == "readme-table":
            from biped_gym.experiments import write_readme_table

            write_readme_table(args.report, args.readme)
            print(f"wrote the results of {args.report} into {args.readme}")
        elif args.command in ("pushmap", "robustness"):
            return int(args.run(args))
    except (ValueError, MissingExtraError) as exc:
        print(f"biped-gym {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
