"""Tests for :mod:`biped_gym.controllers.zmp_mpc` (paper §2.2, Figure 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_gym import robot
from biped_gym.controllers.zmp_mpc import (
    ZmpMpc,
    benchmark,
    discretize,
    error_model,
    expm,
    simulate_error_response,
)

ZC = 0.685
G = 9.81
LO = np.array([robot.SOLE_X_MIN, -robot.SOLE_Y_HALF])
HI = np.array([robot.SOLE_X_MAX, robot.SOLE_Y_HALF])
WIDE_LO = np.array([-1e3, -1e3])
WIDE_HI = np.array([1e3, 1e3])
RS = (1e-2, 1e-4, 1e-6, 1e-8)


def test_expm_and_exact_discretisation() -> None:
    h, t = 0.004, 0.05
    a, b = error_model(t, ZC, G)
    ad, bd = discretize(a, b, h)
    e = math.exp(-h / t)
    # Double-integrator rows are exact polynomials; the lag row has e^{-h/T}.
    assert np.allclose(ad[1:], [[0, 1, h], [0, 0, 1]], atol=1e-15)
    assert np.allclose(bd[1:], [h * h / 2, h], atol=1e-15)
    assert ad[0, 0] == pytest.approx(e, rel=1e-14)
    assert ad[0, 1] == pytest.approx(1 - e, rel=1e-12)
    # Semigroup property and comparison with a fine Euler product.
    ad2, _ = discretize(a, b, 2 * h)
    assert np.allclose(ad @ ad, ad2, atol=1e-14)
    m = np.array([[0.0, 1.0], [-4.0, 0.0]])
    assert np.allclose(
        expm(m * 0.3), [[np.cos(0.6), np.sin(0.6) / 2], [-2 * np.sin(0.6), np.cos(0.6)]]
    )


@pytest.mark.parametrize(
    ("kw", "key"),
    [
        ({"R": 0.0}, "R"),
        ({"horizon": 0}, "horizon"),
        ({"knot_dt": -1.0}, "knot_dt"),
        ({"sensor_lag_s": 0.0}, "sensor_lag_s"),
        ({"acc_bound": 0.0}, "acc_bound"),
        ({"Qc": (1.0, -1.0, 1.0)}, "Qc"),
        ({"solver": "osqp"}, "solver"),
        ({"com_height_m": float("nan")}, "com_height_m"),
    ],
)
def test_invalid_arguments_raise(kw: dict, key: str) -> None:
    args = {"com_height_m": ZC} | kw
    with pytest.raises(ValueError, match=key):
        ZmpMpc(**args)


def _predict(mpc: ZmpMpc, x0: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knot states (N+1, 3) and ZMP shifts dp_cal_k (N,) of one axis."""
    xs = [x0]
    for uk in u:
        xs.append(mpc.A_knot @ xs[-1] + mpc.B_knot * uk)
    xs = np.array(xs)
    return xs, xs[:-1, 1] - ZC / G * u


def _drive(mpc: ZmpMpc, n: int, seed: int = 1) -> list[tuple[np.ndarray, ...]]:
    rng = np.random.default_rng(seed)
    inputs = []
    for _ in range(n):
        inp = (rng.uniform(-0.12, 0.12, 2), rng.uniform(-0.02, 0.02, 2), LO, HI)
        mpc.step(*inp)
        inputs.append(inp)
    return inputs


def test_update_equals_rebuild_and_independent_solver() -> None:
    mpc = ZmpMpc(com_height_m=ZC, R=1e-6)
    _drive(mpc, 50)
    dx, dxd = mpc.offsets
    err, ref = np.array([0.13, -0.04]), np.array([0.01, 0.0])
    out = [a.copy() for a in mpc.step(err, ref, LO, HI)]
    sol = mpc.last_solution.copy()
    fresh = ZmpMpc(com_height_m=ZC, R=1e-6)
    fresh.reset(dx=dx, dxd=dxd)
    out2 = fresh.step(err, ref, LO, HI)
    assert mpc.last_status == "ok" and fresh.last_status == "ok"
    assert np.allclose(sol, fresh.last_solution, atol=1e-9, rtol=0)
    for a, b in zip(out, out2, strict=True):
        assert np.allclose(a, b, atol=1e-12)
    # DAQP on the same QP agrees.
    other = ZmpMpc(com_height_m=ZC, R=1e-6, solver="daqp")
    other.reset(dx=dx, dxd=dxd)
    other.step(err, ref, LO, HI)
    assert other.last_status == "ok"
    assert np.allclose(sol, other.last_solution, atol=1e-5)


