"""CI subset of the paper's experiments (issue 4, §4): real episodes with WBCPolicy.

The full set is the main job (``python scripts/evaluate_baseline.py``). Here, the
experiments the baseline passes in the paper's terms are asserted to pass, and
those it currently fails are ``xfail(strict=True)`` with the measured reason, so
the day one of them passes the test suite says so (XPASS fails the run) and the
marker must be removed.
"""

from __future__ import annotations

import pytest

from biped_gym.experiments import default_experiments, jobs_for, measure_all, run_jobs

pytestmark = pytest.mark.slow  # the closed-loop experiments (tens of episodes)

#: Asserted to pass: the baseline passes these today (README table).
PASSING: tuple[str, ...] = (
    "standing",
    "flat_walk",
    "friction sweep",
    "slope up",
    "slope down",
    "rocking (Fig. 12)",
    "stairs",
)
#: Failing today, with what the main job measured.
FAILING: dict[str, str] = {
    "push (Fig. 8, 9)": "the baseline falls after the paper's 400/20/300 N × 0.1 s push "
    "(measured 2026-12-13: tilt at 1.78 s, 0.28 s after the push ends)",
}


def _exp(name):
    hit = [e for e in default_experiments() if e.name == name]
    assert hit, f"no experiment named {name!r}"
    return hit[0]


@pytest.fixture(scope="module")
def outcomes():
    exps = [_exp(n) for n in (*PASSING, *FAILING)]
    rows = run_jobs(jobs_for(exps), "wbc", workers=2, progress=False)
    return {e.name: o for e, o in measure_all(exps, rows)}


@pytest.mark.parametrize("name", PASSING)
def test_baseline_passes(outcomes, name):
    o = outcomes[name]
    assert o.passed is True, f"{name}: {o.measured}"


@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=r)) for n, r in FAILING.items()],
)
def test_baseline_fails_today(outcomes, name):
    o = outcomes[name]
    assert o.passed is True, f"{name}: {o.measured}"
