"""Tests of the ``biped-gym`` console script (biped_gym/cli.py)."""

from __future__ import annotations

import argparse
import importlib.metadata
import io
import json

import pytest
import yaml

import biped_gym
from biped_gym.tools.cli import HelpFormatter, build_parser, main, run_bench, run_evaluate

SUBCOMMANDS = (
    "evaluate", "train", "bench", "render", "readme-table", "pushmap", "robustness", "soak",
)  # fmt: skip


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"biped-gym {biped_gym.__version__}"
    # one version: pyproject reads it from biped_gym.__version__
    assert importlib.metadata.version("biped_gym") == biped_gym.__version__


@pytest.mark.parametrize("cmd", SUBCOMMANDS)
def test_every_help_shows_the_defaults(cmd, capsys):
    (subs,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    assert set(subs.choices) == set(SUBCOMMANDS)
    with pytest.raises(SystemExit) as exc:
        main([cmd, "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())  # undo the line wrapping
    fmt = HelpFormatter(cmd)
    for a in subs.choices[cmd]._actions:
        if isinstance(a, argparse._HelpAction):
            continue
        assert a.help, f"{cmd} {a.dest}: no help text"
        if a.default is None:  # the help says what None stands for, or shows "None"
            assert "(default" in fmt._get_help_string(a), f"{cmd} {a.dest}"
        else:
            assert f"(default: {a.default})" in text, f"{cmd} {a.dest}"


def test_parser_defaults_and_subcommands():
    p = build_parser()
    a = p.parse_args(["evaluate"])
    assert a.scenarios == [] and a.episodes == 1 and a.seed == 0 and a.policy == "wbc"
    assert a.out == "reports/baseline" and a.workers == 2
    a = p.parse_args(
        [
            "evaluate",
            "push_walk",
            "x.yaml",
            "--episodes",
            "3",
            "--seed",
            "7",
            "--policy",
            "zero",
            "--out",
            "o",
        ]
    )
    assert a.scenarios == ["push_walk", "x.yaml"] and a.episodes == 3 and a.seed == 7
    assert p.parse_args(["train"]).timesteps is None  # the config's n_timesteps
    a = p.parse_args(["bench"])
    assert a.solvers == ["daqp", "piqp"] and a.steps is None and not a.quick and a.cpu is None
    assert a.sections == ["controller", "stepping", "env", "residual", "alloc"] and a.json is None
    a = p.parse_args(["bench", "--quick", "--cpu", "0", "--json", "o.json", "--steps", "5"])
    assert a.quick and a.cpu == 0 and a.json == "o.json" and a.steps == 5
    assert p.parse_args(["render"]).scenario == "push_walk"


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--episodes", "0"],
        ["evaluate", "--seed", "-2"],
        ["bench", "--solvers", "x"],
        ["bench", "--sections", "gpu"],
        ["bench", "--cpu", "-1"],
        ["frobnicate"],
    ],
)
def test_bad_arguments_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2


def test_no_command_prints_help(capsys):
    assert main([]) == 2
    assert "evaluate" in capsys.readouterr().out


def test_unknown_scenario_and_policy_are_clear_errors(tmp_path, capsys):
    assert main(["evaluate", "no_such_scenario", "--out", str(tmp_path)]) == 2
    assert "unknown scenario" in capsys.readouterr().err
    assert main(["evaluate", "standing", "--policy", "bogus", "--out", str(tmp_path)]) == 2
    assert "unknown policy" in capsys.readouterr().err


def test_evaluate_yaml_scenario_writes_report(tmp_path):
    scen = tmp_path / "tiny.yaml"
    scen.write_text(
        yaml.safe_dump({"duration_s": 0.05, "command": {"n_steps": 0, "speed_kmh": 0.0}})
    )
    out = tmp_path / "rep"
    buf = io.StringIO()
    res = run_evaluate(
        [str(scen)],
        episodes=2,
        out=out,
        policy="zero",
        workers=1,
        plots=False,
        progress=False,
        stream=buf,
    )
    assert "our measured figure" in buf.getvalue() and "tiny" in buf.getvalue()
    for f in ("results.json", "results.csv", "experiments.json", "table.md", "table.txt"):
        assert (out / f).is_file(), f
    data = json.loads((out / "results.json").read_text())
    assert [d["seed"] for d in data] == [0, 1]
    exp = json.loads((out / "experiments.json").read_text())
    assert exp[0]["verdict"] in ("PASS", "FAIL")
    assert res["rows"]["tiny"][0]["policy"] == "zero"


def test_bench_prints_split():
    buf = io.StringIO()
    res = run_bench(
        {"duration_s": 0.2, "command": {"n_steps": 0, "speed_kmh": 0.0}},
        steps=30,
        solvers=["daqp"],
        sections=["controller"],
        stream=buf,
    )
    row = res["controller"]["daqp"]
    assert set(row) >= {"estimation", "planner", "mpc", "qp_build", "qp_solve", "predict"}
    assert set(row) >= {"env_step", "tick", "real_time_factor"}
    assert "qp_solve" in buf.getvalue() and "real-time factor" in buf.getvalue()
    with pytest.raises(ValueError, match="allowed"):
        run_bench(steps=1, solvers=["cplex"])


def test_bench_cli_json(tmp_path, capsys):
    out = tmp_path / "b" / "bench.json"
    rc = main(["bench", "--quick", "--sections", "env", "--env-steps", "40", "--json", str(out)])
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["env"]["BipedWBC-v0"]["n_steps"] == 40
    assert "Env steps alone" in capsys.readouterr().out
    assert main(["bench", "--quick", "--sections", "env", "--cpu", "4096"]) == 2


def test_render_writes_video_and_strip(tmp_path, capsys):
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "v.mp4"
    scen = tmp_path / "p.yaml"
    scen.write_text(
        yaml.safe_dump(
            {
                "duration_s": 0.15,
                "command": {"n_steps": 0, "speed_kmh": 0.0},
                "push": [{"t_s": 0.05, "duration_s": 0.05, "force_n": [100.0, 0.0, 0.0]}],
            }
        )
    )
    rc = main(
        [
            "render",
            str(scen),
            "--policy",
            "zero",
            "--out",
            str(out),
            "--fps",
            "60",
            "--width",
            "160",
            "--height",
            "120",
        ]
    )
    assert rc == 0
    assert out.stat().st_size > 0
    assert out.with_suffix(".gif").is_file()
    assert (tmp_path / "v_strip.png").is_file()
    assert "render v.mp4" in capsys.readouterr().err  # the tqdm bar over the 150 steps


@pytest.mark.slow
def test_train_saves_zip(tmp_path):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "agent.zip"
    scen = tmp_path / "t.yaml"
    scen.write_text(
        yaml.safe_dump({"duration_s": 0.05, "command": {"n_steps": 0, "speed_kmh": 0.0}})
    )
    assert (
        main(
            [
                "train",
                "--scenario",
                str(scen),
                "--timesteps",
                "64",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    assert out.is_file()
    from stable_baselines3 import PPO

    from biped_gym.tools.evaluate import evaluate, make_policy
    from biped_gym.wrappers import ResidualPolicy

    pol = make_policy(str(out))
    assert isinstance(pol, ResidualPolicy) and isinstance(pol.agent, PPO)
    assert (tmp_path / "agent.residual.json").is_file()
    rows = evaluate(str(out), str(scen))
    assert rows[0]["n_steps"] > 0


@pytest.mark.slow
def test_stairs_layouts_script_moves_the_stairs(capsys):
    """scripts/stairs_layouts.py: a bad policy config is refused before any episode runs;
    seed 1 walks the experiment's layout (10 of seeds 0-9 walk) and seed 10 falls with the
    stairs 0.075 m further on (0 of seeds 10-19 walk there: a toe snags the riser)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "stairs_layouts.py"
    spec = importlib.util.spec_from_file_location("stairs_layouts", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with pytest.raises(ValueError, match="unknown WBCPolicy config keys"):
        mod.main(["--policy", '{"bad_key": 1}'])
    # seed 1 of the experiment's layout walks; 0.075 m further on, seed 10 falls
    assert mod.layout(0.0)["terrain"]["start_x_m"] == 0.47
    assert mod.walks(mod.layout(0.0), 1) is True
    assert mod.layout(0.075)["terrain"]["start_x_m"] == 0.545
    assert mod.walks(mod.layout(0.075), 10) is False


def test_readme_table_writes_the_report_block(tmp_path):
    from biped_gym.tools.experiments import README_BEGIN, README_END
    from biped_gym.tools.provenance import provenance

    rep = tmp_path / "rep"
    rep.mkdir()
    rows = [
        {"experiment": "standing", "claim": "stands", "measured": "survived", "verdict": "PASS"},
        {"experiment": "push", "claim": "a|b", "measured": "fell", "verdict": "FAIL"},
    ]
    (rep / "experiments.json").write_text(json.dumps(rows))
    (rep / "provenance.json").write_text(json.dumps(provenance()))
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n{README_BEGIN}\nold table\n{README_END}\nafter\n")
    assert main(["readme-table", "--report", str(rep), "--readme", str(readme)]) == 0
    text = readme.read_text()
    block = text[text.index(README_BEGIN) : text.index(README_END)]
    assert "old table" not in block and text.endswith(f"{README_END}\nafter\n")
    assert "| standing | stands | survived | PASS |" in block
    assert "| push | a\\|b | fell | FAIL |" in block  # a cell's "|" is escaped
    assert "1/2 pass" in block and "mujoco " in block
    # no block, or no report: a clear error, the README untouched
    readme.write_text("# no block\n")
    assert main(["readme-table", "--report", str(rep), "--readme", str(readme)]) == 2
    assert main(["readme-table", "--report", str(tmp_path / "none"), "--readme", str(readme)]) == 2
    assert readme.read_text() == "# no block\n"
