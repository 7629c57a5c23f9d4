"""The nested controller configuration (``controllers/config.py``): defaults = paper.yaml,
nested and flat (deprecated) overrides, validation by dotted key, never mutated."""

from __future__ import annotations

import copy
import dataclasses
import warnings

import numpy as np
import pytest
import yaml

from biped_gym.controllers import WBCPolicy
from biped_gym.controllers.config import (
    CONTROLLER_CONFIG_DIR,
    FLAT_ALIASES,
    ControllerConfig,
    EstimatorConfig,
    WbcGains,
    get_path,
    load_controller_config,
)
from biped_gym.errors import ConfigError


def test_paper_yaml_equals_the_dataclass_defaults():
    assert load_controller_config("paper").to_dict() == ControllerConfig().to_dict()
    assert load_controller_config().to_dict() == ControllerConfig().to_dict()
    path = CONTROLLER_CONFIG_DIR / "paper.yaml"
    assert load_controller_config(path).to_dict() == ControllerConfig().to_dict()
    # every key of the YAML is a key of the config and the other way round
    raw = yaml.safe_load(path.read_text())
    assert raw == ControllerConfig().to_dict()


def test_a_config_round_trips_through_its_dict(tmp_path):
    cfg = ControllerConfig(mpc={"R": 1e-6}, qp={"gains": {"kp_base": [1.0, 2.0, 3.0]}})
    again = ControllerConfig(**cfg.to_dict())
    assert again.to_dict() == cfg.to_dict()
    p = tmp_path / "mine.yaml"
    p.write_text(yaml.safe_dump(cfg.to_dict()))
    assert WBCPolicy(str(p)).config.to_dict() == cfg.to_dict()


def test_nested_json_override_reaches_the_qp():
    """The override that used to fail with 'dict' object has no attribute 'reg_qdd'."""
    kp = [20.0, 60.0, 40.0]
    pol = WBCPolicy({"qp": {"gains": {"kp_base": kp}}, "qp_solver": "daqp"})
    g = pol.config.qp.gains
    assert isinstance(g, WbcGains) and isinstance(g.kp_base, np.ndarray)
    np.testing.assert_array_equal(g.kp_base, kp)
    assert g.kd_base.tolist() == WbcGains().kd_base.tolist()  # the rest stays default
    ctrl = pol._controller(0)
    np.testing.assert_array_equal(ctrl.qp.gains.kp_base, kp)
    with pytest.warns(DeprecationWarning, match=r"'qp\.gains'"):
        old = WBCPolicy({"gains": {"kp_base": kp}})
    np.testing.assert_array_equal(old.config.qp.gains.kp_base, kp)


@pytest.mark.parametrize(
    ("config", "key"),
    [
        ({"qp_solvr": "daqp"}, "qp_solvr"),
        ({"qp": {"gains": {"kp_bse": [1, 2, 3]}}}, "qp.gains.kp_bse"),
        ({"adaptations": {"base_relaxx": {}}}, "adaptations.base_relaxx"),
        ({"estimator": {"dt": 0.002}}, "estimator.dt"),  # set by the top-level dt
    ],
)
def test_unknown_keys_are_named_with_the_allowed_ones(config, key):
    with pytest.raises(ConfigError, match="unknown WBCPolicy config keys") as e:
        WBCPolicy(config)
    assert e.value.key == key and key in str(e.value) and "allowed" in str(e.value)


@pytest.mark.parametrize(
    ("config", "key", "text"),
    [
        ({"dt": 0.0}, "dt", "(0.0, 0.1]"),
        ({"qp_solver": "osqp"}, "qp_solver", "daqp"),
        ({"mpc": {"R": -1.0}}, "mpc.R", "(0.0, inf)"),
        ({"mpc": {"horizon": 0}}, "mpc.horizon", ">= 1"),
        ({"qp": {"gains": {"kp_base": [1.0, 2.0]}}}, "qp.gains.kp_base", "3 finite"),
        ({"qp": {"gains": {"w_base": -0.1}}}, "qp.gains.w_base", "[0.0, inf)"),
        ({"qp": {"limits": {"mu": 0.0}}}, "qp.limits.mu", "(0.0, 2.0]"),
        ({"qp": 3}, "qp", "mapping"),
        ({"gait": {"ramp_steps": 1.5}}, "gait.ramp_steps", "integer"),
        ({"gait": {"swing_xy_window": [0.6, 0.4]}}, "gait.swing_xy_window", "a < b"),
        ({"touchdown": {"late_wait_s": -1.0}}, "touchdown.late_wait_s", "[0.0, inf)"),
        ({"estimator": {"contact_force_hi": 10.0}}, "estimator.contact_force_hi", "10.0"),
        ({"footstep": {"reach_x_m": [0.3]}}, "footstep.reach_x_m", "(a, b)"),
        ({"footstep": {"obstacle_lift": "yes"}}, "footstep.obstacle_lift", "true or false"),
        ({"footstep": {"offsets_when_disturbed": 1}}, "footstep.offsets_when_disturbed",
         "true or false"),  # fmt: skip
        ({"adaptations": {"arm_swing": {"gain": "big"}}}, "adaptations.arm_swing.gain", "big"),
        ({"adaptations": {"uneven_cop": {"calm_only": 1}}}, "adaptations.uneven_cop.calm_only",
         "true or false"),  # fmt: skip
    ],
)
def test_bad_values_name_the_dotted_key_range_and_value(config, key, text):
    with pytest.raises(ConfigError) as e:
        ControllerConfig(**config)
    assert e.value.key == key
    assert str(e.value).startswith(key + ":") and text in str(e.value)


