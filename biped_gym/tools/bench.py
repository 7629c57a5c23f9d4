"""Benchmark harness behind ``biped-gym bench`` (and ``scripts/bench.py``).

:func:`run_bench` measures, in one run and on the current machine:

* **controller** (one table, a column group per QP solver): a manual closed loop
  ``WBCPolicy.predict(obs)`` → ``env.step(action)`` on ``BipedWBC-v0``. Each call is
  timed around itself; the controller's own per-stage split comes from
  ``WBCPolicy.diagnostics()["tick_time_s"]`` (columns
  :data:`biped_gym.controllers.controller.TIMING_KEYS`: estimation, planner, mpc,
  qp_build, qp_solve). Median, p90 and max [µs]; the closed-loop real-time factor
  (simulated time / wall time of predict + step) at the env's control rate;
* **env steps/s**: ``BipedWBC-v0`` alone with random actions, and Gymnasium's
  ``Humanoid-v5`` in the same run for comparison (``unavailable`` when it cannot
  be made here);
* **residual agent steps/s**: ``ResidualWBC`` (``biped_gym.wrappers``; 20 control
  ticks per agent step) in ``SubprocVecEnv`` with 1 and 2 environments;
* **allocations** (tracemalloc over ``alloc_ticks`` closed-loop ticks, after a
  warm-up): per tick, the net growth of traced memory and the transient peak above
  the tick's starting memory, for ``predict`` and ``env.step`` separately;
* **memory**: peak resident set size of this process (``getrusage``) and of a
  residual env worker (``VmHWM``), and the tracemalloc peak of the allocation loop.

All timings use ``time.perf_counter``. A run is deterministic in what it
simulates (fixed seeds), not in its timings: the machine's load shows up in
p90/max, use the medians.
"""

from __future__ import annotations

import functools
import inspect
import math
import os
import sys
import time
import tracemalloc
from collections.abc import Callable, Sequence
from typing import Any, TextIO

import numpy as np

from biped_gym.errors import ConfigError
from biped_gym.tools.bench_report import (
    _vm_hwm_mib,
    machine_info,
    peak_memory,
    print_alloc,
    print_controller,
    print_env,
    print_residual,
    print_stepping,
)

#: QP solvers the controller benchmark can use.
BENCH_SOLVERS: tuple[str, ...] = ("daqp", "piqp")
#: What the harness times itself, after the controller's stages in the controller table.
HARNESS_KEYS: tuple[str, ...] = ("predict", "env_step", "tick", "mj_step")
#: Sections of a run, in order.
SECTIONS: tuple[str, ...] = ("controller", "stepping", "env", "residual", "alloc")
#: The stepping section's pushed walk: the push map's cell (direction [deg], impulse [N·s],
#: phase in step 2) of a forward push the stepping planner re-plans for.
STEPPING_CELL: tuple[float, float, float] = (0.0, 30.0, 0.0)
#: Control ticks per agent step of the residual benchmark.
RESIDUAL_DECIMATION: int = 20

#: Sizes of a full run and of ``quick=True`` (a smoke test, seconds).
_FULL = {"env_steps": 20000, "agent_steps": 100, "alloc_ticks": 1000, "alloc_warmup": 300}
_QUICK = {"env_steps": 300, "agent_steps": 3, "alloc_ticks": 50, "alloc_warmup": 20}
_QUICK_STEPS = 60

_TRUE = np.array([True])
_FALSE = np.array([False])


# --------------------------------------------------------------------------- helpers


def stage_keys() -> tuple[str, ...]:
    """The controller's stages, :data:`biped_gym.controllers.controller.TIMING_KEYS`
    (the columns of ``WBCPolicy.diagnostics()["tick_time_s"]``; imported when needed, so
    that ``biped-gym --help`` does not load the controller)."""
    from biped_gym.controllers.controller import TIMING_KEYS

    return tuple(TIMING_KEYS)


def tick_keys() -> tuple[str, ...]:
    """Rows of the controller table: :func:`stage_keys`, then :data:`HARNESS_KEYS`."""
    return (*stage_keys(), *HARNESS_KEYS)


