"""One episode of a policy on ``BipedWBC-v0``, and :func:`evaluate` over several seeds.

See :mod:`biped_gym.tools.evaluate` for what a policy and a row are.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from biped_gym.errors import ConfigError
from biped_gym.policies import check_control_period
from biped_gym.tools.policy_spec import PolicySpec, SupportsPredict, make_policy, policy_label

#: Per-step trace fields recorded with ``record=True``: name -> description [unit].
TRACE_KEYS: dict[str, str] = {
    "t": "simulation time [s]",
    "com": "CoM position, world frame (simulator truth) [m]",
    "com_vel": "CoM velocity, world frame (simulator truth) [m/s]",
    "zmp": "measured ZMP from the ankle F/T sensors, world frame [m] (NaN in flight)",
    "base_rpy": "waist roll, pitch, yaw [rad]",
    "push_force": "external force acting on the robot, world frame [N]",
    "foot_yaw_torque": "true yaw torque Mz of the right and left sole wrench [N*m]",
    "sole_pos": "right and left sole origin positions, world frame [m]",
    "reward": "step reward [-]",
}


#: The controller's per-episode counters an episode record copies from its diagnostics.
CONTROLLER_COUNTERS: tuple[str, ...] = (
    "n_qp_failures",
    "n_mpc_failures",
    "n_step_adjustments",
    "n_stand_recoveries",
    "n_walk_extensions",
    "n_obstacle_lifts",
    "n_base_relax",
    "n_uneven",
    "n_sensor_stale_ticks",
    "n_step_errors",
)


def scenario_label(scenario: Any) -> str:
    """A short printable name of a scenario (name, file stem or ``"custom"``)."""
    if scenario is None:
        return "default"
    if isinstance(scenario, Mapping):
        return str(scenario.get("name", "custom"))
    if isinstance(scenario, (str, os.PathLike)):
        text = os.fspath(scenario)
        return Path(text).stem if text.endswith((".yaml", ".yml")) else text
    return str(getattr(scenario, "name", "custom"))


def _as_action(action: Any) -> np.ndarray:
    a = np.asarray(action, dtype=np.float32)
    if a.ndim == 2:
        a = a[0]
    if a.shape != (12,):
        raise ValueError(f"policy returned an action of shape {np.shape(action)}; expected (1, 12)")
    return a


def _vec(info: Mapping[str, Any], key: str, n: int) -> np.ndarray:
    v = info.get(key)
    if v is None:
        return np.full(n, math.nan)
    arr = np.asarray(v, dtype=np.float64).reshape(-1)
    if arr.size < n:
        return np.full(n, math.nan)
    return arr[:n]


class _TraceRecorder:
    """Collects per-step arrays from ``info`` and the simulator (the harness, not the policy)."""

    def __init__(self, env: Any) -> None:
        self.rows: dict[str, list[np.ndarray]] = {k: [] for k in TRACE_KEYS}
        self._site_ids: list[int] | None = None
        try:
            import mujoco

            from biped_gym.robot import SOLE_SITES

            model = env.unwrapped.model
            ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in SOLE_SITES]
            if min(ids) >= 0:
                self._site_ids = ids
        except Exception:  # noqa: BLE001 - a trace without sole positions is still useful
            self._site_ids = None
        self.env = env

    def add(self, info: Mapping[str, Any], reward: float) -> None:
        r = self.rows
        r["t"].append(np.array([float(info.get("sim_time", math.nan))]))
        r["com"].append(_vec(info, "com", 3))
        r["com_vel"].append(_vec(info, "com_vel", 3))
        r["zmp"].append(_vec(info, "zmp", 2))
        r["base_rpy"].append(_vec(info, "base_rpy", 3))
        pf = info.get("push_force")
        r["push_force"].append(np.zeros(3) if pf is None else _vec(info, "push_force", 3))
        yaw = [
            _vec(info, k + "_true" if k + "_true" in info else k, 6)[5]
            for k in ("foot_wrench_right", "foot_wrench_left")
        ]
        r["foot_yaw_torque"].append(np.array(yaw))
        if self._site_ids is not None:
            xpos = self.env.unwrapped.data.site_xpos
            r["sole_pos"].append(np.concatenate([xpos[i] for i in self._site_ids]))
        else:
            r["sole_pos"].append(np.full(6, math.nan))
        r["reward"].append(np.array([reward]))

    def arrays(self) -> dict[str, np.ndarray]:
        out = {}
        for k, v in self.rows.items():
            a = np.array(v) if v else np.zeros((0, 1))
            if a.ndim == 2 and a.shape[1] == 1:
                a = a[:, 0]
            if k in ("foot_yaw_torque",) and a.ndim == 2:
                a = a.reshape(-1, 2)
            if k == "sole_pos" and a.ndim == 2:
                a = a.reshape(-1, 2, 3)
            out[k] = a
        return out


def _copy_diagnostics(policy: Any) -> dict[str, Any] | None:
    fn = getattr(policy, "diagnostics", None)
    if not callable(fn):
        return None
    try:
        d = fn(0)
    except Exception:  # noqa: BLE001 - diagnostics are optional extras
        return None
    out: dict[str, Any] = {}
    for k, v in d.items():
        out[k] = np.array(v, copy=True) if isinstance(v, np.ndarray) else v
    return out


def run_episode(
    env: Any,
    policy: SupportsPredict,
    seed: int,
    *,
    record: bool = False,
    max_steps: int | None = None,
    step_callback: Callable[[Any, Mapping[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run one episode and return its row (see the module docstring).

    Args:
        env: A ``BipedWBC-v0`` env (any wrapper stack).
        policy: Object with SB3's ``predict``; called as
            ``predict(obs[None], state, episode_start=np.array([first]), deterministic=True)``.
        seed: Seed of ``env.reset``.
        record: Also return the per-step ``trace`` and the policy's ``diagnostics``.
        max_steps: Stop after this many steps (``None``: until terminated/truncated).
        step_callback: Called as ``step_callback(env, info)`` after every step
            (e.g. to render frames).
    """
    t_wall = time.perf_counter()
    obs, info = env.reset(seed=int(seed))
    rec = _TraceRecorder(env) if record else None
    state: Any = None
    first = True
    total = 0.0
    n = 0
    metrics: Mapping[str, Any] = {}
    while True:
        action, state = policy.predict(
            np.asarray(obs)[None], state, episode_start=np.array([first]), deterministic=True
        )
        first = False
        obs, reward, terminated, truncated, info = env.step(_as_action(action))
        total += float(reward)
        n += 1
        if rec is not None:
            rec.add(info, float(reward))
        if step_callback is not None:
            step_callback(env, info)
        if terminated or truncated:
            metrics = info.get("episode_metrics", {}) or {}
            break
        if max_steps is not None and n >= max_steps:
            metrics = info.get("episode_metrics", {}) or {}
            break
    row: dict[str, Any] = {
        "episode": 0,
        "seed": int(seed),
        "n_steps": n,
        "sim_time_s": float(info.get("sim_time", n * float(getattr(env.unwrapped, "dt", 0.001)))),
        "wall_s": time.perf_counter() - t_wall,
        "return": total,
        "terminated": bool(terminated),
    }
    for k, v in metrics.items():
        row.setdefault(k, v)
    cmd = getattr(getattr(env.unwrapped, "scenario", None), "command", None)
    if cmd is not None:
        row["planned_steps"] = int(cmd.n_steps)
        row["step_period_s"] = float(cmd.step_period_s)
        row["planned_distance_m"] = float(cmd.n_steps * cmd.step_length_m)
    diag = _copy_diagnostics(policy)
    if diag is not None:
        for k in (*CONTROLLER_COUNTERS, "n_ticks"):
            if k in diag:
                row[k] = int(diag[k])
        for k in ("n_sensor_faults", "n_sensor_frozen"):  # rejected / frozen readings per group
            if k in diag:
                row[k] = {g: int(v) for g, v in diag[k].items()}
        if "timing_s_per_tick" in diag:
            row["timing_us_per_tick"] = {k: 1e6 * v for k, v in diag["timing_s_per_tick"].items()}
    if rec is not None:
        row["trace"] = rec.arrays()
        if diag is not None:
            row["diagnostics"] = diag
    return row


