"""The measures of the paper's experiments: per-episode rows in, measured figure and verdict out.

Each measure turns the rows of :func:`biped_gym.tools.evaluate.evaluate` (with traces),
grouped by scenario label, into an :class:`Outcome`: our measured figure and a pass/fail
verdict in the paper's own terms. :data:`MEASURES` names them for the experiment table
(``biped_gym/configs/experiments.yaml``).

A fail is a valid outcome: the verdicts are computed from the measurements only, never
adjusted to match the paper.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from biped_gym.envs.scenario import INITIAL_STAND_S
from biped_gym.tools.rollout import (
    SUCCESS_DISTANCE_FRACTION,
    episode_success,
    scenario_label,
    walked_distance,
)

Rows = Mapping[str, Sequence[Mapping[str, Any]]]
#: A measure: ``measure(rows_by_scenario) -> Outcome``.
Measure = Callable[[Rows], "Outcome"]

#: Fraction of the planned walking distance an episode must cover to count as "walks"
#: (the success criterion's, :func:`~biped_gym.tools.rollout.episode_success`).
WALK_FRACTION: float = SUCCESS_DISTANCE_FRACTION


#: Time after the end of a push [s] still counted as "around the push" (paper: normal at 2 s).
PUSH_WINDOW_AFTER_S: float = 1.0


#: The ZMP error counts as removed once it stays below this fraction of the injected error.
ZMP_SETTLE_FRACTION: float = 0.05


#: MPC input weights R of the paper's Fig. 3.
FIG3_R_VALUES: tuple[float, ...] = (1e-2, 1e-4, 1e-6, 1e-8)
#: Fraction of the seeds on which a walking experiment must succeed to pass.
SEED_FRACTION: float = 0.9


@dataclass(frozen=True)
class Outcome:
    """Measured figure of an experiment.

    Attributes:
        measured: Human-readable measured figure(s), paper's units.
        passed: Verdict in the paper's terms (``None``: could not be measured).
        values: Raw numbers behind ``measured`` (for the JSON report).
    """

    measured: str
    passed: bool | None
    values: dict[str, Any] = field(default_factory=dict)


# --------------------------------------------------------------------------- helpers


def _survived(row: Mapping[str, Any]) -> bool:
    return bool(row.get("survived", False))


def _enough(n_ok: int, n: int) -> bool:
    """At least :data:`SEED_FRACTION` of ``n`` seeds succeeded."""
    return n > 0 and n_ok >= math.ceil(SEED_FRACTION * n - 1e-9)


def _seed_list(rows: Sequence[Mapping[str, Any]], ok: Sequence[bool]) -> str:
    """``"k/n seeds"`` plus the failing seeds."""
    bad = [str(r.get("seed", i)) for i, (r, o) in enumerate(zip(rows, ok, strict=True)) if not o]
    txt = f"{sum(ok)}/{len(ok)} seeds"
    return txt + (f" (failed: {', '.join(bad)})" if bad else "")


def _status(row: Mapping[str, Any]) -> str:
    if _survived(row):
        return "survived"
    t = row.get("sim_time_s", float("nan"))
    return f"FELL ({row.get('fall_reason', '?')} at {t:.2f} s)"


def _rows(rows: Rows, scenario: Any) -> Sequence[Mapping[str, Any]]:
    label = scenario_label(scenario)
    if label not in rows or not rows[label]:
        raise KeyError(f"no results for scenario {label!r}")
    return rows[label]


def _push_window(row: Mapping[str, Any]) -> tuple[float, float]:
    pushes = row.get("pushes") or []
    if not pushes:
        return 1.4, 1.5 + PUSH_WINDOW_AFTER_S
    t0 = min(float(p["t_s"]) for p in pushes)
    t1 = max(float(p["t_s"]) + float(p["duration_s"]) for p in pushes)
    return t0, t1 + PUSH_WINDOW_AFTER_S


def com_error(row: Mapping[str, Any], reference: Mapping[str, Any] | None = None) -> dict:
    """CoM tracking error around a push.

    With the controller's diagnostics (``WBCPolicy``): its CoM reference minus its
    estimated CoM. Otherwise: the measured CoM minus the CoM of a reference episode
    (``reference``, the same policy on the flat walk), tick by tick.

    Returns:
        ``{"t": (n,), "err": (n, 3), "source": str}`` over the whole episode [s, m].
    """
    diag = row.get("diagnostics")
    if diag and "com_ref" in diag and int(diag.get("n_ticks", 0)) > 0:
        n = min(int(diag["n_ticks"]), len(diag["t"]))
        return {
            "t": np.asarray(diag["t"][:n]),
            "err": np.asarray(diag["com_ref"][:n]) - np.asarray(diag["com_est"][:n]),
            "source": "controller reference vs estimate",
        }
    tr = row["trace"]
    if reference is None:
        return {"t": tr["t"], "err": np.full((len(tr["t"]), 3), np.nan), "source": "none"}
    ref = reference["trace"]
    n = min(len(tr["t"]), len(ref["t"]))
    return {
        "t": tr["t"][:n],
        "err": ref["com"][:n] - tr["com"][:n],
        "source": "flat-walk CoM vs measured",
    }


def footholds(row: Mapping[str, Any]) -> np.ndarray:
    """Sole positions (x, y) [m] at the end of each planned step, shape (n_steps, 2, 2)."""
    tr = row["trace"]
    cmd_t = row.get("step_period_s")
    period = float(cmd_t) if cmd_t else 0.5
    out = []
    t = tr["t"]
    for k in range(int(row.get("planned_steps", 0))):
        tk = INITIAL_STAND_S + (k + 1) * period - 1e-3
        i = int(np.searchsorted(t, tk))
        if i >= len(t):
            break
        out.append(tr["sole_pos"][i, :, :2])
    return np.array(out).reshape(-1, 2, 2)


# --------------------------------------------------------------------------- measures


def fig3_simulation(
    r_values: Sequence[float] = FIG3_R_VALUES,
) -> dict[float, dict[str, np.ndarray]]:
    """The paper's Fig. 3: 0.15 m ZMP error injected at t = 1 s into the error model (eq. 8),
    closed loop with the project's ZMP MPC (N = 12, h = 4 ms, 1 ms period, T = 50 ms) for
    each R. Uses ``biped_gym.controllers.zmp_mpc.simulate_error_response``.

    The paper's Fig. 3 MPC is unconstrained, so the acceleration bound is lifted and
    the ZMP bounds are wide (1 m): the plot shows eq. 9 itself.

    Returns:
        ``{R: {"t", "dp_rel", "dx", "dxd", "u", ...}}`` arrays over ticks [s, m, m/s, m/s^2].
    """
    from biped_gym.controllers.zmp_mpc import ZmpMpc, simulate_error_response

    out = {}
    for r in r_values:
        mpc = ZmpMpc(
            dt=0.001,
            horizon=12,
            knot_dt=0.004,
            sensor_lag_s=0.05,
            com_height_m=0.685,
            R=float(r),
            acc_bound=1e3,
        )
        out[float(r)] = simulate_error_response(
            mpc, zmp_lo=np.array([-1.0, -1.0]), zmp_hi=np.array([1.0, 1.0])
        )
    return out


def settle_time(
    t: np.ndarray, err: np.ndarray, t_inject: float = 1.0, amplitude: float = 0.15
) -> float:
    """Time [s] after ``t_inject`` until ``|err|`` stays below
    :data:`ZMP_SETTLE_FRACTION` · ``amplitude`` (``inf`` if it never does)."""
    tol = ZMP_SETTLE_FRACTION * amplitude
    after = t >= t_inject
    bad = np.nonzero(after & (np.abs(err) >= tol))[0]
    if len(bad) == 0:
        return 0.0
    last = bad[-1]
    if last + 1 >= len(t):
        return math.inf
    return float(t[last + 1] - t_inject)


def _measure_fig3(_rows: Rows) -> Outcome:
    sims = fig3_simulation()
    times = {r: settle_time(s["t"], s["dp_rel"]) for r, s in sims.items()}
    txt = ", ".join(f"R={r:.0e}: {t:.3f}s" for r, t in times.items())
    small = [t for r, t in times.items() if r <= 1e-4]
    ordered = list(times.values())
    monotone = all(a >= b - 1e-9 for a, b in zip(ordered, ordered[1:], strict=False))
    passed = bool(small) and max(small) <= 0.12 and monotone
    return Outcome(f"0.15 m error removed in {txt}", passed, {"settle_time_s": times})


def _measure_flat(rows: Rows) -> Outcome:
    rs = _rows(rows, "flat_walk")
    dists = [walked_distance(r) for r in rs]
    nqps = [r.get("n_qp_failures") for r in rs]
    oks = [
        _survived(r) and abs(d - 2.0) <= 0.1 and (q is None or q == 0)
        for r, d, q in zip(rs, dists, nqps, strict=True)
    ]
    known = [int(q) for q in nqps if q is not None]
    qp_txt = "n/a" if not known else str(sum(known))
    steps = rs[0].get("planned_steps", "?")
    return Outcome(
        f"{_seed_list(rs, oks)} walk {steps} steps; {min(dists):.2f}–{max(dists):.2f} m; "
        f"QP failures {qp_txt}",
        _enough(sum(oks), len(oks)),
        {
            "distance_m": dists,
            "n_qp_failures": nqps,
            "survived": [_survived(r) for r in rs],
            "seeds": [r.get("seed") for r in rs],
        },
    )


def _measure_standing(rows: Rows) -> Outcome:
    r = _rows(rows, "standing")[0]
    com, t = r["trace"]["com"], r["trace"]["t"]
    drift = float(np.linalg.norm(com[-1, :2] - com[0, :2])) if len(com) else math.nan
    i2 = int(np.searchsorted(t, 2.0))
    late = float(np.linalg.norm(com[-1, :2] - com[i2, :2])) if i2 < len(com) else math.nan
    dur = r.get("sim_time_s", math.nan)
    ok = _survived(r) and drift < 0.01
    return Outcome(
        f"{_status(r)}, CoM drift {100 * drift:.2f} cm in {dur:.1f} s "
        f"({100 * late:.2f} cm after t = 2 s)",
        ok,
        {"drift_m": drift, "drift_after_2s_m": late, "survived": _survived(r)},
    )


def _make_push_measure(scenario: str) -> Callable[[Rows], Outcome]:
    def measure(rows: Rows) -> Outcome:
        r = _rows(rows, scenario)[0]
        ref = _rows(rows, "flat_walk")[0] if "flat_walk" in rows else None
        t0, t1 = _push_window(r)
        tr = r["trace"]
        w = (tr["t"] >= t0) & (tr["t"] <= t1)
        rpy = tr["base_rpy"][w] if np.any(w) else np.zeros((1, 3))
        roll, pitch = float(np.max(np.abs(rpy[:, 0]))), float(np.max(np.abs(rpy[:, 1])))
        ce = com_error(r, ref)
        wc = (ce["t"] >= t0) & (ce["t"] <= t1)
        err = np.max(np.abs(ce["err"][wc]), axis=0) if np.any(wc) else np.full(3, np.nan)
        dev = math.nan
        if ref is not None:
            a, b = footholds(r), footholds(ref)
            n = min(len(a), len(b))
            if n:
                dev = float(np.max(np.linalg.norm(a[:n] - b[:n], axis=-1)))
        dist = walked_distance(r)
        ok = episode_success(r, float(r.get("planned_distance_m", 2.0)))
        txt = (
            f"{_status(r)}, {dist:.2f} m; posture err roll {roll:.3f} / pitch {pitch:.3f} rad; "
            f"CoM err {err[0]:.3f}/{err[1]:.3f}/{err[2]:.3f} m; "
            f"footholds vs flat walk {100 * dev:.1f} cm"
        )
        return Outcome(
            txt,
            ok,
            {
                "survived": _survived(r),
                "distance_m": dist,
                "posture_err_rad": [roll, pitch],
                "com_err_m": err.tolist(),
                "com_err_source": ce["source"],
                "foothold_dev_m": dev,
                "window_s": [t0, t1],
            },
        )

    return measure


def _measure_fast(rows: Rows) -> Outcome:
    rs = _rows(rows, "fast_walk_model_error")
    peaks = [3.6 * float(r.get("peak_speed_mps", math.nan)) for r in rs]
    yaws = [float(r.get("max_abs_foot_yaw_torque_nm", math.nan)) for r in rs]
    surv = [_survived(r) for r in rs]
    # The paper's claim is both: the speed (>= 5.5 km/h peak counts as reaching its 6.2)
    # and the foot yaw torque kept <= 10 N·m.
    oks = [s and p >= 5.5 and y <= 10.0 for s, p, y in zip(surv, peaks, yaws, strict=True)]
    txt = (
        f"{sum(surv)}/{len(rs)} seeds walk; peak speed {min(peaks):.2f}–{max(peaks):.2f} km/h; "
        f"peak |yaw torque| {min(yaws):.1f}–{max(yaws):.1f} N·m"
        + (" (>10!)" if max(yaws) > 10 else "")
    )
    return Outcome(
        txt,
        _enough(sum(oks), len(oks)),
        {"peak_speed_kmh": peaks, "max_yaw_torque_nm": yaws, "survived": surv},
    )


FRICTION_SCENARIOS: tuple[tuple[str, float], ...] = (
    ("friction_0p7", 0.7),
    ("friction_0p4", 0.4),
    ("friction_0p3", 0.3),
    ("friction_0p27", 0.27),
    ("friction_0p25", 0.25),
)


def _measure_friction(rows: Rows) -> Outcome:
    walks: dict[float, list[bool]] = {}
    for name, mu in FRICTION_SCENARIOS:
        walks[mu] = [episode_success(r) for r in _rows(rows, name)]
    ok_mus = [mu for mu, w in walks.items() if _enough(sum(w), len(w))]
    lowest = min(ok_mus) if ok_mus else None
    per = ", ".join(f"{mu:g}: {sum(w)}/{len(w)}" for mu, w in walks.items())
    lo_txt = f"{lowest:g}" if lowest is not None else "none"
    w25 = walks.get(0.25, [])
    return Outcome(
        f"lowest μ that walks (≥ {SEED_FRACTION:.0%} of seeds): {lo_txt} (seeds walked: {per})",
        _enough(sum(w25), len(w25)),
        {"walks": {str(k): v for k, v in walks.items()}, "lowest_mu": lowest},
    )


def _make_walk_measure(scenario: str) -> Callable[[Rows], Outcome]:
    def measure(rows: Rows) -> Outcome:
        rs = _rows(rows, scenario)
        dists = [walked_distance(r) for r in rs]
        planned = float(rs[0].get("planned_distance_m", math.nan))
        oks = [episode_success(r) for r in rs]
        falls = [r for r in rs if not _survived(r)]
        fall_txt = ""
        if falls:
            ts = [float(r.get("sim_time_s", math.nan)) for r in falls]
            fall_txt = f"; {len(falls)} fell at {min(ts):.1f}–{max(ts):.1f} s"
        return Outcome(
            f"{_seed_list(rs, oks)} walk ≥ {WALK_FRACTION:.0%} of {planned:.2f} m{fall_txt}",
            _enough(sum(oks), len(oks)),
            {
                "distance_m": dists,
                "planned_distance_m": planned,
                "survived": [_survived(r) for r in rs],
                "walks": oks,
                "seeds": [r.get("seed") for r in rs],
            },
        )

    return measure


def _measure_rocking(rows: Rows) -> Outcome:
    rs = _rows(rows, "rocking")
    rolls, pitches = [], []
    for r in rs:
        rpy = r["trace"]["base_rpy"]
        rolls.append(math.degrees(float(np.max(np.abs(rpy[:, 0])))) if len(rpy) else math.nan)
        pitches.append(math.degrees(float(np.max(np.abs(rpy[:, 1])))) if len(rpy) else math.nan)
    oks = [
        _survived(r) and ro < 0.5 and pi < 0.5 for r, ro, pi in zip(rs, rolls, pitches, strict=True)
    ]
    surv = sum(_survived(r) for r in rs)
    return Outcome(
        f"{surv}/{len(rs)} seeds survived; max |roll| {min(rolls):.2f}–{max(rolls):.2f}°, "
        f"max |pitch| {min(pitches):.2f}–{max(pitches):.2f}° (< 0.5° on {sum(oks)}/{len(oks)})",
        _enough(sum(oks), len(oks)),
        {"max_roll_deg": rolls, "max_pitch_deg": pitches, "survived": [_survived(r) for r in rs]},
    )


def _fixed(measure: Measure) -> Callable[[], Measure]:
    def factory() -> Measure:
        return measure

    return factory


#: Measures by the name the experiment table gives (``measure:``): each entry makes the
#: measure from the table's ``measure_args``.
MEASURES: dict[str, Callable[..., Measure]] = {
    "fig3": _fixed(_measure_fig3),
    "standing": _fixed(_measure_standing),
    "flat_walk": _fixed(_measure_flat),
    "push": _make_push_measure,
    "fast_walk": _fixed(_measure_fast),
    "friction": _fixed(_measure_friction),
    "walk": _make_walk_measure,
    "rocking": _fixed(_measure_rocking),
}

#: Constants the table's ``criterion`` texts may name (``{SEED_FRACTION:.0%}``).
CRITERION_FIELDS: dict[str, float] = {
    "WALK_FRACTION": WALK_FRACTION,
    "SEED_FRACTION": SEED_FRACTION,
    "ZMP_SETTLE_FRACTION": ZMP_SETTLE_FRACTION,
}


__all__ = [
    "CRITERION_FIELDS",
    "FIG3_R_VALUES",
    "FRICTION_SCENARIOS",
    "MEASURES",
    "Measure",
    "Outcome",
    "Rows",
    "SEED_FRACTION",
    "WALK_FRACTION",
    "com_error",
    "fig3_simulation",
    "footholds",
    "settle_time",
]
