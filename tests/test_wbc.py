"""Whole-body QP: KKT of the solved recorded QPs, the dynamics rows against Pinocchio,
solver agreement, failure fallback."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import biped_gym  # noqa: F401
from biped_gym import robot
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


#: Observations of the recorded walk.
OBS: list[np.ndarray] = []
#: Per recorded QP: the solution and the Pinocchio state it was built at.
STATES: list[dict[str, np.ndarray]] = []


@pytest.fixture(scope="module")
def recorded_qps():
    env = gym.make("BipedWBC-v0", scenario=SHORT_WALK)
    policy = WBCPolicy()
    obs, _ = env.reset(seed=0)
    qps = []
    for k in range(1200):
        act, _ = policy.predict(obs[None], episode_start=np.array([k == 0]))
        if k % 40 == 0:
            ctrl = policy.controllers[0]
            qps.append(ctrl.qp.snapshot())
            STATES.append(
                {"q": ctrl.dyn.q.copy(), "v": ctrl.dyn.v.copy(), "x": ctrl.qp.x.copy(),
                 "tau": ctrl.qp.tau.copy(), "tau_lim": ctrl.qp.torque_limits.copy()}
            )  # fmt: skip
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


def _kkt_residual(qp: dict[str, np.ndarray], x: np.ndarray) -> tuple[float, float]:
    """Stationarity residual (relative) of ``x`` with sign-constrained multipliers on the
    active set only (so complementarity holds by construction), and primal infeasibility."""
    from scipy.optimize import nnls

    H, g, A, b, G = qp["H"], qp["g"], qp["A"], qp["b"], qp["G"]  # noqa: N806
    gx = G @ x
    tol = 1e-7
    scale = lambda r: tol * max(1.0, abs(r))  # noqa: E731
    up = [i for i in range(G.shape[0]) if qp["h_u"][i] - gx[i] <= scale(qp["h_u"][i])]
    lo = [i for i in range(G.shape[0]) if gx[i] - qp["h_l"][i] <= scale(qp["h_l"][i])]
    xu = [i for i in range(x.size) if qp["x_u"][i] - x[i] <= scale(qp["x_u"][i])]
    xl = [i for i in range(x.size) if x[i] - qp["x_l"][i] <= scale(qp["x_l"][i])]
    eye = np.eye(x.size)
    # grad + A^T lam + G_up^T mu_u - G_lo^T mu_l + e_up nu_u - e_lo nu_l = 0, mu, nu >= 0
    cols = [A.T, -A.T, G[up].T, -G[lo].T, eye[:, xu], -eye[:, xl]]
    grad = H @ x + g
    mult, res = nnls(np.hstack(cols), -grad, maxiter=50 * x.size)
    infeas = max(
        float(np.abs(A @ x - b).max()),
        float(np.maximum(gx - qp["h_u"], 0).max()),
        float(np.maximum(qp["h_l"] - gx, 0).max()),
        float(np.maximum(x - qp["x_u"], 0).max()),
        float(np.maximum(qp["x_l"] - x, 0).max()),
    )
    return res / max(1.0, float(np.abs(grad).max()), float(np.abs(g).max())), infeas


def test_solved_recorded_qps_satisfy_kkt(recorded_qps):
    """Each recorded tick's QP (H, g, A, b, G, bounds as built) and the controller's own
    solution: H symmetric positive definite, stationarity with sign-correct multipliers on
    the active constraints (complementarity), primal feasibility."""
    assert len(recorded_qps) >= 20 and len(STATES) == len(recorded_qps)
    worst_stat = worst_feas = 0.0
    for qp, st in zip(recorded_qps, STATES, strict=True):
        H = qp["H"]  # noqa: N806
        assert np.array_equal(H, H.T)
        assert np.linalg.eigvalsh(H).min() > 0.0
        stat, feas = _kkt_residual(qp, st["x"])
        worst_stat, worst_feas = max(worst_stat, stat), max(worst_feas, feas)
    print(f"\nKKT over {len(STATES)} QPs: stationarity {worst_stat:.1e}, primal {worst_feas:.1e}")
    assert worst_stat < 1e-6 and worst_feas < 1e-6


def _eom_residual(dyn, q, v, x, G, tau) -> float:  # noqa: N803
    """Largest relative residual of ``M q̈ + h = S^T tau + sum J_i^T w_i`` with M = crba,
    h = rnea + D v and LOCAL sole Jacobians from Pinocchio (independent of the kernels), on
    the floating-base rows and on the QP's torque rows ``G[:12] x + h_a = tau``."""
    import pinocchio as pin

    from biped_gym.controllers.dynamics import NV

    model, data = dyn.model, dyn.model.createData()
    M = pin.crba(model, data, q)  # noqa: N806
    M = np.triu(M) + np.triu(M, 1).T  # noqa: N806
    h = pin.rnea(model, data, q, v, np.zeros(NV)) + dyn.damping * v
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    jt_w = np.zeros(NV)
    for i, fid in enumerate(dyn.sole_frames):
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL)  # noqa: N806
        jt_w += J.T @ x[NV + 6 * i : NV + 6 * i + 6]
    tau_full = M @ x[:NV] + h - jt_w
    scale = max(1.0, float(np.abs(h).max()))
    base = float(np.abs(tau_full[:6]).max())
    rows = float(np.abs(G[:12] @ x + h[6:] - tau_full[6:]).max())
    torque = float(np.abs(tau - tau_full[6:]).max())
    return max(base, rows, torque) / scale


