"""Fault injection: bad sensor readings are rejected, held, counted, and never raise."""

from __future__ import annotations

import numpy as np
import pytest

from biped_gym.controllers import WBCPolicy
from biped_gym.controllers.qp_solvers import QpResult
from biped_gym.controllers.sensor_guard import FROZEN_TICKS, GROUP_SLICES, GROUPS, MAX_HOLD_TICKS
from biped_gym.envs.observation import obs_slices
from biped_gym.tools.evaluate import make_env

_S = obs_slices()


def _run(fault=None, n_max=None, scenario="flat_walk"):
    """One episode of WBCPolicy; ``fault(n, obs)`` may edit the observation of tick n."""
    env = make_env(scenario)
    pol = WBCPolicy()
    obs, _ = env.reset(seed=0)
    n, term, trunc, actions = 0, False, False, []
    while not (term or trunc) and (n_max is None or n < n_max):
        if fault is not None:
            obs = obs.copy()
            fault(n, obs)
        a, _ = pol.predict(obs)
        actions.append(a)
        obs, _, term, trunc, _ = env.step(a)
        n += 1
    env.close()
    return pol, np.array(actions), term, n


def _set(group, value, ticks):
    def fault(n, obs):
        if n in ticks:
            for s in GROUP_SLICES[group]:
                obs[s] = value

    return fault


@pytest.mark.slow
@pytest.mark.parametrize("group", GROUPS)
def test_5ms_nan_dropout_flat_walk_finishes(group):
    pol, actions, term, n = _run(_set(group, np.nan, range(2000, 2005)))
    assert not term and n == 6900  # the whole paper walk, no fall
    assert np.isfinite(actions).all()
    d = pol.diagnostics()
    assert d["n_sensor_faults"] == {g: (5 if g == group else 0) for g in GROUPS}
    assert d["n_sensor_stale_ticks"] == 0


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("value", [np.nan, np.inf, -1e12])
def test_bad_reading_is_held_and_counted(group, value):
    # 3 bad ticks after 100 good ones: the actions stay finite, exactly 3 faults counted
    pol, actions, _, _ = _run(_set(group, value, range(100, 103)), n_max=110)
    assert np.isfinite(actions).all()
    assert pol.diagnostics()["n_sensor_faults"][group] == 3
    assert sum(pol.diagnostics()["n_sensor_faults"].values()) == 3


def test_good_readings_change_nothing():
    # the guard only writes a rejected group: valid readings give the same actions
    _, ref, _, _ = _run(n_max=150)
    _, got, _, _ = _run(lambda n, obs: None, n_max=150)
    assert np.array_equal(ref, got)


def test_held_reading_is_the_last_good_one():
    # a NaN tick acts as if that tick had repeated the last good readings of the group
    seen = {}

    def fault(n, obs):
        if n == 99:
            seen["q"] = obs[_S["joint_pos"]].copy()
        if n == 100:
            obs[_S["joint_pos"]] = np.nan

    pol, _, _, _ = _run(fault, n_max=101)
    buf = pol._buffers[0][0]
    assert np.array_equal(buf[_S["joint_pos"]], seen["q"])


@pytest.mark.parametrize("group", ["joint_pos", "imu"])
def test_spikes_and_zeroed_sensors_rejected(group):
    # a joint-angle jump of 3 rad in 1 ms, or an all-zero IMU (zero quaternion)
    def fault(n, obs):
        if 100 <= n < 102:
            if group == "joint_pos":
                obs[_S["joint_pos"]] += 3.0
            else:
                obs[_S["imu_quat"]] = 0.0
                obs[_S["imu_gyro"]] = 0.0

    pol, actions, _, _ = _run(fault, n_max=120)
    assert np.isfinite(actions).all()
    assert pol.diagnostics()["n_sensor_faults"][group] == 2


def test_clock_going_back_or_negative_is_a_fault_not_a_reset():
    def fault(n, obs):
        if n == 100:
            obs[_S["clock"].start] = -0.5
        if n == 101:
            obs[_S["clock"].start] = 0.01  # backwards from ~0.1 s

    pol, actions, _, _ = _run(fault, n_max=110)
    d = pol.diagnostics()
    assert d["n_ticks"] == 110  # no new episode began
    assert d["n_sensor_faults"]["clock"] == 2
    assert np.isfinite(actions).all()


def test_frozen_readings_never_raise():
    # every reading frozen at tick 100's for 200 ticks: valid values, so no fault, no raise;
    # frozen from the 20th repeat on (held, then stale), counted apart
    frozen = {}

    def fault(n, obs):
        if n == 100:
            frozen["obs"] = obs.copy()
        if 100 < n < 300:
            clock = obs[_S["clock"]].copy()
            obs[:] = frozen["obs"]
            obs[_S["clock"]] = clock

    pol, actions, _, n_run = _run(fault, n_max=300)
    assert np.isfinite(actions).all()
    d = pol.diagnostics()
    assert sum(d["n_sensor_faults"].values()) == 0
    n = (n_run - 101) - FROZEN_TICKS[0] + 1  # ticks 101.. repeat tick 100's (until a fall)
    assert d["n_sensor_frozen"] == {"joint_pos": n, "joint_vel": n, "imu": n, "ft": n, "clock": 0}
    assert d["n_sensor_stale_ticks"] == n - MAX_HOLD_TICKS


