"""Console script ``biped-gym``: the one argument parser of biped_gym.

The sub-commands call the functions of :mod:`biped_gym.tools.commands` (and of the tool
modules); this module only parses and dispatches.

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
from collections.abc import Sequence
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must precede `import mujoco`

from biped_gym._optional import MissingExtraError  # noqa: E402
from biped_gym.tools.bench import BENCH_SOLVERS  # noqa: E402
from biped_gym.tools.bench import SECTIONS as BENCH_SECTIONS  # noqa: E402
from biped_gym.tools.commands import (  # noqa: E402
    is_agent_zip,
    run_bench,
    run_evaluate,
    run_head_to_head,
    run_pushmap,
    run_robustness,
    run_train,
)
from biped_gym.tools.outputs import (  # noqa: E402
    atomic_write_text,
    check_out_dir,
    check_out_file,
)
from biped_gym.tools.parallel import BACKENDS, check_backend  # noqa: E402


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def _positive_float(text: str) -> float:
    """A finite number > 0 (NaN and inf are refused)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (v > 0.0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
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


def _out_mode_args(p: argparse.ArgumentParser) -> None:
    """--overwrite and --resume: what to do with an earlier report in --out."""
    p.add_argument("--overwrite", action="store_true", help="replace an earlier report in --out")
    p.add_argument(
        "--resume",
        action="store_true",
        help="keep the finished episodes of an interrupted run in --out; run the rest",
    )


def _backend_args(p: argparse.ArgumentParser) -> None:
    """--backend and --address (beside --workers): where the sweep's episodes run."""
    p.add_argument(
        "--backend",
        choices=list(BACKENDS),
        default="process",
        help="process: a local process pool of --workers; ray: Ray tasks (biped_gym[ray]), "
        "a local Ray instance of --workers CPUs or the cluster at --address",
    )
    p.add_argument(
        "--address",
        default=None,
        help="with --backend ray: 'auto' (the cluster started by 'ray start' on this "
        "machine) or HOST:PORT of its head (default: a local Ray instance)",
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
        dest="command",
        metavar="{evaluate,train,bench,render,readme-table,pushmap,robustness,soak}",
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
    _out_mode_args(ev)
    _policy_arg(ev)
    ev.add_argument(
        "--experiments",
        nargs="+",
        default=None,
        help="only these experiments (name prefixes) (default: all)",
    )
    ev.add_argument("--workers", type=_positive_int, default=2, help="parallel processes")
    _backend_args(ev)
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
        type=_positive_float,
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
        "--info-level",
        default="full",
        choices=["full", "light"],
        help="the env's info_level in the controller loop (the env section times both)",
    )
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

    _add_pushmap_parser(sub)  # beyond the paper: pushmap, robustness
    _add_robustness_parser(sub)
    _add_soak_parser(sub)
    for p in sub.choices.values():  # every sub-command's --help shows the defaults
        p.formatter_class = HelpFormatter
    return parser


def _add_pushmap_parser(sub: Any) -> None:
    """The ``pushmap`` sub-command (:mod:`biped_gym.tools.push_map`)."""
    from biped_gym.tools.push_map import CRITERIA, DIRECTIONS_DEG, PHASES

    p = sub.add_parser(
        "pushmap",
        help="push-recovery map: largest impulse survived by push direction and gait phase",
        description="Bisection over the impulse of a 0.1 s horizontal waist push during "
        "the paper's 1.44 km/h walk, for each direction and gait phase at push onset. "
        "Writes push_map.json/.csv/.md/.png to --out and prints the table.",
    )
    p.add_argument(
        "--policy",
        default="wbc",
        help="'wbc', 'zero', an SB3 .zip, or a JSON WBCPolicy config such as '{\"mpc_R\": 1e-4}'",
    )
    p.add_argument("--label", default="paper-faithful", help="name of the first map")
    p.add_argument(
        "--compare",
        default=None,
        help="a second policy (same forms as --policy), mapped beside the first",
    )
    p.add_argument(
        "--compare-label",
        default=None,
        help="name of the second map (default: 'footstep adjustment' or 'compare')",
    )
    p.add_argument(
        "--footstep-adjustment",
        action="store_true",
        help="shorthand for --compare '{\"footstep_adjustment\": true}'",
    )
    p.add_argument(
        "--directions",
        type=float,
        nargs="+",
        default=list(DIRECTIONS_DEG),
        help="push directions [deg] (0 = forward, 90 = left)",
    )
    p.add_argument(
        "--phases", type=float, nargs="+", default=list(PHASES), help="fractions of a step"
    )
    p.add_argument("--step", type=_nonneg_int, default=2, help="step index of the push onset")
    p.add_argument(
        "--grid",
        default="default",
        help="'default' (these flags), 'fine' (16 directions x 8 phases x both swing feet x "
        "3 speeds, 1 N·s, both modes) or a YAML grid; its keys replace the flags and "
        "several maps go to sub-folders of --out",
    )
    p.add_argument("--scenario", default="flat_walk", help="the walk (its pushes are replaced)")
    p.add_argument(
        "--max-impulse", type=_positive_float, default=80.0, help="top of the range [N·s]"
    )
    p.add_argument("--resolution", type=_positive_float, default=2.5, help="grid step [N·s]")
    p.add_argument("--duration", type=_positive_float, default=0.1, help="push duration [s]")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="reset seed of every episode")
    p.add_argument("--no-verify", action="store_true", help="skip the monotonicity check")
    p.add_argument(
        "--criterion",
        choices=list(CRITERIA),
        default="walk",
        help="walk: no fall and >= 90%% of the planned distance; survive: no fall",
    )
    p.add_argument("--workers", type=_positive_int, default=2, help="worker processes")
    _backend_args(p)
    p.add_argument("--out", default="reports/push_map", help="report folder")
    _out_mode_args(p)
    p.add_argument("--plot", default=None, help="polar plot path (default: OUT/push_map.png)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_soak_parser(sub: Any) -> None:
    """The ``soak`` sub-command (:mod:`biped_gym.tools.soak`)."""
    p = sub.add_parser(
        "soak",
        help="WBCPolicy on randomized with injected sensor faults: exceptions, faults, falls, RSS",
    )
    p.add_argument("--episodes", type=_positive_int, default=20, help="episodes (seeds)")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="first seed")
    p.add_argument("--faults", type=_nonneg_int, default=3, help="faults injected per episode")
    p.add_argument(
        "--max-steps", type=_positive_int, default=None, help="cap on ticks (default: whole)"
    )
    p.add_argument("--baseline", action="store_true", help="also the same seeds without faults")
    p.add_argument("--scenario", default="randomized", help="scenario name or YAML")
    p.add_argument("--json", default=None, help="write every episode's record here")