def test_every_flat_alias_resolves_and_warns():
    default = ControllerConfig()
    for flat, path in FLAT_ALIASES.items():
        value = get_path(default, path)  # the dotted key exists
        with pytest.warns(DeprecationWarning, match=path.replace(".", r"\.")):
            got = getattr(default, flat)  # reading a flat key
        assert got is value
    with pytest.warns(DeprecationWarning, match=r"'mpc\.R'"):
        cfg = ControllerConfig(mpc_R=1e-8, mpc_horizon=20)
    assert cfg.mpc.R == 1e-8 and cfg.mpc.horizon == 20
    with pytest.warns(DeprecationWarning, match=r"'qp\.limits\.mu'"):
        pol = WBCPolicy({"mu": 0.5, "cop_x_max": 0.1, "slow_base_gains": None})
    assert pol.config.qp.limits.mu == 0.5 and pol.config.qp.limits.cop_x_max == 0.1
    assert pol.config.qp.slow_base_gains is None
    with warnings.catch_warnings():  # the top-level keys are not deprecated
        warnings.simplefilter("error")
        cfg = ControllerConfig(footstep_adjustment=True, qp_solver="piqp")
    assert cfg.footstep_adjustment and cfg.qp_solver == "piqp"


def test_flat_and_nested_keys_merge():
    with pytest.warns(DeprecationWarning):
        cfg = ControllerConfig(qp={"limits": {"cop_margin": 0.02}}, mu=0.4)
    assert cfg.qp.limits.cop_margin == 0.02 and cfg.qp.limits.mu == 0.4
    assert cfg.qp.gains.w_base == 0.6


def test_the_controller_never_changes_its_config():
    from biped_gym.controllers.controller import WBCController

    with pytest.warns(DeprecationWarning):
        cfg = ControllerConfig(mu=0.5, cop_x_max=0.1)
    before = copy.deepcopy(cfg.to_dict())
    ctrl = WBCController(cfg)
    ctrl.qp.set_friction(0.3)
    ctrl.qp.set_cop_x(-0.02, 0.02)
    assert cfg.to_dict() == before
    assert ctrl.qp.limits.mu == 0.3 and cfg.qp.limits.mu == 0.5
    # the estimator runs at the controller's dt (defined once, at the top)
    ctrl2 = WBCController(ControllerConfig(dt=0.002))
    assert ctrl2.est.cfg.dt == 0.002 and ctrl2.cfg.estimator.dt == EstimatorConfig().dt


def test_sections_validate_on_their_own():
    with pytest.raises(ConfigError, match=r"qp\.gains\.kd_arm") as e:
        WbcGains(kd_arm=np.array([1.0, -1.0]))
    assert e.value.key == "qp.gains.kd_arm"
    g = WbcGains()
    assert dataclasses.replace(g, w_base=1.0).kp_base is g.kp_base  # no copies


def test_a_config_pickles_and_copies():
    import pickle

    cfg = ControllerConfig(mpc={"R": 1e-4}, adaptations={"uneven_cop": {"cop_x_m": None}})
    for again in (pickle.loads(pickle.dumps(cfg)), copy.deepcopy(cfg)):
        assert again.to_dict() == cfg.to_dict() and again is not cfg


def test_paper_yaml_is_package_data_and_names_resolve(tmp_path, monkeypatch):
    from pathlib import Path

    import biped_gym
    from biped_gym.controllers.config import resolve_controller_config

    pkg = Path(biped_gym.__file__).resolve().parent
    assert CONTROLLER_CONFIG_DIR.resolve() == pkg / "configs" / "controller"
    assert (CONTROLLER_CONFIG_DIR / "paper.yaml").is_file()
    monkeypatch.chdir(tmp_path)  # a ./paper.yaml elsewhere does not shadow the name
    (tmp_path / "configs").mkdir()
    assert resolve_controller_config("paper") == CONTROLLER_CONFIG_DIR / "paper.yaml"
    assert resolve_controller_config("paper.yaml") == CONTROLLER_CONFIG_DIR / "paper.yaml"
    with pytest.raises(ConfigError, match="paper"):
        resolve_controller_config("nope")


def test_dotted_keys_reach_their_section_and_bad_ones_are_named():
    """``{"qp.limits.mu": 0.5}`` (the short form of a nested override on the command line)
    sets the nested value; an unknown or bad dotted key is rejected naming it."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # dotted keys are not aliases
        cfg = ControllerConfig(**{"qp.limits.mu": 0.5, "qp": {"limits": {"fz_max": 1000.0}}})
    assert cfg.qp.limits.mu == 0.5 and cfg.qp.limits.fz_max == 1000.0
    for bad, key in (
        ({"qp.limits.muu": 1.0}, "qp.limits.muu"),
        ({"qp.limits.mu": "x"}, "qp.limits.mu"),
    ):
        with pytest.raises(ConfigError) as e:
            ControllerConfig(**bad)
        assert e.value.key == key and key in str(e.value)
