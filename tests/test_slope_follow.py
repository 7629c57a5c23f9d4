"""Slope following (``adaptations.slope_follow``): the kernel and its effect."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_gym.controllers.reference import (
    PAR_ALPHA,
    PAR_BAND,
    PAR_FORCE,
    PAR_LEN,
    RefOut,
    RefPlan,
    RefSensed,
    RefState,
    slope_follow,
)


def _pitched(deg: float) -> np.ndarray:
    """Sole rotation pitched toe-up by ``deg`` (a rising slope along +x)."""
    a = math.radians(-deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _run(deg: float, ticks: int = 2000):
    z = np.zeros
    # plan sample 0: right foot stance, left foot swinging (slope_follow reads only contact)
    plan = RefPlan(*(z((1, 3)),) * 3, *(z((1, 2, 3)),) * 3, np.array([[True, False]]),
                   z(1), z((1, 2)), z((1, 2)), z((1, 3, 2)))  # fmt: skip
    wrench = np.zeros((2, 6))
    wrench[0, 2] = 400.0
    sole_pos = np.array([[0.4, -0.08, 0.07], [0.2, 0.08, 0.1]])
    sole_rot = np.stack([_pitched(deg), _pitched(deg)])
    sensed = RefSensed(wrench, sole_pos, sole_rot)
    par = np.zeros(PAR_LEN)
    par[PAR_FORCE], par[PAR_ALPHA] = 60.0, 0.01
    par[PAR_BAND : PAR_BAND + 2] = np.radians([3.0, 5.0])
    state = np.array([0.0, 0.0])
    st = RefState(z(2), state, z(2, bool), z((2, 3)), z(2), z(2))
    tick = np.zeros(3)
    for _ in range(ticks):
        com = (np.array([0.45, 0.0, 0.7]), np.array([0.4, 0.0, 0.0]), np.zeros(3))
        feet = np.array([[0.4, -0.08, 0.0], [0.55, 0.08, 0.03]])
        foot = (feet, np.zeros((2, 3)), np.zeros((2, 3)))
        foot[1][1, 0] = 1.0  # swing foot moving forward at 1 m/s
        out = RefOut(*com, *foot, z(2), z(2), z(2), z(2), z(2))
        slope_follow(tick, par, plan, sensed, st, out)
    return state, com, foot


def test_flat_ground_changes_nothing():
    for deg in (0.0, 1.6, -2.9):
        _, com, foot = _run(deg)
        assert com[0][2] == 0.7 and com[1][2] == 0.0
        assert foot[0][1, 2] == 0.03 and foot[1][1, 2] == 0.0


@pytest.mark.parametrize("deg", [10.0, -10.0])
def test_references_lie_on_the_sensed_slope(deg):
    state, com, foot = _run(deg)
    s = math.tan(math.radians(deg))
    assert state[0] == pytest.approx(s, rel=1e-6)  # slope from the loaded sole's pitch
    assert state[1] == pytest.approx(0.4, rel=1e-6)  # stance x
    # the swing foot 0.15 m ahead of the stance sole is lifted by s * 0.15, with its velocity
    assert foot[0][1, 2] == pytest.approx(0.03 + s * 0.15, rel=1e-6)
    assert foot[1][1, 2] == pytest.approx(s * 1.0, rel=1e-6)
    assert foot[0][0, 2] == pytest.approx(0.0, abs=1e-9)  # the stance sole stays put
    assert com[0][2] == pytest.approx(0.7 + s * 0.05, rel=1e-6)


def test_deadband_fades_in():
    s4 = _run(4.0)[2][0][1, 2] - 0.03
    s5 = _run(5.0)[2][0][1, 2] - 0.03
    assert 0.0 < s4 < 0.6 * math.tan(math.radians(4.0)) * 0.15
    assert s5 == pytest.approx(math.tan(math.radians(5.0)) * 0.15, rel=1e-6)


@pytest.mark.parametrize("band", [(5.0, 3.0), (-1.0, 2.0), (1.0,), (0.0, 90.0)])
def test_bad_deadband_is_named(band):
    from biped_gym.controllers.controller import ControllerConfig

    with pytest.raises(ValueError, match=r"adaptations\.slope_follow\.deadband_deg"):
        ControllerConfig(adaptations={"slope_follow": {"deadband_deg": band}})
