"""The sweeps' executors. The process pool: fork only on Linux, the same records spawned. The
Ray backend: the same episode records as the process pool, crashed workers retried, Ctrl-C
keeps the delivered episodes; bad --backend/--address refused before any work."""

from __future__ import annotations

import json
import os
import sys

import pytest

from biped_gym._optional import MissingExtraError
from biped_gym.errors import ConfigError
from biped_gym.tools import outputs, parallel
from biped_gym.tools.cli import main
from biped_gym.tools.commands import run_evaluate
from biped_gym.tools.parallel import check_backend, parallel_map

VOLATILE = ("wall_s", "timing_us_per_tick")  # wall-clock figures differ run to run


@pytest.fixture
def short(tmp_path):
    p = tmp_path / "short.yaml"
    p.write_text("name: short\nduration_s: 0.25\n")
    return str(p)


@pytest.fixture(scope="module")
def ray():
    """ray, shut down after this module (parallel_map starts a local instance of 2 CPUs)."""
    ray = pytest.importorskip("ray")
    from ray import cloudpickle

    # the helpers below travel by value: Ray's workers cannot import this test module
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield ray
    cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    ray.shutdown()


def _records(out):
    rows = json.loads((out / "results.json").read_text())
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]


def _eval(short, out, **kw):
    return run_evaluate([short], episodes=4, out=out, workers=2, plots=False, progress=False,
                        **kw)  # fmt: skip


@pytest.mark.parametrize(
    ("platform", "method"),
    [("linux", "fork"), ("darwin", "spawn"), ("win32", "spawn"), ("freebsd14", "spawn")],
)
def test_the_pool_forks_only_on_linux(platform, method):
    assert parallel.start_method(platform) == method


def test_spawned_workers_give_the_forked_workers_records(tmp_path, short, monkeypatch):
    # macOS's pool (spawn: each worker imports the package afresh) against Linux's (fork)
    _eval(short, tmp_path / "fork")
    monkeypatch.setattr(parallel, "start_method", lambda platform=None: "spawn")
    _eval(short, tmp_path / "spawn")
    assert len(_records(tmp_path / "fork")) == 4
    assert _records(tmp_path / "spawn") == _records(tmp_path / "fork")


def test_ray_gives_the_process_pools_records_and_keeps_them_on_ctrl_c(
    tmp_path, short, ray, monkeypatch, capsys
):
    # the process pool first: forking once Ray's threads run in this process is not safe
    _eval(short, tmp_path / "process")
    _eval(short, tmp_path / "ray", backend="ray")
    assert ray.is_initialized() and ray.cluster_resources()["CPU"] == 2
    assert _records(tmp_path / "ray") == _records(tmp_path / "process")
    assert len(_records(tmp_path / "ray")) == 4
    # Ctrl-C after the 2nd delivered episode: the rest cancelled, the 2 kept; --resume ends it
    append = outputs.EpisodeLog.append
    calls = []

    def interrupt_after_two(self, rec):
        append(self, rec)
        calls.append(rec)
        if len(calls) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(outputs.EpisodeLog, "append", interrupt_after_two)
    out = tmp_path / "interrupted"
    with pytest.raises(KeyboardInterrupt):
        _eval(short, out, backend="ray")
    monkeypatch.setattr(outputs.EpisodeLog, "append", append)
    assert len(outputs.read_episodes(out / outputs.EPISODES_FILE)) == 2
    _eval(short, out, backend="ray", resume=True)
    assert "2 finished episodes kept, 2 to run" in capsys.readouterr().out
    assert _records(out) == _records(tmp_path / "process")


def _exit_once(job):
    """Kill the worker process on item 2 the first time (a crash), else ``x + 100``."""
    x, mark = job
    if x == 2 and not os.path.exists(mark):
        open(mark, "w").close()
        os._exit(1)
    return x + 100


def test_a_crashed_ray_worker_is_retried(tmp_path, ray):
    mark = str(tmp_path / "crashed")
    got = []
    res = parallel_map(_exit_once, [(i, mark) for i in range(4)], workers=2, backend="ray",
                       on_result=got.append)  # fmt: skip
    assert os.path.exists(mark)  # the worker did crash
    assert res == [100, 101, 102, 103] and sorted(got) == res


def _raise_on_one(x):
    if x == 1:
        raise ConfigError("item 1 is bad", key="x")
    return x


def test_an_error_in_a_ray_task_is_raised_as_itself(ray):
    with pytest.raises(ConfigError, match="item 1 is bad"):
        parallel_map(_raise_on_one, range(3), workers=2, backend="ray")


@pytest.mark.parametrize(
    ("backend", "address", "match"),
    [
        ("dask", None, r"backend 'dask'; allowed: \['process', 'ray'\]"),
        ("process", "auto", "address 'auto' needs backend ray"),
        ("ray", "nohost", "address 'nohost'; allowed: 'auto'"),
        ("ray", "head:99999", "address 'head:99999'"),
    ],
)
def test_bad_backend_or_address_is_refused(backend, address, match):
    with pytest.raises(ConfigError, match=match):
        check_backend(backend, address)
    with pytest.raises(ConfigError, match=match):
        parallel_map(abs, [1], backend=backend, address=address)


def test_ray_missing_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails
    with pytest.raises(MissingExtraError, match=r"backend ray: .*biped_gym\[ray\]"):
        check_backend("ray")
    out = tmp_path / "map"
    assert main(["pushmap", "--backend", "ray", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--backend ray" in err and "biped_gym[ray]" in err
    assert not out.exists()  # refused before any work


def test_cli_bad_backend_flags_refused_before_any_work(tmp_path, capsys, monkeypatch):
    ran = []
    monkeypatch.setattr("biped_gym.tools.cli.run_robustness", lambda *a, **k: ran.append(1))
    out = str(tmp_path / "rob")
    assert main(["robustness", "--address", "auto", "--out", out]) == 2
    assert "--address 'auto' needs --backend ray" in capsys.readouterr().err
    assert main(["robustness", "--backend", "ray", "--address", "x", "--out", out]) == 2
    assert "--address 'x'; allowed: 'auto'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["evaluate", "--backend", "dask"])
    assert "--backend: invalid choice: 'dask'" in capsys.readouterr().err
    assert not ran
