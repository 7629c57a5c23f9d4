"""WBCPolicy in BipedWBC-v0, fully floating, only the 12 joint torques acting.

These run the real closed loop (1 kHz, the paper's sensor model unless the
scenario says otherwise) and print what they measure.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import biped_gym  # noqa: F401  (registers the env)
from biped_gym import robot
from biped_gym.controllers import WBCPolicy

pytestmark = pytest.mark.slow  # whole episodes of the closed loop


def _run(scenario, seed: int = 0, config=None):
    env = gym.make("BipedWBC-v0", scenario=scenario, record_trace=True)
    policy = WBCPolicy(config)
    obs, _ = env.reset(seed=seed)
    tau_max = robot.torque_limits(env.unwrapped.model)
    start = True
    max_tau_ratio = 0.0
    while True:
        act, _ = policy.predict(obs[None], episode_start=np.array([start]))
        start = False
        max_tau_ratio = max(max_tau_ratio, float(np.abs(act).max()))
        obs, _, term, trunc, info = env.step(act[0])
        if term or trunc:
            break
    metrics = info["episode_metrics"]
    diag = policy.diagnostics(0)
    env.close()
    assert max_tau_ratio <= 1.0  # every torque within its limit (tau = a * tau_max)
    del tau_max
    return metrics, diag, env.unwrapped


def test_stands_10_s():
    m, diag, env = _run("standing")
    com = np.asarray(env.trace["com"])
    drift = float(np.linalg.norm(com[-1, :2] - com[0, :2]))
    print(
        f"\nstanding 10 s: CoM drift {drift * 100:.2f} cm, max tilt "
        f"{np.degrees(m['max_tilt_rad']):.2f} deg, QP failures {diag['n_qp_failures']}"
    )
    assert m["survived"]
    assert drift < 0.01
    assert np.degrees(m["max_tilt_rad"]) < 1.0
    assert diag["n_qp_failures"] == 0


@pytest.fixture(scope="module")
def flat_walk():
    return _run("flat_walk")


def test_flat_walk_paper_gait(flat_walk):
    m, diag, _ = flat_walk
    print(
        f"\nflat walk 10 x 0.2 m @ 1.44 km/h: survived {m['survived']}, distance "
        f"{m['distance_m']:.3f} m, min true-ZMP margin {m['min_zmp_margin_true_m'] * 1000:.1f} mm, "
        f"min measured-ZMP margin {m['min_zmp_margin_m'] * 1000:.1f} mm, slip R/L "
        f"{m['foot_slip_m']['right'] * 100:.2f}/{m['foot_slip_m']['left'] * 100:.2f} cm, "
        f"QP failures {diag['n_qp_failures']}"
    )
    assert m["survived"]
    assert abs(m["distance_m"] - 2.0) <= 0.1
    assert diag["n_qp_failures"] == 0


def test_flat_walk_zmp_inside_support_polygon(flat_walk):
    m, _, _ = flat_walk
    # The true ZMP (contact forces) never leaves the support polygon (1 mm tolerance
    # for the discretisation of the contact points).
    assert m["min_zmp_margin_true_m"] >= -0.001


def test_flat_walk_foot_slip_below_1cm(flat_walk):
    """Foot slip per foot < 1 cm on the paper's walk (0.92/0.93 cm measured with the
    swing-leg ZMP correction of the CoM plan; 1.17/1.22 cm without it)."""
    m, _, _ = flat_walk
    print(
        f"\nflat walk foot slip R/L {m['foot_slip_m']['right'] * 100:.2f}/"
        f"{m['foot_slip_m']['left'] * 100:.2f} cm (limit 1 cm)"
    )
    assert max(m["foot_slip_m"].values()) < 0.01


def test_fast_walk_reaches_5p5_kmh():
    """6 km/h (0.5 m, 0.3 s, no double support): walks all 10 steps, peak >= 5.5 km/h."""
    m, diag, _ = _run("fast_walk")
    print(
        f"\nfast walk: survived {m['survived']}, distance {m['distance_m']:.2f} m, peak "
        f"{m['peak_speed_mps'] * 3.6:.2f} km/h, peak |foot yaw torque| "
        f"{m['max_abs_foot_yaw_torque_nm']:.1f} N*m, QP failures {diag['n_qp_failures']}"
    )
    assert m["survived"] and m["peak_speed_mps"] * 3.6 >= 5.5
    # 10 steps of 0.5 m plus 2 + 2 shorter acceleration and deceleration steps: 5 m
    assert abs(m["distance_m"] - 5.0) <= 0.25
    assert diag["n_qp_failures"] == 0
