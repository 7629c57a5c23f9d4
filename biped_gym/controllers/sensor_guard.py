"""Per-tick validation of the controller's sensor readings (the observation it acts on).

Each tick every sensor group is checked (finite, physically possible); a rejected group is
replaced in the observation by its last good reading (the clock: last good + dt), held for
at most :data:`MAX_HOLD_TICKS` ticks, and counted per group. A group held longer makes the
tick *stale*: the policy then sends zero torque (counted) until the readings come back.

A *frozen* group (a dead IMU, a stuck encoder bus) reads valid values that never change: a
group whose reading equals the previous tick's :data:`FROZEN_TICKS` ticks in a row is held
like a rejected one (then stale) and counted apart (``n_sensor_frozen``). With the paper's
sensor noise no reading repeats; without noise none repeated either (flat walk, 10 s stand),
except an unloaded F/T sensor, which reads exactly 0: an all-zero F/T group (both feet off
the ground) is never frozen. The clock always advances, so one repeated reading is frozen.
One compiled kernel on preallocated arrays: a tick allocates nothing.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from biped_gym import robot
from biped_gym.envs.observation import OBS_DIM, obs_slices

#: Sensor groups, in the order of the counters (``diagnostics()["n_sensor_faults"]``).
GROUPS = ("joint_pos", "joint_vel", "imu", "ft", "clock")
G_QPOS, G_QVEL, G_IMU, G_FT, G_CLOCK = range(5)

LOG_ROWS = 1024  #: the raw-observation log's first capacity [ticks]
LOG_ROWS_MAX = 1 << 14  #: most rows allocated up front at a reset (7 MB; beyond: doubling)
MAX_HOLD_TICKS = 50  #: longest hold of a last good reading [ticks] before a tick is stale
MAX_JOINT_POS_RAD = 10.0  #: |joint angle| beyond this is impossible [rad]
MAX_JOINT_STEP_RAD = 0.5  #: largest joint-angle change per tick (per held tick) [rad]
MAX_JOINT_VEL = 200.0  #: [rad/s]
MAX_GYRO = 100.0  #: [rad/s]
#: per accelerometer component [m/s^2]; the paper's walks, stairs and push read at most 37
MAX_ACC = 2000.0
QUAT_NORM_RANGE = (0.5, 2.0)  #: an IMU quaternion's norm outside this is impossible
MAX_FORCE_N = 1e5  #: per F/T force component [N]
MAX_MOMENT_NM = 1e4  #: per F/T moment component [N*m]
MAX_CLOCK_JUMP_S = 1.0  #: the clock never goes back, nor forward by more than this [s]
MAX_CLOCK_S = 1e6  #: a first clock reading beyond this is impossible [s]
#: Per group (GROUPS order), the repeated ticks in a row that make a reading frozen: 20 ms
#: (far beyond any repeat seen, well within MAX_HOLD_TICKS) for the sensors; the clock at once.
FROZEN_TICKS = (20, 20, 20, 20, 1)

_S = obs_slices()
_QPOS, _QVEL = _S["joint_pos"].start, _S["joint_vel"].start
_QUAT, _GYRO, _ACC = _S["imu_quat"].start, _S["imu_gyro"].start, _S["imu_acc"].start
assert _GYRO == _QUAT + 4 and _ACC == _GYRO + 3  # the IMU group is checked as one block
_FTR, _FTL = _S["ft_right"].start, _S["ft_left"].start
_CLK = _S["clock"].start
#: The observation entries of each sensor group (the clock group: its time entry).
GROUP_SLICES: dict[str, list[slice]] = {
    "joint_pos": [_S["joint_pos"]],
    "joint_vel": [_S["joint_vel"]],
    "imu": [_S["imu_quat"], _S["imu_gyro"], _S["imu_acc"]],
    "ft": [_S["ft_right"], _S["ft_left"]],
    "clock": [slice(_CLK, _CLK + 1)],
}


class GuardState(NamedTuple):
    """The guard's arrays (in/out, one set per controller), packed in three so that a call
    unboxes few arrays; the properties name their parts."""

    f: np.ndarray  # (3 * OBS_DIM + 1,) last good observation, nominal readings, raw, dt
    i: np.ndarray  # (22,) int64 hold ticks (5), faults (5), stale ticks, ticks checked,
    #                repeated ticks in a row (5), frozen readings (5)
    log: np.ndarray  # (cap, OBS_DIM) this episode's raw observations (WBCPolicy's pickles)

    @property
    def last(self) -> np.ndarray:
        """(OBS_DIM,) last good observation (nominal readings before the first)."""
        return self.f[:OBS_DIM]

    @property
    def nominal(self) -> np.ndarray:
        """(OBS_DIM,) the readings assumed before any good one."""
        return self.f[OBS_DIM : 2 * OBS_DIM]

    @property
    def raw(self) -> np.ndarray:
        """(OBS_DIM,) this tick's observation as it came."""
        return self.f[2 * OBS_DIM : 3 * OBS_DIM]

    @property
    def hold(self) -> np.ndarray:
        """(5,) ticks each group has been held."""
        return self.i[0:5]

    @property
    def faults(self) -> np.ndarray:
        """(5,) rejected readings per group this episode."""
        return self.i[5:10]

    @property
    def counts(self) -> np.ndarray:
        """(2,) stale ticks this episode, ticks checked (= log rows)."""
        return self.i[10:12]

    @property
    def repeats(self) -> np.ndarray:
        """(5,) ticks in a row each group has read the same values as the tick before."""
        return self.i[12:17]

    @property
    def frozen(self) -> np.ndarray:
        """(5,) frozen readings (held) per group this episode."""
        return self.i[17:22]