def _add_robustness_parser(sub: Any) -> None:
    """The ``robustness`` sub-command (:mod:`biped_gym.tools.robustness`)."""
    p = sub.add_parser(
        "robustness",
        help="robustness sweep: success rate over seeded randomized episodes, failures by cause",
        description="Run seeds SEED..SEED+EPISODES-1 of a randomized scenario; print success "
        "by drawn factor and failures by cause; write robustness.json/.csv/.md/.png to --out.",
    )
    p.add_argument("--scenario", default="randomized", help="scenario name, YAML path")
    p.add_argument(
        "--episodes", type=_positive_int, default=100, help="number of seeded episodes"
    )
    p.add_argument("--seed", type=_nonneg_int, default=0, help="first seed")
    p.add_argument(
        "--policy",
        default="wbc",
        help="'wbc', 'zero', an SB3 .zip, or a JSON WBCPolicy config",
    )
    p.add_argument("--workers", type=_positive_int, default=2, help="worker processes")
    _backend_args(p)
    p.add_argument("--out", default="reports/robustness", help="report folder")
    _out_mode_args(p)
    p.add_argument("--no-plot", action="store_true", help="skip the bar chart")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _run_pushmap(args: argparse.Namespace) -> None:
    from biped_gym.tools.push_map import PushMapConfig

    cfg = PushMapConfig(
        base_scenario=args.scenario,
        step_index=args.step,
        phases=tuple(args.phases),
        directions_deg=tuple(args.directions),
        duration_s=args.duration,
        impulse_max_ns=args.max_impulse,
        resolution_ns=args.resolution,
        seed=args.seed,
        verify=not args.no_verify,
        criterion=args.criterion,
    )
    run_pushmap(
        args.policy,
        label=args.label,
        compare=args.compare,
        compare_label=args.compare_label,
        footstep_adjustment=args.footstep_adjustment,
        config=cfg,
        workers=args.workers,
        out=args.out,
        plot=args.plot,
        progress=not args.no_progress,
        overwrite=args.overwrite,
        resume=args.resume,
        backend=args.backend,
        address=args.address,
        grid=args.grid,
    )


