"""``WBCPolicy``: the paper's controller behind Stable-Baselines3's ``predict`` API."""

from __future__ import annotations

import copy
import os
import warnings
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from biped_gym.controllers.config import ControllerConfig, load_controller_config
from biped_gym.controllers.controller import WBCController
from biped_gym.controllers.sensor_guard import fault_counts, frozen_counts
from biped_gym.controllers.stepping import AGENT_STATE_DIM, SteppingPlanner
from biped_gym.envs.observation import OBS_DIM, obs_slices, split_obs
from biped_gym.errors import ConfigError

_CLOCK_T = obs_slices()["clock"].start  #: index of the gait clock t [s] in the observation


class WBCPolicy:
    """Deterministic model-based policy (preview control → ZMP MPC → whole-body QP).

    Acts from observations only (IMU, encoders, ankle F/T, gait clock and
    command): it never reads the simulator. It keeps one :class:`WBCController`
    per batch index; an index's controller is reset when ``episode_start`` is
    true for it, or when its gait clock reads t = 0.

    Each tick's readings are validated first (:mod:`~biped_gym.controllers.sensor_guard`):
    a bad one is held and counted (``diagnostics()["n_sensor_faults"]``; a valid but frozen
    one, ``["n_sensor_frozen"]``), so ``predict`` never raises mid-episode. It pickles and
    deep-copies mid-episode, continuing bit for bit.

    Args:
        config: Controller configuration; ``None`` takes the paper's values
            (``configs/controller/paper.yaml``). A ``dict`` (the JSON of
            ``biped-gym evaluate --policy``) overrides them: nested sections
            (``{"qp": {"gains": {"kp_base": [...]}}}``) or the deprecated flat keys
            (``{"mpc_R": 1e-8}``); a ``str`` names a packaged config or a YAML file.
            Unknown keys raise :class:`~biped_gym.errors.ConfigError` naming the dotted key.

    Example:
        >>> policy = WBCPolicy()
        >>> action, _ = policy.predict(obs, deterministic=True)
    """

    def __init__(
        self, config: ControllerConfig | Mapping[str, Any] | str | os.PathLike[str] | None = None
    ) -> None:
        # None: the packaged paper.yaml (equal to ControllerConfig()'s defaults, tested)
        self.config = load_controller_config("paper" if config is None else config)
        self.controllers: list[WBCController] = []
        self._buffers: list[tuple[np.ndarray, Mapping[str, np.ndarray]]] = []

    def _controller(self, i: int) -> WBCController:
        while len(self.controllers) <= i:
            self.controllers.append(WBCController(copy.deepcopy(self.config)))
            # Per-index observation buffer and named views of it, made once: each tick
            # copies the observation in instead of slicing it anew. Read-only mapping: the
            # estimator reads these views in place (no per-tick copies).
            buf = np.zeros(OBS_DIM)
            self._buffers.append((buf, MappingProxyType(split_obs(buf))))
        return self.controllers[i]

    def set_reference_offsets(
        self, target: np.ndarray, index: int = 0, tau_s: float | None = None
    ) -> None:
        """Offsets on batch index ``index``'s CoM and torso references, from the next tick
        on (:class:`~biped_gym.controllers.reference_offsets.ReferenceOffsets`: ``com_dx``,
        ``com_dy`` [m], ``torso_pitch``, ``torso_roll`` [rad], low-passed with time constant
        ``tau_s`` [s]). Zero offsets leave the controller bit for bit unchanged. Kept across
        an episode reset (set them before the first tick). Not part of a pickle: a policy
        driven by offsets does not continue bit for bit after unpickling."""
        offs = self._controller(index).offsets
        if tau_s is not None:
            offs.set_tau(tau_s)
        offs.set_target(target)

    def reference_offsets(self, index: int = 0) -> np.ndarray:
        """The offsets applied at batch index ``index``'s last tick (a copy, SI units)."""
        return self._controller(index).offsets.value.copy()

    def set_step_offsets(self, target: np.ndarray, index: int = 0) -> None:
        """Offsets on batch index ``index``'s next touch-down, from the next tick on: its
        foothold (``step_dx``, ``step_dy`` [m]) and time (``step_dt`` [s]) from where the
        stepping planner has them (:meth:`SteppingPlanner.set_step_target
        <biped_gym.controllers.stepping.SteppingPlanner.set_step_target>`). Needs
        ``footstep_adjustment``; zeros leave the controller bit for bit unchanged. Kept
        across an episode reset; not part of a pickle (as the reference offsets)."""
        planner = self._controller(index).planner
        if not isinstance(planner, SteppingPlanner) or not self.config.footstep_adjustment:
            raise ConfigError(
                "step offsets need the stepping planner: a config with footstep_adjustment "
                "true",
                key="footstep_adjustment",
            )
        planner.set_step_target(target)

    def step_offsets(self, index: int = 0) -> np.ndarray:
        """What of the step offsets batch index ``index``'s re-plans applied to its next
        touch-down so far (dx, dy [m], dt [s]; a copy)."""
        planner = self._controller(index).planner
        if not isinstance(planner, SteppingPlanner):
            return np.zeros(3)
        return planner.step_applied.copy()

    def step_state(self, index: int = 0) -> np.ndarray:
        """The stepping planner's state at batch index ``index``'s last tick (5,): the DCM
        error it answers (x, y) [m], the time to the next touch-down [s], that foothold less
        the estimated CoM (x, y) [m] (:meth:`SteppingPlanner.agent_state
        <biped_gym.controllers.stepping.SteppingPlanner.agent_state>`; zeros without one)."""
        planner = self._controller(index).planner
        if not isinstance(planner, SteppingPlanner):
            return np.zeros(AGENT_STATE_DIM)
        return planner.agent_state()

    def reset(self) -> None:
        """Forget every index's controller state (they restart at the next observation)."""
        for c in self.controllers:
            c.plan = None

    # A pickle holds the config and each index's observations since its episode began;
    # unpickling replays them (the controller is deterministic), so it continues bit for bit.
    def __getstate__(self) -> dict[str, Any]:
        logs = [
            c.observation_log() if c.plan is not None else np.zeros((0, OBS_DIM))
            for c in self.controllers
        ]
        return {"config": self.config, "logs": logs}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["config"])  # type: ignore[misc]
        with warnings.catch_warnings():  # the original already warned of these ticks
            warnings.simplefilter("ignore", RuntimeWarning)
            for i, log in enumerate(state["logs"]):
                ctrl = self._controller(i)
                buf, parts = self._buffers[i]
                for r in range(log.shape[0]):
                    buf[:] = log[r]
                    self._tick(ctrl, buf, parts, r == 0)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Compute normalised joint torques.

        Args:
            observation: One observation (56,) or a batch (n, 56).
            state: Unused (the controllers keep their own state); returned as is.
            episode_start: (n,) bools, true where a new episode begins.
            deterministic: Ignored; the policy is deterministic.

        Returns:
            Actions in [-1, 1], shape (12,) or (n, 12) (float32), and ``state``.
        """
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        if single and obs.shape[0] == OBS_DIM and self.controllers:
            # one observation, no flags or one bool flag (SB3's): the loop below for n = 1,
            # without its arrays
            es = episode_start
            if es is None:
                start: bool | None = False
            elif type(es) is np.ndarray and es.dtype == np.bool_ and es.shape == (1,):
                start = bool(es[0])
            else:
                start = None  # any other flags: the general path
            if start is not None:
                ctrl = self.controllers[0]
                buf, parts = self._buffers[0]
                buf[:] = obs
                return self._tick(ctrl, buf, parts, start).astype(np.float32), state
        if obs.shape[-1] != OBS_DIM:
            raise ValueError(f"observation must have shape (..., {OBS_DIM}), got {obs.shape}")
        batch = obs.reshape(-1, OBS_DIM)
        n = batch.shape[0]
        starts = (
            np.zeros(n, dtype=bool)
            if episode_start is None
            else np.asarray(episode_start, bool).reshape(n)
        )
        out = np.zeros((n, 12), dtype=np.float32)
        for i in range(n):
            ctrl = self._controller(i)
            buf, parts = self._buffers[i]
            buf[:] = batch[i]
            out[i] = self._tick(ctrl, buf, parts, bool(starts[i]))
        return (out[0] if single else out), state

    @staticmethod
    def _tick(
        ctrl: WBCController, buf: np.ndarray, parts: Mapping[str, np.ndarray], start: bool
    ) -> np.ndarray:
        """One tick of one index: readings validated (bad ones held, counted), a reset at
        a new episode (clock 0), then the controller; no torque while a reading is stale."""
        flags = ctrl.check(buf, start or ctrl.plan is None)
        if flags & 1:
            if not np.isfinite(parts["command"]).all():  # read once, at a new episode
                raise ValueError(f"observation: command must be finite, got {parts['command']}")
            ctrl.reset(parts)
        if flags & 8:
            warnings.warn(
                f"WBCPolicy: the observation clock advanced by a step other than the "
                f"controller's dt = {ctrl.cfg.dt} s; make the config's dt the env's period",
                RuntimeWarning,
                stacklevel=3,
            )
        if flags & 2:
            ctrl.action[:] = 0.0
            return ctrl.action
        try:
            return ctrl.step(parts)
        except Exception as exc:  # noqa: BLE001  (mid-episode: hold the torques, count, warn)
            ctrl.n_step_errors += 1
            if not ctrl.last_step_error:
                warnings.warn(
                    f"WBCPolicy: the controller raised {exc!r} at t = {buf[_CLOCK_T]:.3f} s; "
                    "the last torques are held (diagnostics()['n_step_errors'])",
                    RuntimeWarning,
                    stacklevel=3,
                )
            ctrl.last_step_error = repr(exc)
            return ctrl.action

    def diagnostics(self, index: int = 0) -> dict[str, Any]:
        """Per-tick diagnostics and counters of one batch index's current episode."""
        c = self._controller(index)
        n = c.n_ticks
        return {
            "n_ticks": n,
            "n_qp_failures": c.n_qp_failures,
            "n_step_errors": c.n_step_errors,
            "last_step_error": c.last_step_error,
            "n_sensor_faults": fault_counts(c.guard),
            "n_sensor_frozen": frozen_counts(c.guard),
            "n_sensor_stale_ticks": int(c.guard.counts[0]),
            "n_mpc_failures": c.n_mpc_failures,
            "n_step_adjustments": c.n_step_adjustments,
            "n_stand_recoveries": c.n_stand_recoveries,
            "n_walk_extensions": c.n_walk_extensions,
            "n_obstacle_lifts": c.n_obstacle_lifts,
            "n_base_relax": c.n_base_relax,
            "n_uneven": c.n_uneven,
            "step_adjustments": list(c.step_adjustments),
            "timing_s_per_tick": {k: v / max(n, 1) for k, v in c.timing.items()},
            **{k: v for k, v in c.diag.items()},
        }
