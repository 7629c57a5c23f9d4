"""Tests of SB3 training and head-to-head evaluation (biped_gym/train.py, cli train/evaluate).

Each training run is a few hundred control ticks on a 0.2 s scenario (small nets,
``n_envs=1``, DummyVecEnv), saved, loaded and evaluated.
"""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from biped_gym.tools.cli import main, run_head_to_head  # noqa: E402
from biped_gym.tools.evaluate import (  # noqa: E402
    evaluate,
    make_policy,
    read_agent_meta,
    vecnormalize_path,
)
from biped_gym.tools.train import (  # noqa: E402
    EVAL_SEED_OFFSET,
    RL_CONFIG_DIR,
    TRAIN_SEED_OFFSET,
    load_rl_config,
    make_wrapped_env,
    train,
)
from biped_gym.wrappers import ResidualPolicy  # noqa: E402

TINY = {"duration_s": 0.2, "command": {"n_steps": 0, "speed_kmh": 0.0}}


def tiny_config(algo: str, base="wbc", **extra):
    cfg = {
        "algo": algo,
        "policy": "MlpPolicy",
        "n_timesteps": 64,
        "n_envs": 1,
        "vec_env": "dummy",
        "normalize": {"norm_obs": True, "norm_reward": True},
        "env_kwargs": {"scenario": TINY},
        "wrapper_kwargs": {"base_policy": base, "decimation": 10},
        "eval": {"scenario": TINY, "n_episodes": 1, "freq": 32},
        "checkpoint_freq": 32,
        "policy_kwargs": {"net_arch": [16, 16]},
    }
    if algo == "ppo":
        cfg.update({"n_steps": 32, "batch_size": 16, "n_epochs": 2})
    else:
        cfg.update({"buffer_size": 1000, "learning_starts": 16, "batch_size": 16})
    cfg.update(extra)
    return {"BipedWBC-v0": cfg}


@pytest.mark.parametrize(
    "name", ["ppo_residual", "sac_residual", "ppo_pure", "sac_residual_step", "ppo_residual_step"]
)
def test_shipped_configs_load(name):
    cfg = load_rl_config(name)
    assert cfg["algo"] in ("ppo", "sac") and cfg["n_timesteps"] >= 1
    assert (RL_CONFIG_DIR / f"{name}.yaml").is_file()
    env = make_wrapped_env(TINY, cfg["wrapper_kwargs"])
    assert env.decimation == cfg["wrapper_kwargs"]["decimation"]
    env.close()


def test_bad_configs_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown RL config"):
        load_rl_config("no_such_config")
    bad = tiny_config("ppo", learning_rat=1e-3)
    with pytest.raises(ValueError, match="learning_rat"):
        load_rl_config(bad)
    with pytest.raises(ValueError, match="algo"):
        load_rl_config({"BipedWBC-v0": {"algo": "dqn"}})
    with pytest.raises(ValueError, match="vec_env"):
        load_rl_config({"BipedWBC-v0": {"vec_env": "ray"}})
    with pytest.raises(ValueError, match="max_wall_s"):
        load_rl_config({"BipedWBC-v0": {"max_wall_s": -1}})
    with pytest.raises(ValueError, match="resume"):
        train(tiny_config("ppo"), out=tmp_path / "a.zip", resume=tmp_path / "none.zip")


def _rollout(pol, seed=0):
    rows = evaluate(pol, TINY, episodes=1, seed=seed)
    return rows[0]


