"""Tests of the reference-space residual: ResidualWBC(env, residual="references")."""

from __future__ import annotations

import io

import numpy as np
import pytest

from biped_gym.controllers.policy import WBCPolicy
from biped_gym.controllers.reference_offsets import REFERENCE_FIELDS
from biped_gym.tools.evaluate import ZeroPolicy, make_env
from biped_gym.wrappers import REFERENCE_OBS_FIELDS, REFERENCE_RANGES, ResidualPolicy, ResidualWBC

from residual_agents import LinearAgent, ZeroAgent, policy_rollout, wrapper_rollout

WALK = {"duration_s": 0.3, "command": {"n_steps": 2, "speed_kmh": 1.44}}
N_REF = len(REFERENCE_FIELDS)


def _base_actions(scenario, seed, n):
    env = make_env(scenario)
    pol = WBCPolicy()
    obs, _ = env.reset(seed=seed)
    acts, first = [], True
    for _ in range(n):
        a, _ = pol.predict(obs[None], None, episode_start=np.array([first]))
        first = False
        acts.append(a[0].copy())
        obs, _, term, trunc, _ = env.step(a[0])
        if term or trunc:
            break
    env.close()
    return np.array(acts), obs


def test_spaces_and_observation_layout():
    env = ResidualWBC(make_env(WALK), residual="references", decimation=20)
    assert env.action_space.shape == (N_REF,)
    assert env.observation_space.shape == (sum(n for _, n in REFERENCE_OBS_FIELDS),) == (72,)
    np.testing.assert_array_equal(env.residual_scale, REFERENCE_RANGES)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (72,)
    np.testing.assert_array_equal(obs[56:], 0.0)  # no base action and no offset yet
    obs, _, _, _, info = env.step(np.ones(N_REF))
    assert info["n_ticks"] == 20
    # the offsets low-passed toward the range (tau 20 ms over 20 ticks: 1 - 0.95**20)
    np.testing.assert_allclose(info["reference_offsets"], (1 - 0.95**20) * np.array(REFERENCE_RANGES))
    np.testing.assert_allclose(obs[-N_REF:], 1 - 0.95**20)
    np.testing.assert_array_equal(obs[56:68], info["base_action"])
    env.close()


def test_zero_action_is_bit_identical_to_the_base_controller():
    base_acts, base_final = _base_actions(WALK, 2, 300)
    spy_actions = []
    env = ResidualWBC(make_env(WALK), residual="references", decimation=20)
    inner_step = env.env.step

    def spy(a):
        spy_actions.append(np.array(a))
        return inner_step(a)

    env.env.step = spy
    env.reset(seed=2)
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(np.zeros(N_REF))
        done = term or trunc
    assert len(spy_actions) == len(base_acts) == 300
    np.testing.assert_array_equal(np.array(spy_actions), base_acts)
    np.testing.assert_array_equal(obs[:56], base_final)
    np.testing.assert_array_equal(info["reference_offsets"], 0.0)
    env.close()
    # and through ResidualPolicy on the bare env
    pol = ResidualPolicy(ZeroAgent(N_REF), residual="references", decimation=20, include_base_action=True,
                         residual_scale=None)  # fmt: skip
    bare = make_env(WALK)
    obs, _ = bare.reset(seed=2)
    acts, first = [], True
    for _ in range(300):
        a, _ = pol.predict(obs[None], None, episode_start=np.array([first]))
        first = False
        acts.append(a[0])
        obs, *_ = bare.step(a[0])
    np.testing.assert_array_equal(np.array(acts), base_acts)
    bare.close()


def test_offsets_change_the_actions_and_the_com_reference():
    base_acts, _ = _base_actions(WALK, 2, 100)
    pol = WBCPolicy()
    env = make_env(WALK)
    obs, _ = env.reset(seed=2)
    pol.set_reference_offsets([0.02, 0.0, 0.0, 0.0], 0, tau_s=0.0)
    a, _ = pol.predict(obs[None], None, episode_start=np.array([True]))
    ctrl = pol.controllers[0]
    # tau 0: the whole offset at once; the ZMP stage adds its own offset on top afterwards
    np.testing.assert_allclose(pol.reference_offsets(0), [0.02, 0, 0, 0])
    assert not np.array_equal(a[0], base_acts[0])
    assert ctrl.offsets.active
    pol.set_reference_offsets([0.0, 0.0, 0.05, 0.0], 0, tau_s=0.0)
    obs, *_ = env.step(a[0])
    pol.predict(obs[None])
    rot = ctrl.ref.base_rot
    np.testing.assert_allclose(rot[0, 2], np.sin(0.05))  # pitch about y: z tilts toward +x
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    env.close()


