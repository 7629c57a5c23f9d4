"""The sweeps' process pool: a safe start method per platform, the same records with either."""

from __future__ import annotations

import json

import pytest

from biped_gym.tools import parallel
from biped_gym.tools.commands import run_evaluate

VOLATILE = ("wall_s", "timing_us_per_tick")  # wall-clock figures differ run to run


@pytest.mark.parametrize(
    ("platform", "method"),
    [("linux", "fork"), ("darwin", "spawn"), ("win32", "spawn"), ("freebsd14", "spawn")],
)
def test_fork_only_on_linux(platform, method):
    assert parallel.start_method(platform) == method


def _records(out):
    rows = json.loads((out / "results.json").read_text())
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]


def test_spawned_workers_give_the_forked_workers_records(tmp_path, monkeypatch):
    # macOS's pool (spawn: each worker imports the package afresh) against Linux's (fork)
    short = tmp_path / "short.yaml"
    short.write_text("name: short\nduration_s: 0.25\n")

    def run(out):
        run_evaluate([str(short)], episodes=4, out=out, workers=2, plots=False, progress=False)
        return _records(out)

    forked = run(tmp_path / "fork")
    monkeypatch.setattr(parallel, "start_method", lambda platform=None: "spawn")
    spawned = run(tmp_path / "spawn")
    assert len(forked) == 4 and spawned == forked