def new_guard_state(dt: float, total_mass_kg: float) -> GuardState:
    """A guard for a controller of period ``dt``; before any good reading it assumes the
    robot standing still, upright, each foot carrying half its weight."""
    nominal = np.zeros(OBS_DIM)
    nominal[_QUAT] = 1.0
    nominal[_ACC + 2] = 9.81  # upright at rest: the specific force is +g on z
    nominal[_QPOS : _QPOS + robot.N_JOINTS] = robot.nominal_joint_positions()
    nominal[_FTR + 2] = nominal[_FTL + 2] = 0.5 * 9.81 * total_mass_kg
    f = np.concatenate([nominal, nominal, np.zeros(OBS_DIM), [dt]])
    return GuardState(f, np.zeros(22, np.int64), np.zeros((LOG_ROWS, OBS_DIM)))


def grow_log(g: GuardState, rows: int) -> GuardState:
    """``g`` with a log of at least ``rows`` rows, its logged rows kept (rare: a new episode
    longer than the log, or a log full mid-episode)."""
    cap = g.log.shape[0]
    if rows <= cap:
        return g
    log = np.zeros((max(rows, 2 * cap), OBS_DIM))
    log[:cap] = g.log
    return g._replace(log=log)


@njit(cache=True, nogil=True)
def _finite_within(buf: np.ndarray, a: int, n: int, lim: float) -> bool:
    for i in range(a, a + n):
        x = buf[i]
        if not (abs(x) <= lim):  # false for NaN too
            return False
    return True


@njit(cache=True, nogil=True)
def _repeated(buf: np.ndarray, prev: np.ndarray, a: int, n: int) -> bool:
    """The entries ``[a, a + n)`` equal the previous tick's (NaN never does)."""
    for i in range(a, a + n):
        if buf[i] != prev[i]:
            return False
    return True


@njit(cache=True, nogil=True)
def _frozen(iv: np.ndarray, grp: int, repeated: bool) -> bool:
    """Count a repeated reading of ``grp`` (``iv[12 + grp]``, reset by a new one); frozen
    once it has repeated FROZEN_TICKS[grp] ticks in a row."""
    iv[12 + grp] = iv[12 + grp] + 1 if repeated else 0
    return iv[12 + grp] >= FROZEN_TICKS[grp]


@njit(cache=True, nogil=True)
def _accept(
    buf: np.ndarray,
    last: np.ndarray,
    iv: np.ndarray,
    grp: int,
    ok: bool,
    frozen: bool,
    a: int,
    n: int,
) -> None:
    """Keep a good group as the last good one, or put the last good one in its place
    (``iv``: hold ticks at [grp]; a rejected reading counted at [5 + grp], a valid but frozen
    one at [17 + grp])."""
    if ok and not frozen:
        for i in range(a, a + n):
            last[i] = buf[i]
        iv[grp] = 0
    else:
        for i in range(a, a + n):
            buf[i] = last[i]
        iv[grp] += 1
        iv[(5 if not ok else 17) + grp] += 1