@pytest.mark.slow
@pytest.mark.parametrize("group", GROUPS)
def test_frozen_group_mid_walk_is_counted_and_the_walk_finishes(group):
    # the soak's freeze fault: 40 ms of one group stuck at its first tick's reading
    from biped_gym.tools.soak import inject

    faults, frozen = [(group, "freeze", 2000, 40)], {}
    pol, actions, term, n = _run(lambda n, obs: inject(obs, n, faults, frozen))
    assert not term and n == 6900  # the whole paper walk, no fall
    assert np.isfinite(actions).all()
    d = pol.diagnostics()
    held = 39 - FROZEN_TICKS[GROUPS.index(group)] + 1  # 39 repeats, held from the bound on
    assert d["n_sensor_frozen"] == {g: (held if g == group else 0) for g in GROUPS}
    assert sum(d["n_sensor_faults"].values()) == 0 and d["n_sensor_stale_ticks"] == 0


def test_frozen_group_is_held_then_stale_then_recovers():
    # joint velocities stuck for 100 ticks: accepted for FROZEN_TICKS repeats, then held
    # (counted), zero torque past the hold bound, control back when they move again
    def fault(n, obs):
        if n == 100:
            fault.q = obs[_S["joint_vel"]].copy()
        if 100 < n < 200:
            obs[_S["joint_vel"]] = fault.q

    pol, actions, _, _ = _run(fault, n_max=220)
    d = pol.diagnostics()
    held = 99 - FROZEN_TICKS[1] + 1
    assert d["n_sensor_frozen"]["joint_vel"] == held and d["n_sensor_faults"]["joint_vel"] == 0
    assert d["n_sensor_stale_ticks"] == held - MAX_HOLD_TICKS
    first_stale = 100 + FROZEN_TICKS[1] + MAX_HOLD_TICKS  # held from the 20th repeat
    assert np.all(actions[first_stale:200] == 0.0) and np.any(actions[first_stale - 1] != 0.0)
    assert np.any(actions[-5:] != 0.0)


def test_frozen_kernel_rules():
    # the kernel alone: an unloaded (all-zero) F/T never freezes, a repeated clock is frozen
    # at once, a repeated rejected clock stays a fault
    from biped_gym.controllers.sensor_guard import guard_tick, new_guard_state

    g = new_guard_state(0.001, 30.0)
    clk, ft, qv = _S["clock"].start, _S["ft_right"].start, _S["joint_vel"].start
    qp, gy = _S["joint_pos"].start, _S["imu_gyro"].start
    b = g.nominal.copy()
    guard_tick(b, g, True)
    good = b.copy()
    good[ft : ft + 12] = 0.0  # both feet off the ground, no noise
    for k in range(1, 60):
        b = good.copy()
        b[clk], b[qv], b[qp], b[gy] = 0.001 * k, 0.01 * k, 1e-4 * k, 1e-3 * k
        guard_tick(b, g, False)
    assert list(g.frozen) == [0, 0, 0, 0, 0] and list(g.faults) == [0] * 5
    b = good.copy()
    b[clk], b[qv] = 0.001 * 59, 1.0  # the clock repeats: frozen, runs on by dt
    guard_tick(b, g, False)
    assert b[clk] == 0.001 * 59 + 0.001 and g.frozen[4] == 1 and g.faults[4] == 0
    for _ in range(2):  # a clock going back, repeated: a fault each time, as before
        b = good.copy()
        b[clk], b[qv] = 0.01, 1.0
        guard_tick(b, g, False)
    assert g.faults[4] == 2 and g.frozen[4] == 1


def test_hold_is_bounded_then_no_torque():
    # a dropout longer than MAX_HOLD_TICKS: held, then zero torque, counted as stale
    long = range(100, 100 + MAX_HOLD_TICKS + 10)
    pol, actions, _, _ = _run(_set("joint_vel", np.nan, long), n_max=100 + MAX_HOLD_TICKS + 20)
    d = pol.diagnostics()
    assert d["n_sensor_stale_ticks"] == 10  # held ticks past the bound
    assert np.all(actions[100 + MAX_HOLD_TICKS : 100 + MAX_HOLD_TICKS + 10] == 0.0)
    assert np.any(actions[100 + MAX_HOLD_TICKS - 1] != 0.0)  # the last held tick still acts
    assert np.any(actions[-5:] != 0.0)  # control resumes with good readings
    assert d["n_sensor_faults"]["joint_vel"] == MAX_HOLD_TICKS + 10


def test_nan_first_observation_never_raises():
    env = make_env("flat_walk")
    obs, _ = env.reset(seed=0)
    pol = WBCPolicy()
    bad = obs.copy()
    bad[: _S["command"].start] = np.nan  # every reading; the command stays (checked below)
    a, _ = pol.predict(bad)
    assert np.isfinite(a).all()
    assert all(v == 1 for v in pol.diagnostics()["n_sensor_faults"].values())