def test_recorded_qps_encode_pinocchio_dynamics(recorded_qps):
    """The equality and torque rows are the equations of motion at every recorded solution,
    and the controller's torques are the actuated rows' (within their bounds)."""
    from biped_gym.controllers.dynamics import RobotDynamics

    dyn = RobotDynamics()
    worst = 0.0
    for qp, st in zip(recorded_qps, STATES, strict=True):
        worst = max(worst, _eom_residual(dyn, st["q"], st["v"], st["x"], qp["G"], st["tau"]))
        assert np.all(np.abs(st["tau"]) <= st["tau_lim"] + 1e-9)
    assert worst < 1e-8, worst


def test_qp_at_random_states_is_optimal_and_dynamic():
    """Without a closed loop (fast, also run without the JIT): QPs built at random states
    near the stance, references off the current poses, random contact ramps; the solution
    satisfies KKT and the Pinocchio equations of motion."""
    import pinocchio as pin

    from biped_gym.controllers.dynamics import RobotDynamics, mj_to_pin
    from biped_gym.controllers.wbc import WbcReference, WholeBodyQP

    dyn = RobotDynamics()
    qp = WholeBodyQP(dyn, tau_max=np.full(12, 1e4))
    ref = WbcReference()
    m = robot.load_model()
    rng = np.random.default_rng(11)
    for k in range(12):
        qpos = robot.nominal_qpos(m)
        qpos[7:] += rng.normal(0, 0.05, 12)
        q, v = mj_to_pin(qpos, rng.normal(0, 0.3, 18))
        dyn.update(q, v)
        ref.com_pos[:] = dyn.com + rng.normal(0, 0.01, 3)
        ref.foot_pos[:] = dyn.sole_pos + rng.normal(0, 0.01, (2, 3))
        ref.foot_rot[:] = [pin.exp3(rng.normal(0, 0.05, 3)) @ r for r in dyn.sole_rot]
        ref.base_rot[:] = pin.exp3(rng.normal(0, 0.05, 3)) @ dyn.base_rot
        ref.contact[:] = [1.0, rng.uniform()] if k % 2 else [rng.uniform(), 1.0]
        ref.cop[:] = rng.normal(0, 0.01, (2, 2))
        ref.force_z[:] = 200.0 * ref.contact
        tau, res = qp.solve(ref, q[-2:], v[-2:])
        assert res.ok, res.status
        snap = qp.snapshot()
        assert np.array_equal(snap["H"], snap["H"].T)
        stat, feas = _kkt_residual(snap, qp.x)
        assert stat < 1e-6 and feas < 1e-6, (stat, feas)
        assert _eom_residual(dyn, q, v, qp.x, snap["G"], tau) < 1e-8


def test_log3_kernel_matches_pinocchio():
    import pinocchio as pin

    from biped_gym.controllers.rotations import log3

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
