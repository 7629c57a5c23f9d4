"""Uneven-ground CoP range (``adaptations.uneven_cop``) and the QP's CoP bounds."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import biped_gym  # noqa: F401
from biped_gym.controllers import WBCPolicy
from biped_gym.controllers.adaptations import soles_disagree
from biped_gym.controllers.controller import ControllerConfig, WBCController
from biped_gym.errors import ConfigError

SHORT_WALK = {
    "duration_s": 1.5,
    "command": {"speed_kmh": 1.44, "step_period_s": 0.5, "double_support_ratio": 0.05,
                "n_steps": 2},
}  # fmt: skip


def _rot_y(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def test_soles_disagree_on_tilt_or_height_of_two_loaded_soles():
    w = np.zeros((2, 6))
    w[:, 2] = 200.0
    pos = np.zeros((2, 3))
    rot = np.stack([_rot_y(10.0), _rot_y(10.0)])  # same slope: agree
    cos8 = math.cos(math.radians(8.0))
    assert not soles_disagree(w, pos, rot, 60.0, cos8, 0.025)
    rot[1] = _rot_y(1.0)  # 9 deg apart
    assert soles_disagree(w, pos, rot, 60.0, cos8, 0.025)
    rot[1] = _rot_y(3.0)  # 7 deg apart
    assert not soles_disagree(w, pos, rot, 60.0, cos8, 0.025)
    rot[:] = np.eye(3)
    pos[1, 2] = 0.03  # a 3 cm step
    assert soles_disagree(w, pos, rot, 60.0, cos8, 0.025)
    w[1, 2] = 50.0  # one sole barely loaded: no verdict
    assert not soles_disagree(w, pos, rot, 60.0, cos8, 0.025)


def _qp_cops(config: dict, scenario, ticks: int, seed: int = 0):
    """Run ``ticks`` control ticks; per tick, the QP's CoP x of each loaded sole [m]
    (NaN where unloaded) and the bounds it was solved under."""
    env = gym.make("BipedWBC-v0", scenario=scenario)
    pol = WBCPolicy(config)
    obs, _ = env.reset(seed=seed)
    cops, bounds = np.full((ticks, 2), np.nan), np.full((ticks, 2, 2), np.nan)
    for k in range(ticks):
        act, _ = pol.predict(obs)
        ctrl = pol.controllers[0]
        nv = ctrl.qp.x.size - 12
        bounds[k] = [ctrl.qp.foot_cop_x(0), ctrl.qp.foot_cop_x(1)]
        wr = ctrl.qp.x[nv:].reshape(2, 6)
        for i in range(2):
            if wr[i, 2] > 20.0:
                cops[k, i] = -wr[i, 4] / wr[i, 2]
        obs, _, term, trunc, _ = env.step(act)
        if term or trunc:
            break
    return cops, bounds, pol.diagnostics()


@pytest.mark.slow
def test_cop_x_bounds_hold_in_the_qp_solution():
    """``cop_x_min`` / ``cop_x_max`` bound the QP's CoP; the whole sole's range is used
    beyond them on the same walk, so the bound is what keeps it in."""
    free, _, _ = _qp_cops({"adaptations": {"uneven_cop": {"cop_x_m": None}}}, SHORT_WALK, 1500)
    assert np.nanmax(np.abs(free)) > 0.06
    cops, bounds, _ = _qp_cops(
        {"qp": {"limits": {"cop_x_min": -0.06, "cop_x_max": 0.06}}}, SHORT_WALK, 1500
    )
    assert np.allclose(bounds[~np.isnan(bounds)].reshape(-1, 2), [-0.06, 0.06])
    assert np.nanmax(np.abs(cops)) <= 0.06 + 1e-6


@pytest.mark.slow
def test_flat_ground_never_narrows_the_cop_range():
    """On flat ground the detector stays off and the actions equal those without it."""
    acts = []
    for cfg in ({}, {"adaptations": {"uneven_cop": {"cop_x_m": None}}}):
        env = gym.make("BipedWBC-v0", scenario=SHORT_WALK)
        pol = WBCPolicy(cfg)
        obs, _ = env.reset(seed=3)
        run = []
        for _ in range(1500):
            a, _ = pol.predict(obs)
            run.append(a)
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
        acts.append(np.array(run))
        if cfg == {}:
            assert pol.diagnostics()["n_uneven"] == 0
    assert np.array_equal(acts[0], acts[1])


@pytest.mark.slow
def test_stairs_narrow_the_cop_range_and_the_qp_keeps_it():
    """The first stairs edge switches the range on (a straddling or overhanging sole);
    while on, every loaded sole's QP CoP lies within 5 cm of the ankle."""
    cops, bounds, diag = _qp_cops({}, "stairs", 2600)
    assert diag["n_uneven"] >= 1
    on = np.all(np.isclose(bounds, [-0.05, 0.05]), axis=(1, 2))
    assert on.sum() > 300  # held for uneven_hold_s after each detection
    c = cops[on]
    assert np.nanmax(np.abs(c)) <= 0.05 + 1e-6
    assert bounds[0, 0, 1] > 0.1  # the whole sole's range at the start


def test_an_empty_cop_range_is_rejected():
    """cop_x_max behind the heel's usable edge (heel + cop_margin) leaves no CoP range."""
    with pytest.raises(ValueError, match="CoP x range is empty"):
        WBCController(ControllerConfig(qp={"limits": {"cop_x_max": -0.115}}))


@pytest.mark.parametrize(
    ("key", "kw"),
    [
        ("adaptations.uneven_cop.cop_x_m", {"cop_x_m": (0.05, -0.05)}),
        ("adaptations.uneven_cop.cop_x_m", {"cop_x_m": (-0.2, 0.05)}),
        ("adaptations.uneven_cop.cop_x_m", {"cop_x_m": "narrow"}),
        ("adaptations.uneven_cop.tilt_deg", {"tilt_deg": 0.0}),
        ("adaptations.uneven_cop.step_m", {"step_m": -0.01}),
        ("adaptations.uneven_cop.hold_s", {"hold_s": math.inf}),
        ("qp.limits.cop_x_max", {"cop_x_max": 0.2}),
        ("qp.limits.cop_x_min", {"cop_x_min": 0.05, "cop_x_max": 0.04}),
    ],
)
def test_bad_cop_settings_are_rejected_by_name(key, kw):
    qp = key.startswith("qp")
    section = {"qp": {"limits": kw}} if qp else {"adaptations": {"uneven_cop": kw}}
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")) as e:
        ControllerConfig(**section)
    assert e.value.key == key