def __getattr__(name: str) -> tuple[str, ...]:
    # STAGE_KEYS and TICK_KEYS, the module constants of before, computed on first use
    if name == "STAGE_KEYS":
        return stage_keys()
    if name == "TICK_KEYS":
        return tick_keys()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def stats_us(seconds: Sequence[float] | np.ndarray) -> dict[str, float]:
    """``{median, p90, max, mean}`` [µs] of durations in seconds (NaN when empty)."""
    x = np.asarray(seconds, dtype=float) * 1e6
    if x.size == 0:
        return {"median": math.nan, "p90": math.nan, "max": math.nan, "mean": math.nan}
    return {
        "median": float(np.median(x)),
        "p90": float(np.percentile(x, 90)),
        "max": float(np.max(x)),
        "mean": float(np.mean(x)),
    }


def pin_to_cpu(cpu: int) -> set[int]:
    """Pin this process to core ``cpu`` (``os.sched_setaffinity``); returns the previous set.

    Raises:
        ValueError: ``cpu`` is not one of the cores this process may run on.
    """
    allowed = os.sched_getaffinity(0)
    if isinstance(cpu, bool) or not isinstance(cpu, int) or cpu not in allowed:
        raise ConfigError(
            f"cpu: must be one of the allowed cores {sorted(allowed)}, got {cpu!r}",
            key="cpu",
        )
    os.sched_setaffinity(0, {cpu})
    return allowed


def _make_bench_env(scenario: Any, info_level: str = "full") -> Any:
    from biped_gym.tools.evaluate import make_env

    # the default passed as no argument: the harness also times code before info_level
    return make_env(scenario, **({} if info_level == "full" else {"info_level": info_level}))


def _stage_times(policy: Any) -> np.ndarray:
    """Per-tick stage times [s] of the episode, its first tick (the plan) left out.

    Rows = ticks run (the non-zero rows of ``diagnostics()["tick_time_s"]``),
    columns = :func:`stage_keys`.
    """
    diag = policy.diagnostics()
    tt = diag.get("tick_time_s")
    n_stages = len(stage_keys())
    if tt is None:
        return np.zeros((0, n_stages))
    tt = np.asarray(tt, dtype=float).reshape(-1, n_stages)
    return tt[tt.sum(axis=1) > 0.0][1:]


# --------------------------------------------------------------------------- sections


