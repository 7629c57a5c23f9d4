"""Whole-body QP: solver agreement on recorded QPs, KKT quality, failure fallback."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import biped_gym  # noqa: F401
from biped_gym.controllers import WBCPolicy
from biped_gym.controllers.qp_solvers import QpResult, make_solver
from biped_gym.controllers.wbc import N_EQ, N_INEQ, NX

SHORT_WALK = {
    "duration_s": 1.2,
    "command": {
        "speed_kmh": 1.44,
        "step_period_s": 0.5,
        "double_support_ratio": 0.05,
        "n_steps": 2,
    },
}


#: Worst relative difference between the compiled and the NumPy reference QP build,
#: filled by the ``recorded_qps`` fixture (one entry per QP array).
BUILD_DIFF: dict[str, float] = {}
#: Observations of the recorded walk.
OBS: list[np.ndarray] = []


def _compare_builds(ctrl) -> None:
    """Rebuild this tick's QP with the plain NumPy reference and compare."""
    qp = ctrl.qp
    fast = qp.snapshot()
    qp.build_reference(ctrl.ref, ctrl.est.q[-2:], ctrl.est.v[-2:])
    ref = qp.snapshot()
    for key, r in ref.items():
        finite = np.abs(r) < 1e29  # INF bounds compare exactly below
        assert np.array_equal(fast[key][~finite], r[~finite]), key
        scale = max(1.0, float(np.abs(r[finite]).max(initial=0.0)))
        diff = float(np.abs(fast[key][finite] - r[finite]).max(initial=0.0)) / scale
        BUILD_DIFF[key] = max(BUILD_DIFF.get(key, 0.0), diff)
    qp.build(ctrl.ref, ctrl.est.q[-2:], ctrl.est.v[-2:])


@pytest.fixture(scope="module")
def recorded_qps():
    env = gym.make("BipedWBC-v0", scenario=SHORT_WALK)
    policy = WBCPolicy()
    obs, _ = env.reset(seed=0)
    qps = []
    for k in range(1200):
        act, _ = policy.predict(obs[None], episode_start=np.array([k == 0]))
        if k % 40 == 0:
            qps.append(policy.controllers[0].qp.snapshot())
        if k % 20 == 0:
            _compare_builds(policy.controllers[0])
        OBS.append(obs.copy())
        obs, _, term, trunc, _ = env.step(act[0])
        if term or trunc:
            break
    return qps


def test_piqp_and_daqp_agree_on_recorded_walk_qps(recorded_qps):
    piqp = make_solver("piqp", NX, N_EQ, N_INEQ)
    daqp = make_solver("daqp", NX, N_EQ, N_INEQ)
    worst = 0.0
    for qp in recorded_qps:
        args = (
            qp["H"],
            qp["g"],
            qp["A"],
            qp["b"],
            qp["G"],
            qp["h_l"],
            qp["h_u"],
            qp["x_l"],
            qp["x_u"],
        )
        a, b = piqp.solve(*args), daqp.solve(*args)
        assert a.ok and b.ok
        scale = max(1.0, np.abs(b.x).max())
        worst = max(worst, np.abs(a.x - b.x).max() / scale)
        for r in (a, b):
            # primal feasibility (KKT): equalities, inequalities, bounds
            assert np.abs(qp["A"] @ r.x - qp["b"]).max() < 1e-6
            gx = qp["G"] @ r.x
            assert np.all(gx <= qp["h_u"] + 1e-6) and np.all(gx >= qp["h_l"] - 1e-6)
            assert np.all(r.x <= qp["x_u"] + 1e-6) and np.all(r.x >= qp["x_l"] - 1e-6)
    print(f"\n{len(recorded_qps)} recorded QPs: max relative PIQP-DAQP difference {worst:.1e}")
    assert worst < 1e-6


def test_solver_failure_falls_back_and_is_counted():
    env = gym.make(
        "BipedWBC-v0", scenario={"duration_s": 0.2, "command": {"speed_kmh": 0.0, "n_steps": 0}}
    )
    policy = WBCPolicy()
    obs, _ = env.reset(seed=0)
    act, _ = policy.predict(obs[None], episode_start=np.array([True]))
    ctrl = policy.controllers[0]

    class Failing:
        def solve(self, *args):
            return QpResult(
                x=np.full(NX, np.nan), ok=False, status="forced", iterations=0, solve_time_s=0.0
            )

    before = ctrl.qp.tau.copy()
    ctrl.qp.solver = Failing()
    obs, *_ = env.step(act[0])
    act2, _ = policy.predict(obs[None])
    assert np.all(np.isfinite(act2))
    assert ctrl.n_qp_failures == 1 and policy.diagnostics(0)["n_qp_failures"] == 1
    np.testing.assert_allclose(ctrl.qp.tau, np.clip(before, -ctrl.tau_max, ctrl.tau_max))


