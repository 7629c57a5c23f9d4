"""Residual RL on top of the paper's controller, and the like-for-like pure-RL set-up.

:class:`ResidualWBC` wraps a ``BipedWBC-v0`` env for an RL agent that acts at a
lower rate than the 1 kHz control loop:

* each **agent step** runs ``decimation`` control ticks (default 20: the agent acts
  at 50 Hz while the base policy runs at 1 kHz);
* at every tick the applied action is

  .. math::  a = \\mathrm{clip}(a_{base}(o_t) + s \\cdot \\mathrm{clip}(a_{RL}, -1, 1), -1, 1)

  with ``s = residual_scale`` and ``a_RL`` held over the agent step (zero-order
  hold). ``a_base`` is the base policy's action for the *current* tick's
  observation (``WBCPolicy`` by default); with ``base_policy=None`` it is zero,
  which gives a pure-RL agent with exactly the same interface (action =
  ``clip(s * a_RL)``);
* the **reward** of an agent step is the sum of the env's per-tick rewards over
  the ticks it ran; the step's ``info`` is the last tick's ``info`` (so the last
  step of an episode carries ``info["episode_metrics"]``) plus ``n_ticks``,
  ``residual_action`` and ``base_action`` (the last tick's);
* an episode that ends inside the window (a fall, or the scenario's time limit)
  ends the agent step at that tick: ``terminated``/``truncated`` are the env's;
* ``metadata["render_fps"]`` is the **agent rate** ``1/(dt * decimation)`` (50 Hz by
  default): recorders that take one ``render()`` frame per step (Gymnasium's
  ``RecordVideo``, SB3's ``VecVideoRecorder``) then play in real time with the inner
  env in ``render_mode="rgb_array"``.

**Reference residual** (``residual="references"``): the agent's action (4) is not added
to the torques but moves the base controller's references: target offsets
``residual_scale * clip(a_RL, -1, 1)`` on the CoM x/y [m] and torso pitch/roll [rad]
references (:mod:`biped_gym.controllers.reference_offsets`, low-passed with time
constant ``offset_tau_s``), and the base's torques go to the env unchanged; a zero action
gives ``WBCPolicy``'s actions bit for bit. Its agent observation
(:data:`REFERENCE_OBS_FIELDS`, 72) is the env's observation at the first tick of the agent
step, the previous tick's base action (zeros at an episode start; with
``include_base_action``) and the applied offsets divided by ``residual_scale``.

**Step residual** (``residual="steps"``, a base with ``footstep_adjustment``): the agent's
action (3) moves the stepping planner's next touch-down from where the planner has it:
its foothold (``step_dx``, ``step_dy`` [m]) and its time (``step_dt`` [s]), target
``residual_scale * clip(a_RL, -1, 1)``, re-planned within the step QP's bounds
(:meth:`~biped_gym.controllers.stepping.SteppingPlanner.set_step_target`); the next step
is re-targeted again while the action holds. Its agent observation
(:data:`STEP_OBS_FIELDS`, 76): as the reference residual's, the applied step offsets
divided by ``residual_scale``, then the planner's DCM error, time to the touch-down and
foothold less the CoM (:meth:`~biped_gym.controllers.policy.WBCPolicy.step_state`).

**Agent observation** (:data:`AGENT_OBS_FIELDS`, float64): the env's observation
at the first tick of the agent step (:data:`biped_gym.envs.observation.OBS_FIELDS`:
IMU quaternion, gyro, accelerometer, base velocity estimate, joint positions and
velocities, both ankle F/T wrenches, gait clock ``[t, sin, cos]`` and command
``[v, T_step, ds_ratio, n_steps]``) followed, when ``include_base_action`` is true
and there is a base policy, by ``base_action`` (12, normalized torques in [-1, 1]):
the base policy's action for that same tick. It is built from the observation
only, never from simulator state or ``info``.

The base policy is reset at every env reset (its first ``predict`` of an
episode gets ``episode_start=True``). With the same seed, the same agent actions
give the same trajectory (the env and ``WBCPolicy`` are deterministic).

:class:`ResidualPolicy` runs a trained agent the other way round: as one 1 kHz
SB3-style policy on the bare env (for :func:`biped_gym.evaluate.evaluate`), holding the
agent's action for ``decimation`` ticks exactly as :class:`ResidualWBC` does.

Example:
    >>> from biped_gym.evaluate import make_env
    >>> env = ResidualWBC(make_env("push_walk"), decimation=20, residual_scale=0.2)
    >>> obs, info = env.reset(seed=0)           # obs: (68,) = 56 env + 12 base action
    >>> obs, r, term, trunc, info = env.step(env.action_space.sample())
    >>> info["n_ticks"]                         # 20 control ticks ran
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from biped_gym.controllers.reference_offsets import (
    DEFAULT_TAU_S,
    REFERENCE_FIELDS,
    REFERENCE_UNITS,
)
from biped_gym.controllers.stepping import AGENT_STATE_DIM
from biped_gym.envs.observation import OBS_DIM, OBS_FIELDS
from biped_gym.errors import ConfigError, PolicySpecError
from biped_gym.policies import WBC_NAME, check_control_period, wbc_policy_from_spec

#: Layout of the agent observation with the base action (``include_base_action=True``).
AGENT_OBS_FIELDS: tuple[tuple[str, int], ...] = (*OBS_FIELDS, ("base_action", 12))

#: Number of actuated joints (length of a torque residual's action).
N_ACT: int = 12

#: ``residual`` modes: an added joint torque, offsets on the controller's references, or on
#: the stepping planner's next touch-down.
RESIDUAL_MODES: tuple[str, ...] = ("torques", "references", "steps")
#: The modes whose agent sets offsets on the base controller (its torques go unchanged).
OFFSET_MODES: tuple[str, ...] = ("references", "steps")
#: ``residual="steps"``: the next touch-down's foothold x, y [m] and time [s].
STEP_FIELDS: tuple[str, ...] = ("step_dx", "step_dy", "step_dt")
STEP_UNITS: tuple[str, ...] = ("m", "m", "s")
#: Default range of each step offset (action 1 -> this offset), :data:`STEP_FIELDS` order.
STEP_RANGES: tuple[float, ...] = (0.1, 0.1, 0.1)
#: Largest range accepted per step offset.
STEP_RANGE_MAX: tuple[float, ...] = (0.3, 0.3, 0.3)
#: Default physical range of each reference offset (action 1 -> this offset), in
#: :data:`~biped_gym.controllers.reference_offsets.REFERENCE_FIELDS` order: CoM x, y [m],
#: torso pitch, roll [rad].
REFERENCE_RANGES: tuple[float, ...] = (0.03, 0.03, 0.1, 0.1)
#: Largest range accepted per reference offset (same order and units).
REFERENCE_RANGE_MAX: tuple[float, ...] = (0.1, 0.1, 0.3, 0.3)
#: Agent observation of ``residual="references"``: the env's, the last tick's base action
#: (``include_base_action``), then the applied offsets divided by their ranges.
REFERENCE_OBS_FIELDS: tuple[tuple[str, int], ...] = (
    *OBS_FIELDS,
    ("base_action", 12),
    ("reference_offsets", len(REFERENCE_FIELDS)),
)
#: Agent observation of ``residual="steps"``: the env's, the last tick's base action
#: (``include_base_action``), the applied step offsets divided by their ranges, then the
#: planner's state (``WBCPolicy.step_state``: DCM error x, y [m], time to the touch-down
#: [s], its foothold less the CoM x, y [m]).
STEP_OBS_FIELDS: tuple[tuple[str, int], ...] = (
    *OBS_FIELDS,
    ("base_action", 12),
    ("step_offsets", len(STEP_FIELDS)),
    ("step_state", AGENT_STATE_DIM),
)


def _check_mode(residual: Any) -> str:
    if residual not in RESIDUAL_MODES:
        raise ConfigError(
            f"residual: {residual!r}; allowed: {list(RESIDUAL_MODES)}", key="residual"
        )
    return str(residual)


def _offset_fields(mode: str) -> tuple[tuple[str, ...], tuple[str, ...], tuple, tuple]:
    """An offset mode's fields, units, default ranges and largest ranges."""
    if mode == "steps":
        return STEP_FIELDS, STEP_UNITS, STEP_RANGES, STEP_RANGE_MAX
    return REFERENCE_FIELDS, REFERENCE_UNITS, REFERENCE_RANGES, REFERENCE_RANGE_MAX