@pytest.mark.slow
def test_ppo_residual_train_save_load_evaluate_resume(tmp_path):
    out = train(tiny_config("ppo"), out=tmp_path / "ppo.zip", seed=1, progress=False)
    assert out.is_file() and vecnormalize_path(out).is_file()
    run = tmp_path / "ppo_run"
    assert list((run / "checkpoints").glob("ppo_*_steps.zip"))
    assert list((run / "checkpoints").glob("ppo_vecnormalize_*_steps.pkl"))
    assert (run / "eval" / "evaluations.npz").is_file()
    assert "successes" in np.load(run / "eval" / "evaluations.npz").files  # info["is_success"]
    assert (tmp_path / "ppo.curve.png").is_file()
    meta = read_agent_meta(out)
    assert meta["algo"] == "ppo" and meta["base_policy"] == "wbc"
    assert meta["decimation"] == 10 and meta["timesteps"] == 64 and meta["agent_obs_dim"] == 68
    assert meta["steps_per_s_this_run"] > 0
    pol = make_policy(str(out))
    assert isinstance(pol, ResidualPolicy) and pol.obs_normalizer is not None
    # shapes and no NaN from the agent itself
    env = make_wrapped_env(TINY, {"decimation": 10})
    obs, _ = env.reset(seed=0)
    act, _ = pol.agent.predict(pol.obs_normalizer.normalize_obs(obs), deterministic=True)
    assert act.shape == (12,) and np.all(np.isfinite(act))
    env.close()
    # deterministic=True: two evaluations give identical episodes, without NaN
    a, b = _rollout(pol), _rollout(make_policy(str(out)))
    assert a["n_steps"] == 200 and a["return"] == b["return"]
    assert a["distance_m"] == b["distance_m"] and np.isfinite(a["return"])
    # resume from a checkpoint (+ its VecNormalize) to 96 steps in total
    ckpt = sorted((run / "checkpoints").glob("ppo_*_steps.zip"))[-1]
    out2 = train(
        tiny_config("ppo"),
        out=tmp_path / "ppo2.zip",
        timesteps=96,
        resume=ckpt,
        progress=False,
        tensorboard=False,
    )
    meta2 = read_agent_meta(out2)
    assert meta2["timesteps"] >= 96 and meta2["resumed_from"] == str(ckpt)


@pytest.mark.slow
def test_sac_residual_and_seed_offsets(tmp_path):
    out = train(tiny_config("sac"), out=tmp_path / "sac.zip", progress=False, tensorboard=False)
    meta = read_agent_meta(out)
    assert meta["algo"] == "sac"
    pol = make_policy(str(out))
    from stable_baselines3 import SAC

    assert isinstance(pol.agent, SAC)
    a, b = _rollout(pol, seed=2), _rollout(make_policy(str(out)), seed=2)
    assert a["return"] == b["return"] and np.isfinite(a["return"])
    assert TRAIN_SEED_OFFSET >= 10_000 and EVAL_SEED_OFFSET >= 10_000


@pytest.mark.slow
def test_cli_pure_rl_and_head_to_head_table(tmp_path):
    scen = tmp_path / "tiny.yaml"
    scen.write_text(yaml.safe_dump(TINY))
    cfg = tiny_config("ppo", base=None, eval={"scenario": str(scen), "n_episodes": 1, "freq": 0})
    cfg_path = tmp_path / "pure.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg))
    pure = tmp_path / "pure.zip"
    rc = main(
        ["train", "--config", str(cfg_path), "--timesteps", "48", "--out", str(pure)]
        + ["--no-progress", "--no-tensorboard"]
    )
    assert rc == 0 and read_agent_meta(pure)["base_policy"] is None
    res_cfg = tiny_config("ppo", eval={"scenario": str(scen), "n_episodes": 1, "freq": 0})
    resid = train(res_cfg, out=tmp_path / "res.zip", progress=False, tensorboard=False)
    buf = io.StringIO()
    rep = run_head_to_head(
        [resid, pure], [], episodes=2, out=tmp_path / "rep", progress=False, stream=buf
    )
    text = buf.getvalue()
    for label in ("WBC alone", "residual", "pure RL", "success", "max tilt", "energy"):
        assert label in text
    summ = json.loads((tmp_path / "rep" / "head_to_head.json").read_text())["summary"]
    assert set(summ["tiny"]) == {"WBC alone", "residual", "pure RL"}
    assert summ["tiny"]["WBC alone"]["episodes"] == 2
    assert summ["tiny"]["WBC alone"]["seeds"] == [0, 1]
    assert rep["results"]["tiny"]["WBC alone"]["success"] == 2  # standing 0.2 s
    # the console script dispatches --policy <agent zip> to the head-to-head table
    rc = main(
        ["evaluate", str(scen), "--policy", str(resid), "--episodes", "1", "--workers", "1"]
        + ["--out", str(tmp_path / "rep2"), "--no-progress"]
    )
    assert rc == 0 and (tmp_path / "rep2" / "head_to_head.md").is_file()
    with pytest.raises(ValueError, match="not an agent"):
        run_head_to_head([tmp_path / "nope.zip"], [str(scen)], progress=False)


