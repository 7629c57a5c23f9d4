"""Sweeps never lose finished work: per-episode JSON lines, Ctrl-C, --resume, --out checks."""

from __future__ import annotations

import json
import os

import pytest

from biped_gym.errors import ConfigError
from biped_gym.tools import outputs
from biped_gym.tools.cli import main
from biped_gym.tools.commands import run_evaluate

VOLATILE = ("wall_s", "timing_us_per_tick")  # wall-clock figures differ run to run


@pytest.fixture
def short(tmp_path):
    p = tmp_path / "short.yaml"
    p.write_text("name: short\nduration_s: 0.25\n")
    return str(p)


def _eval(short, out, **kw):
    return run_evaluate(
        [short], episodes=4, out=out, workers=1, plots=False, progress=False, **kw
    )


def _records(out):
    rows = json.loads((out / "results.json").read_text())
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]


def test_interrupted_then_resumed_gives_the_same_records(tmp_path, short, monkeypatch, capsys):
    _eval(short, tmp_path / "ref")
    append = outputs.EpisodeLog.append
    calls = []

    def interrupt_after_two(self, rec):
        append(self, rec)
        calls.append(rec)
        if len(calls) == 2:
            raise KeyboardInterrupt  # as Ctrl-C after the 2nd finished episode

    monkeypatch.setattr(outputs.EpisodeLog, "append", interrupt_after_two)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        _eval(short, out)
    monkeypatch.setattr(outputs.EpisodeLog, "append", append)
    kept = outputs.read_episodes(out / outputs.EPISODES_FILE)
    assert [r["seed"] for r in kept] == [0, 1]  # finished episodes survived the interrupt
    assert not (out / "results.json").exists()
    with pytest.raises(ConfigError, match="earlier results"):
        _eval(short, out)  # neither --resume nor --overwrite
    _eval(short, out, resume=True)
    assert "2 finished episodes kept, 2 to run" in capsys.readouterr().out
    assert _records(out) == _records(tmp_path / "ref")
    assert len(outputs.read_episodes(out / outputs.EPISODES_FILE)) == 4


def test_resume_refuses_other_settings(tmp_path, short):
    _eval(short, tmp_path)
    with pytest.raises(ConfigError, match="--resume"):
        run_evaluate([short], episodes=2, out=tmp_path, workers=1, plots=False,
                     progress=False, resume=True)  # fmt: skip


def test_a_line_cut_short_by_a_crash_is_dropped(tmp_path):
    p = tmp_path / "e.jsonl"
    p.write_text('{"seed": 0}\n{"seed": 1}\n{"se')
    assert outputs.read_episodes(p) == [{"seed": 0}, {"seed": 1}]


def test_atomic_write_leaves_no_temporary_file(tmp_path):
    p = outputs.atomic_write_text(tmp_path / "a.json", "{}")
    assert p.read_text() == "{}" and [f.name for f in tmp_path.iterdir()] == ["a.json"]


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "flat_walk", "--out", "{file}"],
        ["robustness", "--out", "{file}"],
        ["render", "flat_walk", "--out", "{dir}"],
        ["bench", "--json", "{dir}"],
        ["evaluate", "flat_walk", "--out", "{readonly}/x"],
        ["evaluate", "flat_walk", "--out", "{report}"],
    ],
)
def test_cli_out_refused_before_any_work(tmp_path, argv, capsys, monkeypatch):
    if "{readonly}" in argv[-1] and os.geteuid() == 0:
        pytest.skip("root writes into a read-only folder")
    f = tmp_path / "file.txt"
    f.write_text("x")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    rep = tmp_path / "report"
    rep.mkdir()
    (rep / "results.json").write_text("[]")
    ran = []
    monkeypatch.setattr("biped_gym.tools.cli.run_evaluate", lambda *a, **k: ran.append(1))
    monkeypatch.setattr("biped_gym.tools.cli.run_robustness", lambda *a, **k: ran.append(1))
    monkeypatch.setattr("biped_gym.tools.cli.run_bench", lambda *a, **k: ran.append(1))
    subs = {"{file}": str(f), "{dir}": str(tmp_path), "{readonly}": str(ro), "{report}": str(rep)}
    args = [a for a in argv]
    for i, a in enumerate(args):
        for k, v in subs.items():
            a = a.replace(k, v)
        args[i] = a
    try:
        assert main(args) == 2
    finally:
        ro.chmod(0o700)
    assert not ran
    err = capsys.readouterr().err
    assert "--out" in err or "--json" in err
    if "{report}" in argv[-1]:
        assert main([*args, "--overwrite"]) == 0 and ran  # allowed when asked


def test_robustness_sweep_interrupted_then_resumed(tmp_path, short, monkeypatch):
    from biped_gym.tools.robustness import sweep_and_write

    def sweep(out, **kw):
        return sweep_and_write("wbc", short, 3, 0, out=out, workers=1, progress=False,
                               plot=False, **kw)  # fmt: skip

    def recs(out):
        doc = json.loads((out / "robustness.json").read_text())
        return [{k: v for k, v in r.items() if k not in VOLATILE} for r in doc["records"]]

    sweep(tmp_path / "ref")
    append = outputs.EpisodeLog.append

    def interrupt_after_one(self, rec):
        append(self, rec)
        raise KeyboardInterrupt

    monkeypatch.setattr(outputs.EpisodeLog, "append", interrupt_after_one)
    with pytest.raises(KeyboardInterrupt):
        sweep(tmp_path / "run")
    monkeypatch.setattr(outputs.EpisodeLog, "append", append)
    assert len(outputs.read_episodes(tmp_path / "run" / outputs.EPISODES_FILE)) == 1
    sweep(tmp_path / "run", resume=True)
    assert recs(tmp_path / "run") == recs(tmp_path / "ref")


@pytest.mark.parametrize(
    "argv",
    [
        ["pushmap", "--workers", "0"],
        ["pushmap", "--max-impulse", "nan"],
        ["robustness", "--episodes", "-3"],
        ["train", "--max-wall-s", "inf"],
    ],
)
def test_cli_numbers_refused_by_the_parser(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2 and argv[1] in capsys.readouterr().err


def test_killed_cli_sweep_resumes_to_the_same_records(tmp_path, short):
    # SIGKILL the evaluate process after 2 finished episodes, then --resume
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    path = os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])
    env = dict(os.environ, PYTHONPATH=path)

    def cli(out, *extra):
        return [sys.executable, "-m", "biped_gym.tools.cli", "evaluate", short,
                "--episodes", "5", "--out", str(out), "--workers", "1", "--no-plots",
                "--no-progress", *extra]  # fmt: skip

    subprocess.run(cli(tmp_path / "ref"), env=env, check=True, capture_output=True, timeout=300)
    out = tmp_path / "run"
    proc = subprocess.Popen(cli(out), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    log = out / outputs.EPISODES_FILE
    t0 = time.time()
    while time.time() - t0 < 240 and proc.poll() is None:
        if log.exists() and len(log.read_text().splitlines()) >= 2:
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.05)
    proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL, "the sweep finished before it was killed"
    n_kept = len(outputs.read_episodes(log))
    assert 2 <= n_kept < 5 and not (out / "results.json").exists()
    subprocess.run(cli(out, "--resume"), env=env, check=True, capture_output=True, timeout=300)
    assert _records(out) == _records(tmp_path / "ref")