def _n_offsets(mode: str) -> int:
    """The agent's action size in an offset mode (0: not one)."""
    return len(_offset_fields(mode)[0]) if mode in OFFSET_MODES else 0


def _offset_obs_size(mode: str) -> int:
    """The size of :func:`_offset_obs`: the offsets and, for ``"steps"``, the planner state."""
    return _n_offsets(mode) + (AGENT_STATE_DIM if mode == "steps" else 0)


def _check_ref_scale(scale: Any, mode: str = "references") -> np.ndarray:
    """``None`` -> the mode's default ranges; else one number per field in (0, its max]."""
    fields, units, ranges, range_max = _offset_fields(mode)
    if scale is None:
        return np.array(ranges)
    allowed = (
        f"null (defaults {list(ranges)}) or {len(fields)} numbers "
        f"{[f'{f} [{u}]' for f, u in zip(fields, units, strict=True)]}, "
        f"each in (0, {list(range_max)}]"
    )
    try:
        arr = np.asarray(scale)
        ok = (
            arr.shape == (len(fields),)
            and arr.dtype != bool
            and np.issubdtype(arr.dtype, np.number)
            and bool(np.all((arr > 0.0) & (arr <= np.array(range_max))))
        )
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigError(
            f"residual_scale: with residual={mode!r} must be {allowed}, got {scale!r}",
            key="residual_scale",
        )
    return arr.astype(np.float64)