# --------------------------------------------------------------------------- main


def _check_outputs(args: argparse.Namespace) -> None:
    """The output paths of a command, checked before it runs (ConfigError naming the flag)."""
    cmd = args.command
    if cmd == "evaluate" and not (is_agent_zip(args.policy) or args.compare):
        check_out_dir(args.out, overwrite=args.overwrite, resume=args.resume)
    elif cmd == "evaluate":
        out = args.out if args.out != "reports/baseline" else "reports/rl"
        check_out_dir(out, overwrite=args.overwrite, resume=args.resume)
    elif cmd == "robustness":
        check_out_dir(args.out, overwrite=args.overwrite, resume=args.resume)
    elif cmd == "pushmap":
        check_out_dir(args.out, overwrite=args.overwrite, resume=args.resume)
        if args.plot:
            check_out_file(args.plot, key="--plot")
    elif cmd == "train":
        check_out_file(args.out)
    elif cmd == "render" and args.out:
        check_out_file(args.out)
    elif cmd in ("bench", "soak") and args.json:
        check_out_file(args.json, key="--json")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``biped-gym``; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        if args.command in ("evaluate", "pushmap", "robustness"):  # before any work
            check_backend(args.backend, args.address, flags=True)
        _check_outputs(args)  # every output path, before any work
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
                overwrite=args.overwrite,
                resume=args.resume,
                backend=args.backend,
                address=args.address,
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
                overwrite=args.overwrite,
                resume=args.resume,
                backend=args.backend,
                address=args.address,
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
                info_level=args.info_level,
            )
            if args.json:
                atomic_write_text(args.json, json.dumps(res, indent=2))
        elif args.command == "render":
            from biped_gym.tools.evaluate import scenario_label
            from biped_gym.tools.video import render_episode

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
            from biped_gym.tools.experiments import write_readme_table

            write_readme_table(args.report, args.readme)
            print(f"wrote the results of {args.report} into {args.readme}")
        elif args.command == "pushmap":
            _run_pushmap(args)
        elif args.command == "robustness":
            run_robustness(
                args.policy,
                args.scenario,
                args.episodes,
                args.seed,
                out=args.out,
                workers=args.workers,
                plot=not args.no_plot,
                progress=not args.no_progress,
                resume=args.resume,
                backend=args.backend,
                address=args.address,
            )
        elif args.command == "soak":
            from biped_gym.envs.scenario import load_scenario
            from biped_gym.tools.soak import run_soak, soak_failed

            load_scenario(args.scenario)  # before any episode
            runs = run_soak(
                args.episodes, args.seed, faults=args.faults, max_steps=args.max_steps,
                baseline=args.baseline, scenario=args.scenario, json_out=args.json,
            )  # fmt: skip
            return 1 if soak_failed(runs) else 0
    except (ValueError, MissingExtraError) as exc:
        print(f"biped-gym {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return 0


__all__ = [
    "BENCH_SECTIONS",
    "BENCH_SOLVERS",
    "HelpFormatter",
    "build_parser",
    "is_agent_zip",
    "main",
    "run_bench",
    "run_evaluate",
    "run_head_to_head",
    "run_pushmap",
    "run_robustness",
    "run_train",
]


if __name__ == "__main__":
    raise SystemExit(main())
