"""Tests for :mod:`biped_gym.controllers.preview`."""

from __future__ import annotations

import numpy as np
import pytest

from biped_gym.controllers.gait import GaitParams
from biped_gym.controllers.walk_planner import plan_walk
from biped_gym.controllers.preview import PreviewController, preview_gains, solve_dare

ZC = 0.685
FEET = np.array([[-0.0218, -0.08], [-0.0218, 0.08]])
PAPER_GAIT = GaitParams(speed_mps=0.4, step_period_s=0.5, double_support_ratio=0.05, n_steps=10)


def _augmented(dt: float = 0.001) -> tuple[np.ndarray, np.ndarray]:
    gn = preview_gains(dt, ZC, 9.81, 10, 1.0, 0.0, 1e-8)
    at = np.zeros((4, 4))
    at[0, 0] = 1.0
    at[0, 1:] = gn.c @ gn.a
    at[1:, 1:] = gn.a
    bt = np.concatenate(([gn.c @ gn.b], gn.b))[:, None]
    return at, bt


def test_dare_solution_satisfies_riccati_equation() -> None:
    at, bt = _augmented()
    q = np.diag([1.0, 0.0, 0.0, 0.0])
    r = np.array([[1e-8]])
    p = solve_dare(at, bt, q, r)
    rhs = at.T @ p @ at - at.T @ p @ bt @ np.linalg.solve(r + bt.T @ p @ bt, bt.T @ p @ at) + q
    assert np.allclose(p, rhs, rtol=1e-8, atol=1e-10 * np.abs(p).max())
    # Closed loop is stable.
    k = np.linalg.solve(r + bt.T @ p @ bt, bt.T @ p @ at)
    assert np.abs(np.linalg.eigvals(at - bt @ k)).max() < 1.0


def test_dare_matches_scipy() -> None:
    scipy_linalg = pytest.importorskip("scipy.linalg")
    at, bt = _augmented()
    q = np.diag([1.0, 0.0, 0.0, 0.0])
    r = np.array([[1e-8]])
    ref = scipy_linalg.solve_discrete_are(at, bt, q, r)
    assert np.allclose(solve_dare(at, bt, q, r), ref, rtol=1e-7, atol=1e-9 * np.abs(ref).max())


def test_gains_are_cached_and_read_only() -> None:
    a = PreviewController(0.001, ZC)
    b = PreviewController(0.001, ZC)
    assert a.gains is b.gains
    assert a.n_preview == 1600
    with pytest.raises(ValueError):
        a.gains.gp[0] = 1.0


def test_constant_reference_keeps_com_still_anywhere() -> None:
    pc = PreviewController(0.001, ZC)
    ref = np.full((500, 2), [0.3, -0.2])
    pos, vel, acc, zmp = pc.run(ref)
    assert np.allclose(pos, ref, atol=1e-12)
    assert np.allclose(vel, 0.0, atol=1e-9) and np.allclose(acc, 0.0, atol=1e-9)
    assert np.allclose(zmp, ref, atol=1e-12)


def test_outputs_are_consistent_with_cart_table() -> None:
    pc = PreviewController(0.001, ZC)
    ref = np.zeros(3000)
    ref[1000:] = 0.1
    pos, vel, acc, zmp = pc.run(ref)
    assert np.allclose(zmp, pos - ZC / 9.81 * acc)
    dt = 0.001
    jerk = np.diff(acc) / dt  # piecewise-constant input between samples
    pred = pos[:-1] + vel[:-1] * dt + acc[:-1] * dt**2 / 2 + jerk * dt**3 / 6
    assert np.allclose(pos[1:], pred, atol=1e-12)
    assert np.allclose(vel[1:], vel[:-1] + acc[:-1] * dt + jerk * dt**2 / 2, atol=1e-12)
    assert abs(pos[-1] - 0.1) < 1e-4  # settles on the final reference


def test_preview_time_controls_tracking_error() -> None:
    """Paper gait (1.44 km/h): 1.6 s preview ~1 mm, 0.5 s (paper's N_L = 500) several cm."""
    errs = {}
    for pt in (0.5, 1.6):
        plan = plan_walk(
            PAPER_GAIT, init_feet_xy=FEET, com_height_m=ZC, total_mass_kg=40.58, preview_time_s=pt
        )
        errs[pt] = np.abs(plan.zmp_com - plan.zmp_ref).max(axis=0)
    print(
        f"\npreview ZMP error max [x, y] mm: 0.5 s: {np.round(errs[0.5] * 1e3, 2)}, "
        f"1.6 s: {np.round(errs[1.6] * 1e3, 2)}"
    )
    assert errs[1.6].max() < 5e-3
    assert errs[0.5].max() > 1e-2
    assert errs[0.5].max() > 10 * errs[1.6].max()


