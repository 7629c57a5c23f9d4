"""The built wheel works on its own: installed into a fresh venv, run outside the checkout.

The test builds the wheel from a copy of the sources (pyproject.toml, README.md,
biped_gym/), installs it with ``--no-deps`` into a new venv, and makes the test
interpreter's dependencies (mujoco, pinocchio, torch, ...) visible to that venv through
a ``.pth`` hook that processes their site-packages' ``.pth`` files *except* those of
biped_gym: an editable install's path finder would otherwise serve the checkout again.
Every run checks that ``biped_gym`` is imported from the venv, not from the checkout.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import biped_gym

ROOT = Path(__file__).resolve().parents[1]
PKG = Path(biped_gym.__file__).resolve().parent

#: Runs in the venv: where everything was imported from, and what the package ships.
CHECK = r"""
import importlib.metadata as md, json, sys, types
import mujoco
import biped_gym, biped_gym.evaluate as ev
from biped_gym import robot
from biped_gym.envs.scenario import SCENARIO_DIR, list_scenarios
from biped_gym.train import RL_CONFIG_DIR
from biped_gym.tools.experiments import default_experiments
scene = mujoco.MjModel.from_xml_path(str(robot.SCENE_PATH))
print(json.dumps({
    "file": biped_gym.__file__,
    "dist": str(md.distribution("biped_gym").locate_file("biped_gym/__init__.py")),
    "version": md.version("biped_gym"),
    "scenario_dir": str(SCENARIO_DIR),
    "scenarios": list_scenarios(),
    "rl_configs": sorted(p.stem for p in RL_CONFIG_DIR.glob("*.yaml")),
    "experiments": len(default_experiments()),
    "scene_keys": scene.nkey,
    "evaluate_is_module": isinstance(ev, types.ModuleType),
    "finders": [type(f).__module__ for f in sys.meta_path],
    "path": sys.path,
}))
"""


def _deps_hook(venv_site: Path) -> None:
    """Make this interpreter's site-packages importable in the venv, minus biped_gym's .pth."""
    dirs = [d for d in site.getsitepackages() if Path(d).is_dir()]
    (venv_site / "_test_deps_site.py").write_text(
        "import os, site, sys\n"
        f"for d in {dirs!r}:\n"
        "    sys.path.append(d)\n"
        "    for n in sorted(os.listdir(d)):\n"
        "        if n.endswith('.pth') and 'biped_gym' not in n:  # not the editable finder\n"
        "            site.addpackage(d, n, None)\n"
    )
    (venv_site / "_test_deps_site.pth").write_text("import _test_deps_site\n")


def _run(args, cwd, env, timeout=1800):
    res = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, (
        f"{args}\n--- stdout\n{res.stdout[-3000:]}\n--- stderr\n{res.stderr[-3000:]}"
    )
    return res


@pytest.mark.slow
def test_wheel_installs_and_runs_outside_the_checkout(tmp_path):
    pytest.importorskip("setuptools")
    if not (ROOT / "pyproject.toml").is_file():
        pytest.skip("needs the source checkout (pyproject.toml)")
    # 1. build the wheel from a clean copy of what the sdist would hold
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(
        ROOT / "biped_gym", src / "biped_gym", ignore=shutil.ignore_patterns("__pycache__")
    )
    dist = tmp_path / "dist"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check"]
    _run(
        [
            *pip,
            "wheel",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "-w",
            str(dist),
            ".",
        ],
        src,
        None,
    )
    (whl,) = dist.glob("biped_gym-*.whl")
    names = set(zipfile.ZipFile(whl).namelist())
    want = {
        f"biped_gym/configs/scenarios/{p.name}" for p in (PKG / "configs/scenarios").glob("*.yaml")
    }
    want |= {f"biped_gym/configs/rl/{p.name}" for p in (PKG / "configs/rl").glob("*.yaml")}
    want |= {"biped_gym/assets/biped.xml", "biped_gym/assets/scene.xml", "biped_gym/py.typed"}
    assert len(want) >= 18 + 3 + 3 and want <= names

    # 2. a fresh venv with only the wheel; the dependencies come through the hook
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp_path, None)
    py = venv / "bin" / "python"
    _run(
        [*pip, "--python", str(py), "install", "-q", "--no-deps", "--no-index", str(whl)],
        tmp_path,
        None,
    )
    venv_site = Path(
        _run(
            [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            tmp_path,
            None,
        ).stdout.strip()
    )
    _deps_hook(venv_site)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "BIPED_GYM_SCENARIO_DIR")}
    env.update(PYTHONNOUSERSITE="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    run = tmp_path / "run"  # outside the checkout: no ./biped_gym, no ./configs
    run.mkdir()

    # 3. everything is imported from the venv, and the package data is there
    info = json.loads(_run([str(py), "-c", CHECK], run, env).stdout.strip().splitlines()[-1])
    pkg = venv_site / "biped_gym"
    assert Path(info["file"]) == pkg / "__init__.py"
    assert Path(info["dist"]) == pkg / "__init__.py"  # the wheel's metadata, not the editable's
    assert Path(info["scenario_dir"]) == pkg / "configs" / "scenarios"
    assert not any("editable" in f for f in info["finders"])
    assert str(ROOT) not in info["path"] and str(PKG) not in info["path"]
    assert info["version"] == biped_gym.__version__
    assert info["scenarios"] == sorted(p.stem for p in (PKG / "configs/scenarios").glob("*.yaml"))
    assert info["rl_configs"] == [
        "ppo_pure", "ppo_residual", "ppo_residual_ref", "ppo_residual_step", "sac_residual",
        "sac_residual_ref", "sac_residual_ref_step", "sac_residual_step",
    ]
    assert info["experiments"] == 11  # configs/experiments.yaml is package data
    assert info["scene_keys"] == 1 and info["evaluate_is_module"]

    # 4. the console script of the wheel
    cli = str(venv / "bin" / "biped-gym")
    assert _run([cli, "--version"], run, env).stdout.strip() == f"biped-gym {biped_gym.__version__}"
    ev = _run(
        [
            cli,
            "evaluate",
            "flat_walk",
            "--episodes",
            "1",
            "--workers",
            "1",
            "--no-plots",
            "--no-progress",
            "--out",
            "ev",
        ],
        run,
        env,
    )
    assert "| flat_walk" in ev.stdout and "PASS" in ev.stdout
    rows = json.loads((run / "ev" / "results.json").read_text())
    assert len(rows) == 1 and rows[0]["survived"]
    _run(
        [
            cli,
            "train",
            "--config",
            "ppo_residual",
            "--timesteps",
            "64",
            "--no-progress",
            "--no-tensorboard",
            "--out",
            "agent/a.zip",
        ],
        run,
        env,
    )
    meta = json.loads((run / "agent" / "a.residual.json").read_text())
    assert (run / "agent" / "a.zip").is_file() and meta["timesteps"] == 64
