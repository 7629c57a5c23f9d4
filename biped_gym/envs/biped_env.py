"""``BipedWBC-v0``: the torque-controlled biped of Sun et al. (Sensors 2020) in MuJoCo."""

from __future__ import annotations

import math
import os
from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from biped_gym import robot
from biped_gym.envs import _kernels as _K
from biped_gym.envs import terrain as terrain_mod
from biped_gym.envs.observation import OBS_DIM, obs_slice
from biped_gym.envs.scenario import Scenario, ScenarioInstance, load_scenario
from biped_gym.envs.sensors import SensorModel

#: Sensors read into the observation, in observation order: (sensor name, sign).
#: The MuJoCo force/torque sensors at the sole sites measure the wrench the sole
#: receives from the foot, i.e. minus the ground reaction: they are negated.
_RAW_SENSORS: tuple[tuple[str, float], ...] = (
    ("imu_quat", 1.0),
    ("imu_gyro", 1.0),
    ("imu_acc", 1.0),
    ("imu_vel", 1.0),
    *((f"{j}_pos", 1.0) for j in robot.JOINT_NAMES),
    *((f"{j}_vel", 1.0) for j in robot.JOINT_NAMES),
    ("r_ft_force", -1.0),
    ("r_ft_torque", -1.0),
    ("l_ft_force", -1.0),
    ("l_ft_torque", -1.0),
)
_N_RAW = 4 + 3 + 3 + 3 + 12 + 12 + 12  # sensor part of the observation
_CLOCK = obs_slice("clock")
_COMMAND = obs_slice("command")
_FT_R = obs_slice("ft_right")
_FT_L = obs_slice("ft_left")
_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)
#: Attributes made by ``BipedWBCEnv._bind_views`` (views; never pickled).
_VIEW_ATTRS: tuple[str, ...] = (
    "_v",
    "_raw_head",
    "_sole_rot",
    "_raw_ft",
    "_obs_ft",
    "_zmp_in_meas",
    "_zmp_in_true",
    "_zmp_in5",
    "_zmp_out5",
    "_zmp_in_flat",
    "_zmp_out_flat",
)
#: Time constant [s] of the low-pass on the forward CoM speed used for ``peak_speed_mps``.
PEAK_SPEED_FILTER_S: float = 0.05
#: Joint/base speeds above this [rad/s or m/s] count as a simulator blow-up.
MAX_SANE_VELOCITY: float = 1.0e3


def _check_render_fps(render_fps: Any, dt: float, rendering: bool) -> int:
    """Control steps per frame, ``1/(dt*render_fps)``; ``ValueError`` names the allowed values.

    The divisibility check only applies when rendering, so that a headless env with an odd
    control rate (e.g. ``frame_skip=3``) keeps the default ``render_fps``.
    """
    if isinstance(render_fps, bool) or not isinstance(render_fps, (int, np.integer)):
        raise ValueError(f"render_fps: must be a positive integer [Hz], got {render_fps!r}")
    rate = 1.0 / dt
    steps = rate / int(render_fps) if render_fps >= 1 else 0.0
    exact = steps >= 1.0 and abs(steps - round(steps)) <= 1e-9 * steps
    if render_fps < 1 or (rendering and not exact):
        n = int(math.floor(rate + 1e-9))
        allowed = [f for f in range(1, n + 1) if abs(rate / f - round(rate / f)) <= 1e-9 * rate]
        raise ValueError(
            f"render_fps: must be a positive integer that divides the control rate "
            f"1/dt = {rate:g} Hz (a frame every 1/(dt*render_fps) control steps); "
            f"allowed: {', '.join(map(str, allowed)) or 'none at this dt'}; got {render_fps!r}"
        )
    return max(1, int(round(steps)))


