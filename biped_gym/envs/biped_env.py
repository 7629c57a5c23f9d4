"""``BipedWBC-v0``: the torque-controlled biped of Sun et al. (Sensors 2020) in MuJoCo.

:class:`BipedWBCEnv` holds the Gymnasium API, the simulation loop (actions, physics steps,
the rocking platform, the stability check), and composes:

* :mod:`biped_gym.envs.model`: model building and caching, robot index tables, model error;
* :mod:`biped_gym.envs.sensors`: the observation (true readings, sensor model, clock);
* :mod:`biped_gym.envs.pushes`: the push schedule and its application;
* :mod:`biped_gym.envs.episode`: per-step info, reward, falls, episode metrics, trace;
* :mod:`biped_gym.envs.render`: renderer, viewer, frame schedule, push arrow.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any, Generic, TypeVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from biped_gym import robot
from biped_gym.checks import check_int, check_num, is_number
from biped_gym.envs import _kernels as _K
from biped_gym.envs import terrain as terrain_mod
from biped_gym._jit import bind
from biped_gym.envs.episode import INFO_LEVELS, PEAK_SPEED_FILTER_S, EpisodeRecorder
from biped_gym.envs.model import ModelCache, RobotIndex, apply_model_error, build_model
from biped_gym.envs.observation import OBS_DIM
from biped_gym.envs.pushes import PushSchedule
from biped_gym.envs.render import EnvRenderer, check_render_fps
from biped_gym.envs.scenario import Scenario, ScenarioInstance, load_scenario
from biped_gym.envs.sensors import Readout
from biped_gym.errors import ConfigError

__all__ = [
    "INFO_LEVELS",
    "MAX_SANE_VELOCITY",
    "PEAK_SPEED_FILTER_S",
    "BipedWBCEnv",
    "build_model",
]

_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)
#: Attributes made by ``BipedWBCEnv._bind_views`` (views; never pickled).
_VIEW_ATTRS: tuple[str, ...] = ("_v", "_prep_action", "_stability")
#: Entries of the floating base (3 position + 4 quaternion) before the joints in ``qpos``
#: and (3 linear + 3 angular) in ``qvel``.
_BASE_NQ, _BASE_NV = 7, 6
#: Joint/base speeds above this [rad/s or m/s] count as a simulator blow-up.
MAX_SANE_VELOCITY: float = 1.0e3

_T = TypeVar("_T")

#: The env's numeric keyword arguments: (lowest, highest, lowest excluded).
_KW_RANGES: dict[str, tuple[float, float, bool]] = {
    "reset_noise_scale": (0.0, math.inf, False),
    "forward_reward_weight": (-math.inf, math.inf, False),
    "tracking_sigma_mps": (0.0, math.inf, True),
    "healthy_reward": (-math.inf, math.inf, False),
    "progress_reward_weight": (-math.inf, math.inf, False),
    "ctrl_cost_weight": (0.0, math.inf, False),
    "tilt_cost_weight": (0.0, math.inf, False),
    "min_base_height_m": (0.0, math.inf, False),
    "max_tilt_rad": (0.0, math.pi, True),
    "camera_distance_m": (0.0, math.inf, True),
}
_KW_INTS = ("width", "height", "model_cache_size")  #: integers >= 1


def _check_kwargs(kw: Mapping[str, Any]) -> None:
    """Every numeric keyword argument finite and in range (NaN would switch a check off)."""
    for key, (lo, hi, lo_open) in _KW_RANGES.items():
        check_num(kw[key], key, lo, hi, lo_open=lo_open)
    for key in _KW_INTS:
        check_int(kw[key], key, 1)


class _Part(Generic[_T]):
    """An env attribute kept by one of its parts: ``env.x`` reads and writes ``env.<part>.x``
    (one copy, so that setting it after construction still takes effect)."""

    def __init__(self, part: str) -> None:
        self.part = part

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, objtype: Any = None) -> _T:
        if obj is None:  # on the class: the descriptor itself
            return self  # type: ignore[return-value]
        return getattr(getattr(obj, self.part), self.name)  # type: ignore[no-any-return]

    def __set__(self, obj: Any, value: _T) -> None:
        setattr(getattr(obj, self.part), self.name, value)


class BipedWBCEnv(gym.Env):
    r"""The 12-DoF torque-controlled biped of the paper walking through disturbance scenarios.

    ## Description
    The robot of Sun et al., "Simulation of Disturbance Recovery Based on MPC and
    Whole-Body Dynamics Control of Biped Walking" (Sensors 2020), Table 1: a 40.58 kg
    biped with 5 joints per leg (hip roll/pitch, knee, ankle pitch/roll) and one
    shoulder-pitch joint per arm, four contact spheres per sole and an ankle
    force/torque sensor per foot (``biped_gym/assets/biped.xml``). A *scenario*
    (see :mod:`biped_gym.envs.scenario`) sets the walking command, pushes, terrain
    (flat, stairs, slope, rocking platform), friction, model error and sensor
    noise; distributions in it are drawn at every reset. The terrain never appears
    in the observation.

    ## Action Space
    ``Box(-1, 1, (12,), float32)``: normalized joint torques in ``robot.JOINT_NAMES``
    order; ``tau = clip(a, -1, 1) * tau_max`` with ``tau_max = robot.torque_limits``
    (hip roll 150, hip pitch 200, knee 250, ankle pitch 150, ankle roll 80,
    shoulder 60 N*m). Applied for ``frame_skip`` physics steps (the control
    period ``dt``, 1 ms by default). Non-finite actions raise ``ValueError``.

    ## Observation Space
    ``Box(-inf, inf, (56,), float64)``, sensor readings only, layout
    :data:`biped_gym.envs.observation.OBS_FIELDS` (use ``split_obs``):
    IMU quaternion (4), gyro (3), accelerometer (3), base velocity estimate (3),
    joint positions (12) and velocities (12), right and left sole wrenches (6 + 6,
    ground reaction in the sole frame), clock ``[t, sin, cos]`` of phase
    ``2*pi*t/(2*T_step)`` (3) and command ``[v, T_step, ds_ratio, n_steps]`` (4).
    Position/velocity sensors read the state after the step; the F/T and
    accelerometer readings are those of the step just simulated (the forces
    under the torque just applied). Scenario ``sensors`` add Gaussian noise
    and first-order low-pass lags.

    ## Rewards
    Per control step, every term is in ``info`` as ``reward_<name>`` and the
    reward is their sum:

    * ``tracking``: ``forward_reward_weight * exp(-((v - v_cmd(t)) / tracking_sigma_mps)^2)``,
      ``v`` the true forward CoM speed, ``v_cmd`` the commanded speed while stepping, else 0;
    * ``alive``: ``healthy_reward`` unless the robot fell on this step;
    * ``progress``: ``progress_reward_weight`` times this step's growth of
      ``min(x - x_0, s(t))``, the CoM's travel along x capped at the commanded walk's
      (``s(t)``, the integral of ``v_cmd``): over an episode it sums to the weight times the
      distance walked, up to the commanded distance; running ahead of the command earns
      nothing, catching up after a push earns what was lost (default weight 0: off);
    * ``ctrl``: ``-ctrl_cost_weight * mean(a^2)``;
    * ``tilt``: ``-tilt_cost_weight * (roll^2 + pitch^2)`` of the base.

    ## Starting State
    ``robot.nominal_qpos``: upright, feet flat on the terrain, sole centres at ``x = 0``,
    zero velocity. With ``reset_noise_scale = s > 0`` the joint positions get
    ``U(-s, s)`` rad and all velocities ``U(-s, s)`` noise. Only ``mj_forward``
    runs at reset; the controller acts from the first step.

    ## Episode End
    *Termination* (a fall or a blow-up): base height above the terrain under it
    below ``min_base_height_m``; base tilt (angle of its z axis from vertical)
    above ``max_tilt_rad``; any robot geom other than the feet (contact spheres
    and foot plates of ``r_foot``/``l_foot``) touching the terrain; or an unstable
    simulation (MuJoCo bad-qacc/qpos/qvel warning, non-finite state or
    speeds above 1e3), reported as ``fall_reason = "sim_unstable"``, never raised.
    *Truncation*: when the simulated time reaches the scenario's ``duration_s``
    (the environment keeps its own time limit; register without
    ``max_episode_steps``). The last step carries ``info["episode_metrics"]``.

    ## Arguments
    | Parameter | Default | Description |
    |---|---|---|
    | ``scenario`` | ``None`` | name, YAML path, mapping or ``Scenario``; ``None`` = defaults |
    | ``render_mode`` | ``None`` | ``"rgb_array"``, ``"rgb_array_list"`` or ``"human"`` (below) |
    | ``render_fps`` | ``50`` | frames per second of simulated time (below) |
    | ``record_trace`` | ``False`` | keep a per-step trace in ``env.unwrapped.trace`` |
    | ``info_level`` | ``"full"`` | per-step ``info``: ``"full"`` (every key) or ``"light"`` |
    |  |  | (``sim_time``, ``command_speed_mps``, ``reward_*``; episode metrics the same) |
    | ``sim_timestep`` | ``0.001`` | physics step [s] |
    | ``frame_skip`` | ``1`` | physics steps per control step; ``dt = sim_timestep*frame_skip`` |
    | ``reset_noise_scale`` | ``0.0`` | uniform noise on joints/velocities at reset |
    | ``forward_reward_weight`` | ``1.0`` | weight of the speed-tracking term |
    | ``tracking_sigma_mps`` | ``0.25`` | width of the speed-tracking kernel [m/s] |
    | ``healthy_reward`` | ``1.0`` | alive bonus per step |
    | ``progress_reward_weight`` | ``0.0`` | reward per metre walked, up to the commanded walk [1/m] |
    | ``ctrl_cost_weight`` | ``0.1`` | weight of the mean squared normalized torque |
    | ``tilt_cost_weight`` | ``1.0`` | weight of roll^2 + pitch^2 [1/rad^2] |
    | ``min_base_height_m`` | ``0.45`` | fall if the base is lower above the terrain [m] |
    | ``max_tilt_rad`` | ``pi/4`` | fall if the base tilts more [rad] |
    | ``width``, ``height`` | ``640, 480`` | rendered frame size [px] |
    | ``camera_distance_m`` | ``2.5`` | tracking camera distance [m] |
    | ``model_cache_size`` | ``8`` | compiled terrain models kept |

    ## Rendering
    ``render_fps`` must divide the control rate ``1/dt`` (1000 Hz by default): a frame is
    due every ``1/(dt*render_fps)`` control steps (20 at the defaults), counted from reset,
    and ``metadata["render_fps"]`` is ``render_fps``, so a video of the due frames plays in
    real time.

    * ``"rgb_array"``: ``render()`` draws the current state, an (height, width, 3) uint8
      frame, whenever it is called (one frame per ``render()`` call).
    * ``"rgb_array_list"``: the env draws the due frames itself (at reset and every
      ``1/(dt*render_fps)`` steps) and ``render()`` returns the list drawn since the last
      ``render()`` or reset (often empty). This is the mode for Gymnasium's
      ``RecordVideo`` on this 1 kHz env: it keeps the last frame of each non-empty list
      (warning once about the empty ones), i.e. ``render_fps`` frames per simulated
      second. (``RecordVideo`` also keeps every list frame in its ``render_history``
      until its own ``render()`` is called.)
    * ``"human"``: a passive MuJoCo viewer, synced on the due steps (needs a display).

    Recorders that take one ``"rgb_array"`` frame per step (``RecordVideo``, SB3's
    ``VecVideoRecorder``) play in real time on :class:`~biped_gym.wrappers.ResidualWBC`,
    whose ``metadata["render_fps"]`` is its agent rate (one frame per agent step). On the
    bare env with ``"rgb_array"`` they get one frame per control step, which is real time
    only with ``render_fps = 1/dt``.

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array", "rgb_array_list"], "render_fps": 50}

    # reward, fall and trace settings live on the episode recorder, frame settings on the
    # renderer
    forward_reward_weight = _Part[float]("_ep")
    tracking_sigma_mps = _Part[float]("_ep")
    healthy_reward = _Part[float]("_ep")
    progress_reward_weight = _Part[float]("_ep")
    ctrl_cost_weight = _Part[float]("_ep")
    tilt_cost_weight = _Part[float]("_ep")
    min_base_height_m = _Part[float]("_ep")
    max_tilt_rad = _Part[float]("_ep")
    record_trace = _Part[bool]("_ep")
    width = _Part[int]("_view")
    height = _Part[int]("_view")
    camera_distance_m = _Part[float]("_view")

    def __init__(
        self,
        scenario: str | os.PathLike | Mapping[str, Any] | Scenario | None = None,
        render_mode: str | None = None,
        render_fps: int = 50,
        record_trace: bool = False,
        sim_timestep: float = 0.001,
        frame_skip: int = 1,
        reset_noise_scale: float = 0.0,
        forward_reward_weight: float = 1.0,
        tracking_sigma_mps: float = 0.25,
        healthy_reward: float = 1.0,
        progress_reward_weight: float = 0.0,
        ctrl_cost_weight: float = 0.1,
        tilt_cost_weight: float = 1.0,
        min_base_height_m: float = 0.45,
        max_tilt_rad: float = math.pi / 4,
        width: int = 640,
        height: int = 480,
        camera_distance_m: float = 2.5,
        model_cache_size: int = 8,
        info_level: str = "full",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: {render_mode!r} is not supported; allowed: None, "
                + ", ".join(repr(m) for m in self.metadata["render_modes"])
            )
        if not (is_number(sim_timestep) and sim_timestep > 0.0 and math.isfinite(sim_timestep)):
            raise ConfigError(
                f"sim_timestep: must be a positive time [s], got {sim_timestep!r}",
                key="sim_timestep",
            )
        if not is_number(frame_skip) or int(frame_skip) != frame_skip or frame_skip < 1:
            raise ConfigError(
                f"frame_skip: must be a positive integer, got {frame_skip!r}", key="frame_skip"
            )
        _check_kwargs(locals())
        if not (isinstance(info_level, str) and info_level in INFO_LEVELS):
            raise ConfigError(
                f"info_level: must be one of {list(INFO_LEVELS)}, got {info_level!r}",
                key="info_level",
            )
        render_every = check_render_fps(
            render_fps, float(sim_timestep) * int(frame_skip), render_mode is not None
        )
        self.render_fps = int(render_fps)
        self.render_mode = render_mode
        self.sim_timestep = float(sim_timestep)
        self.frame_skip = int(frame_skip)
        self.reset_noise_scale = float(reset_noise_scale)
        self.model_cache_size = int(model_cache_size)
        self.metadata = {**type(self).metadata, "render_fps": self.render_fps}

        self._base_scenario: Scenario = load_scenario(scenario)
        self._models = ModelCache(self.model_cache_size)
        self._view = EnvRenderer(
            render_mode, render_every, int(width), int(height), float(camera_distance_m)
        )
        self._ep = EpisodeRecorder(
            sim_timestep=self.sim_timestep,
            frame_skip=self.frame_skip,
            forward_reward_weight=float(forward_reward_weight),
            tracking_sigma_mps=float(tracking_sigma_mps),
            healthy_reward=float(healthy_reward),
            progress_reward_weight=float(progress_reward_weight),
            ctrl_cost_weight=float(ctrl_cost_weight),
            tilt_cost_weight=float(tilt_cost_weight),
            min_base_height_m=float(min_base_height_m),
            max_tilt_rad=float(max_tilt_rad),
            record_trace=bool(record_trace),
            info_level=info_level,
        )
        self._push = PushSchedule()  # this episode's pushes (none before the first reset)

        self.action_space = spaces.Box(-1.0, 1.0, (robot.N_JOINTS,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float64)
        self._a = np.zeros(robot.N_JOINTS)  # each step's action as float64, clipped in place

        # A first model so that model/data exist before reset (terrain of a
        # deterministic sample of the scenario).
        first = self._base_scenario.sample(np.random.default_rng(0))
        self.scenario: ScenarioInstance = first
        self._set_model(first.terrain)
        self._episode_started = False

    # ------------------------------------------------------------------ properties

    @property
    def dt(self) -> float:
        """Control period [s] (``sim_timestep * frame_skip``)."""
        return self.sim_timestep * self.frame_skip

    @property
    def scenario_spec(self) -> Scenario:
        """The scenario (possibly random) used when ``reset`` gets no ``scenario`` option."""
        return self._base_scenario

    @property
    def trace(self) -> dict[str, list]:
        """Per-step trace lists by key (``record_trace=True``; else empty), first = reset."""
        return self._ep.trace

    @property
    def model_error_factors(self) -> dict[str, tuple[float, float]]:
        """This episode's ``{body: (mass factor, inertia factor)}`` of the robot links."""
        m = self.model
        return {
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(b)): (
                float(self._mass_factors[b]),
                float(self._inertia_factors[b]),
            )
            for b in self._ix.robot_bodies
        }

    @property
    def robot_mass(self) -> float:
        """Total simulated robot mass [kg] (with the episode's model error)."""
        return float(self.model.body_subtreemass[self._ix.waist])

    @property
    def _waist(self) -> int:
        """Body id of the base (the robot's root link)."""
        return self._ix.waist

    # ------------------------------------------------------------------ model binding

    def _set_model(self, terrain: terrain_mod.Terrain) -> None:
        model = self._models.get(terrain, self.sim_timestep)
        if getattr(self, "model", None) is model:
            return
        self.model = model
        self.data = mujoco.MjData(model)
        self._terrain = terrain
        self._bind()
        self._view.close()

    def _bind(self) -> None:
        """Precompute ids, index arrays and buffers for the current model."""
        m = self.model
        self._ix = RobotIndex(m)
        self._readout = Readout(m, self.sim_timestep)
        self._mass_factors = np.ones(m.nbody)
        self._inertia_factors = np.ones(m.nbody)
        # a cached model may still carry the previous episode's model error
        self._nominal_mass, self._nominal_inertia = self._models.nominal(
            self._terrain, self.sim_timestep
        )
        self._nominal_qpos_cache: dict[float, np.ndarray] = {}
        self._ep.bind(m, self._ix)
        self._bind_views()

    def _bind_views(self) -> None:
        """Cache numpy views into ``self.data`` and the buffers (rebuilt on unpickling)."""
        d = self.data
        self._v: dict[str, Any] = self._ix.data_views(d)
        self._readout.bind_views(d.sensordata)
        self._ep.bind_views(d, self._v, self._readout.raw, self._readout.obs)
        # the small kernels bound to their arguments' types (no dispatcher typing per step)
        ix, v = self._ix, self._v
        self._prep_action = bind(_K.prep_action, self._a, ix.act_to_joint, ix.ctrl_scale, v["ctrl"])
        self._stability = bind(
            _K.stability, v["warning"], np.zeros(0, np.int64), np.zeros(0, np.int64), v["qvel"],
            v["qpos"], MAX_SANE_VELOCITY,
        )  # fmt: skip

    # ------------------------------------------------------------------ reset

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset to the nominal stance; ``options={"scenario": ...}`` replaces the scenario.

        Args:
            seed: Seed of ``self.np_random`` (all randomness of the env).
            options: ``{"scenario": name | path | mapping | Scenario}`` for this episode.

        Returns:
            ``(observation, info)``.
        """
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(
                f"options: expected a mapping such as {{'scenario': 'stairs'}}, got {options!r}"
            )
        # until this reset completes, step raises; a failed reset leaves the next one working
        self._episode_started = False
        super().reset(seed=seed)
        options = dict(options or {})
        scen = self._base_scenario
        if options.get("scenario") is not None:
            scen = load_scenario(options.pop("scenario"))
        else:
            options.pop("scenario", None)
        if options:
            raise ValueError(f"options: unknown keys {sorted(options)}; allowed: scenario")
        rng = self.np_random
        inst = scen.sample(rng)
        self.scenario = inst
        self._set_model(inst.terrain)
        m, d = self.model, self.data

        # friction and model error (the controller keeps the nominal model)
        terrain_mod.set_friction(m, inst.friction)
        nominal = (self._nominal_mass, self._nominal_inertia)
        factors = apply_model_error(m, self._ix.robot_bodies, nominal, inst.model_error, rng)
        self._mass_factors, self._inertia_factors = factors
        mujoco.mj_resetData(m, d)
        mujoco.mj_setConst(m, d)
        mujoco.mj_resetData(m, d)

        # initial state
        ground = float(inst.terrain.height_at(0.0, 0.0, 0.0))
        if ground not in self._nominal_qpos_cache:
            self._nominal_qpos_cache[ground] = robot.nominal_qpos(m, ground)
        d.qpos[:] = self._nominal_qpos_cache[ground]
        s = self.reset_noise_scale
        if s > 0.0:
            d.qpos[_BASE_NQ : _BASE_NQ + robot.N_JOINTS] += rng.uniform(-s, s, robot.N_JOINTS)
            d.qvel[: _BASE_NV + robot.N_JOINTS] += rng.uniform(-s, s, _BASE_NV + robot.N_JOINTS)
        self._set_platform(0.0)
        mujoco.mj_forward(m, d)

        self._push = PushSchedule(m, inst.pushes, self.sim_timestep)
        self._sim_step = 0
        self._n_sim_steps = max(1, int(round(inst.duration_s / self.sim_timestep)))
        self._warn_idx = np.array([int(w) for w in _WARNINGS], dtype=np.int64)
        self._warn0 = d.warning.number[self._warn_idx].astype(np.int64)
        self._readout.begin(inst.sensors, self.dt, inst.command)
        self._episode_started = True
        self._done = False
        self._ep.begin(d, inst, self._terrain.height_at, self._push)
        obs = self._readout.observe(0, self.np_random)
        info, _ = self._ep.step_info(m, d, 0, obs, np.zeros(robot.N_JOINTS), {}, reset=True)
        if self._view.auto:
            self._view.reset(m, d, self._ix.waist, self._push)
        return obs, info

    def _set_platform(self, t: float) -> None:
        ix = self._ix
        if ix.platform_qadr >= 0:
            ter = self._terrain
            assert isinstance(ter, terrain_mod.RockingTerrain)  # the only one with a platform
            self.data.qpos[ix.platform_qadr] = ter.angle_at(t)
            self.data.qvel[ix.platform_dadr] = ter.rate_at(t)

    # ------------------------------------------------------------------ step

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply normalized torques for one control period ``dt``.

        Args:
            action: 12 normalized torques in ``robot.JOINT_NAMES`` order (clipped to [-1, 1]).

        Returns:
            ``(observation, reward, terminated, truncated, info)``.

        Raises:
            ValueError: The action has the wrong shape or a non-finite entry.
        """
        a = self._a  # the action as float64, clipped in place below
        if type(action) is np.ndarray and action.shape == a.shape and action.dtype.kind in "fiu":
            a[:] = action
        else:
            self._check_action(action)
            a[:] = np.asarray(action, dtype=np.float64).reshape(robot.N_JOINTS)
        if not self._episode_started:
            self._check_finite(a)
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode has ended (terminated or truncated); call reset()")
        m, d = self.model, self.data
        v = self._v
        ix = self._ix
        # clip in place (== np.clip(a, -1, 1)) and write the actuator torques
        if not self._prep_action(a, ix.act_to_joint, ix.ctrl_scale, v["ctrl"]):
            self._check_finite(a)

        unstable = False
        push = self._push
        pushes = bool(push.windows)
        platform = ix.platform_qadr >= 0
        for _ in range(self.frame_skip):
            if pushes:
                push.apply(d.xfrc_applied, self._sim_step)
            mujoco.mj_step2(m, d)
            self._sim_step += 1
            if platform:
                self._set_platform(self._sim_step * self.sim_timestep)
            mujoco.mj_step1(m, d)
            if self._is_unstable():
                unstable = True
                break

        if unstable:
            obs = self._readout.observe_safe(self._sim_step)
            obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
        else:
            obs = self._readout.observe(self._sim_step, self.np_random)
        events: dict[str, Any] = {"unstable": unstable, "obs_is_buffer": not unstable}
        info, reward = self._ep.step_info(m, d, self._sim_step, obs, a, events)
        fell = events["fall_reason"] is not None
        terminated = bool(fell)
        truncated = (not terminated) and self._sim_step >= self._n_sim_steps
        if terminated or truncated:
            info["episode_metrics"] = self._episode_metrics(events["fall_reason"])
            self._done = True
        if self._view.auto:
            self._view.step(m, d, ix.waist, push)
        return obs, reward, terminated, truncated, info

    @staticmethod
    def _check_action(action: Any) -> None:
        """An action must be 12 real numbers ((12,), or (1, 12): a batch of one)."""
        dt = getattr(action, "dtype", None)
        if dt is None:
            dt = np.asarray(action).dtype
        if dt.kind not in "fiu":
            raise ValueError(f"action: expected 12 real numbers, got dtype {dt}")
        if np.shape(action) not in ((robot.N_JOINTS,), (1, robot.N_JOINTS)):
            raise ValueError(f"action: expected shape ({robot.N_JOINTS},), got {np.shape(action)}")

    @staticmethod
    def _check_finite(a: np.ndarray) -> None:
        if not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.isfinite(a)).tolist()
            raise ValueError(f"action: non-finite entries at indices {bad}; actions must be finite")

    def _is_unstable(self) -> bool:
        """A MuJoCo bad-qacc/qpos/qvel warning since reset, a non-finite ``qpos`` or speeds
        of at least :data:`MAX_SANE_VELOCITY` (also NaN speeds)."""
        v = self._v
        r = self._stability(
            v["warning"], self._warn_idx, self._warn0, v["qvel"], v["qpos"], MAX_SANE_VELOCITY
        )
        if r < 2:
            return r == 1
        # sum(qpos) finite: certain when sum(qpos^2) < 1e300 (every |q| < 1e150)
        return not math.isfinite(float(np.add.reduce(v["qpos"])))

    # ------------------------------------------------------------------ metrics, trace

    def _episode_metrics(self, fall_reason: str | None) -> dict[str, Any]:
        """``info["episode_metrics"]`` of the episode so far."""
        return self._ep.episode_metrics(self.data, self._sim_step, self.robot_mass, fall_reason)

    def trace_arrays(self) -> dict[str, np.ndarray]:
        """The per-step trace as numpy arrays (``record_trace=True``), first row = reset."""
        return self._ep.trace_arrays()

    # ------------------------------------------------------------------ rendering, pickling

    def render(self) -> np.ndarray | list[Any] | None:  # list: frames (ndarrays)
        """``rgb_array``: an (height, width, 3) uint8 frame of the current state;
        ``rgb_array_list``: the frames drawn since the last call (see *Rendering*);
        ``human``: sync the viewer."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        return self._view.render(self.model, self.data, self._ix.waist, self._push)

    def close(self) -> None:
        """Release the renderer and the viewer."""
        self._view.close()

    def __getstate__(self) -> dict[str, Any]:
        # the renderer, viewer, frames and model cache drop their own state (see theirs)
        state = self.__dict__.copy()
        for k in _VIEW_ATTRS:  # views into data and buffers: rebuilt on unpickling
            state.pop(k, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        nominal = (self._nominal_mass, self._nominal_inertia)
        self._models.put(self._terrain, self.sim_timestep, self.model, nominal)
        self._bind_views()
