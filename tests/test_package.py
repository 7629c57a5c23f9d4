"""Packaging: configs as package data, version, optional extras, submodule names."""

from __future__ import annotations

import builtins
import re
from pathlib import Path

import pytest
import yaml

import biped_gym
from biped_gym._optional import MissingExtraError, optional_import
from biped_gym.tools.cli import main
from biped_gym.envs.scenario import SCENARIO_DIR, list_scenarios, load_scenario, scenario_dir
from biped_gym.tools.train import RL_CONFIG_DIR, load_rl_config, resolve_config

PKG = Path(biped_gym.__file__).resolve().parent


def test_configs_are_package_data():
    # both folders live inside the package, so a wheel carries them
    for d in (SCENARIO_DIR, RL_CONFIG_DIR):
        assert d.is_dir() and PKG in d.resolve().parents
    assert {"flat_walk", "push_train", "randomized"} <= set(list_scenarios())
    assert sorted(p.stem for p in RL_CONFIG_DIR.glob("*.yaml")) == [
        "ppo_pure",
        "ppo_residual",
        "ppo_residual_ref",
        "ppo_residual_step",
        "sac_residual",
        "sac_residual_ref",
        "sac_residual_ref_step",
        "sac_residual_step",
    ]
    # no second copy beside the package (the old checkout layout)
    assert not list((PKG.parent / "configs").glob("**/*.yaml"))


def test_names_resolve_to_the_packaged_files(tmp_path, monkeypatch):
    monkeypatch.delenv("BIPED_GYM_SCENARIO_DIR", raising=False)
    # a ./configs folder in the working directory does not shadow the packaged files
    (tmp_path / "configs" / "scenarios").mkdir(parents=True)
    (tmp_path / "configs" / "rl").mkdir()
    (tmp_path / "configs" / "scenarios" / "flat_walk.yaml").write_text("friction: 0.1\n")
    (tmp_path / "configs" / "scenarios" / "only_here.yaml").write_text("friction: 0.1\n")
    (tmp_path / "configs" / "rl" / "ppo_residual.yaml").write_text("{}\n")
    monkeypatch.chdir(tmp_path)
    s = load_scenario("flat_walk")
    assert Path(s.source) == SCENARIO_DIR / "flat_walk.yaml"
    assert s.sample().friction != 0.1
    with pytest.raises(ValueError, match="unknown scenario 'only_here'"):
        load_scenario("only_here")
    assert resolve_config("ppo_residual") == RL_CONFIG_DIR / "ppo_residual.yaml"
    assert resolve_config("ppo_residual.yaml") == RL_CONFIG_DIR / "ppo_residual.yaml"
    # a path is a path: the local file, not the packaged one
    assert resolve_config("configs/rl/ppo_residual.yaml") == Path("configs/rl/ppo_residual.yaml")
    assert load_scenario("configs/scenarios/flat_walk.yaml").sample().friction == 0.1
    with pytest.raises(ValueError, match="unknown RL config 'configs/rl/nope.yaml'"):
        resolve_config("configs/rl/nope.yaml")


def test_scenario_dir_env_var(tmp_path, monkeypatch):
    (tmp_path / "mine.yaml").write_text(yaml.safe_dump({"friction": 0.55}))
    monkeypatch.setenv("BIPED_GYM_SCENARIO_DIR", str(tmp_path))
    assert scenario_dir() == tmp_path
    assert list_scenarios() == ["mine"]
    assert load_scenario("mine").sample().friction == 0.55
    where = re.escape(str(tmp_path))
    with pytest.raises(ValueError, match=f"valid names: mine .*looked in {where}"):
        load_scenario("flat_walk")
    monkeypatch.delenv("BIPED_GYM_SCENARIO_DIR")
    assert scenario_dir() == SCENARIO_DIR


def test_rl_config_path_forms(tmp_path):
    f = tmp_path / "my.yaml"
    f.write_text((RL_CONFIG_DIR / "ppo_residual.yaml").read_text())
    assert load_rl_config(f) == load_rl_config("ppo_residual")
    with pytest.raises(ValueError, match=r"allowed: a YAML path or one of \['ppo_pure'"):
        load_rl_config("nope")


@pytest.fixture
def block_imports(monkeypatch):
    """``block_imports("stable_baselines3", ...)``: those packages fail to import."""

    def block(*names: str) -> None:
        real = builtins.__import__

        def fake(name, globals=None, locals=None, fromlist=(), level=0):
            if level == 0 and name.partition(".")[0] in names:
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            return real(name, globals, locals, fromlist, level)

        monkeypatch.setattr(builtins, "__import__", fake)

    return block


def test_optional_import_names_the_extra(block_imports):
    block_imports("stable_baselines3", "imageio", "some_other_pkg")
    with pytest.raises(
        MissingExtraError, match=r"this needs stable-baselines3: install biped_gym\[rl\]"
    ):
        with optional_import("rl"):
            from stable_baselines3.common.vec_env import VecNormalize  # noqa: F401
    with pytest.raises(MissingExtraError, match=r"this needs imageio: install biped_gym\[video\]"):
        with optional_import("video"):
            import imageio.v2  # noqa: F401
    # a module that is no part of the extra is not dressed up as one
    with pytest.raises(ModuleNotFoundError) as exc:
        with optional_import("rl"):
            import some_other_pkg  # noqa: F401
    assert not isinstance(exc.value, MissingExtraError)
    allowed = r"allowed: \['ray', 'rl', 'video'\]"
    with pytest.raises(ValueError, match=r"extra: unknown extra 'gpu'; " + allowed):
        with optional_import("gpu"):
            pass


def test_missing_extras_at_the_call_sites(block_imports, tmp_path, capsys):
    block_imports("stable_baselines3", "imageio")
    from biped_gym.tools.evaluate import make_policy
    from biped_gym.tools.train import load_rl_config
    from biped_gym.tools.video import render_episode

    with pytest.raises(MissingExtraError, match="install biped_gym"):
        load_rl_config("ppo_residual")
    zips = sorted((PKG.parent / "models").glob("*.zip"))
    if zips:  # the checkout's trained agents (not part of the package)
        with pytest.raises(MissingExtraError, match="stable-baselines3"):
            make_policy(str(zips[0]))
    with pytest.raises(MissingExtraError, match=r"imageio: install biped_gym\[video\]"):
        render_episode("zero", "standing", tmp_path / "v.mp4")
    # the console script prints the message, not a traceback, and exits with 2
    assert main(["train", "--timesteps", "8", "--out", str(tmp_path / "a.zip")]) == 2
    err = capsys.readouterr().err
    assert "biped-gym train: error: this needs stable-baselines3: install biped_gym[rl]" in err
    assert not (tmp_path / "a_run").exists()