def test_same_seed_same_trajectory_and_policy_reproduces_wrapper():
    agent = LinearAgent(72, N_REF)
    trajs, ticks = [], []
    for _ in range(2):
        env = ResidualWBC(make_env(WALK), residual="references", decimation=20)
        traj, n = wrapper_rollout(env, agent, 3)
        trajs.append(traj)
        ticks.append(n)
    np.testing.assert_array_equal(trajs[0], trajs[1])
    assert ticks[0] == ticks[1] == 300
    assert np.abs(trajs[0][:, -N_REF:]).max() > 0.1  # the agent did move the references
    pol = ResidualPolicy(agent, residual="references", residual_scale=None, decimation=20,
                         include_base_action=True)  # fmt: skip
    obs, n = policy_rollout(pol, WALK, 3)
    assert n == ticks[0]
    np.testing.assert_array_equal(obs, trajs[0][-1][:56])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"residual": "joints"}, r"residual.*\['torques', 'references', 'steps'\]"),
        ({"residual": "references", "base_policy": None}, "base_policy.*'wbc'"),
        ({"residual": "references", "base_policy": ZeroPolicy()}, "base_policy.*'wbc'"),
        ({"residual": "references", "residual_scale": 0.2}, "residual_scale.*com_dx"),
        ({"residual": "references", "residual_scale": [0.03, 0.03, 0.1, 0.5]}, "residual_scale"),
        ({"residual": "references", "residual_scale": [0.03, 0.0, 0.1, 0.1]}, "residual_scale"),
        ({"residual": "references", "offset_tau_s": -1.0}, "offset_tau_s"),
        ({"residual": "references", "offset_tau_s": "fast"}, "offset_tau_s"),
    ],
)
def test_bad_arguments_name_the_key_and_allowed_values(kwargs, match):
    from biped_gym.errors import ConfigError

    env = make_env(WALK)
    with pytest.raises(ConfigError, match=match):
        ResidualWBC(env, **kwargs)
    env.close()


def test_bad_action_size():
    env = ResidualWBC(make_env(WALK), residual="references")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="4 elements"):
        env.step(np.zeros(12))
    env.close()


def test_exact_mcnemar_and_pairing():
    from biped_gym.tools.head_to_head import mcnemar_exact_p, paired_success

    assert mcnemar_exact_p(10, 2) == pytest.approx(2 * (1 + 12 + 66) / 2**12)
    assert mcnemar_exact_p(2, 10) == mcnemar_exact_p(10, 2)
    assert mcnemar_exact_p(0, 0) == 1.0 and mcnemar_exact_p(3, 3) == 1.0
    assert mcnemar_exact_p(0, 6) == pytest.approx(2 / 64)
    ok = {"survived": True, "distance_m": 1.0, "planned_distance_m": 1.0}
    bad = {"survived": False, "distance_m": 0.2, "planned_distance_m": 1.0}
    base = [{**ok, "seed": 0}, {**bad, "seed": 1}, {**bad, "seed": 2}, {**ok, "seed": 3}]
    other = [{**ok, "seed": 0}, {**ok, "seed": 1}, {**ok, "seed": 2}, {**bad, "seed": 3},
             {**ok, "seed": 9}]  # fmt: skip
    p = paired_success(base, other)
    assert (p["pairs"], p["both"], p["only_base"], p["only_other"], p["neither"]) == (4, 1, 1, 2, 0)
    assert p["mcnemar_p"] == pytest.approx(1.0)


