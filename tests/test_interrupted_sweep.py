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


# --------------------------------------------------------------------------- push map


def _fake_episode(calls):
    """A push-map episode without the simulator: survived below a threshold per direction,
    with a non-monotone hole (so the check episode and its second search run too)."""
    import math

    def episode(policy, scenario, seed, criterion="walk"):
        push = scenario.get("push") or []
        f = push[0]["force_n"] if push else [0.0, 0.0, 0.0]
        j = math.hypot(f[0], f[1]) * (push[0]["duration_s"] if push else 0.0)
        limit = 37.0 if f[1] == 0.0 else 12.0
        ok = j <= limit and not (f[1] == 0.0 and abs(j - 17.5) < 1e-6)
        calls.append(round(j, 6))
        return {"success": ok, "survived": ok, "fall_reason": None if ok else "tilt",
                "sim_time_s": 3.5, "distance_m": math.nan if j > 50 else 0.8,
                "robot_mass_kg": 30.0, "wall_s": 0.01 * len(calls)}  # fmt: skip

    return episode


def _map_cfg(**kw):
    from biped_gym.tools.push_map import PushMapConfig

    walk = {"name": "w", "duration_s": 3.5, "command": {"speed_kmh": 1.44, "step_period_s": 0.5,
            "double_support_ratio": 0.05, "n_steps": 4}}  # fmt: skip
    args = {"base_scenario": walk, "step_index": 1, "phases": (0.0, 0.5),
            "directions_deg": (0.0, 90.0), "impulse_max_ns": 80.0, "resolution_ns": 2.5}
    return PushMapConfig(**{**args, **kw})


def _map_doc(out):
    """push_map.json without the wall times (which differ run to run)."""
    doc = json.loads((out / "push_map.json").read_text())
    for m in doc.values():
        m.pop("wall_s")
        for c in m["cells"]:
            c.pop("wall_s")
            for e in c["episodes"]:
                e.pop("wall_s")
        m["unpushed"].pop("wall_s")
    return doc


@pytest.mark.parametrize("stop_after", [1, 4, 11])
def test_push_map_interrupted_then_resumed_gives_the_same_map(tmp_path, monkeypatch, stop_after):
    from biped_gym.tools import push_map as pm

    calls: list[float] = []
    monkeypatch.setattr(pm, "_episode", _fake_episode(calls))
    pols = {"a": "zero", "b": "zero"}

    def run(out, **kw):
        return pm.push_maps_to_folder(pols, _map_cfg(), out, workers=1, progress=False, **kw)

    ref, _ = run(tmp_path / "ref")
    n_total = len(calls)
    assert n_total == sum(m["n_episodes"] for m in ref.values())
    assert not ref["a"]["cells"][0]["monotone"]  # the hole at 17.5 N·s (the check: half of 35)
    append = outputs.EpisodeLog.append
    seen = []

    def interrupt(self, rec):
        append(self, rec)
        seen.append(rec)
        if len(seen) == stop_after:
            raise KeyboardInterrupt

    monkeypatch.setattr(outputs.EpisodeLog, "append", interrupt)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        run(out)
    monkeypatch.setattr(outputs.EpisodeLog, "append", append)
    assert len(outputs.read_episodes(out / outputs.EPISODES_FILE)) == stop_after
    assert not (out / "push_map.json").exists()
    with pytest.raises(ConfigError, match="earlier results"):
        run(out)  # neither --resume nor --overwrite: refused before any episode
    with pytest.raises(ConfigError, match=r"--resume.*config\.resolution_ns"):
        pm.push_maps_to_folder(pols, _map_cfg(resolution_ns=5.0), out, workers=1,
                               progress=False, resume=True)  # fmt: skip
    del calls[:]
    run(out, resume=True)
    assert len(calls) == n_total - stop_after  # the logged episodes were replayed, not re-run
    assert _map_doc(out) == _map_doc(tmp_path / "ref")
    assert len(outputs.read_episodes(out / outputs.EPISODES_FILE)) == n_total
    run(out, overwrite=True)  # replaced when asked
    assert _map_doc(out) == _map_doc(tmp_path / "ref")