def _check_tau(tau: Any) -> float:
    if (
        isinstance(tau, bool)
        or not isinstance(tau, numbers.Real)
        or not np.isfinite(float(tau))
        or not 0.0 <= float(tau) <= 1.0
    ):
        raise ConfigError(
            f"offset_tau_s: must be a number of seconds in [0, 1], got {tau!r}",
            key="offset_tau_s",
        )
    return float(tau)


def _is_monitor(env: Any) -> bool:
    try:
        from stable_baselines3.common.monitor import Monitor
    except ImportError:  # no SB3: no Monitor to move
        return False
    return isinstance(env, Monitor)


class _AgentSteps:
    """What a relocated Monitor wraps: the :class:`ResidualWBC` that holds it, whose
    ``reset``/``step`` (agent steps) it then counts."""

    def __init__(self, owner: ResidualWBC) -> None:
        self._owner = owner

    def reset(self, **kwargs: Any) -> Any:
        return self._owner.reset(**kwargs)

    def step(self, action: Any) -> Any:
        return self._owner.step(action)

    def close(self) -> None:
        pass

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._owner, name)


def _mark_success(info: dict[str, Any], env: Any) -> None:
    """``info["is_success"]`` at an episode's end, as :func:`biped_gym.evaluate.evaluate`
    scores it (no fall, >= 90 % of the scenario's planned distance); SB3's EvalCallback
    records it. Only for the log: the agent never observes it."""
    metrics = info.get("episode_metrics")
    if isinstance(metrics, Mapping):
        from biped_gym.tools.rollout import episode_success

        row = dict(metrics)
        cmd = getattr(getattr(env.unwrapped, "scenario", None), "command", None)
        if cmd is not None:
            row["planned_distance_m"] = float(cmd.n_steps * cmd.step_length_m)
        info["is_success"] = episode_success(row)


def _check_reference_base(base_policy: Any, mode: str = "references") -> None:
    if not callable(getattr(base_policy, "set_reference_offsets", None)):
        raise ConfigError(
            f"base_policy: residual={mode!r} needs a base with reference offsets; "
            f"allowed: 'wbc' or a WBCPolicy config mapping, got {base_policy!r:.80}",
            key="base_policy",
        )
    if mode == "steps" and not base_policy.config.footstep_adjustment:
        raise ConfigError(
            "base_policy: residual='steps' moves the stepping planner's footholds; allowed: "
            "a WBCPolicy config mapping with footstep_adjustment true, e.g. "
            "{'footstep_adjustment': True}",
            key="base_policy",
        )


def _set_offsets(base: Any, mode: str, target: np.ndarray, index: int, tau_s: float) -> None:
    """An offset mode's target on the base ``WBCPolicy``'s batch index ``index``."""
    if mode == "steps":
        base.set_step_offsets(target, index)
    else:
        base.set_reference_offsets(target, index, tau_s)


def _applied_offsets(base: Any, mode: str, index: int) -> np.ndarray:
    """The offsets the base applied at its last tick (SI units)."""
    if mode == "steps":
        return base.step_offsets(index)  # type: ignore[no-any-return]
    return base.reference_offsets(index)  # type: ignore[no-any-return]


def _offset_obs(base: Any, mode: str, index: int, scale: Any, fresh: bool) -> np.ndarray:
    """The agent observation's offset part: the offsets the base applied at its last tick
    over their ranges and, for ``"steps"``, the planner's state; zeros at an episode's
    first tick (``fresh``: the base restarts there)."""
    if fresh:
        return np.zeros(_offset_obs_size(mode))
    parts = [_applied_offsets(base, mode, index) / scale]
    if mode == "steps":
        parts.append(base.step_state(index))
    return np.concatenate(parts)