@njit(cache=True, nogil=True)
def guard_tick(buf: np.ndarray, g: GuardState, force_reset: bool) -> int:
    """Validate ``buf`` (one observation) in place and log it as it came. Returns bit 0: a
    new episode begins (``force_reset`` or the clock reads t = 0; the counters restart), bit 1:
    the tick is stale, bit 2: the log is full (this row is in ``raw`` only), bit 3: the
    clock's first step differs from dt (the env runs at another period)."""
    na = robot.N_JOINTS
    f, iv = g.f, g.i
    last, nominal, raw = f[:OBS_DIM], f[OBS_DIM : 2 * OBS_DIM], f[2 * OBS_DIM : 3 * OBS_DIM]
    dt = f[3 * OBS_DIM]
    hold, faults, counts = iv[0:5], iv[5:10], iv[10:12]
    t = buf[_CLK]
    t_last = last[_CLK]
    # a new episode: the env's clock at t = 0 exactly (t, sin, cos = 0, 0, 1); a zeroed or
    # negative clock alone is a fault
    reset = force_reset or (t == 0.0 and buf[_CLK + 1] == 0.0 and buf[_CLK + 2] == 1.0)
    # each group read the same as last tick? (raw still holds last tick's reading)
    rep_q = _repeated(buf, raw, _QPOS, na)
    rep_v = _repeated(buf, raw, _QVEL, na)
    rep_i = _repeated(buf, raw, _QUAT, 10)
    # an unloaded F/T reads exactly 0 without noise: all zeros (|x| <= 0) is no repeat
    rep_f = _repeated(buf, raw, _FTR, 12) and not _finite_within(buf, _FTR, 12, 0.0)
    rep_c = buf[_CLK] == raw[_CLK]
    for i in range(OBS_DIM):
        raw[i] = buf[i]
    ok = 0.0 <= t <= MAX_CLOCK_S  # a new episode's first clock (false for NaN)
    if reset:
        hold[:] = 0
        faults[:] = 0
        counts[:] = 0
        iv[12:22] = 0
        last[:] = nominal
        rep_q = rep_v = rep_i = rep_f = rep_c = False
    # the clock's repeats count from an accepted reading (a repeated rejected one is checked
    # as before); frozen, it runs on by dt as when rejected
    frozen = _frozen(iv, G_CLOCK, rep_c and (hold[G_CLOCK] == 0 or iv[12 + G_CLOCK] > 0))
    if not reset:
        ok = frozen or t_last <= t <= t_last + MAX_CLOCK_JUMP_S
        if not ok and hold[G_CLOCK] >= MAX_HOLD_TICKS and 0.0 <= t <= MAX_CLOCK_S:
            ok = True  # held long enough: a plausible reading is taken as the clock again
    # the episode's second tick: does the clock advance by the controller's dt?
    period_off = not reset and ok and not frozen and counts[1] == 1
    period_off = period_off and abs(t - t_last - dt) > 1e-9
    if ok and not frozen:
        hold[G_CLOCK] = 0
    else:  # the clock runs on from its last good reading (0 at a new episode)
        t = 0.0 if reset else t_last + dt
        buf[_CLK] = t
        hold[G_CLOCK] += 1
        iv[(5 if not ok else 17) + G_CLOCK] += 1
    last[_CLK] = t
    # joint angles: bounded, and not jumping more than MAX_JOINT_STEP_RAD per (held) tick
    ok = _finite_within(buf, _QPOS, na, MAX_JOINT_POS_RAD)
    if ok and not reset:
        step = MAX_JOINT_STEP_RAD * (hold[G_QPOS] + 1)
        for i in range(_QPOS, _QPOS + na):
            if abs(buf[i] - last[i]) > step:
                ok = False
    _accept(buf, last, iv, G_QPOS, ok, _frozen(iv, G_QPOS, rep_q), _QPOS, na)
    ok = _finite_within(buf, _QVEL, na, MAX_JOINT_VEL)
    _accept(buf, last, iv, G_QVEL, ok, _frozen(iv, G_QVEL, rep_v), _QVEL, na)
    ok = _finite_within(buf, _GYRO, 3, MAX_GYRO) and _finite_within(buf, _QUAT, 4, 2.0)
    ok = ok and _finite_within(buf, _ACC, 3, MAX_ACC)
    if ok:
        nq = 0.0
        for i in range(_QUAT, _QUAT + 4):
            nq += buf[i] * buf[i]
        ok = QUAT_NORM_RANGE[0] ** 2 <= nq <= QUAT_NORM_RANGE[1] ** 2
    # quaternion, gyro and accelerometer are adjacent
    _accept(buf, last, iv, G_IMU, ok, _frozen(iv, G_IMU, rep_i), _QUAT, 10)
    ok = True
    for a in (_FTR, _FTL):
        ok = ok and _finite_within(buf, a, 3, MAX_FORCE_N)
        ok = ok and _finite_within(buf, a + 3, 3, MAX_MOMENT_NM)
    # the two F/T sensors are adjacent; all zeros (no load, no noise) is never frozen
    _accept(buf, last, iv, G_FT, ok, _frozen(iv, G_FT, rep_f), _FTR, 12)
    row = counts[1]
    full = row >= g.log.shape[0]
    if not full:
        for i in range(OBS_DIM):
            g.log[row, i] = raw[i]
    counts[1] = row + 1
    stale = False
    for grp in range(5):
        if hold[grp] > MAX_HOLD_TICKS:
            stale = True
    if stale:
        counts[0] += 1
    return (1 if reset else 0) | (2 if stale else 0) | (4 if full else 0) | (8 if period_off else 0)


def fault_counts(g: GuardState) -> dict[str, int]:
    """``{group: rejected readings this episode}``."""
    return {name: int(n) for name, n in zip(GROUPS, g.faults, strict=True)}


def frozen_counts(g: GuardState) -> dict[str, int]:
    """``{group: valid but frozen readings held this episode}``."""
    return {name: int(n) for name, n in zip(GROUPS, g.frozen, strict=True)}
