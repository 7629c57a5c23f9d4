"""RL Zoo compatibility: the shipped RL configs load in rl_zoo3 unchanged, biped-gym train
reads the same files, the Monitor counts agent steps, and an RL Zoo run folder evaluates.

The tests that need rl_zoo3 (the optional ``zoo`` extra) skip when it is absent."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from biped_gym.errors import ConfigError  # noqa: E402
from biped_gym.tools.evaluate import make_env  # noqa: E402
from biped_gym.tools.train import RL_CONFIG_DIR, load_rl_config  # noqa: E402
from biped_gym.wrappers import ResidualWBC  # noqa: E402

SHORT = {"duration_s": 0.2, "command": {"n_steps": 0, "speed_kmh": 0.0}}
CONFIGS = sorted(p.stem for p in RL_CONFIG_DIR.glob("*.yaml"))
REPO = Path(__file__).resolve().parents[1]


def test_every_shipped_config_is_in_rl_zoo_format():
    import yaml

    assert {"ppo_residual", "ppo_residual_ref", "sac_residual", "sac_residual_ref"} <= set(CONFIGS)
    for name in CONFIGS:
        raw = yaml.safe_load((RL_CONFIG_DIR / f"{name}.yaml").read_text())
        assert set(raw) == {"BipedWBC-v0", "biped_gym"}, name
        env = raw["BipedWBC-v0"]
        # nothing RL Zoo would pass on to the algorithm that the algorithm does not take
        for key in ("algo", "vec_env", "eval", "checkpoint_freq", "max_wall_s", "wrapper_kwargs"):
            assert key not in env, (name, key)
        assert isinstance(env["policy_kwargs"], str)
        (wrapper,) = env["env_wrapper"]
        assert list(wrapper) == ["biped_gym.wrappers.ResidualWBC"]
        cfg = load_rl_config(name)
        assert cfg["wrapper_kwargs"] == wrapper["biped_gym.wrappers.ResidualWBC"]
        assert cfg["algo"] == raw["biped_gym"]["algo"]
        assert isinstance(cfg["policy_kwargs"], dict)


def test_the_torque_residual_config_reads_as_before():
    """The committed residual_ppo_push agent's config, now in RL Zoo format: the same values."""
    cfg = load_rl_config("ppo_residual")
    meta = json.loads((REPO / "models" / "residual_ppo_push.residual.json").read_text())
    old = meta["config"]
    for key in ("algo", "policy", "n_envs", "vec_env", "normalize", "env_kwargs", "wrapper_kwargs",
                "eval", "checkpoint_freq", "batch_size", "n_epochs", "learning_rate", "gamma",
                "gae_lambda", "clip_range", "target_kl"):  # fmt: skip
        assert cfg[key] == old[key], key
    pk = cfg["policy_kwargs"]
    assert pk["activation_fn"] == "nn.Tanh" and old["policy_kwargs"]["activation_fn"] == "tanh"
    assert {k: v for k, v in pk.items() if k != "activation_fn"} == {
        k: v for k, v in old["policy_kwargs"].items() if k != "activation_fn"
    }


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        ({"BipedWBC-v0": {}, "extra": {}}, r"top-level keys \['extra'\]"),
        ({"BipedWBC-v0": {}, "biped_gym": {"n_steps": 3}}, r"n_steps.*allowed: \['algo'"),
        ({"BipedWBC-v0": {"algo": "ppo"}, "biped_gym": {"algo": "ppo"}}, "both under"),
        ({"BipedWBC-v0": {"env_wrapper": "gym.wrappers.TimeLimit"}}, "env_wrapper must be"),
        ({"BipedWBC-v0": {"env_wrapper": ["a", "b"]}}, "env_wrapper must name one"),
        ({"BipedWBC-v0": {"policy_kwargs": "dict(net_arch=__import__('os'))"}}, "policy_kwargs"),
        ({"BipedWBC-v0": {"policy_kwargs": "dict(("}}, "policy_kwargs: not a Python"),
        ({"BipedWBC-v0": {"frame_stack": 4}}, "frame_stack"),
        (
            {"BipedWBC-v0": {"env_wrapper": "biped_gym.wrappers.ResidualWBC",
                             "wrapper_kwargs": {}}},  # fmt: skip
            "not both",
        ),
    ],
)
def test_bad_rl_zoo_style_configs_name_the_key(raw, match):
    with pytest.raises(ConfigError, match=match):
        load_rl_config(raw)


def test_string_policy_kwargs_are_parsed_without_eval():
    cfg = load_rl_config(
        {"BipedWBC-v0": {"policy_kwargs": "dict(log_std_init=-1.5, activation_fn=nn.ReLU, "
                                          "net_arch=dict(pi=[8], vf=[8]), ortho_init=False)",
                         "normalize": "dict(norm_obs=True, norm_reward=False)"}}  # fmt: skip
    )
    assert cfg["policy_kwargs"] == {
        "log_std_init": -1.5, "activation_fn": "nn.ReLU", "net_arch": {"pi": [8], "vf": [8]},
        "ortho_init": False,
    }  # fmt: skip
    assert cfg["normalize"] == {"norm_obs": True, "norm_reward": False}


