"""The kernels' unit tests pass with Numba's JIT disabled (the kernels run as plain Python).

The compiled kernels are the only implementation of their formulas; running their
oracle tests interpreted shows that the Python source itself is right (and lets a
debugger step through it), not just the compiled code.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Fast oracle tests of the kernels (each file's ``not slow`` part, or named tests).
KERNEL_TESTS = [
    "tests/test_dynamics.py",
    "tests/test_estimator.py",
    "tests/test_zmp_mpc.py",
    "tests/test_wbc.py::test_log3_kernel_matches_pinocchio",
    "tests/test_wbc.py::test_qp_at_random_states_is_optimal_and_dynamic",
    "tests/test_env_fast.py::test_hull_and_margin_match_qhull",
    "tests/test_fault_injection.py::test_guard_kernel_holds_and_counts",
    "tests/test_fault_injection.py::test_frozen_kernel_rules",
    "tests/test_preview.py::test_servo_kernel_matches_the_numpy_loop",
    "tests/test_preview.py::test_fma_rounds_once",
    "tests/test_gait.py::test_plan_kernels_match_their_numpy_formulas",
]


@pytest.mark.slow
def test_kernel_tests_pass_without_jit():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    cmd = [sys.executable, "-m", "pytest", "-q", "-m", "not slow", "-p", "no:cacheprovider"]
    res = subprocess.run(
        cmd + KERNEL_TESTS, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
    assert " passed" in res.stdout and "failed" not in res.stdout