def test_interrupted_train_leaves_a_loadable_checkpoint(tmp_path, monkeypatch):
    from stable_baselines3.common.callbacks import BaseCallback

    import biped_gym.tools.train as tr

    class CtrlC(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 32:
                raise KeyboardInterrupt
            return True

    real = tr._callbacks
    monkeypatch.setattr(tr, "_callbacks", lambda *a: [*real(*a), CtrlC()])
    with pytest.raises(KeyboardInterrupt):
        train(tiny_config("ppo"), out=tmp_path / "ppo.zip", seed=1, progress=False)
    last = tmp_path / "ppo_run" / "ppo_interrupted.zip"
    assert last.is_file() and not (tmp_path / "ppo.zip").exists()
    assert read_agent_meta(last)["timesteps"] >= 32
    pol = make_policy(str(last))  # loads, with its VecNormalize statistics
    assert isinstance(pol, ResidualPolicy) and pol.obs_normalizer is not None


def test_failed_train_leaves_no_run_folder(tmp_path):
    with pytest.raises(ValueError):
        train(tiny_config("ppo"), out=tmp_path / "ppo.zip", resume=tmp_path / "missing.zip",
              progress=False)  # fmt: skip
    assert not (tmp_path / "ppo_run").exists()


def test_training_curve_png(tmp_path):
    from biped_gym.tools.train import curve_path, plot_training_curve

    run = tmp_path / "a_run"
    assert plot_training_curve(run, tmp_path / "x.png") is None  # no evaluation yet
    (run / "eval").mkdir(parents=True)
    np.savez(run / "eval" / "evaluations.npz", timesteps=np.array([100, 200]),
             results=np.array([[1.0, 2.0], [3.0, 5.0]]), ep_lengths=np.array([[5, 5], [5, 5]]),
             successes=np.array([[0.0, 1.0], [1.0, 1.0]]))  # fmt: skip
    (run / "eval" / "wall_clock.json").write_text(json.dumps({"evaluations": [[100, 3.0], [200, 7.5]]}))
    out = plot_training_curve(run, curve_path(tmp_path / "a.zip"))
    assert out == tmp_path / "a.curve.png"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


@pytest.mark.slow
def test_reference_residual_train_and_load(tmp_path):
    cfg = tiny_config("ppo", wrapper_kwargs={"residual": "references", "decimation": 10,
                                             "residual_scale": [0.04, 0.04, 0.15, 0.15]})  # fmt: skip
    out = train(cfg, out=tmp_path / "ref.zip", seed=0, progress=False, tensorboard=False)
    meta = read_agent_meta(out)
    assert meta["residual"] == "references" and meta["agent_obs_dim"] == 72
    assert meta["residual_scale"] == [0.04, 0.04, 0.15, 0.15] and meta["offset_tau_s"] == 0.02
    pol = make_policy(str(out))
    assert isinstance(pol, ResidualPolicy) and pol.residual == "references"
    a, b = _rollout(pol), _rollout(make_policy(str(out)))
    assert a["n_steps"] == 200 and a["return"] == b["return"]


@pytest.mark.slow
def test_step_residual_train_and_load(tmp_path):
    # the shipped step configs' base: offsets only where the planner answers a disturbance
    base = {"footstep_adjustment": True, "footstep": {"offsets_when_disturbed": True}}
    cfg = tiny_config("sac", wrapper_kwargs={"residual": "steps", "decimation": 10,
                                             "base_policy": base})  # fmt: skip
    out = train(cfg, out=tmp_path / "step.zip", seed=0, progress=False, tensorboard=False)
    meta = read_agent_meta(out)
    assert meta["residual"] == "steps" and meta["agent_obs_dim"] == 76
    assert meta["base_policy"] == base
    assert meta["residual_scale"] == [0.1, 0.1, 0.1]
    pol = make_policy(str(out))
    assert isinstance(pol, ResidualPolicy) and pol.residual == "steps"
    assert pol.base_policy.config.footstep_adjustment
    assert pol.base_policy.config.footstep.offsets_when_disturbed
    a, b = _rollout(pol), _rollout(make_policy(str(out)))
    assert a["n_steps"] == 200 and a["return"] == b["return"]