@pytest.mark.parametrize("residual", ["torques", "references"])
def test_monitor_inside_counts_agent_steps(tmp_path, residual):
    """SB3's make_vec_env (as RL Zoo calls it) wraps Monitor first, then the env_wrapper:
    ResidualWBC moves the Monitor outside, so it counts agent steps."""
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(
        lambda: make_env(SHORT), n_envs=1, seed=0, monitor_dir=str(tmp_path),
        wrapper_class=ResidualWBC,
        wrapper_kwargs={"decimation": 20, "residual": residual},
    )  # fmt: skip
    venv.reset()
    n_act = venv.action_space.shape[0]
    episodes, n = [], 0
    while len(episodes) < 2:
        _, _, dones, infos = venv.step(np.zeros((1, n_act), np.float32))
        n += 1
        if dones[0]:
            episodes.append((n, infos[0]["episode"]["l"], infos[0]["is_success"]))
            n = 0
    venv.close()
    # 0.2 s = 200 ticks = 10 agent steps per episode, not 200
    assert episodes[0][:2] == (10, 10) and episodes[1][:2] == (10, 10)
    assert episodes[0][2] is True  # standing still for 0.2 s: no fall, nothing planned
    lines = (tmp_path / "0.monitor.csv").read_text().splitlines()
    assert [ln.split(",")[1] for ln in lines[2:4]] == ["10", "10"]


def test_render_fps_is_the_agent_rate():
    env = ResidualWBC(make_env(SHORT), decimation=40, residual="references")
    assert env.metadata["render_fps"] == 25
    env.close()


@pytest.mark.parametrize("name", CONFIGS)
def test_configs_load_in_rl_zoo_experiment_manager(tmp_path, name):
    pytest.importorskip("rl_zoo3")
    import argparse

    from rl_zoo3.exp_manager import ExperimentManager

    algo = load_rl_config(name)["algo"]
    mgr = ExperimentManager(
        argparse.Namespace(), algo, "BipedWBC-v0", str(tmp_path), n_timesteps=64, eval_freq=-1,
        config=str(RL_CONFIG_DIR / f"{name}.yaml"), env_kwargs={"scenario": SHORT}, seed=0,
        verbose=0, device="cpu",
    )  # fmt: skip
    model, saved = mgr.setup_experiment()
    env = model.get_env()
    inner = env.venv.envs[0] if hasattr(env, "venv") else env.envs[0]
    assert isinstance(inner, ResidualWBC)
    want = load_rl_config(name)["wrapper_kwargs"]
    assert inner.decimation == want["decimation"]
    assert inner.residual == want.get("residual", "torques")
    assert model.__class__.__name__.lower() == algo
    assert saved["n_timesteps"] == load_rl_config(name)["n_timesteps"]
    env.close()


@pytest.mark.slow
def test_rl_zoo_train_run_folder_evaluates(tmp_path):
    """A tiny `python -m rl_zoo3.train` run of the reference residual; `biped-gym evaluate
    --policy RUN_FOLDER` (make_policy) runs it on the bare env."""
    pytest.importorskip("rl_zoo3")
    from biped_gym.evaluate import evaluate, make_policy, read_agent_meta
    from biped_gym.wrappers import ResidualPolicy

    cmd = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "BipedWBC-v0",
        "--gym-packages", "biped_gym", "--conf-file", str(RL_CONFIG_DIR / "ppo_residual_ref.yaml"),
        "-n", "256", "--eval-freq", "-1", "--log-folder", str(tmp_path), "--seed", "0",
        "--env-kwargs", "scenario:'push_train'", "-params", "n_steps:64", "batch_size:64",
    ]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=REPO)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    run = tmp_path / "ppo" / "BipedWBC-v0_1"
    assert (run / "BipedWBC-v0.zip").is_file()
    meta = read_agent_meta(run)
    assert meta["residual"] == "references" and meta["base_policy"] == "wbc"
    # the Monitor logged agent steps: the 3.5 s push_train episodes are <= 175 agent steps
    lengths = []
    for f in run.glob("*.monitor.csv"):
        lengths += [int(ln.split(",")[1]) for ln in f.read_text().splitlines()[2:]]
    assert lengths and max(lengths) <= 175
    pol = make_policy(str(run))
    assert isinstance(pol, ResidualPolicy) and pol.residual == "references"
    assert pol.obs_normalizer is not None
    rows = evaluate(str(run), SHORT, episodes=1, seed=0)
    assert rows[0]["steps"] == 200
    bad = tmp_path / "empty"
    bad.mkdir()
    with pytest.raises(ValueError, match="not an RL Zoo run"):
        make_policy(str(bad))