def test_constraints_hold_and_bind() -> None:
    mpc = ZmpMpc(com_height_m=ZC, R=1e-8, acc_bound=5.0)
    _drive(mpc, 20)
    dx, dxd = mpc.offsets
    err = np.array([0.15, -0.08])
    ref = np.array([0.0, 0.01])
    mpc.step(err, ref, LO, HI)
    assert mpc.last_status == "ok"
    u = mpc.last_solution
    assert np.all(np.abs(u) <= 5.0 + 1e-7)
    for ax in range(2):
        x0 = np.array([err[ax], dx[ax], dxd[ax]])
        _, pcal = _predict(mpc, x0, u[ax])
        assert np.all(ref[ax] + pcal >= LO[ax] - 1e-7)
        assert np.all(ref[ax] + pcal <= HI[ax] + 1e-7)
    # Here the ZMP bound is active (the unconstrained MPC would leave the foot).
    x0 = np.array([err[0], dx[0], dxd[0]])
    _, pcal = _predict(mpc, x0, u[0])
    assert np.isclose((ref[0] + pcal).min(), LO[0], atol=1e-6)
    wide = ZmpMpc(com_height_m=ZC, R=1e-8, acc_bound=1e4)
    wide.reset(dx=dx, dxd=dxd)
    wide.step(err, ref, WIDE_LO, WIDE_HI)
    _, pcal_wide = _predict(wide, x0, wide.last_solution[0])
    assert (ref[0] + pcal_wide).min() < LO[0] - 0.1


def test_step_integrates_offsets_with_applied_input() -> None:
    mpc = ZmpMpc(com_height_m=ZC)
    dx0, dxd0, u0 = (a.copy() for a in mpc.step(np.array([0.05, 0.0]), np.zeros(2), LO, HI))
    assert np.allclose(dx0, 0.0) and np.allclose(dxd0, 0.0)
    dx1, dxd1, _ = mpc.step(np.array([0.05, 0.0]), np.zeros(2), LO, HI)
    assert np.allclose(dxd1, u0 * 0.001)
    assert np.allclose(dx1, 0.5 * u0 * 0.001**2)


def test_failure_fallback_never_raises() -> None:
    mpc = ZmpMpc(com_height_m=ZC, max_iter=1)  # PIQP cannot converge in one iteration
    for _ in range(5):
        dx, dxd, u = mpc.step(np.array([0.1, -0.05]), np.zeros(2), LO, HI)
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= mpc.acc_bound)
    assert mpc.n_failures == 5 and mpc.last_status != "ok"
    ok = ZmpMpc(com_height_m=ZC)
    _, _, u = ok.step(np.array([np.nan, 0.0]), np.zeros(2), LO, HI)
    assert np.all(np.isfinite(u)) and ok.n_failures == 1
    _, _, u = ok.step(np.zeros(2), np.zeros(2), HI, LO)  # inverted box
    assert np.all(np.isfinite(u))
    ok.reset()
    assert ok.n_failures == 0


# ----------------------------------------------------------------- Figure 3


def _metrics(rec: dict[str, np.ndarray], i0: int = 1000) -> dict[str, float]:
    e = np.abs(rec["dp_rel"][i0:])
    dt = rec["t"][1] - rec["t"][0]

    def first_below(th: float) -> float:
        idx = np.nonzero(e < th)[0]
        return float(idx[0] * dt) if idx.size else math.inf

    def settled_below(th: float) -> float:
        idx = np.nonzero(e >= th)[0]
        return float((idx[-1] + 1) * dt) if idx.size else 0.0

    return {
        "t5": first_below(0.05 * 0.15),
        "t5_settled": settled_below(0.05 * 0.15),
        "t1cm": first_below(0.01),
        "u_peak": float(np.abs(rec["u"]).max()),
        "pcal_min": float(rec["dp_cal"].min()),
        "dx_end": float(abs(rec["dx"][-1])),
    }


VARIANTS = {
    # name: (constructor kwargs, bounds)
    "default+foot": ({}, (LO, HI)),
    "default+wide": ({"acc_bound": 1e4}, (WIDE_LO, WIDE_HI)),
    "paper+foot": ({"terminal_cost": False}, (LO, HI)),
    "paper+wide": ({"terminal_cost": False, "acc_bound": 1e4}, (WIDE_LO, WIDE_HI)),
    "Qc100+foot": ({"terminal_cost": False, "Qc": (100.0, 1.0, 1.0)}, (LO, HI)),
}