def _check_base_policy(base_policy: Any) -> Any:
    """``"wbc"`` -> a new ``WBCPolicy``; a mapping -> ``WBCPolicy(mapping)`` (a controller
    configuration, e.g. the one a saved agent was trained on); ``None`` stays ``None``;
    else it needs ``predict``."""
    if base_policy is None:
        return None
    if isinstance(base_policy, Mapping):
        return wbc_policy_from_spec(base_policy)
    if isinstance(base_policy, str):
        if base_policy != WBC_NAME:
            raise PolicySpecError(
                f"base_policy: unknown name {base_policy!r}; allowed: 'wbc', a WBCPolicy "
                "config mapping, None (pure RL) "
                "or an object with predict(observation, state, episode_start, deterministic)"
            )
        return wbc_policy_from_spec(WBC_NAME)
    if not callable(getattr(base_policy, "predict", None)):
        raise PolicySpecError(
            f"base_policy: {type(base_policy).__name__} has no predict() method; allowed: "
            "'wbc', None (pure RL) or an object with "
            "predict(observation, state, episode_start, deterministic)"
        )
    return base_policy


def base_policy_spec(base_policy: Any) -> Any:
    """How a base policy is recorded: ``None``, a name, a config mapping (copied), or
    ``"object"`` for any other policy object."""
    if base_policy is None or isinstance(base_policy, str):
        return base_policy
    if isinstance(base_policy, Mapping):
        return dict(base_policy)
    return "object"


def _check_decimation(decimation: Any) -> int:
    if (
        isinstance(decimation, bool)
        or not isinstance(decimation, numbers.Integral)
        or int(decimation) < 1
    ):
        raise ConfigError(
            f"decimation: must be an integer >= 1 (control ticks per agent step), "
            f"got {decimation!r}",
            key="decimation",
        )
    return int(decimation)


def _check_scale(residual_scale: Any) -> float | np.ndarray:
    """A number in (0, 1], or 12 of them (one per joint, ``robot.JOINT_NAMES`` order)."""
    allowed = (
        "a number in (0, 1] or a list of 12 such numbers (per joint, robot.JOINT_NAMES order; "
        "normalized torque units)"
    )
    if isinstance(residual_scale, (list, tuple, np.ndarray)):
        arr = np.asarray(residual_scale)
        if (
            arr.shape != (N_ACT,)
            or arr.dtype == bool
            or not np.issubdtype(arr.dtype, np.number)
            or not np.all((arr > 0.0) & (arr <= 1.0))
        ):
            raise ConfigError(
                f"residual_scale: must be {allowed}, got {residual_scale!r}",
                key="residual_scale",
            )
        return arr.astype(np.float32)
    if (
        isinstance(residual_scale, bool)
        or not isinstance(residual_scale, numbers.Real)
        or not (0.0 < float(residual_scale) <= 1.0)
    ):
        raise ConfigError(
            f"residual_scale: must be {allowed}, got {residual_scale!r}",
            key="residual_scale",
        )
    return float(residual_scale)


def scale_to_json(scale: float | np.ndarray) -> float | list[float]:
    """``residual_scale`` as plain JSON (a float or a list of 12 floats)."""
    if isinstance(scale, np.ndarray):
        return [round(float(x), 6) for x in scale]
    return float(scale)


def default_residual_scale(base_policy: Any) -> float:
    """Default ``residual_scale``: 0.2 on top of a base policy, 1.0 for pure RL."""
    return 1.0 if base_policy is None else 0.2


