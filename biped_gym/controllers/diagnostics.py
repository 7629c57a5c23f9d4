"""Per-tick diagnostics of :class:`~biped_gym.controllers.controller.WBCController`.

One packed float array per episode, written by :func:`finish_tick` (the last stage of a
tick: torques out, stage times and the logged signals in), so a tick allocates nothing.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

NA = 12  #: actuated joints

#: Stages whose wall time is summed per episode (``WBCController.timing``).
TIMING_KEYS = ("estimation", "planner", "mpc", "qp_build", "qp_solve")

#: Columns of the controller's packed per-tick float diagnostics (see ``finish_tick``).
DIAG_COLUMNS = {
    "t": (0, 1),
    "qp_time_s": (1, 2),
    "com_ref": (2, 5),
    "com_est": (5, 8),
    "zmp_ref": (8, 10),
    "zmp_meas": (10, 12),
    "contact": (12, 14),
    "mpc_dx": (14, 16),
    "tick_time_s": (16, 21),
}
DIAG_WIDTH = 21
#: Diagnostics rows allocated at a reset (more as a longer episode reaches them): 8192 rows
#: (1.4 MB) hold a whole paper walk (6,901 ticks) in one allocation.
DIAG_ROWS = 1 << 13


class TickLog(NamedTuple):
    """The arrays :func:`finish_tick` reads and writes (bound at each reset: the episode's
    ``diag`` and plan)."""

    tau: np.ndarray  # (12,) the QP's torques [N*m]
    tau_max: np.ndarray  # (12,)
    action: np.ndarray  # out (12,) float32 normalised torques
    stamps: np.ndarray  # (5,) perf_counter at t0..t4 [s]
    timing_sum: np.ndarray  # in/out (5,) per-stage sums [s]
    diag: np.ndarray  # out (n, DIAG_WIDTH) packed per-tick diagnostics
    com_ref: np.ndarray  # (3,)
    com_est: np.ndarray  # (3,)
    zmp_ref: np.ndarray  # (n, 2) the plan's ZMP reference
    zmp_meas: np.ndarray  # (2,)
    contact: np.ndarray  # (2,)


#: Indices into ``finish_tick``'s per-tick scalars ``now`` (indices stored as floats: exact).
NOW_ROW, NOW_SOLVE_S, NOW_T, NOW_K = 0, 1, 2, 3


@njit(cache=True, nogil=True)
def finish_tick(now: np.ndarray, log: TickLog) -> None:
    """Normalise and clip the torques, accumulate stage times, write diagnostics row
    ``now[NOW_ROW]`` (``now``: row, QP solve time [s], t [s], plan sample k)."""
    j = int(now[NOW_ROW])
    solve_s = now[NOW_SOLVE_S]
    k = int(now[NOW_K])
    tau, tau_max, action, stamps, timing_sum, diag = (
        log.tau, log.tau_max, log.action, log.stamps, log.timing_sum, log.diag
    )
    com_ref, com_est, zmp_ref, zmp_meas, contact = (
        log.com_ref, log.com_est, log.zmp_ref, log.zmp_meas, log.contact
    )
    for r in range(NA):
        action[r] = min(max(tau[r] / tau_max[r], -1.0), 1.0)
    row = diag[j]
    row[16] = stamps[1] - stamps[0]  # estimation
    row[17] = stamps[2] - stamps[1]  # planner
    row[18] = stamps[3] - stamps[2]  # mpc
    row[19] = (stamps[4] - stamps[3]) - solve_s  # qp build
    row[20] = solve_s
    for s in range(5):
        timing_sum[s] += row[16 + s]
    row[0] = now[NOW_T]
    row[1] = solve_s
    for a in range(3):
        row[2 + a] = com_ref[a]
        row[5 + a] = com_est[a]
    for a in range(2):
        row[8 + a] = zmp_ref[k, a]
        row[10 + a] = zmp_meas[a]
        row[12 + a] = contact[a]


def new_diagnostics(n: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The packed (n, DIAG_WIDTH) array of n plan samples and the named views of it."""
    packed = np.zeros((n, DIAG_WIDTH))
    diag = {
        name: packed[:, a] if b - a == 1 else packed[:, a:b]
        for name, (a, b) in DIAG_COLUMNS.items()
    }
    diag["qp_ok"] = np.zeros(n, dtype=bool)
    diag["qp_iter"] = np.zeros(n, dtype=np.int32)
    return packed, diag