def test_each_agent_is_paired_with_the_base_it_was_trained_on(tmp_path, monkeypatch):
    import json

    import biped_gym.tools.evaluate as ev
    from biped_gym.tools.commands import agent_base_spec, run_head_to_head

    stepping = {"footstep_adjustment": True}
    assert agent_base_spec({"base_policy": None}) == "wbc"
    assert agent_base_spec({"base_policy": "wbc"}) == "wbc"
    assert json.loads(agent_base_spec({"base_policy": stepping})) == stepping
    for name, base in (("step_agent", stepping), ("wbc_agent", "wbc"), ("pure", None)):
        (tmp_path / f"{name}.zip").write_bytes(b"")
        (tmp_path / f"{name}.residual.json").write_text(json.dumps(
            {"residual_scale": 1.0, "base_policy": base, "residual": "references",
             "eval_scenario": "flat_walk"}))  # fmt: skip
    ok = {"survived": True, "distance_m": 1.0, "planned_distance_m": 1.0}
    bad = {"survived": False, "distance_m": 0.1, "planned_distance_m": 1.0}
    succeeds = {  # seeds 0..3 per policy spec: the stepping base walks where WBC does not
        "wbc": [0, 0, 0, 1],
        agent_base_spec({"base_policy": stepping}): [1, 1, 1, 1],
        str(tmp_path / "step_agent.zip"): [1, 1, 0, 0],
        str(tmp_path / "wbc_agent.zip"): [0, 1, 0, 1],
        str(tmp_path / "pure.zip"): [0, 0, 0, 0],
    }
    seen = []

    def fake_head_to_head(policies, scenarios, episodes, seed, **kw):
        from biped_gym.tools.head_to_head import policy_labels, summarize

        seen.extend(policies)
        per = {}
        for spec, lab in zip(policies, policy_labels(policies), strict=True):
            rows = [{**(ok if w else bad), "seed": i, "scenario": "flat_walk", "policy": lab}
                    for i, w in enumerate(succeeds[spec])]  # fmt: skip
            per[lab] = {**summarize(rows), "rows": rows}
        return {"flat_walk": per}

    monkeypatch.setattr(ev, "head_to_head", fake_head_to_head)
    agents = [tmp_path / "step_agent.zip", tmp_path / "wbc_agent.zip", tmp_path / "pure.zip"]
    rep = run_head_to_head(agents, [], episodes=4, out=tmp_path / "rep", progress=False,
                           stream=io.StringIO())  # fmt: skip
    assert seen[:2] == ["wbc", agent_base_spec({"base_policy": stepping})]
    paired = json.loads((tmp_path / "rep" / "head_to_head.json").read_text())["paired"]
    per = paired["flat_walk"]
    step_base = agent_base_spec({"base_policy": stepping})
    by_base = {lab: (p["base"], p["only_base"], p["only_other"]) for lab, p in per.items()}
    assert by_base[step_base] == ("WBC alone", 0, 3)
    agent_lab, wbc_lab = "residual (references)", "residual (references) (wbc_agent)"
    assert by_base[agent_lab] == (step_base, 2, 0)  # against its own base, not WBC alone
    assert by_base[wbc_lab] == ("WBC alone", 0, 1)
    assert by_base["pure RL"] == ("WBC alone", 1, 0)
    assert f"{agent_lab} vs {step_base}" in rep["table"]


def test_committed_reference_agent_loads_and_reproduces_the_wrapper():
    """models/residual_ref_push.zip through make_policy on the bare env = ResidualWBC + the
    agent + its VecNormalize statistics, bit for bit (the first 1.5 s of a push_eval episode)."""
    pytest.importorskip("stable_baselines3")
    from pathlib import Path

    from biped_gym.evaluate import make_policy, read_agent_meta

    zp = Path(__file__).resolve().parents[1] / "models" / "residual_ref_push.zip"
    meta = read_agent_meta(zp)
    assert meta["residual"] == "references" and meta["base_policy"] == "wbc"
    pol = make_policy(str(zp))
    assert isinstance(pol, ResidualPolicy) and pol.residual == "references"
    env = ResidualWBC(make_env("push_eval"), residual="references", decimation=pol.decimation,
                      residual_scale=pol.residual_scale, offset_tau_s=pol.offset_tau_s)  # fmt: skip
    obs, _ = env.reset(seed=4)
    acts = []
    for _ in range(75):
        a, _ = pol.agent.predict(pol.obs_normalizer.normalize_obs(obs[None]), deterministic=True)
        acts.append(a[0])
        obs, *_ = env.step(a[0])
    env.close()
    assert np.abs(np.array(acts)).max() > 0.05  # the agent acts
    bare = make_env("push_eval")
    o, _ = bare.reset(seed=4)
    for t in range(75 * pol.decimation):
        a, _ = pol.predict(o[None], None, episode_start=np.array([t == 0]))
        o, *_ = bare.step(a[0])
    bare.close()
    np.testing.assert_array_equal(o, obs[:56])