class ResidualWBC(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Decimated residual RL on top of a base policy (or pure RL with ``base_policy=None``).

    See the module docstring for the action, reward, observation and episode-end rules.

    Args:
        env: A ``BipedWBC-v0`` env (any wrapper stack; its observation must be the
            56-D sensor observation).
        base_policy: ``"wbc"`` (default: a new ``WBCPolicy``), an object with SB3's
            ``predict``, or ``None`` for pure RL (zero base action).
        decimation: Control ticks per agent step, integer >= 1 (20 -> 50 Hz at 1 kHz).
        residual_scale: Scale ``s`` of the agent's action, in (0, 1] (normalized
            torque units, i.e. fractions of each joint's torque limit), or 12 such
            numbers (per joint, ``robot.JOINT_NAMES`` order); ``None``:
            :func:`default_residual_scale` (0.2 residual, 1.0 pure RL).
        include_base_action: Append the base action to the agent observation
            (ignored, i.e. false, when ``base_policy`` is ``None``).
        residual: ``"torques"`` (default: the agent adds joint torques) or
            ``"references"`` (the agent's 4 actions move the base ``WBCPolicy``'s CoM x/y
            and torso pitch/roll references, action 1 = ``residual_scale``: 4 numbers in
            m, m, rad, rad, default :data:`REFERENCE_RANGES`; see
            :mod:`biped_gym.controllers.reference_offsets`).
        offset_tau_s: ``"references"`` only: time constant [s] of the low pass from the
            agent's target offsets to the applied ones (0: none).

    Attributes:
        last_base_action: The base action of the last tick run (12,), float32.
        n_ticks: Control ticks run by the last ``step`` (``decimation`` unless the
            episode ended inside the window).

    Raises:
        ValueError: A bad ``decimation``, ``residual_scale`` or ``base_policy``
            (the message names the argument and what is allowed).
    """

    def __init__(
        self,
        env: gym.Env,
        base_policy: Any = "wbc",
        decimation: int = 20,
        residual_scale: float | Any | None = None,
        include_base_action: bool = True,
        residual: str = "torques",
        offset_tau_s: float = DEFAULT_TAU_S,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self,
            base_policy=base_policy,
            decimation=decimation,
            residual_scale=residual_scale,
            include_base_action=include_base_action,
            residual=residual,
            offset_tau_s=offset_tau_s,
        )
        # An SB3 Monitor directly inside (RL Zoo's make_vec_env puts it there, before
        # env_wrapper) is moved outside: it then counts agent steps, not control ticks.
        self._monitor: Any = None
        self._via_monitor = False
        if _is_monitor(env):
            self._monitor = env
            env = env.env  # type: ignore[attr-defined]
            self._monitor.env = _AgentSteps(self)
        gym.Wrapper.__init__(self, env)
        #: ``"torques"`` or ``"references"`` (:data:`RESIDUAL_MODES`).
        self.residual = _check_mode(residual)
        self.base_policy = _check_base_policy(base_policy)
        #: The base as given (see :func:`base_policy_spec`), for an agent's sidecar.
        self.base_policy_spec: Any = base_policy_spec(base_policy)
        self.decimation = _check_decimation(decimation)
        self.offset_tau_s = _check_tau(offset_tau_s)
        if self.residual in OFFSET_MODES:
            _check_reference_base(self.base_policy, self.residual)
            self.residual_scale: float | np.ndarray = _check_ref_scale(residual_scale, residual)
        else:
            if residual_scale is None:
                residual_scale = default_residual_scale(self.base_policy)
            self.residual_scale = _check_scale(residual_scale)
        if not isinstance(include_base_action, (bool, np.bool_)):
            raise ConfigError(
                f"include_base_action: must be True or False, got {include_base_action!r}",
                key="include_base_action",
            )
        self.include_base_action = bool(include_base_action) and self.base_policy is not None
        check_control_period(self.base_policy, env)
        inner = env.observation_space
        if not isinstance(inner, gym.spaces.Box) or inner.shape != (OBS_DIM,):
            raise ConfigError(
                f"env: observation space must be a Box of shape ({OBS_DIM},), got {inner}",
                key="env",
            )
        self._n_offsets = n_ref = _n_offsets(self.residual)
        n_extra = (N_ACT if self.include_base_action else 0) + _offset_obs_size(self.residual)
        if n_extra:
            low = np.concatenate([inner.low, -np.ones(n_extra)]).astype(np.float64)
            high = np.concatenate([inner.high, np.ones(n_extra)]).astype(np.float64)
            self.observation_space = gym.spaces.Box(low, high, dtype=np.float64)
        else:
            self.observation_space = inner
        n_act = n_ref or N_ACT
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        #: The offsets applied at the last tick run (SI units; zeros for torques).
        self.reference_offsets = np.zeros(n_ref or len(REFERENCE_FIELDS))
        self._obs: np.ndarray | None = None
        self._base: np.ndarray | None = None
        self._start = True
        self._state: Any = None
        self.last_base_action = np.zeros(N_ACT, dtype=np.float32)
        self.n_ticks = 0
        dt = getattr(env.unwrapped, "dt", None)
        if dt:  # one frame per agent step: the video's rate is the agent rate
            rate = 1.0 / (float(dt) * self.decimation)
            fps = int(round(rate)) if abs(rate - round(rate)) <= 1e-9 * rate else rate
            self.metadata = {**env.metadata, "render_fps": fps}

    # ------------------------------------------------------------------ internals

    def _through_monitor(self, fn: Any, *args: Any, **kwargs: Any) -> Any:
        """Call the relocated Monitor's ``reset``/``step``; it calls back into this wrapper."""
        self._via_monitor = True
        try:
            return fn(*args, **kwargs)
        finally:
            self._via_monitor = False

    def close(self) -> None:
        """Close the env (and a relocated Monitor's log file)."""
        if self._monitor is not None:
            mon, self._monitor = self._monitor, None
            mon.env = self.env  # its close() then closes the env once
            mon.close()
            return
        super().close()

    def _predict_base(self, obs: np.ndarray) -> np.ndarray:
        """Base action for ``obs`` (zeros in pure-RL mode); advances the base policy."""
        if self.base_policy is None:
            return np.zeros(N_ACT, dtype=np.float32)
        act, self._state = self.base_policy.predict(
            obs[None], self._state, episode_start=np.array([self._start]), deterministic=True
        )
        self._start = False
        act = np.asarray(act, dtype=np.float32).reshape(-1)
        if act.shape != (N_ACT,) or not np.all(np.isfinite(act)):
            raise ValueError(
                f"base_policy returned {act!r}; expected {N_ACT} finite normalized torques"
            )
        return act

    def _agent_obs(self) -> np.ndarray:
        assert self._obs is not None and self._base is not None
        if self.residual in OFFSET_MODES:  # the last tick's base action, the offsets applied
            parts = [self._obs]
            if self.include_base_action:
                parts.append(self.last_base_action.astype(np.float64))
            parts.append(_offset_obs(self.base_policy, self.residual, 0, self.residual_scale,
                                     self._start))  # fmt: skip
            return np.concatenate(parts)
        if self.include_base_action:
            return np.concatenate([self._obs, self._base.astype(np.float64)])
        return self._obs.copy()

    # ------------------------------------------------------------------ gymnasium API

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the env and the base policy; returns the agent observation and the env's info."""
        if self._monitor is not None and not self._via_monitor:
            return self._through_monitor(self._monitor.reset, **kwargs)  # type: ignore[no-any-return]
        obs, info = self.env.reset(**kwargs)
        self._obs = np.asarray(obs, dtype=np.float64)
        self._start = True
        self._state = None
        self.n_ticks = 0
        if self.residual in OFFSET_MODES:  # the base runs once the agent's offsets are set
            _set_offsets(self.base_policy, self.residual, np.zeros(self._n_offsets), 0,
                         self.offset_tau_s)  # fmt: skip
            self.last_base_action = np.zeros(N_ACT, dtype=np.float32)
            self.reference_offsets = np.zeros(self._n_offsets)
            self._base = self.last_base_action
            return self._agent_obs(), info
        self._base = self._predict_base(self._obs)
        return self._agent_obs(), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Run up to ``decimation`` ticks with ``clip(base + s * clip(action))``.

        Returns:
            ``(agent observation, summed reward, terminated, truncated, info)``.

        Raises:
            ValueError: A non-finite action or one of the wrong size.
            RuntimeError: ``step`` before ``reset`` or after the episode ended.
        """
        if self._monitor is not None and not self._via_monitor:
            return self._through_monitor(self._monitor.step, action)  # type: ignore[no-any-return]
        a_rl = np.asarray(action, dtype=np.float32)
        n_act = self._n_offsets or N_ACT
        if a_rl.size != n_act:
            raise ConfigError(
                f"action must have {n_act} elements, got shape {a_rl.shape}",
                key="action",
            )
        a_rl = a_rl.reshape(n_act)
        if not np.all(np.isfinite(a_rl)):
            raise ConfigError("action must be finite", key="action")
        if self._obs is None or self._base is None:
            raise RuntimeError("call reset() before step() (and after an episode ended)")
        if self.residual in OFFSET_MODES:
            return self._step_references(a_rl)
        res = self.residual_scale * np.clip(a_rl, -1.0, 1.0)
        total_reward = 0.0
        terminated = truncated = False
        info: dict[str, Any] = {}
        k = 0
        base = self._base
        for k in range(1, self.decimation + 1):  # noqa: B007 - k is the tick count after the loop
            applied = np.clip(base + res, -1.0, 1.0).astype(np.float32)
            obs, reward, terminated, truncated, info = self.env.step(applied)
            total_reward += float(reward)
            self.last_base_action = base
            self._obs = np.asarray(obs, dtype=np.float64)
            if terminated or truncated:
                break
            base = self._predict_base(self._obs)
        info = self._step_info(info, k, a_rl)
        if terminated or truncated:
            _mark_success(info, self.env)
            out = (
                np.concatenate([self._obs, self.last_base_action.astype(np.float64)])
                if self.include_base_action
                else self._obs.copy()
            )
            self._base = None
            return out, total_reward, bool(terminated), bool(truncated), info
        self._base = base
        return self._agent_obs(), total_reward, False, False, info

    def _step_info(self, info: dict[str, Any], k: int, a_rl: np.ndarray) -> dict[str, Any]:
        """The last tick's ``info`` with the agent step's ``n_ticks`` (also kept as
        ``self.n_ticks``), residual action and base action added (a copy)."""
        self.n_ticks = k
        out = dict(info)
        out["n_ticks"] = k
        out["residual_action"] = a_rl
        out["base_action"] = self.last_base_action
        return out

    def _step_references(
        self, a_rl: np.ndarray
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """``residual="references"`` / ``"steps"``: the offsets' target for this agent step,
        then the base (with its offsets) drives every tick; its action goes to the env
        unchanged."""
        assert self._obs is not None
        target = self.residual_scale * np.clip(a_rl.astype(np.float64), -1.0, 1.0)
        _set_offsets(self.base_policy, self.residual, target, 0, self.offset_tau_s)
        total_reward = 0.0
        terminated = truncated = False
        info: dict[str, Any] = {}
        k = 0
        for k in range(1, self.decimation + 1):  # noqa: B007 - k is the tick count after the loop
            base = self._predict_base(self._obs)
            obs, reward, terminated, truncated, info = self.env.step(base)
            total_reward += float(reward)
            self.last_base_action = base
            self._obs = np.asarray(obs, dtype=np.float64)
            if terminated or truncated:
                break
        self.reference_offsets = _applied_offsets(self.base_policy, self.residual, 0)
        info = self._step_info(info, k, a_rl)
        info["reference_offsets"] = self.reference_offsets.copy()
        self._base = self.last_base_action
        out = self._agent_obs()
        if terminated or truncated:
            _mark_success(info, self.env)
            self._base = None
        return out, total_reward, bool(terminated), bool(truncated), info


class ResidualWBCWrapper(ResidualWBC):
    """Backwards-compatible alias: one agent step per control tick, observation unchanged.

    Same as ``ResidualWBC(env, base_policy, decimation=1, residual_scale=0.1,
    include_base_action=False)``, except that ``base_policy=None`` means a new
    ``WBCPolicy`` (as before ``ResidualWBC`` existed), not pure RL.
    """

    def __init__(
        self,
        env: gym.Env,
        base_policy: Any = None,
        residual_scale: float = 0.1,
        decimation: int = 1,
        include_base_action: bool = False,
    ) -> None:
        super().__init__(
            env,
            base_policy="wbc" if base_policy is None else base_policy,
            decimation=decimation,
            residual_scale=residual_scale,
            include_base_action=include_base_action,
        )

    def base_action(self) -> np.ndarray:
        """The base action the next tick will apply (12,)."""
        if self._base is None:
            raise RuntimeError("call reset() before step()")
        return self._base.copy()


class ResidualPolicy:
    """A trained agent (residual or pure RL) as one 1 kHz SB3-style policy on the bare env.

    At every tick: ``clip(base(obs) + s * agent_action, -1, 1)``, where the agent is
    queried every ``decimation`` ticks (counted from each episode start) on the
    agent observation of :class:`ResidualWBC` (``obs`` and, if
    ``include_base_action``, the base action of that tick), normalized by
    ``obs_normalizer`` when given, and its action is held in between. This
    reproduces ``ResidualWBC`` + the agent exactly, so trained agents run through
    :func:`biped_gym.evaluate.evaluate` like ``WBCPolicy``.

    Args:
        agent: The trained SB3 model (or anything with ``predict``).
        base_policy: ``"wbc"`` (default: a new ``WBCPolicy``), an object with
            ``predict``, or ``None`` (pure RL: zero base action).
        residual_scale: Scale used in training, in (0, 1] (or 12 such numbers).
        decimation: Control ticks per agent step used in training, >= 1.
        include_base_action: Whether the agent observation ends with the base action.
        obs_normalizer: Object with ``normalize_obs(obs)`` (a loaded ``VecNormalize``)
            or ``None``.
        residual: ``"torques"`` or ``"references"`` (as :class:`ResidualWBC`: the agent's
            held target offsets go to the base ``WBCPolicy`` on each agent tick).
        offset_tau_s: Low-pass time constant of ``"references"`` [s].
    """

    def __init__(
        self,
        agent: Any,
        base_policy: Any = "wbc",
        residual_scale: float | Any = 0.1,
        decimation: int = 1,
        include_base_action: bool = False,
        obs_normalizer: Any = None,
        residual: str = "torques",
        offset_tau_s: float = DEFAULT_TAU_S,
    ) -> None:
        if not callable(getattr(agent, "predict", None)):
            raise PolicySpecError(f"agent: {type(agent).__name__} has no predict() method")
        self.agent = agent
        self.residual = _check_mode(residual)
        self.base_policy = _check_base_policy(base_policy)
        #: The base as given (see :func:`base_policy_spec`), for an agent's sidecar.
        self.base_policy_spec: Any = base_policy_spec(base_policy)
        self.offset_tau_s = _check_tau(offset_tau_s)
        if self.residual in OFFSET_MODES:
            _check_reference_base(self.base_policy, self.residual)
            self.residual_scale: float | np.ndarray = _check_ref_scale(residual_scale, residual)
        else:
            self.residual_scale = _check_scale(residual_scale)
        self.decimation = _check_decimation(decimation)
        self.include_base_action = bool(include_base_action) and self.base_policy is not None
        self.obs_normalizer = obs_normalizer
        self._n_act = _n_offsets(self.residual) or N_ACT
        self._ticks = np.zeros(0, dtype=np.int64)
        self._held = np.zeros((0, self._n_act), dtype=np.float32)
        self._last_base = np.zeros((0, N_ACT), dtype=np.float32)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Batched like SB3: observations (n, 56) or (56,) -> actions (n, 12) or (12,)."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs.reshape(-1, obs.shape[-1])
        n = batch.shape[0]
        starts = (
            np.zeros(n, dtype=bool)
            if episode_start is None
            else np.asarray(episode_start, bool).reshape(n)
        )
        if self._ticks.shape[0] != n:
            self._ticks = np.zeros(n, dtype=np.int64)
            self._held = np.zeros((n, self._n_act), dtype=np.float32)
            self._last_base = np.zeros((n, N_ACT), dtype=np.float32)
            starts = np.ones(n, dtype=bool)
        self._ticks[starts] = 0
        if self.residual in OFFSET_MODES:
            return self._predict_references(batch, state, starts, deterministic, single)
        if self.base_policy is None:
            base = np.zeros((n, N_ACT), dtype=np.float32)
        else:
            b, _ = self.base_policy.predict(batch, None, starts, True)
            base = np.asarray(b, dtype=np.float32).reshape(n, N_ACT)
        due = self._ticks % self.decimation == 0
        if due.any():
            a_obs = np.concatenate([batch, base], axis=1) if self.include_base_action else batch
            if self.obs_normalizer is not None:
                a_obs = self.obs_normalizer.normalize_obs(a_obs)
            res, state = self.agent.predict(a_obs, state, starts, deterministic)
            res = np.clip(np.asarray(res, dtype=np.float32).reshape(n, N_ACT), -1.0, 1.0)
            self._held[due] = res[due]
        self._ticks += 1
        out = np.clip(base + self.residual_scale * self._held, -1.0, 1.0).astype(np.float32)
        return (out[0] if single else out), state

    def _predict_references(
        self, batch: np.ndarray, state: Any, starts: np.ndarray, deterministic: bool, single: bool
    ) -> tuple[np.ndarray, Any]:
        """``residual="references"``: on an agent tick, the agent's offsets (from the
        observation, the last tick's base action and the offsets applied, as
        :class:`ResidualWBC` builds them) become the base's target; the base acts."""
        n = batch.shape[0]
        n_ref, mode, base = self._n_act, self.residual, self.base_policy
        self._last_base[starts] = 0.0
        due = self._ticks % self.decimation == 0
        if due.any():
            rows = [_offset_obs(base, mode, i, self.residual_scale, bool(starts[i]))
                    for i in range(n)]  # fmt: skip
            parts = [batch]
            if self.include_base_action:
                parts.append(self._last_base.astype(np.float64))
            parts.append(np.stack(rows))
            a_obs = np.concatenate(parts, axis=1)
            if self.obs_normalizer is not None:
                a_obs = self.obs_normalizer.normalize_obs(a_obs)
            res, state = self.agent.predict(a_obs, state, starts, deterministic)
            res = np.clip(np.asarray(res, dtype=np.float32).reshape(n, n_ref), -1.0, 1.0)
            self._held[due] = res[due]
            for j in np.flatnonzero(due):
                target = self.residual_scale * self._held[j].astype(np.float64)
                _set_offsets(base, mode, target, int(j), self.offset_tau_s)
        b, _ = self.base_policy.predict(batch, None, starts, True)
        out = np.asarray(b, dtype=np.float32).reshape(n, N_ACT)
        self._last_base[:] = out
        self._ticks += 1
        return (out[0].copy() if single else out.copy()), state

    def diagnostics(self, index: int = 0) -> dict[str, Any]:
        """The base policy's diagnostics (``WBCPolicy``); ``AttributeError`` if it has none."""
        if self.base_policy is None:
            raise AttributeError("a pure-RL policy has no base-policy diagnostics")
        return self.base_policy.diagnostics(index)


__all__ = [
    "AGENT_OBS_FIELDS",
    "REFERENCE_FIELDS",
    "REFERENCE_OBS_FIELDS",
    "REFERENCE_RANGES",
    "STEP_FIELDS",
    "STEP_OBS_FIELDS",
    "STEP_RANGES",
    "RESIDUAL_MODES",
    "ResidualPolicy",
    "ResidualWBC",
    "ResidualWBCWrapper",
    "default_residual_scale",
    "scale_to_json",
]