def make_env(scenario: Any = None, **kwargs: Any) -> Any:
    """``gymnasium.make("BipedWBC-v0", scenario=scenario, **kwargs)`` (registers the env)."""
    import gymnasium as gym

    import biped_gym  # noqa: F401 - registers BipedWBC-v0

    return gym.make("biped_gym:BipedWBC-v0", scenario=scenario, **kwargs)


def evaluate(
    policy: PolicySpec,
    scenario: Any = None,
    episodes: int = 1,
    seed: int = 0,
    *,
    record: bool = False,
    max_steps: int | None = None,
    progress: bool = False,
    env_kwargs: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Evaluate a policy on one scenario for several episodes.

    Episode ``i`` is reset with seed ``seed + i``, so results are deterministic
    per seed (randomized scenarios draw from the env's ``np_random``).

    Args:
        policy: An object with SB3's ``predict``, or a spec for :func:`make_policy`
            (``"wbc"``, ``"zero"``, a path to an SB3 ``.zip``).
        scenario: Scenario name, YAML path or mapping (see ``biped_gym.envs.scenario``).
        episodes: Number of episodes (>= 1).
        seed: Seed of the first episode.
        record: Keep per-step traces and policy diagnostics in the rows.
        max_steps: Cap on steps per episode (``None``: the scenario's duration).
        progress: Show a tqdm progress bar over episodes.
        env_kwargs: Extra keyword arguments of ``gymnasium.make``.

    Returns:
        One row (``dict``) per episode: scenario, policy, episode, seed, n_steps,
        sim_time_s [s], wall_s [s], return, and ``info["episode_metrics"]``.

    Raises:
        ValueError: Bad ``episodes``/``seed``, unknown policy or invalid scenario.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ConfigError(f"episodes must be an integer >= 1, got {episodes!r}", key="episodes")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be an integer >= 0, got {seed!r}", key="seed")
    if max_steps is not None and (not isinstance(max_steps, (int, np.integer)) or max_steps < 1):
        raise ConfigError(
            f"max_steps must be None or an integer >= 1, got {max_steps!r}",
            key="max_steps",
        )
    pol = make_policy(policy)
    env = make_env(scenario, **dict(env_kwargs or {}))
    try:
        check_control_period(pol, env)
    except ConfigError:
        env.close()
        raise
    rows: list[dict[str, Any]] = []
    it: Iterable[int] = range(int(episodes))
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(it, desc=scenario_label(scenario), unit="ep")
    try:
        for i in it:
            row = run_episode(env, pol, int(seed) + i, record=record, max_steps=max_steps)
            row["episode"] = i
            row = {"scenario": scenario_label(scenario), "policy": policy_label(policy), **row}
            rows.append(row)
    finally:
        env.close()
    return rows


#: Fraction of the planned walking distance a successful episode must cover.
SUCCESS_DISTANCE_FRACTION: float = 0.9


def walked_distance(row: Mapping[str, Any]) -> float:
    """The distance an episode walked, as its plan counts it [m]: the soles' midpoint's
    travel along x (``feet_distance_m``; the planned distance is the footholds' travel, and
    the CoM ends a walk elsewhere over the feet than it starts: the reset pose has it
    4.7 cm ahead of the ankles, the plan ends with it over them), or the CoM's travel
    (``distance_m``) in records written before that metric."""
    d = row.get("feet_distance_m")
    return float(d if d is not None else row.get("distance_m", math.nan))


def episode_success(row: Mapping[str, Any], planned: float | None = None) -> bool:
    """Success of one episode: no fall, and >= 90 % of the planned distance walked
    (:func:`walked_distance`); ``planned``: the planned distance [m] (default: the row's
    ``planned_distance_m``; 0 or less: no walk, survival alone)."""
    if planned is None:
        planned = float(row.get("planned_distance_m", 0.0) or 0.0)
    return bool(row.get("survived")) and (
        planned <= 0.0 or walked_distance(row) >= SUCCESS_DISTANCE_FRACTION * planned
    )


__all__ = [
    "SUCCESS_DISTANCE_FRACTION",
    "TRACE_KEYS",
    "episode_success",
    "evaluate",
    "walked_distance",
    "make_env",
    "run_episode",
    "scenario_label",
]