def test_non_finite_command_at_reset_is_a_value_error():
    env = make_env("flat_walk")
    obs, _ = env.reset(seed=0)
    obs[_S["command"].start] = np.nan
    with pytest.raises(ValueError, match="command"):
        WBCPolicy().predict(obs)


def test_every_qp_fallback_is_counted():
    # a solver that says "ok" but returns NaN (as DAQP can): the fallback is counted
    env = make_env("flat_walk")
    obs, _ = env.reset(seed=0)
    pol = WBCPolicy()
    for _ in range(20):
        obs, *_ = env.step(pol.predict(obs)[0])
    qp = pol.controllers[0].qp
    n = qp.x.size

    def bad_solve(*args):
        return QpResult(x=np.full(n, np.nan), ok=True, status="ok", iterations=1, solve_time_s=0.0)

    qp.solver.solve = bad_solve
    before = qp.n_failures
    for _ in range(7):
        obs, *_ = env.step(pol.predict(obs)[0])
    d = pol.diagnostics()
    assert qp.n_failures - before == 7
    assert d["n_qp_failures"] == 7
    assert not d["qp_ok"][20:27].any()


def test_guard_kernel_holds_and_counts():
    # the kernel alone (also run with NUMBA_DISABLE_JIT by tests/test_nojit.py)
    from biped_gym.controllers.sensor_guard import GuardState, guard_tick, new_guard_state

    g: GuardState = new_guard_state(0.001, 30.0)
    clk, qv = _S["clock"].start, _S["joint_vel"].start
    b = g.nominal.copy()
    assert guard_tick(b, g, True) == 1  # a new episode
    good = b.copy()
    good[clk], good[qv] = 0.001, 0.5
    b = good.copy()
    assert guard_tick(b, g, False) == 0 and np.array_equal(b, good)  # valid: untouched
    b = good.copy()
    b[clk], b[qv] = np.nan, np.inf
    assert guard_tick(b, g, False) == 0
    assert b[clk] == 0.002 and b[qv] == 0.5  # clock runs on by dt, the velocity is held
    assert list(g.faults) == [0, 1, 0, 0, 1] and list(g.hold) == [0, 1, 0, 0, 1]
    assert np.isnan(g.log[2, clk])  # the log keeps the reading as it came


def test_a_raising_stage_holds_the_torques_counts_and_warns():
    env = make_env("flat_walk")
    obs, _ = env.reset(seed=0)
    pol = WBCPolicy()
    for _ in range(50):
        obs, *_ = env.step(pol.predict(obs)[0])
    ctrl = pol.controllers[0]
    last = ctrl.action.copy()
    real = ctrl.zmp.step

    def boom(*a):
        raise FloatingPointError("injected")

    ctrl.zmp.step = boom
    with pytest.warns(RuntimeWarning, match="injected"):
        a, _ = pol.predict(obs)
    assert np.array_equal(a, last)
    ctrl.zmp.step = real
    obs, *_ = env.step(a)
    assert np.isfinite(pol.predict(obs)[0]).all()
    d = pol.diagnostics()
    assert d["n_step_errors"] == 1 and "injected" in d["last_step_error"]


def test_zeroed_clock_mid_episode_is_a_fault_not_a_new_episode():
    pol, actions, _, _ = _run(_set("clock", 0.0, range(100, 103)), n_max=110)
    d = pol.diagnostics()
    assert d["n_ticks"] == 110 and d["n_sensor_faults"]["clock"] == 3
    assert np.isfinite(actions).all()


def test_clock_jump_is_resynced_after_the_hold_bound():
    # from tick 100 the clock reads 2 s ahead: held (extrapolated), then taken again
    def fault(n, obs):
        if n >= 100:
            obs[_S["clock"].start] += 2.0

    pol, actions, _, _ = _run(fault, n_max=100 + MAX_HOLD_TICKS + 30)
    d = pol.diagnostics()
    assert d["n_sensor_faults"]["clock"] == MAX_HOLD_TICKS
    assert d["n_sensor_stale_ticks"] == 0
    t_last = 0.001 * (100 + MAX_HOLD_TICKS + 29) + 2.0  # the last tick's reading, taken again
    assert pol._buffers[0][0][_S["clock"].start] == pytest.approx(t_last)


def test_soak_command_reports_and_writes_records(tmp_path, capsys):
    import json

    from biped_gym.tools.cli import main

    out = tmp_path / "soak.json"
    argv = ["soak", "--episodes", "2", "--max-steps", "250", "--faults", "4", "--json", str(out)]
    rc = main(argv)
    assert rc == 0
    text = capsys.readouterr().out
    assert "exceptions: 0" in text and "non-finite actions: 0" in text and "RSS:" in text
    recs = json.loads(out.read_text())["faults"]
    assert [len(r["faults"]) for r in recs] == [4, 4] and all(r["steps"] == 250 for r in recs)