def test_unknown_solver_is_rejected():
    with pytest.raises(ValueError, match="allowed"):
        make_solver("cvxopt", NX, N_EQ, N_INEQ)


def test_compiled_qp_build_equals_numpy_reference(recorded_qps):
    """The compiled build (``WholeBodyQP.build``) equals the plain NumPy build to 1e-10."""
    assert len(recorded_qps) >= 20 and len(BUILD_DIFF) == 9
    print("compiled vs reference build, worst relative difference:", BUILD_DIFF)
    assert max(BUILD_DIFF.values()) <= 1e-10, BUILD_DIFF


def test_log3_kernel_matches_pinocchio():
    import pinocchio as pin

    from biped_gym.controllers._kernels import log3

    rng = np.random.default_rng(0)
    out = np.zeros(3)
    worst = 0.0
    for k in range(300):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = [1e-9, 1e-5, 0.3, 2.0, 3.0, np.pi - 1e-3, np.pi - 1e-6][k % 7]
        rot = pin.exp3(axis * angle)
        log3(rot, out)
        worst = max(worst, np.abs(out - pin.log3(rot)).max())
    assert worst < 1e-9, worst
    # Small angles to a relative 1e-12 (the near-pi branch once also caught 1e-6..1e-4 rad
    # and lost 8 digits there: 1.1e-12 rad off at 7.9e-5 rad).
    rel = 0.0
    for k in range(200):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = [2e-6, 1e-5, 7.9e-5, 1e-4, 3e-4][k % 5]
        rot = pin.exp3(axis * angle)
        log3(rot, out)
        rel = max(rel, np.abs(out - pin.log3(rot)).max() / angle)
    assert rel < 1e-12, rel


def test_compiled_estimator_equals_numpy_reference(recorded_qps):
    from biped_gym.controllers.dynamics import RobotDynamics
    from biped_gym.controllers.estimator import StateEstimator
    from biped_gym.envs.observation import split_obs

    dyn = RobotDynamics()
    fast, ref = StateEstimator(dyn), StateEstimator(dyn)
    fast.reset(split_obs(OBS[0]))
    ref.reset(split_obs(OBS[0]))
    worst = 0.0
    for o in OBS[1:]:
        parts = split_obs(o)
        fast.update(parts)
        ref.update_reference(parts)
        for name in ("q", "v", "base_pos", "base_vel", "contact", "sole_pos", "anchor", "zmp"):
            a, b = getattr(fast, name), getattr(ref, name)
            assert np.array_equal(np.isnan(a), np.isnan(b)), name
            worst = max(worst, float(np.nanmax(np.abs(a - b), initial=0.0)))
    assert len(OBS) > 1000 and worst <= 1e-10, worst


def test_no_kernel_has_the_leaky_argument_count():
    """Numba 0.68 leaked ~200 B per call to functions of exactly 20 positional arguments."""
    import inspect

    from biped_gym.controllers import _kernels
    from biped_gym.envs import _kernels as env_kernels
    from biped_gym.envs import sensors

    counts = {
        f"{mod.__name__}.{name}": len(inspect.signature(obj.py_func).parameters)
        for mod in (_kernels, env_kernels, sensors)
        for name, obj in vars(mod).items()
        if hasattr(obj, "py_func")
    }
    assert len(counts) >= 20
    bad = {n: c for n, c in counts.items() if c == _kernels.LEAKY_ARG_COUNT}
    assert not bad, bad


def test_piqp_solves_qps_with_a_switched_off_swing_wrench():
    """Three closed-loop QPs (fast walk, stairs, slope up) where a swing foot's wrench is
    fixed by equal bounds (x_l = x_u = 0). With PIQP's default primal-infeasibility
    tolerance (1e-4) PIQP declared each of them infeasible; DAQP solves them."""
    data = np.load(Path(__file__).parent / "data" / "piqp_equal_bounds_qps.npz")
    keys = ("H", "g", "A", "b", "G", "h_l", "h_u", "x_l", "x_u")
    piqp = make_solver("piqp", NX, N_EQ, N_INEQ)
    daqp = make_solver("daqp", NX, N_EQ, N_INEQ)
    for i in range(3):
        args = tuple(data[f"{k}_{i}"] for k in keys)
        assert np.any(args[7] == args[8])  # equal bounds present
        a, b = piqp.solve(*args), daqp.solve(*args)
        assert a.ok, a.status
        assert b.ok, b.status
        assert np.abs(a.x - b.x).max() / max(1.0, np.abs(b.x).max()) < 1e-6