@pytest.fixture(scope="module")
def fig3() -> dict[str, dict[float, dict[str, float]]]:
    out: dict[str, dict[float, dict[str, float]]] = {}
    out["lag only"] = {0.0: _metrics(simulate_error_response(None, t_end_s=3.0))}
    for name, (kw, (lo, hi)) in VARIANTS.items():
        out[name] = {}
        for r in RS:
            mpc = ZmpMpc(com_height_m=ZC, R=r, **kw)
            rec = simulate_error_response(mpc, t_end_s=3.0, zmp_lo=lo, zmp_hi=hi)
            m = _metrics(rec)
            m["failures"] = mpc.n_failures
            out[name][r] = m
    print("\nFigure 3 (0.15 m ZMP error at t = 1 s; times after injection [s])")
    print(
        f"{'variant':14s} {'R':>7s} {'t<5%':>6s} {'settled':>7s} {'t<1cm':>6s} "
        f"{'|u|max':>7s} {'dp_cal min':>10s} {'|dx|(3s)':>8s} fails"
    )
    for name, rows in out.items():
        for r, m in rows.items():
            print(
                f"{name:14s} {r:7.0e} {m['t5']:6.3f} {m['t5_settled']:7.3f} {m['t1cm']:6.3f} "
                f"{m['u_peak']:7.3f} {m['pcal_min']:10.3f} {m['dx_end']:8.4f} "
                f"{m.get('failures', 0)}"
            )
    return out


@pytest.mark.slow
def test_lag_alone_has_50ms_time_constant(fig3: dict) -> None:
    m = fig3["lag only"][0.0]
    assert m["t5"] == pytest.approx(0.05 * math.log(20.0), abs=0.0015)  # 0.150 s


@pytest.mark.slow
def test_default_mpc_is_stable_and_respects_the_foot(fig3: dict) -> None:
    for r in RS:
        m = fig3["default+foot"][r]
        assert m["failures"] == 0
        assert m["t5_settled"] < 0.6  # removed and stays removed
        assert m["dx_end"] < 2e-3  # offsets return to 0
        assert m["pcal_min"] >= LO[0] - 1e-6  # ZMP demand stays in the sole
        assert m["u_peak"] <= 10.0 + 1e-6
    # Smaller R -> larger input (unconstrained), as in Figure 3d.
    peaks = [fig3["default+wide"][r]["u_peak"] for r in RS]
    assert all(a < b for a, b in zip(peaks[:-1], peaks[1:], strict=True)) or np.allclose(
        peaks[2:], peaks[3]
    )
    assert peaks[0] < peaks[1] < peaks[2]
    # Without the foot constraint small R demands ZMP shifts far outside the sole.
    assert fig3["default+wide"][1e-8]["pcal_min"] < -0.4


@pytest.mark.slow
def test_paper_trend_only_with_error_weighted_and_then_unstable(fig3: dict) -> None:
    """What is true: with Qc = I the paper's trend does not reproduce (nothing beats
    the 0.15 s lag); weighting the ZMP error (Qc = (100, 1, 1)) removes it in about
    0.04 s with the trend of Figure 3, but without a terminal cost the closed loop of
    eq. (9) diverges (the LIP's unstable mode is invisible to a 48 ms horizon)."""
    lag = fig3["lag only"][0.0]["t5"]
    assert all(fig3["paper+foot"][r]["t5"] >= lag - 0.01 for r in RS[1:])
    t5 = [fig3["Qc100+foot"][r]["t5"] for r in RS]
    assert all(a >= b - 1e-9 for a, b in zip(t5[:-1], t5[1:], strict=True))
    assert t5[-1] < 0.1 < lag
    assert fig3["Qc100+foot"][1e-8]["dx_end"] > 0.1  # drifts away
    assert fig3["paper+wide"][1e-8]["dx_end"] > 5e-3  # slow drift even unconstrained


def test_benchmark_runs() -> None:
    """Both solvers' benchmark runs and times something (how fast is not a test's to say)."""
    us = benchmark(300, solver="piqp")
    us_daqp = benchmark(300, solver="daqp")
    print(f"\nZmpMpc median per solve: PIQP {us:.1f} us, DAQP {us_daqp:.1f} us (24 variables)")
    assert math.isfinite(us) and us > 0.0
    assert math.isfinite(us_daqp) and us_daqp > 0.0


def _rollout(mpc: ZmpMpc, x0: np.ndarray, u: np.ndarray) -> tuple[float, np.ndarray]:
    """Cost of eq. (9) (terminal knot weighted by ``P_terminal``) and the computed ZMP shifts
    dp_cal_k = dx_k - (z_c/g) u_k, k = 0..N-1, by stepping the knot model (the oracle)."""
    n, k_zmp = mpc.horizon, mpc.com_height_m / mpc.g
    q = np.diag(mpc.Qc)
    x, cost, dp = x0.copy(), 0.0, np.zeros(n)
    for k in range(n):
        dp[k] = x[1] - k_zmp * u[k]
        x = mpc.A_knot @ x + mpc.B_knot * u[k]
        cost += x @ (mpc.P_terminal if k == n - 1 else q) @ x + mpc.R * u[k] ** 2
    return cost, dp