def test_push_map_cells_advance_together_in_worker_processes(tmp_path):
    # workers > 1: the episodes come back from the pool and are logged as they finish
    from biped_gym.tools import push_map as pm

    serial, _ = pm.push_maps_to_folder({"a": "wbc"}, _tiny_real_cfg(), tmp_path / "s",
                                       workers=1, progress=False)  # fmt: skip
    par, _ = pm.push_maps_to_folder({"a": "wbc"}, _tiny_real_cfg(), tmp_path / "p",
                                    workers=2, progress=False)  # fmt: skip
    assert serial["a"]["unpushed"]["success"] and len(serial["a"]["cells"]) == 2
    s, p = _map_doc(tmp_path / "s"), _map_doc(tmp_path / "p")
    assert (s["a"].pop("workers"), p["a"].pop("workers")) == (1, 2) and s == p
    logged = outputs.read_episodes(tmp_path / "p" / outputs.EPISODES_FILE)
    assert len(logged) == par["a"]["n_episodes"]
    assert {(r["direction_deg"], r["phase"]) for r in logged} == {(None, None), (0.0, 0.0),
                                                                  (90.0, 0.0)}  # fmt: skip


def _tiny_real_cfg():
    """Two cells, 2 impulses each, of the walk's first 0.5 s (the push at 0.4 s)."""
    from biped_gym.tools.push_map import PushMapConfig

    walk = {"name": "start", "duration_s": 0.5, "command": {"speed_kmh": 1.44,
            "step_period_s": 0.5, "double_support_ratio": 0.05, "n_steps": 2}}  # fmt: skip
    return PushMapConfig(base_scenario=walk, step_index=0, phases=(0.0,),
                         directions_deg=(0.0, 90.0), impulse_max_ns=10.0, resolution_ns=5.0,
                         criterion="survive")  # fmt: skip


def test_cli_pushmap_resume_flag(tmp_path, monkeypatch, capsys):
    from biped_gym.tools import push_map as pm

    calls: list[float] = []
    monkeypatch.setattr(pm, "_episode", _fake_episode(calls))
    argv = ["pushmap", "--policy", "zero", "--scenario", "flat_walk", "--directions", "0",
            "--phases", "0", "--resolution", "20", "--max-impulse", "80", "--workers", "1",
            "--out", str(tmp_path), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    n = len(calls)
    assert main(argv) == 2 and "earlier results" in capsys.readouterr().err
    assert main([*argv, "--resume"]) == 0 and len(calls) == n  # all replayed
    assert main([*argv, "--overwrite"]) == 0 and len(calls) == 2 * n


# --------------------------------------------------------------------------- head-to-head


def test_head_to_head_interrupted_then_resumed(tmp_path, short, monkeypatch):
    import io

    from biped_gym.tools import commands

    monkeypatch.setattr(commands, "is_agent_zip", lambda a: True)  # "zero" stands for an agent

    def h2h(out, **kw):
        return commands.run_head_to_head(["zero"], [short], episodes=3, out=out, workers=1,
                                         progress=False, stream=io.StringIO(), **kw)  # fmt: skip

    def summary(out):
        doc = json.loads((out / "head_to_head.json").read_text())
        return doc["summary"]

    h2h(tmp_path / "ref")
    append = outputs.EpisodeLog.append
    seen = []

    def interrupt_after_four(self, rec):
        append(self, rec)
        seen.append(rec)
        if len(seen) == 4:
            raise KeyboardInterrupt

    monkeypatch.setattr(outputs.EpisodeLog, "append", interrupt_after_four)
    with pytest.raises(KeyboardInterrupt):
        h2h(tmp_path / "run")
    monkeypatch.setattr(outputs.EpisodeLog, "append", append)
    kept = outputs.read_episodes(tmp_path / "run" / outputs.EPISODES_FILE)
    assert [(r["policy"], r["seed"]) for r in kept] == [("WBC alone", 0), ("WBC alone", 1),
                                                         ("WBC alone", 2), ("zero", 0)]  # fmt: skip
    with pytest.raises(ConfigError, match="earlier results"):
        h2h(tmp_path / "run")
    with pytest.raises(ConfigError, match=r"--resume.*episodes: 3 there, 2 now"):
        commands.run_head_to_head(["zero"], [short], episodes=2, out=tmp_path / "run",
                                  workers=1, progress=False, stream=io.StringIO(),
                                  resume=True)  # fmt: skip
    h2h(tmp_path / "run", resume=True)
    assert summary(tmp_path / "run") == summary(tmp_path / "ref")
    assert _records(tmp_path / "run") == _records(tmp_path / "ref")