def build_model(terrain: terrain_mod.Terrain, sim_timestep: float = 0.001) -> mujoco.MjModel:
    """Compile the robot (``biped.xml``) plus ``terrain`` into one ``MjModel``."""
    spec = mujoco.MjSpec.from_file(str(robot.MODEL_PATH))
    terrain_mod.add_visuals(spec)
    terrain.add_to_spec(spec)
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080
    model = spec.compile()
    model.opt.timestep = sim_timestep
    return model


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
    | ``sim_timestep`` | ``0.001`` | physics step [s] |
    | ``frame_skip`` | ``1`` | physics steps per control step; ``dt = sim_timestep*frame_skip`` |
    | ``reset_noise_scale`` | ``0.0`` | uniform noise on joints/velocities at reset |
    | ``forward_reward_weight`` | ``1.0`` | weight of the speed-tracking term |
    | ``tracking_sigma_mps`` | ``0.25`` | width of the speed-tracking kernel [m/s] |
    | ``healthy_reward`` | ``1.0`` | alive bonus per step |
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
        ctrl_cost_weight: float = 0.1,
        tilt_cost_weight: float = 1.0,
        min_base_height_m: float = 0.45,
        max_tilt_rad: float = math.pi / 4,
        width: int = 640,
        height: int = 480,
        camera_distance_m: float = 2.5,
        model_cache_size: int = 8,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: {render_mode!r} is not supported; allowed: None, "
                + ", ".join(repr(m) for m in self.metadata["render_modes"])
            )
        if not (sim_timestep > 0.0 and math.isfinite(sim_timestep)):
            raise ValueError(f"sim_timestep: must be a positive time [s], got {sim_timestep}")
        if int(frame_skip) != frame_skip or frame_skip < 1:
            raise ValueError(f"frame_skip: must be a positive integer, got {frame_skip}")
        self._render_every = _check_render_fps(
            render_fps, float(sim_timestep) * int(frame_skip), render_mode is not None
        )
        self.render_fps = int(render_fps)
        self.render_mode = render_mode
        self.record_trace = bool(record_trace)
        self.sim_timestep = float(sim_timestep)
        self.frame_skip = int(frame_skip)
        self.reset_noise_scale = float(reset_noise_scale)
        self.forward_reward_weight = float(forward_reward_weight)
        self.tracking_sigma_mps = float(tracking_sigma_mps)
        self.healthy_reward = float(healthy_reward)
        self.ctrl_cost_weight = float(ctrl_cost_weight)
        self.tilt_cost_weight = float(tilt_cost_weight)
        self.min_base_height_m = float(min_base_height_m)
        self.max_tilt_rad = float(max_tilt_rad)
        self.width = int(width)
        self.height = int(height)
        self.camera_distance_m = float(camera_distance_m)
        self.model_cache_size = int(model_cache_size)
        self.metadata = {**type(self).metadata, "render_fps": self.render_fps}

        self._base_scenario: Scenario = load_scenario(scenario)
        self._models: OrderedDict[Any, mujoco.MjModel] = OrderedDict()
        #: per cached model: nominal (body_mass, body_inertia), before any model error
        self._nominals: dict[Any, tuple[np.ndarray, np.ndarray]] = {}
        self._renderer: mujoco.Renderer | None = None
        self._viewer: Any = None
        self._frames: list[np.ndarray] = []  # "rgb_array_list": drawn since the last render()
        self._ctrl_step = 0  # control steps since reset (which ones are due for a frame)
        self.trace: dict[str, list] = {}

        self.action_space = spaces.Box(-1.0, 1.0, (robot.N_JOINTS,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float64)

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
    def model_error_factors(self) -> dict[str, tuple[float, float]]:
        """This episode's ``{body: (mass factor, inertia factor)}`` of the robot links."""
        m = self.model
        return {
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(b)): (
                float(self._mass_factors[b]),
                float(self._inertia_factors[b]),
            )
            for b in self._robot_bodies
        }

    @property
    def robot_mass(self) -> float:
        """Total simulated robot mass [kg] (with the episode's model error)."""
        return float(self.model.body_subtreemass[self._waist])

    # ------------------------------------------------------------------ model binding

    def _get_model(self, terrain: terrain_mod.Terrain) -> mujoco.MjModel:
        key = (terrain, self.sim_timestep)
        if key in self._models:
            self._models.move_to_end(key)
            return self._models[key]
        model = build_model(terrain, self.sim_timestep)
        self._models[key] = model
        self._nominals[key] = (model.body_mass.copy(), model.body_inertia.copy())
        while len(self._models) > max(1, self.model_cache_size):
            old, _ = self._models.popitem(last=False)
            self._nominals.pop(old, None)
        return model

    def _set_model(self, terrain: terrain_mod.Terrain) -> None:
        model = self._get_model(terrain)
        if getattr(self, "model", None) is model:
            return
        self.model = model
        self.data = mujoco.MjData(model)
        self._terrain = terrain
        self._bind()
        self._close_renderer()

    def _bind(self) -> None:
        """Precompute ids and index arrays for the current model."""
        m = self.model
        name2id = mujoco.mj_name2id
        obj = mujoco.mjtObj
        idx: list[int] = []
        sign: list[float] = []
        for name, sg in _RAW_SENSORS:
            sid = name2id(m, obj.mjOBJ_SENSOR, name)
            if sid < 0:
                raise RuntimeError(f"robot model lacks sensor {name!r}")
            adr, dim = int(m.sensor_adr[sid]), int(m.sensor_dim[sid])
            idx.extend(range(adr, adr + dim))
            sign.extend([sg] * dim)
        self._raw_idx = np.array(idx, dtype=np.intp)
        self._raw_sign = np.array(sign)
        assert self._raw_idx.size == _N_RAW
        # actuators -> joint order
        self._tau_max = robot.torque_limits(m)
        self._act_to_joint = np.zeros(m.nu, dtype=np.intp)
        for a in range(m.nu):
            j = int(m.actuator_trnid[a, 0])
            self._act_to_joint[a] = robot.JOINT_NAMES.index(
                mujoco.mj_id2name(m, obj.mjOBJ_JOINT, j)
            )
        self._ctrl_scale = self._tau_max[self._act_to_joint]
        jids = [name2id(m, obj.mjOBJ_JOINT, j) for j in robot.JOINT_NAMES]
        self._joint_dof = np.array([m.jnt_dofadr[j] for j in jids], dtype=np.intp)
        self._waist = name2id(m, obj.mjOBJ_BODY, robot.BASE_BODY)
        self._sole_sites = [name2id(m, obj.mjOBJ_SITE, s) for s in robot.SOLE_SITES]
        # robot bodies: subtree of the waist
        self._robot_bodies = np.array(
            [b for b in range(m.nbody) if self._in_subtree(b, self._waist)], dtype=np.intp
        )
        self._mass_factors = np.ones(m.nbody)
        self._inertia_factors = np.ones(m.nbody)
        # a cached model may still carry the previous episode's model error
        self._nominal_mass, self._nominal_inertia = self._nominals[
            (self._terrain, self.sim_timestep)
        ]
        # geoms
        self._terrain_geoms = terrain_mod.terrain_geom_ids(m)
        is_terrain = np.zeros(m.ngeom, dtype=bool)
        is_terrain[self._terrain_geoms] = True
        self._geom_is_terrain = is_terrain
        self._geom_sphere = np.full(m.ngeom, -1, dtype=np.intp)
        self._sphere_geoms = []
        for side, names in enumerate(robot.FOOT_GEOMS):
            for k, gname in enumerate(names):
                g = name2id(m, obj.mjOBJ_GEOM, gname)
                self._geom_sphere[g] = side * 4 + k
                self._sphere_geoms.append(g)
        foot_bodies = {
            name2id(m, obj.mjOBJ_BODY, b) for b in ("r_foot", "l_foot", *robot.SOLE_BODIES)
        }
        robot_set = set(self._robot_bodies.tolist())
        self._geom_nonfoot = np.array(
            [
                (int(m.geom_bodyid[g]) in robot_set) and (int(m.geom_bodyid[g]) not in foot_bodies)
                for g in range(m.ngeom)
            ]
        )
        pj = name2id(m, obj.mjOBJ_JOINT, terrain_mod.PLATFORM_JOINT)
        self._platform_qadr = int(m.jnt_qposadr[pj]) if pj >= 0 else -1
        self._platform_dadr = int(m.jnt_dofadr[pj]) if pj >= 0 else -1
        self._nominal_qpos_cache: dict[float, np.ndarray] = {}
        # buffers
        self._raw = np.zeros(OBS_DIM)
        self._obs = np.zeros(OBS_DIM)
        # per-step lookups as plain Python lists (cheaper to index than numpy arrays)
        dof = self._joint_dof
        self._joint_dof_slice = (
            slice(int(dof[0]), int(dof[0]) + dof.size)
            if np.array_equal(dof, np.arange(dof[0], dof[0] + dof.size))
            else None
        )
        # ZMP: R @ f and R @ m of both soles in one broadcast matmul, measured and true
        s_r, s_l = self._sole_sites
        self._soles_adjacent = s_l == s_r + 1
        self._sole_idx = np.array([s_r, s_l], dtype=np.intp)
        self._sole_rot_buf = np.zeros((2, 9))
        # [measured/true, right/left, force/moment, xyz]: wrenches in, rotated out
        self._zmp_in = np.zeros((2, 2, 2, 3))
        self._zmp_out = np.zeros((2, 2, 2, 3))
        if self._tau_max.size != 12:  # sum12 (reward and energy) sums 12 joints
            raise RuntimeError(f"robot model has {self._tau_max.size} joints, expected 12")
        # the step kernel's lookups and buffers
        self._k_lut = np.stack(
            [
                self._geom_is_terrain.astype(np.int64),
                self._geom_sphere.astype(np.int64),
                self._geom_nonfoot.astype(np.int64),
                m.geom_bodyid.astype(np.int64),
            ],
            axis=1,
        )
        self._k_ids = np.array([s_r, s_l, *self._sphere_geoms], dtype=np.int64)
        assert self._k_ids.size == _K.N_IDS
        self._k_par = np.zeros(_K.N_PAR)
        self._k_out = np.zeros(_K.N_OUT)
        self._k_mt = np.zeros(_K.N_MT)
        self._k_slip_body = np.full(8, -1, dtype=np.int64)
        self._k_work = np.zeros(_K.N_WORK)
        self._bind_views()

    def _bind_views(self) -> None:
        """Cache numpy views into ``self.data`` and the buffers (rebuilt on unpickling)."""
        d = self.data
        self._raw_head = self._raw[:_N_RAW]
        s_r = self._sole_sites[0]
        # sole rotations (1, 2, 1, 3, 3), broadcast over (measured, true) and (force, moment)
        self._sole_rot = (
            d.site_xmat[s_r : s_r + 2] if self._soles_adjacent else self._sole_rot_buf
        ).reshape(1, 2, 1, 3, 3)
        self._raw_ft = self._raw[_FT_R.start : _FT_L.stop]
        self._obs_ft = self._obs[_FT_R.start : _FT_L.stop]
        self._zmp_in_meas = self._zmp_in[0].reshape(12)
        self._zmp_in_true = self._zmp_in[1].reshape(12)
        self._zmp_in5 = self._zmp_in.reshape(2, 2, 2, 3, 1)
        self._zmp_in_flat = self._zmp_in.reshape(24)
        self._zmp_out_flat = self._zmp_out.reshape(24)
        self._zmp_out5 = self._zmp_out.reshape(2, 2, 2, 3, 1)
        self._v: dict[str, Any] = {  # arrays (views); "joint_qvel" may be None
            "qpos": d.qpos,
            "qvel": d.qvel,
            "ctrl": d.ctrl,
            "sensordata": d.sensordata,
            "warning": d.warning.number,
            "xpos": d.xpos,
            "xmat": d.xmat,
            "waist_xpos": d.xpos[self._waist],
            "waist_xmat": d.xmat[self._waist],
            "com": d.subtree_com[self._waist],
            "com_vel": d.subtree_linvel[self._waist],
            "site_xpos": d.site_xpos,
            "site_xmat": d.site_xmat,
            "sole_xpos_r": d.site_xpos[self._sole_sites[0]],
            "sole_xpos_l": d.site_xpos[self._sole_sites[1]],
            "geom_xpos": d.geom_xpos,
            "joint_qvel": (
                d.qvel[self._joint_dof_slice] if self._joint_dof_slice is not None else None
            ),
        }

    def _in_subtree(self, body: int, root: int) -> bool:
        while body > 0:
            if body == root:
                return True
            body = int(self.model.body_parentid[body])
        return root == 0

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
        m.body_mass[:] = self._nominal_mass
        m.body_inertia[:] = self._nominal_inertia
        me = inst.model_error
        self._mass_factors = np.ones(m.nbody)
        self._inertia_factors = np.ones(m.nbody)
        for b in self._robot_bodies:
            # one factor per link ~ U(1 - pct/100, 1 + pct/100), mass then inertia
            fm = 1.0 + rng.uniform(-1.0, 1.0) * me.mass_pct / 100.0 if me.mass_pct else 1.0
            fi = 1.0 + rng.uniform(-1.0, 1.0) * me.inertia_pct / 100.0 if me.inertia_pct else 1.0
            self._mass_factors[b] = fm
            self._inertia_factors[b] = fi
        m.body_mass[:] = self._nominal_mass * self._mass_factors
        m.body_inertia[:] = self._nominal_inertia * self._inertia_factors[:, None]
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
            d.qpos[7 : 7 + robot.N_JOINTS] += rng.uniform(-s, s, robot.N_JOINTS)
            d.qvel[: 6 + robot.N_JOINTS] += rng.uniform(-s, s, 6 + robot.N_JOINTS)
        self._set_platform(0.0)
        mujoco.mj_forward(m, d)

        # pushes: integer step windows so that the applied impulse is exact
        ts = self.sim_timestep
        self._pushes = []
        for p in inst.pushes:
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, p.body)
            k0 = int(round(p.t_s / ts))
            k1 = k0 + max(1, int(round(p.duration_s / ts)))
            self._pushes.append((bid, k0, k1, np.array(p.force_n, dtype=float), p))
        self._push_bodies = sorted({b for b, *_ in self._pushes})
        self._push_steps = [0] * len(self._pushes)
        self._push_force = np.zeros(3)

        self._sim_step = 0
        self._n_sim_steps = max(1, int(round(inst.duration_s / ts)))
        self._warn_idx = np.array([int(w) for w in _WARNINGS], dtype=np.int64)
        self._warn0 = d.warning.number[self._warn_idx].astype(np.int64)
        c = inst.command
        self._step_period = c.step_period_s
        self._command_obs = np.array(
            (c.speed_mps, c.step_period_s, c.double_support_ratio, float(c.n_steps))
        )
        # == c.speed_at(t), precomputed: (walking at all, start [s], end [s], speed [m/s])
        self._walk = (c.n_steps > 0, c.walk_start_s, c.walk_end_s, c.speed_mps)
        self._height_at = self._terrain.height_at
        self._sensors = SensorModel(inst.sensors, self.dt)
        self._read_raw()
        self._sensors.reset(self._raw)
        self._episode_started = True
        self._done = False
        self._init_metrics()
        if self.record_trace:
            self.trace = {k: [] for k in _TRACE_KEYS}
        obs = self._observe()
        info, _ = self._step_info(obs, np.zeros(robot.N_JOINTS), {}, reset=True)
        self._ctrl_step = 0
        if self.render_mode is not None and self.render_mode != "rgb_array":
            self._frames = []
            self._render_due()
        return obs, info

    def _set_platform(self, t: float) -> None:
        if self._platform_qadr >= 0:
            ter = self._terrain
            assert isinstance(ter, terrain_mod.RockingTerrain)  # the only one with a platform
            self.data.qpos[self._platform_qadr] = ter.angle_at(t)
            self.data.qvel[self._platform_dadr] = ter.rate_at(t)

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
        a = np.array(action, dtype=np.float64)  # a copy: clipped in place below
        if a.shape != (robot.N_JOINTS,):
            a = a.reshape(-1)
            if a.shape != (robot.N_JOINTS,):
                raise ValueError(
                    f"action: expected shape ({robot.N_JOINTS},), got {np.shape(action)}"
                )
        if not self._episode_started:
            self._check_finite(a)
            raise RuntimeError("call reset() before step()")
        m, d = self.model, self.data
        v = self._v
        # clip in place (== np.clip(a, -1, 1)) and write the actuator torques
        if not _K.prep_action(a, self._act_to_joint, self._ctrl_scale, v["ctrl"]):
            self._check_finite(a)

        unstable = False
        pushes = bool(self._pushes)
        platform = self._platform_qadr >= 0
        for _ in range(self.frame_skip):
            if pushes:
                self._apply_pushes()
            mujoco.mj_step2(m, d)
            self._sim_step += 1
            if platform:
                self._set_platform(self._sim_step * self.sim_timestep)
            mujoco.mj_step1(m, d)
            if self._is_unstable():
                unstable = True
                break

        if unstable:
            obs = np.nan_to_num(self._observe_safe(), nan=0.0, posinf=0.0, neginf=0.0)
        else:  # == self._read_raw(); obs = self._observe(), inlined
            head = self._raw_head
            v["sensordata"].take(self._raw_idx, 0, head, "clip")
            np.multiply(head, self._raw_sign, out=head)
            buf = self._obs
            self._sensors.apply(self._raw, self.np_random, buf)
            self._fill_clock(buf)
            obs = buf.copy()
        events: dict[str, Any] = {"unstable": unstable, "obs_is_buffer": not unstable}
        info, reward = self._step_info(obs, a, events)
        fell = events["fall_reason"] is not None
        terminated = bool(fell)
        truncated = (not terminated) and self._sim_step >= self._n_sim_steps
        if terminated or truncated:
            info["episode_metrics"] = self._episode_metrics(events["fall_reason"])
            self._done = True
        self._ctrl_step += 1
        if (
            self.render_mode is not None
            and self.render_mode != "rgb_array"
            and self._ctrl_step % self._render_every == 0
        ):
            self._render_due()
        return obs, reward, terminated, truncated, info

    @staticmethod
    def _check_finite(a: np.ndarray) -> None:
        if not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.isfinite(a)).tolist()
            raise ValueError(f"action: non-finite entries at indices {bad}; actions must be finite")

    def _apply_pushes(self) -> None:
        """Set ``xfrc_applied`` for the physics step starting at ``self._sim_step``."""
        if not self._pushes:
            return
        d = self.data
        k = self._sim_step
        d.xfrc_applied[self._push_bodies, :3] = 0.0
        self._push_force[:] = 0.0
        for i, (bid, k0, k1, f, _p) in enumerate(self._pushes):
            if k0 <= k < k1:
                d.xfrc_applied[bid, :3] += f
                self._push_force += f
                self._push_steps[i] += 1

    def _is_unstable(self) -> bool:
        """A MuJoCo bad-qacc/qpos/qvel warning since reset, a non-finite ``qpos`` or speeds
        of at least :data:`MAX_SANE_VELOCITY` (also NaN speeds)."""
        v = self._v
        r = _K.stability(
            v["warning"], self._warn_idx, self._warn0, v["qvel"], v["qpos"], MAX_SANE_VELOCITY
        )
        if r < 2:
            return r == 1
        # sum(qpos) finite: certain when sum(qpos^2) < 1e300 (every |q| < 1e150)
        return not math.isfinite(float(np.add.reduce(v["qpos"])))

    # ------------------------------------------------------------------ observation

    def _read_raw(self) -> None:
        """True sensor readings (observation layout) into ``self._raw``."""
        head = self._raw_head
        self._v["sensordata"].take(self._raw_idx, 0, head, "clip")  # indices valid: no buffering
        np.multiply(head, self._raw_sign, out=head)

    def _observe(self) -> np.ndarray:
        obs = self._obs
        self._sensors.apply(self._raw, self.np_random, obs)
        self._fill_clock(obs)
        return obs.copy()

    def _observe_safe(self) -> np.ndarray:
        obs = self._obs.copy()
        self._fill_clock(obs)
        return obs

    def _fill_clock(self, obs: np.ndarray) -> None:
        t = self._sim_step * self.sim_timestep
        ph = 2.0 * math.pi * t / (2.0 * self._step_period)
        i = _CLOCK.start
        obs[i] = t
        obs[i + 1] = math.sin(ph)
        obs[i + 2] = math.cos(ph)
        obs[_COMMAND] = self._command_obs

    # ------------------------------------------------------------------ info, reward, metrics

    def _step_info(
        self, obs: np.ndarray, a: np.ndarray, events: dict[str, Any], reset: bool = False
    ) -> tuple[dict[str, Any], float]:
        """The step's ``info`` and reward; updates the metrics (and the trace).

        Per-step cost matters here (it runs at 1 kHz): the numbers come from one compiled
        kernel (:func:`biped_gym.envs._kernels.step_info`; its support-polygon kernels are in
        :mod:`biped_gym.envs.metrics`).
        """
        m, d = self.model, self.data
        v = self._v
        t = self._sim_step * self.sim_timestep
        com = v["com"].copy()
        mujoco.mj_subtreeVel(m, d)
        com_vel = v["com_vel"].copy()
        # sole wrenches, measured and true, rotated to the world in one broadcast matmul
        # (bit for bit each R @ w[:3], R @ w[3:])
        if not self._soles_adjacent:
            v["site_xmat"].take(self._sole_idx, 0, self._sole_rot_buf, "clip")
        # obs is a copy of self._obs unless the step was unstable (then NaN-cleaned)
        ft = self._obs_ft if events.get("obs_is_buffer") else obs[_FT_R.start : _FT_L.stop]
        np.copyto(self._zmp_in_meas, ft)
        np.copyto(self._zmp_in_true, self._raw_ft)
        np.matmul(self._sole_rot, self._zmp_in5, out=self._zmp_out5)
        walks, t0, t1, speed = self._walk
        v_cmd = speed if walks and t0 <= t < t1 else 0.0  # == scenario.command.speed_at(t)
        par = self._k_par
        par[_K.P_VX] = com_vel[0]
        par[_K.P_VCMD] = v_cmd
        qd = v["joint_qvel"]
        _K.step_info(
            v["waist_xmat"], self._zmp_in_flat, self._zmp_out_flat, v["site_xpos"],
            v["geom_xpos"], v["xpos"], v["xmat"], d.contact.geom, self._k_lut, self._k_ids,
            a, qd if qd is not None else v["qvel"][self._joint_dof], self._tau_max, par,
            self._k_out, self._k_mt, self._k_slip_body, self._k_work, not reset,
        )  # fmt: skip
        o = self._k_out.copy()
        roll, pitch, _yaw, tilt = o[:4].tolist()
        bad = int(o[_K.O_BAD_GEOM])

        # falls
        fall: str | None = None
        if events.get("unstable"):
            fall = "sim_unstable"
        elif not reset:
            bx, by, bz = v["waist_xpos"].tolist()
            if bz - self._height_at(bx, by, t) < self.min_base_height_m:
                fall = "base_height"
            elif tilt > self.max_tilt_rad:
                fall = "tilt"
            elif bad >= 0:
                fall = "non_foot_contact:" + (
                    mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, bad) or str(bad)
                )
        events["fall_reason"] = fall

        # the kernel's roll and pitch; the reward terms use x ** 2 (pow(x, 2))
        r_track = self.forward_reward_weight * math.exp(
            -(((float(com_vel[0]) - v_cmd) / self.tracking_sigma_mps) ** 2)
        )
        r_ctrl = float(o[_K.O_R_CTRL])
        r_tilt = -self.tilt_cost_weight * float(roll**2 + pitch**2)
        r_alive = self.healthy_reward if fall is None else 0.0
        reward = r_track + r_alive + r_ctrl + r_tilt
        contact = (o[_K.O_CONTACT_R] > 0.0, o[_K.O_CONTACT_L] > 0.0)
        zin = self._zmp_in_flat.copy()
        w_meas = (zin[0:6], zin[6:12])
        w_true = (zin[12:18], zin[18:24])
        zmp = o[_K.O_ZMP : _K.O_ZMP + 2]
        info: dict[str, Any] = {
            "sim_time": t,
            "zmp": zmp,
            "zmp_true": o[_K.O_ZMP_TRUE : _K.O_ZMP_TRUE + 2],
            "cop_right": o[_K.O_COP_R : _K.O_COP_R + 2],
            "cop_left": o[_K.O_COP_L : _K.O_COP_L + 2],
            "foot_wrench_right": w_meas[0],
            "foot_wrench_left": w_meas[1],
            "foot_wrench_right_true": w_true[0],
            "foot_wrench_left_true": w_true[1],
            "foot_contact": np.array(contact),
            "base_rpy": o[:3],
            "com": com,
            "com_vel": com_vel,
            "push_force": self._push_force.copy() if not reset else np.zeros(3),
            "command_speed_mps": v_cmd,
            "reward_tracking": r_track,
            "reward_alive": r_alive,
            "reward_ctrl": r_ctrl,
            "reward_tilt": r_tilt,
        }
        if not reset:
            self._return += reward
        if self.record_trace:
            tr = self.trace
            tr["time"].append(t)
            tr["com"].append(com)
            tr["com_vel"].append(com_vel)
            tr["zmp"].append(zmp)
            tr["zmp_true"].append(info["zmp_true"])
            tr["base_pos"].append(v["waist_xpos"].copy())
            tr["base_rpy"].append(info["base_rpy"])
            tr["foot_pos_right"].append(v["sole_xpos_r"].copy())
            tr["foot_pos_left"].append(v["sole_xpos_l"].copy())
            tr["contact_right"].append(contact[0])
            tr["contact_left"].append(contact[1])
            tr["ft_right"].append(w_meas[0])
            tr["ft_left"].append(w_meas[1])
            tr["push_force"].append(info["push_force"])
            tr["command_speed"].append(v_cmd)
            tr["reward"].append(0.0 if reset else reward)
        return info, reward

    def _init_metrics(self) -> None:
        d = self.data
        self._com_x0 = float(d.subtree_com[self._waist][0])
        _K.init_metrics(self._k_mt, self._k_slip_body)
        self._return = 0.0
        par = self._k_par
        par[_K.P_CTRL_W] = self.ctrl_cost_weight
        par[_K.P_ALPHA_V] = self.dt / (PEAK_SPEED_FILTER_S + self.dt)
        par[_K.P_DT] = self.dt

    def _episode_metrics(self, fall_reason: str | None) -> dict[str, Any]:
        d = self.data
        mt = self._metrics()
        t = self._sim_step * self.sim_timestep
        com_x = float(d.subtree_com[self._waist][0])
        dist = com_x - self._com_x0
        mass = self.robot_mass
        pushes = []
        for (_b, _k0, _k1, f, p), n in zip(self._pushes, self._push_steps, strict=True):
            dur = n * self.sim_timestep
            imp = [float(x) * dur for x in f]
            pushes.append(
                {
                    "t_s": p.t_s,
                    "body": p.body,
                    "force_n": [float(x) for x in f],
                    "duration_s": dur,
                    "impulse_ns": imp,
                    "delta_v_mps": [x / mass for x in imp],
                }
            )

        def fin(x: float) -> float:
            return float(x) if math.isfinite(x) else math.nan

        return {
            "scenario": self.scenario.name,
            "terrain": self.scenario.terrain.kind,
            "friction": self.scenario.friction,
            "survived": fall_reason is None,
            "fall_reason": fall_reason,
            "sim_unstable": fall_reason == "sim_unstable",
            "sim_time_s": t,
            "steps": self._sim_step // self.frame_skip,
            "distance_m": dist,
            "mean_speed_mps": dist / t if t > 0 else 0.0,
            "peak_speed_mps": fin(mt["peak_speed_mps"]),
            "peak_speed_raw_mps": fin(mt["peak_speed_raw_mps"]),
            "max_tilt_rad": mt["max_tilt_rad"],
            "max_abs_roll_rad": mt["max_abs_roll_rad"],
            "max_abs_pitch_rad": mt["max_abs_pitch_rad"],
            "min_zmp_margin_m": fin(mt["min_zmp_margin_m"]),
            "min_zmp_margin_true_m": fin(mt["min_zmp_margin_true_m"]),
            "foot_slip_m": {"right": mt["slip_right_m"], "left": mt["slip_left_m"]},
            "energy_j": mt["energy_j"],
            "max_abs_foot_yaw_torque_nm": mt["max_abs_foot_yaw_torque_nm"],
            "pushes": pushes,
            "robot_mass_kg": mass,
            "return": self._return,
        }

    def _metrics(self) -> dict[str, float]:
        """The running episode metrics of the kernel, by name."""
        k = self._k_mt.tolist()
        return {
            "peak_speed_mps": k[_K.M_PEAK_SPEED],
            "peak_speed_raw_mps": k[_K.M_PEAK_SPEED_RAW],
            "max_tilt_rad": k[_K.M_MAX_TILT],
            "max_abs_roll_rad": k[_K.M_MAX_ROLL],
            "max_abs_pitch_rad": k[_K.M_MAX_PITCH],
            "min_zmp_margin_m": k[_K.M_MIN_MARGIN],
            "min_zmp_margin_true_m": k[_K.M_MIN_MARGIN_TRUE],
            "energy_j": k[_K.M_ENERGY],
            "max_abs_foot_yaw_torque_nm": k[_K.M_MAX_YAW_TORQUE],
            "slip_right_m": k[_K.M_SLIP_R],
            "slip_left_m": k[_K.M_SLIP_L],
        }

    def trace_arrays(self) -> dict[str, np.ndarray]:
        """The per-step trace as numpy arrays (``record_trace=True``), first row = reset."""
        return {k: np.asarray(v) for k, v in self.trace.items()}

    # ------------------------------------------------------------------ rendering

    def render(self) -> np.ndarray | list[Any] | None:  # list: frames (ndarrays)
        """``rgb_array``: an (height, width, 3) uint8 frame of the current state;
        ``rgb_array_list``: the frames drawn since the last call (see *Rendering*);
        ``human``: sync the viewer."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        if self.render_mode == "rgb_array":
            return self._draw()
        if self.render_mode == "rgb_array_list":
            frames, self._frames = self._frames, []
            return frames
        self._sync_viewer()
        return None

    def _render_due(self) -> None:
        """A due frame (reset, every ``1/(dt*render_fps)`` steps): draw it or sync the viewer."""
        if self.render_mode == "rgb_array_list":
            self._frames.append(self._draw())
        elif self.render_mode == "human":
            self._sync_viewer()

    def _draw(self) -> np.ndarray:
        """Draw the current state with the tracking camera: (height, width, 3) uint8."""
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.height, self.width)
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            cam.trackbodyid = self._waist
            cam.distance = self.camera_distance_m
            cam.azimuth = 120.0
            cam.elevation = -15.0
            self._camera = cam
        r = self._renderer
        r.update_scene(self.data, camera=self._camera)
        self._draw_push(r.scene)
        return r.render()

    def _sync_viewer(self) -> None:
        if self._viewer is None:
            if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
                raise RuntimeError(
                    "render_mode='human' needs a display (DISPLAY/WAYLAND_DISPLAY unset); "
                    "use render_mode='rgb_array' on a headless machine"
                )
            from mujoco import viewer as mj_viewer

            self._viewer = mj_viewer.launch_passive(self.model, self.data)
        if self._viewer.is_running():
            self._viewer.sync()

    def _draw_push(self, scene: mujoco.MjvScene) -> None:
        f = self._push_force
        if not np.any(f) or scene.ngeom >= scene.maxgeom or not self._push_bodies:
            return
        to = self.data.xipos[self._push_bodies[0]]
        frm = to - f * 0.002  # 2 mm per N
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(
            g,
            mujoco.mjtGeom.mjGEOM_ARROW,
            np.zeros(3),
            np.zeros(3),
            np.eye(3).flatten(),
            np.array([1.0, 0.1, 0.1, 1.0], dtype=np.float32),
        )
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.02, frm, to)
        scene.ngeom += 1

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def close(self) -> None:
        """Release the renderer and the viewer."""
        self._close_renderer()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        state["_viewer"] = None
        state["_frames"] = []
        state["_models"] = OrderedDict()
        state["_nominals"] = {}
        for k in _VIEW_ATTRS:  # views into data and buffers: rebuilt on unpickling
            state.pop(k, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        key = (self._terrain, self.sim_timestep)
        self._models[key] = self.model
        self._nominals[key] = (self._nominal_mass, self._nominal_inertia)
        self._bind_views()


_TRACE_KEYS: tuple[str, ...] = (
    "time",
    "com",
    "com_vel",
    "zmp",
    "zmp_true",
    "base_pos",
    "base_rpy",
    "foot_pos_right",
    "foot_pos_left",
    "contact_right",
    "contact_left",
    "ft_right",
    "ft_left",
    "push_force",
    "command_speed",
    "reward",
)