def test_condensed_qp_equals_the_horizon_rollout() -> None:
    """The compiled condensing (``mpc_prepare``) against the horizon's own dynamics: the QP
    objective equals the scaled cost of eq. (9) minus its U = 0 value, the constraint rows
    are the computed ZMP within the support bounds, U* zeroes the QP's gradient, and the
    fast-path flag says whether U* is feasible."""
    from biped_gym.controllers.zmp_mpc_kernels import MpcIn, mpc_prepare

    mpc = ZmpMpc(com_height_m=0.68, R=1e-2, acc_bound=1.0)
    n = mpc.horizon
    h1 = mpc._H[:n, :n]
    g1 = mpc._G[:n, :n]
    rng = np.random.default_rng(3)
    flags = []
    for k in range(200):
        err = rng.normal(scale=[0.001, 0.01, 0.05, 0.2][k % 4], size=2)
        mpc._dx[:] = rng.normal(scale=0.01, size=2)
        mpc._dxd[:] = rng.normal(scale=0.02, size=2)
        ref = rng.normal(scale=0.05, size=2)
        lo, hi = ref - rng.uniform(0.0, 0.1, 2), ref + rng.uniform(0.0, 0.1, 2)
        flag = mpc_prepare(MpcIn(err, ref, lo, hi), mpc._const, mpc.acc_bound, mpc._state, mpc._qpd)
        flags.append(flag)
        feasible = True
        for ax in range(2):
            x0 = np.array([err[ax], mpc._dx[ax], mpc._dxd[ax]])
            np.testing.assert_array_equal(mpc._x0[ax], x0)
            c = mpc._c2[ax]
            u = rng.normal(size=n)
            j_u, dp = _rollout(mpc, x0, u)
            j_0, dp0 = _rollout(mpc, x0, np.zeros(n))
            q_u = 0.5 * u @ h1 @ u + c @ u
            assert q_u == pytest.approx((j_u - j_0) * mpc._scale, rel=1e-9, abs=1e-12)
            lo_k, hi_k = lo[ax] - ref[ax] - dp0, hi[ax] - ref[ax] - dp0
            np.testing.assert_allclose(g1 @ u, dp - dp0, rtol=0, atol=1e-12)
            np.testing.assert_allclose(mpc._hl2[ax], lo_k, rtol=0, atol=1e-12)
            np.testing.assert_allclose(mpc._hu2[ax], hi_k, rtol=0, atol=1e-12)
            uu = mpc._uu[ax]
            np.testing.assert_allclose(h1 @ uu + c, 0.0, rtol=0, atol=1e-9)
            _, dp_uu = _rollout(mpc, x0, uu)
            zmp = ref[ax] + dp_uu
            tol = 1e-12
            feasible &= bool(np.all(np.abs(uu) <= mpc.acc_bound))
            feasible &= bool(np.all(zmp >= lo[ax] - tol) and np.all(zmp <= hi[ax] + tol))
        assert flag == (0 if feasible else 1)
    assert {0, 1} <= set(flags)  # both branches exercised
    bad = np.array([np.nan, 0.0])
    args = (mpc._const, mpc.acc_bound, mpc._state, mpc._qpd)
    assert mpc_prepare(MpcIn(bad, ref, lo, hi), *args) == 2
    assert np.all(np.isfinite(mpc._c2))
    hi_inf = np.array([np.inf, 0.1])
    inp = MpcIn(err, ref, lo, hi_inf)
    assert mpc_prepare(inp, *args) == 2


def test_unconstrained_fast_path_equals_solver() -> None:
    """Where the fast path is taken, its input equals the QP solver's to solver tolerance."""
    fast = ZmpMpc(com_height_m=0.68, R=1e-2, acc_bound=1.0)
    slow = ZmpMpc(com_height_m=0.68, R=1e-2, acc_bound=1.0)
    # the minimiser check always fails: always solve
    slow._const = slow._const._replace(KT=np.zeros_like(slow._KT) + 1e6)
    ref, lo, hi = np.zeros(2), np.full(2, -0.05), np.full(2, 0.08)
    worst = 0.0
    for k in range(300):
        e = np.array([0.02 * math.sin(0.01 * k), 0.01 * math.cos(0.013 * k)])
        a = fast.step(e, ref, lo, hi)[2].copy()
        b = slow.step(e, ref, lo, hi)[2].copy()
        worst = max(worst, float(np.abs(a - b).max()))
    assert fast.n_unconstrained > 200 and slow.n_unconstrained == 0
    assert fast.n_failures == 0 and slow.n_failures == 0
    assert worst < 1e-6, worst