def bench_controller(
    scenario: Any,
    solver: str,
    steps: int,
    seed: int = 0,
    info_level: str = "full",
    config: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Closed loop ``predict`` → ``env.step`` for ``steps`` ticks with one QP solver
    (the env's ``info_level``: ``"full"``, its default, or ``"light"``; ``config``: more
    ``WBCPolicy`` keys, such as ``{"footstep_adjustment": True}``).

    The first tick of each episode builds the plan (and, in a fresh process, loads
    compiled kernels): it is reported as ``first_tick_us`` (the largest) and left out
    of every other figure, which are the steady state.

    Returns:
        ``{stage or predict/env_step/tick: {median, p90, max, mean} [µs], ...}`` plus
        ``real_time_factor`` (simulated / wall time of predict + step),
        ``real_time_factor_cpu`` (the same with this thread's CPU time, which other
        processes on the core do not inflate), ``first_tick_us``,
        ``n_ticks``, ``n_episodes``, ``n_qp_failures`` and ``control_rate_hz``.
        ``mj_step`` is one bare ``mujoco.mj_step`` of the same model from each steady tick's
        recorded state (replayed after the loop, on a data of its own), the yardstick of
        ``ratio_to_mj_step`` (``predict``, ``env_step`` and ``tick`` medians over its median).
    """
    import mujoco

    from biped_gym.controllers.policy import WBCPolicy

    env = _make_bench_env(scenario, info_level)
    policy = WBCPolicy({**(config or {}), "qp_solver": solver})
    dt = float(env.unwrapped.dt)
    obs, _ = env.reset(seed=seed)
    t_pred = np.zeros(steps)
    t_step = np.zeros(steps)
    first = np.zeros(steps, dtype=bool)  # the first tick of an episode builds the plan
    stages: list[np.ndarray] = []
    failures = 0
    episodes = 1
    start = _TRUE
    # each tick's physics state after env.step, for the bare mj_step replay below
    u = env.unwrapped
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    states = np.zeros((steps, mujoco.mj_stateSize(u.model, spec)))
    get_state = mujoco.mj_getState
    pc, tt = time.perf_counter, time.thread_time
    cpu_skip = 0.0  # CPU time of first ticks, resets and diagnostics [s]
    cpu0 = tt()
    for i in range(steps):
        if start is _TRUE:
            c = tt()
        t0 = pc()
        action, _ = policy.predict(obs, None, start)
        t1 = pc()
        if start is _TRUE:
            cpu_skip += tt() - c
        obs, _r, terminated, truncated, _info = env.step(action)
        t2 = pc()
        c = tt()
        get_state(u.model, u.data, states[i], spec)  # not timed: its CPU time is skipped
        cpu_skip += tt() - c
        t_pred[i] = t1 - t0
        t_step[i] = t2 - t1
        first[i] = start is _TRUE
        start = _FALSE
        ended = terminated or truncated
        if ended:
            c = tt()
            stages.append(_stage_times(policy))
            failures += int(policy.diagnostics().get("n_qp_failures", 0))
            if i + 1 < steps:
                obs, _ = env.reset()
                start = _TRUE
                episodes += 1
            cpu_skip += tt() - c
    cpu = tt() - cpu0 - cpu_skip
    if not ended:
        stages.append(_stage_times(policy))
        failures += int(policy.diagnostics().get("n_qp_failures", 0))
    # bare mj_step from each recorded state (an env reset may change the model: the last
    # episode's model is used for all, the same model on the scenarios here)
    d2 = mujoco.MjData(u.model)
    t_bare = np.zeros(steps)
    for i in range(steps):
        mujoco.mj_setState(u.model, d2, states[i], spec)
        t0 = pc()
        mujoco.mj_step(u.model, d2)
        t_bare[i] = pc() - t0
    env.close()
    keys = stage_keys()
    st = np.concatenate(stages) if stages else np.zeros((0, len(keys)))
    out: dict[str, Any] = {k: stats_us(st[:, j]) for j, k in enumerate(keys)}
    steady = ~first
    tick = t_pred + t_step
    out["predict"] = stats_us(t_pred[steady])
    out["env_step"] = stats_us(t_step[steady])
    out["tick"] = stats_us(tick[steady])
    out["mj_step"] = stats_us(t_bare[steady])
    bare = out["mj_step"]["median"]
    out["ratio_to_mj_step"] = {k: out[k]["median"] / bare for k in ("predict", "env_step", "tick")}
    out["real_time_factor"] = float(steady.sum() * dt / tick[steady].sum())
    out["real_time_factor_cpu"] = float(steady.sum() * dt / cpu) if cpu > 0 else math.nan
    out["first_tick_us"] = float(t_pred[first].max() * 1e6)
    out["n_ticks"] = int(steps)
    out["n_episodes"] = int(episodes)
    out["n_qp_failures"] = int(failures)
    out["control_rate_hz"] = 1.0 / dt
    return out


def bench_stepping(solver: str, steps: int, seed: int = 0) -> dict[str, Any]:
    """The stepping planner's cost: the closed loop on the pushed walk of
    :data:`STEPPING_CELL`, paper-faithful and with ``footstep_adjustment``, one solver.

    Returns:
        ``{"scenario": (direction, impulse, phase), "paper": ..., "stepping": ...}`` with
        :func:`bench_controller`'s figures for each, and ``"n_step_adjustments"``: the
        stepping run's re-plans.
    """
    from biped_gym.tools.push_map import cell_scenario

    scen = cell_scenario(*STEPPING_CELL)
    out: dict[str, Any] = {"scenario": STEPPING_CELL}
    out["paper"] = bench_controller(scen, solver, steps, seed)
    out["stepping"] = bench_controller(scen, solver, steps, seed,
                                       config={"footstep_adjustment": True})  # fmt: skip
    return out


def bench_env_steps(make: Callable[[], Any], steps: int, seed: int = 0) -> dict[str, Any]:
    """Steps/s of an env with random actions (drawn before timing; resets not timed).

    Returns:
        ``steps_per_s`` (``steps`` / wall time in ``step``), ``steps_per_s_cpu`` (the
        same with this thread's CPU time: not inflated by other processes on the core),
        ``steps_per_s_median`` (1 / median step), ``steps_per_s_with_resets``,
        ``step_us`` stats and ``n_resets``.
    """
    env = make()
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    t = np.zeros(steps)
    resets = 0
    t_reset = cpu_reset = 0.0
    pc, tt = time.perf_counter, time.thread_time
    cpu0 = tt()
    for i in range(steps):
        t0 = pc()
        _o, _r, terminated, truncated, _info = env.step(actions[i])
        t[i] = pc() - t0
        if terminated or truncated:
            c0 = tt()
            t0 = pc()
            env.reset()
            t_reset += pc() - t0
            cpu_reset += tt() - c0
            resets += 1
    cpu = tt() - cpu0 - cpu_reset
    env.close()
    s = stats_us(t)
    return {
        "steps_per_s": float(steps / t.sum()),
        "steps_per_s_cpu": float(steps / cpu) if cpu > 0 else math.nan,
        "steps_per_s_median": float(1e6 / s["median"]),
        "steps_per_s_with_resets": float(steps / (t.sum() + t_reset)),
        "step_us": s,
        "n_steps": int(steps),
        "n_resets": int(resets),
    }


def _bench_light_env(scenario: Any, steps: int, seed: int = 0) -> dict[str, Any]:
    """:func:`bench_env_steps` of ``BipedWBC-v0`` with ``info_level="light"``;
    ``{"error": ...}`` on code without that argument (an A/B run against older code)."""
    try:
        _make_bench_env(scenario, "light").close()
    except TypeError as exc:
        return {"error": f"TypeError: {exc}"}
    res = bench_env_steps(lambda: _make_bench_env(scenario, "light"), steps, seed)
    res["note"] = "the same, info_level='light'"
    return res


def bench_humanoid(steps: int, seed: int = 0) -> dict[str, Any]:
    """:func:`bench_env_steps` of Gymnasium's ``Humanoid-v5``; ``{"error": ...}`` if unavailable."""
    import gymnasium as gym

    try:
        probe = gym.make("Humanoid-v5")
    except Exception as exc:  # noqa: BLE001 - any missing dependency makes it unavailable
        return {"error": f"{type(exc).__name__}: {exc}"}
    u: Any = probe.unwrapped  # MujocoEnv: frame_skip, model
    note = f"{u.frame_skip} physics steps of {u.model.opt.timestep * 1e3:g} ms per env step"
    probe.close()
    res = bench_env_steps(lambda: gym.make("Humanoid-v5"), steps, seed)
    res["note"] = note
    return res


def residual_wrapper_class() -> type:
    """``biped_gym.wrappers.ResidualWBC`` (or the older ``ResidualWBCWrapper``)."""
    from biped_gym import wrappers

    cls = getattr(wrappers, "ResidualWBC", None) or getattr(wrappers, "ResidualWBCWrapper", None)
    if cls is None:
        raise RuntimeError("biped_gym.wrappers has neither ResidualWBC nor ResidualWBCWrapper")
    return cls


def make_residual_env(scenario: Any, decimation: int = RESIDUAL_DECIMATION) -> Any:
    """A ``BipedWBC-v0`` env inside the residual wrapper (``WBCPolicy`` base, picklable)."""
    cls = residual_wrapper_class()
    env = _make_bench_env(scenario)
    params = inspect.signature(cls).parameters
    kwargs = {"decimation": decimation} if "decimation" in params else {}
    return cls(env, **kwargs)


def bench_residual(
    scenario: Any, n_envs: int, agent_steps: int, seed: int = 0, warmup: int = 2
) -> dict[str, Any]:
    """Agent steps/s of the residual wrapper in an SB3 ``SubprocVecEnv`` of ``n_envs``.

    Random agent actions in [-1, 1]; worker start-up and ``warmup`` steps are not timed.

    Returns:
        ``agent_steps_per_s`` (summed over the envs), ``ticks_per_s`` (control ticks
        actually run, from ``info["n_ticks"]`` when the wrapper reports it, else
        agent steps × decimation), ``decimation``, ``wrapper``, ``n_envs``,
        ``worker_max_rss_mib`` (largest peak RSS of a worker process, NaN if unknown).
    """
    from biped_gym._optional import optional_import

    with optional_import("rl"):
        from stable_baselines3.common.vec_env import SubprocVecEnv

    cls = residual_wrapper_class()
    has_dec = "decimation" in inspect.signature(cls).parameters
    decimation = RESIDUAL_DECIMATION if has_dec else 1
    vec = SubprocVecEnv([functools.partial(make_residual_env, scenario)] * n_envs)
    try:
        vec.seed(seed)
        vec.reset()
        rng = np.random.default_rng(seed)
        space_shape = vec.action_space.shape
        assert space_shape is not None  # a Box
        shape = (n_envs, *space_shape)
        for _ in range(warmup):
            vec.step(rng.uniform(-1.0, 1.0, shape).astype(np.float32))
        actions = rng.uniform(-1.0, 1.0, (agent_steps, *shape)).astype(np.float32)
        ticks = 0
        t0 = time.perf_counter()
        for k in range(agent_steps):
            _o, _r, _d, infos = vec.step(actions[k])
            ticks += sum(int(inf.get("n_ticks", decimation)) for inf in infos)
        wall = time.perf_counter() - t0
        worker_rss = [_vm_hwm_mib(p.pid) for p in getattr(vec, "processes", [])]
    finally:
        vec.close()
    return {
        "wrapper": cls.__name__,
        "n_envs": int(n_envs),
        "decimation": int(decimation),
        "agent_steps_per_s": float(n_envs * agent_steps / wall),
        "ticks_per_s": float(ticks / wall),
        "n_agent_steps": int(n_envs * agent_steps),
        "worker_max_rss_mib": max((r for r in worker_rss if r == r), default=math.nan),
    }


def bench_allocations(
    scenario: Any, solver: str, ticks: int = 1000, warmup: int = 300, seed: int = 0
) -> dict[str, Any]:
    """tracemalloc over ``ticks`` closed-loop ticks (after ``warmup`` untraced ones).

    Per tick and for ``predict`` and ``env.step`` separately: ``net_bytes_per_tick``
    (growth of traced memory, i.e. what the call keeps), ``peak_bytes`` (median and
    max of the transient peak above the call's starting memory: what it allocates at
    its worst moment, a lower bound of all it allocates), and the top allocation sites
    of the net growth over the whole loop. Episode ends stop the loop early.
    """
    from biped_gym.controllers.policy import WBCPolicy

    env = _make_bench_env(scenario)
    policy = WBCPolicy({"qp_solver": solver})
    obs, _ = env.reset(seed=seed)
    start = _TRUE
    for _ in range(warmup):
        action, _ = policy.predict(obs, None, start)
        start = _FALSE
        obs, _r, terminated, truncated, _info = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
            start = _TRUE
    was_tracing = tracemalloc.is_tracing()
    if not was_tracing:
        tracemalloc.start(1)
    peaks_p = np.zeros(ticks)
    peaks_e = np.zeros(ticks)
    net_p = net_e = 0
    n = 0
    get, reset_peak = tracemalloc.get_traced_memory, tracemalloc.reset_peak
    try:
        snap0 = tracemalloc.take_snapshot()
        top_peak = 0
        for i in range(ticks):
            reset_peak()
            c0 = get()[0]
            action, _ = policy.predict(obs, None, start)
            c1, p1 = get()
            reset_peak()
            obs, _r, terminated, truncated, _info = env.step(action)
            c2, p2 = get()
            start = _FALSE
            peaks_p[i] = p1 - c0
            peaks_e[i] = p2 - c1
            net_p += c1 - c0
            net_e += c2 - c1
            top_peak = max(top_peak, p1, p2)
            n += 1
            if terminated or truncated:
                break
        snap1 = tracemalloc.take_snapshot()
    finally:
        if not was_tracing:
            tracemalloc.stop()
    env.close()
    flt = [tracemalloc.Filter(False, tracemalloc.__file__), tracemalloc.Filter(False, __file__)]
    diff = snap1.filter_traces(flt).compare_to(snap0.filter_traces(flt), "lineno")
    sites = [
        {"site": f"{d.traceback[0].filename}:{d.traceback[0].lineno}", "bytes": int(d.size_diff)}
        for d in sorted(diff, key=lambda d: -d.size_diff)[:3]
        if d.size_diff > 0
    ]
    return {
        "n_ticks": int(n),
        "predict": {
            "net_bytes_per_tick": net_p / max(n, 1),
            "peak_bytes_median": float(np.median(peaks_p[:n])) if n else math.nan,
            "peak_bytes_max": float(np.max(peaks_p[:n])) if n else math.nan,
        },
        "env_step": {
            "net_bytes_per_tick": net_e / max(n, 1),
            "peak_bytes_median": float(np.median(peaks_e[:n])) if n else math.nan,
            "peak_bytes_max": float(np.max(peaks_e[:n])) if n else math.nan,
        },
        "net_growth_top_sites": sites,
        "tracemalloc_peak_bytes": int(top_peak),
    }


# --------------------------------------------------------------------------- run


def run_bench(
    scenario: Any = "flat_walk",
    *,
    steps: int | None = None,
    solvers: Sequence[str] = BENCH_SOLVERS,
    quick: bool = False,
    cpu: int | None = None,
    sections: Sequence[str] = SECTIONS,
    env_steps: int | None = None,
    seed: int = 0,
    stream: TextIO | None = None,
    info_level: str = "full",
) -> dict[str, Any]:
    """Run the benchmark, print one compact table per section and return every number.

    Args:
        scenario: Scenario of the controller, env and residual runs.
        steps: Closed-loop ticks per QP solver (default 2000; 60 with ``quick``).
        solvers: QP solvers to time (:data:`BENCH_SOLVERS`).
        quick: Tiny sizes for a smoke test (the numbers are then not meaningful).
        cpu: Pin this process to that core first (``os.sched_setaffinity``). The
            residual section runs its workers on the cores allowed before pinning
            (2 environments need 2 cores).
        sections: Subset of :data:`SECTIONS` to run.
        env_steps: Steps of each env-alone run (default 20000; 300 with ``quick``).
        seed: Seed of every env and of the random actions.
        stream: Where to print (default ``sys.stdout``).
        info_level: The env's ``info_level`` in the controller loop (``"full"``, the env's
            default, or ``"light"``); the env section times both.

    Returns:
        ``{"machine", "scenario", "controller": {solver: ...}, "stepping": {...},
        "env": {name: ...},
        "residual": [...], "alloc": {...}, "memory": {...}}`` (see the ``bench_*``
        functions for the inner keys; times in µs, rates per second).

    Raises:
        ValueError: Unknown solver or section, a bad ``steps``/``env_steps``, or a
            ``cpu`` this process may not run on.
    """
    stream = stream or sys.stdout
    bad = [s for s in solvers if s not in BENCH_SOLVERS]
    if bad or not solvers:
        raise ConfigError(
            f"unknown QP solver(s) {bad}; allowed: {list(BENCH_SOLVERS)}", key="solvers"
        )
    bad = [s for s in sections if s not in SECTIONS]
    if bad:
        raise ConfigError(f"unknown section(s) {bad}; allowed: {list(SECTIONS)}", key="sections")
    for name, val in (("steps", steps), ("env_steps", env_steps)):
        if val is not None and (isinstance(val, bool) or not isinstance(val, int) or val < 1):
            raise ConfigError(f"{name}: must be a positive integer, got {val!r}", key=name)
    sizes = dict(_QUICK if quick else _FULL)
    steps = steps or (_QUICK_STEPS if quick else 2000)
    if env_steps:
        sizes["env_steps"] = env_steps
    original_affinity = pin_to_cpu(cpu) if cpu is not None else None
    info = machine_info()
    out: dict[str, Any] = {"machine": info, "scenario": scenario, "quick": bool(quick)}
    pinned = f"pinned to core {cpu}" if cpu is not None else "not pinned"
    print(
        f"biped-gym bench: {info['cpu_model']}, {info['cpu_count']} cores, {pinned} "
        f"(affinity {info['affinity']}), Python {info['python']}, numpy {info['numpy']}",
        file=stream,
    )
    out["cpu"] = cpu
    try:
        if "controller" in sections:
            ctl = {s: bench_controller(scenario, s, steps, seed, info_level) for s in solvers}
            out["controller"] = ctl
            print_controller(ctl, scenario, stream)
            print(f"(env info_level={info_level!r})", file=stream)
        if "stepping" in sections:
            out["stepping"] = bench_stepping(solvers[0], steps, seed)
            print_stepping(out["stepping"], solvers[0], stream)
        if "env" in sections:
            n = sizes["env_steps"]
            env = {
                "BipedWBC-v0": bench_env_steps(lambda: _make_bench_env(scenario), n, seed),
                "BipedWBC light": _bench_light_env(scenario, n, seed),
                "Humanoid-v5": bench_humanoid(n, seed),
            }
            env["BipedWBC-v0"]["note"] = f"scenario {scenario}, 1 physics step of 1 ms"
            out["env"] = env
            print_env(env, stream)
        if "residual" in sections:
            note = ""
            if original_affinity is not None:
                os.sched_setaffinity(0, original_affinity)
                note = f" (workers on cores {sorted(original_affinity)})"
            try:
                res = [bench_residual(scenario, n, sizes["agent_steps"], seed) for n in (1, 2)]
            finally:
                if cpu is not None:
                    os.sched_setaffinity(0, {cpu})
            out["residual"] = res
            print_residual(res, note, stream)
        if "alloc" in sections:
            al = bench_allocations(
                scenario, solvers[0], sizes["alloc_ticks"], sizes["alloc_warmup"], seed
            )
            out["alloc"] = al
            print_alloc(al, solvers[0], stream)
    finally:
        if original_affinity is not None:
            os.sched_setaffinity(0, original_affinity)
    mem = peak_memory()
    extra = ""
    if "residual" in out:
        mem["residual_worker_max_rss_mib"] = max(r["worker_max_rss_mib"] for r in out["residual"])
        extra += f", {mem['residual_worker_max_rss_mib']:.0f} MiB per residual env worker"
    if "alloc" in out:
        mem["tracemalloc_peak_kib"] = out["alloc"]["tracemalloc_peak_bytes"] / 1024.0
        extra += f", tracemalloc peak {mem['tracemalloc_peak_kib']:.0f} KiB in the alloc loop"
    out["memory"] = mem
    print(f"\nPeak memory: max RSS {mem['max_rss_mib']:.0f} MiB (this process){extra}", file=stream)
    return out


__all__ = [
    "BENCH_SOLVERS",
    "SECTIONS",
    "HARNESS_KEYS",
    "bench_allocations",
    "bench_controller",
    "bench_env_steps",
    "bench_humanoid",
    "bench_residual",
    "bench_stepping",
    "machine_info",
    "make_residual_env",
    "peak_memory",
    "pin_to_cpu",
    "residual_wrapper_class",
    "run_bench",
    "stage_keys",
    "stats_us",
    "tick_keys",
]