def test_run_tracks_a_ten_second_plan() -> None:
    """A 10 s two-axis reference (x ramp, y square wave): finite outputs of its shape, the
    cart-table ZMP on the ramp and, away from the jumps, on the square wave, the CoM
    swaying inside it. (Speed is ``biped-gym bench``'s to measure, not a test's.)"""
    pc = PreviewController(0.001, ZC)
    ref = np.zeros((10_000, 2))
    ref[2000:, 0] = np.linspace(0, 3.0, 8000)
    ref[2000:, 1] = 0.08 * np.sign(np.sin(np.arange(8000) * 0.001 * np.pi / 0.5))
    out = pc.run(ref)
    for arr in out:
        assert arr.shape == ref.shape and np.all(np.isfinite(arr))
    pos, _vel, _acc, zmp = out
    err = np.abs(zmp - ref)
    assert err[:, 0].max() < 1e-3  # 0.5 mm
    assert err[:, 1].mean() < 1e-3  # 0.5 mm; up to 55 mm just after a jump
    assert np.abs(pos[:, 1]).max() < 0.08  # 69 mm


@pytest.mark.parametrize(
    ("kw", "key"),
    [
        ({"dt": 0.0}, "dt"),
        ({"com_height_m": -1.0}, "com_height_m"),
        ({"R": 0.0}, "R"),
        ({"Qe": -1.0}, "Qe"),
        ({"preview_time_s": 0.0}, "preview_time_s"),
    ],
)
def test_invalid_arguments_raise(kw: dict, key: str) -> None:
    args = {"dt": 0.001, "com_height_m": ZC} | kw
    with pytest.raises(ValueError, match=key):
        PreviewController(**args)


def _numpy_servo(pc: PreviewController, ref2: np.ndarray, ff: np.ndarray, x: np.ndarray):
    """The servo loop as numpy ran it before it was compiled (the oracle of the kernel)."""
    gn = pc.gains
    a, b, c, gi, gx = gn.a, gn.b, gn.c, gn.gi, gn.gx
    x_init = x.copy()
    out = np.empty((ref2.shape[0], 3, ref2.shape[1]))
    err_sum = np.zeros(ref2.shape[1])
    for k in range(ref2.shape[0]):
        out[k] = x
        err_sum += c @ x - ref2[k]
        u = -gi * err_sum - gx @ (x - x_init) - ff[k]
        x = a @ x + np.outer(b, u)
    return out[:, 0], out[:, 1], out[:, 2]


def test_servo_kernel_matches_the_numpy_loop() -> None:
    # the compiled loop rounds as numpy/OpenBLAS did: the plans are bit for bit the same
    from biped_gym.controllers.preview import _servo

    plan = plan_walk(PAPER_GAIT, init_feet_xy=FEET, com_height_m=ZC, total_mass_kg=40.58)
    pc = PreviewController(0.001, ZC)
    rng = np.random.default_rng(0)
    ref = np.ascontiguousarray(plan.zmp_ref[:1500])
    ff = rng.normal(0.0, 1e-2, ref.shape)
    x = np.zeros((3, 2))
    x[0] = ref[0] + 0.01
    want = _numpy_servo(pc, ref, ff, x)
    got = tuple(np.empty(ref.shape) for _ in range(3))
    gn = pc.gains
    _servo(ref, ff, x.copy(), gn.a, gn.b, gn.c, gn.gi, gn.gx, *got)
    for w, g in zip(want, got, strict=True):
        assert np.array_equal(w, g)


def test_fma_rounds_once() -> None:
    from numba import njit

    from biped_gym._jit import fma

    args = (0.1, 10.0, -1.0)  # 0.1 * 10 rounds to 1.0: only a fused add keeps the residue
    assert fma(*args) == 2.0**-54 and 0.1 * 10.0 - 1.0 == 0.0
    assert njit(lambda a, b, c: fma(a, b, c))(*args) == fma(*args)


def test_a_long_plan_costs_linear_time_and_bounded_memory() -> None:
    """n_steps 400 (a 202 s walk, 201,901 samples): the first predict's tracemalloc peak.
    Before the planner was made linear: 123 MB and 5.9 s (the holds after each step
    written to the end of the tables, the servo loop in numpy, every diagnostics row
    allocated at once); now about 89 MB (the plan's own tables are 67 MB) and 0.7 s."""
    import tracemalloc

    from biped_gym.controllers import WBCPolicy
    from biped_gym.tools.evaluate import make_env
    from biped_gym.tools.push_map import base_scenario_mapping

    def first_predict(n_steps):
        scen = base_scenario_mapping("flat_walk")
        scen["command"] = {**scen["command"], "n_steps": n_steps}
        env = make_env(scen)
        obs, _ = env.reset(seed=0)
        pol = WBCPolicy()
        tracemalloc.start()
        try:
            pol.predict(obs)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
            env.close()
        return pol.controllers[0].plan.n, peak

    first_predict(2)  # compiled kernels loaded
    n, peak = first_predict(400)
    assert n == 201_901
    assert peak < 105e6, f"{peak / 1e6:.0f} MB"  # 123 MB before
