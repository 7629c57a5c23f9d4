"""Per-step info, reward, falls and episode metrics of ``BipedWBC-v0``.

Owns the compiled step kernel's lookups and buffers (:func:`_kernels.step_info`), the ZMP
wrench buffers, the fall checks, the reward terms, the running episode metrics and return,
the ``info["episode_metrics"]`` summary and the optional per-step trace.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from biped_gym._jit import bind
from biped_gym.envs import _kernels as _K
from biped_gym.envs.model import RobotIndex
from biped_gym.envs.observation import obs_slice
from biped_gym.envs.pushes import PushSchedule
from biped_gym.envs.scenario import ScenarioInstance

_FT_R = obs_slice("ft_right")
_FT_L = obs_slice("ft_left")
#: Time constant [s] of the low-pass on the forward CoM speed used for ``peak_speed_mps``.
PEAK_SPEED_FILTER_S: float = 0.05
#: Attributes made by :meth:`EpisodeRecorder.bind_views` (views; never pickled).
_VIEW_ATTRS: tuple[str, ...] = (
    "_v",
    "_sole_rot",
    "_raw_ft",
    "_obs_ft",
    "_zmp_in_meas",
    "_zmp_in_true",
    "_zmp_in5",
    "_zmp_out5",
    "_zmp_in_flat",
    "_zmp_out_flat",
    "_com",
    "_com_vel",
    "_waist_xpos",
    "_k_args",
    "_step_kernel",
)
#: Values of the env's ``info_level``: every per-step ``info`` key (``"full"``, the
#: default) or only the scalar ones (``"light"``: ``sim_time``, ``command_speed_mps``,
#: ``reward_*``), the episode metrics exact in both.
INFO_LEVELS: tuple[str, ...] = ("full", "light")
#: Keys of the per-step trace (``record_trace=True``), one entry per step, first = reset.
TRACE_KEYS: tuple[str, ...] = (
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


class EpisodeRecorder:
    """Info, reward and metrics of the steps of one env (``bind`` per model, ``begin`` per
    episode, ``step_info`` per control step, ``episode_metrics`` at the end)."""

    def __init__(
        self,
        *,
        sim_timestep: float,
        frame_skip: int,
        forward_reward_weight: float,
        tracking_sigma_mps: float,
        healthy_reward: float,
        ctrl_cost_weight: float,
        progress_reward_weight: float = 0.0,
        tilt_cost_weight: float,
        min_base_height_m: float,
        max_tilt_rad: float,
        record_trace: bool,
        info_level: str = "full",
    ) -> None:
        self.sim_timestep = sim_timestep
        self.info_level = info_level
        self.frame_skip = frame_skip
        self.dt = sim_timestep * frame_skip
        self.forward_reward_weight = forward_reward_weight
        self.tracking_sigma_mps = tracking_sigma_mps
        self.healthy_reward = healthy_reward
        self.progress_reward_weight = progress_reward_weight
        self.ctrl_cost_weight = ctrl_cost_weight
        self.tilt_cost_weight = tilt_cost_weight
        self.min_base_height_m = min_base_height_m
        self.max_tilt_rad = max_tilt_rad
        self.record_trace = record_trace
        self.trace: dict[str, list] = {}
        self._return = 0.0

    # ------------------------------------------------------------------ binding

    def bind(self, m: mujoco.MjModel, ix: RobotIndex) -> None:
        """Lookups and buffers for a (new) model; the kernel buffers start from zero."""
        self._tau_max = ix.tau_max
        self._joint_dof = ix.joint_dof
        self._waist = ix.waist
        # ZMP: R @ f and R @ m of both soles in one broadcast matmul, measured and true
        s_r, s_l = ix.sole_sites
        self._soles_adjacent = s_l == s_r + 1
        self._sole_idx = np.array([s_r, s_l], dtype=np.intp)
        self._sole_rot_buf = np.zeros((2, 9))
        # [measured/true, right/left, force/moment, xyz]: wrenches in, rotated out
        self._zmp_in = np.zeros((2, 2, 2, 3))
        self._zmp_out = np.zeros((2, 2, 2, 3))
        # the step kernel's lookups and buffers
        self._k_lut = np.stack(
            [
                ix.geom_is_terrain.astype(np.int64),
                ix.geom_sphere.astype(np.int64),
                ix.geom_nonfoot.astype(np.int64),
                m.geom_bodyid.astype(np.int64),
            ],
            axis=1,
        )
        self._k_ids = np.array([s_r, s_l, *ix.sphere_geoms], dtype=np.int64)
        assert self._k_ids.size == _K.N_IDS
        self._k_par = np.zeros(_K.N_PAR)
        self._k_out = np.zeros(_K.N_OUT)
        self._k_mt = np.zeros(_K.N_MT)
        self._k_slip_body = np.full(8, -1, dtype=np.int64)
        self._k_work = np.zeros(_K.N_WORK)

    def bind_views(
        self, d: mujoco.MjData, v: dict[str, Any], raw: np.ndarray, obs: np.ndarray
    ) -> None:
        """Views into ``d``, the env's data views ``v``, raw and observation buffers and
        this recorder's buffers (rebuilt on unpickling)."""
        self._v = v
        s_r = int(self._sole_idx[0])
        # sole rotations (1, 2, 1, 3, 3), broadcast over (measured, true) and (force, moment)
        self._sole_rot = (
            d.site_xmat[s_r : s_r + 2] if self._soles_adjacent else self._sole_rot_buf
        ).reshape(1, 2, 1, 3, 3)
        self._raw_ft = raw[_FT_R.start : _FT_L.stop]
        self._obs_ft = obs[_FT_R.start : _FT_L.stop]
        self._zmp_in_meas = self._zmp_in[0].reshape(12)
        self._zmp_in_true = self._zmp_in[1].reshape(12)
        self._zmp_in5 = self._zmp_in.reshape(2, 2, 2, 3, 1)
        self._zmp_in_flat = self._zmp_in.reshape(24)
        self._zmp_out_flat = self._zmp_out.reshape(24)
        self._zmp_out5 = self._zmp_out.reshape(2, 2, 2, 3, 1)
        self._com, self._com_vel, self._waist_xpos = v["com"], v["com_vel"], v["waist_xpos"]
        qd = v["joint_qvel"]
        # the step kernel's arguments that stay the same objects all episode (before the
        # contacts, the action and the joint velocities; after them)
        self._k_args = (
            (v["waist_xmat"], self._zmp_in_flat, self._zmp_out_flat, v["site_xpos"],
             v["geom_xpos"], v["xpos"], v["xmat"]),
            (self._k_lut, self._k_ids),
            (self._tau_max, self._k_par, self._k_out, self._k_mt, self._k_slip_body,
             self._k_work),
        )  # fmt: skip
        a0 = np.zeros(len(self._tau_max))
        qd0 = qd if qd is not None else v["qvel"][self._joint_dof]
        pre, lut, post = self._k_args
        # bound to these arguments' types (skips the dispatcher's typing of 19 arguments);
        # data.contact.geom is a strided view of the contact structs: any layout ("A")
        con = np.zeros((2, 4), np.int32)[:, :2]
        self._step_kernel = bind(_K.step_info, *pre, con, *lut, a0, qd0, *post, True)

    # ------------------------------------------------------------------ episode

    def begin(
        self,
        d: mujoco.MjData,
        scenario: ScenarioInstance,
        height_at: Callable[[float, float, float], float],
        pushes: PushSchedule,
    ) -> None:
        """Episode start: command, terrain height and pushes of the episode; metrics reset."""
        c = scenario.command
        # == c.speed_at(t), precomputed: (walking at all, start [s], end [s], speed [m/s])
        self._walk = (c.n_steps > 0, c.walk_start_s, c.walk_end_s, c.speed_mps)
        self._height_at = height_at
        self._pushes = pushes
        self._scenario = scenario
        self._com_x0 = float(d.subtree_com[self._waist][0])
        self._walked_s = 0.0  # the commanded travel so far, and min(CoM travel, it)
        self._progress = 0.0
        self._feet_x0 = float(d.site_xpos[self._sole_idx, 0].mean())
        _K.init_metrics(self._k_mt, self._k_slip_body)
        self._return = 0.0
        par = self._k_par
        par[_K.P_CTRL_W] = self.ctrl_cost_weight
        par[_K.P_ALPHA_V] = self.dt / (PEAK_SPEED_FILTER_S + self.dt)
        par[_K.P_DT] = self.dt
        if self.record_trace:
            self.trace = {k: [] for k in TRACE_KEYS}

    def step_info(
        self,
        m: mujoco.MjModel,
        d: mujoco.MjData,
        sim_step: int,
        obs: np.ndarray,
        a: np.ndarray,
        events: dict[str, Any],
        reset: bool = False,
    ) -> tuple[dict[str, Any], float]:
        """The step's ``info`` and reward; updates the metrics (and the trace).

        Per-step cost matters here (it runs at 1 kHz): the numbers come from one compiled
        kernel (:func:`biped_gym.envs._kernels.step_info`) that repeats the floating-point
        operations of the plain helpers of :mod:`biped_gym.envs.metrics`. With
        ``info_level="light"`` the arrays of ``info`` are not assembled (the metrics, the
        reward and the trace are the same).
        """
        v = self._v
        t = sim_step * self.sim_timestep
        full = self.info_level == "full"
        mujoco.mj_subtreeVel(m, d)
        vx = float(self._com_vel[0])
        # sole wrenches, measured and true, rotated to the world in one broadcast matmul
        # (bit for bit each R @ w[:3], R @ w[3:] of zmp_world)
        if not self._soles_adjacent:
            v["site_xmat"].take(self._sole_idx, 0, self._sole_rot_buf, "clip")
        # obs is a copy of the env's buffer unless the step was unstable (then NaN-cleaned)
        ft = self._obs_ft if events.get("obs_is_buffer") else obs[_FT_R.start : _FT_L.stop]
        np.copyto(self._zmp_in_meas, ft)
        np.copyto(self._zmp_in_true, self._raw_ft)
        np.matmul(self._sole_rot, self._zmp_in5, out=self._zmp_out5)
        walks, t0, t1, speed = self._walk
        v_cmd = speed if walks and t0 <= t < t1 else 0.0  # == scenario.command.speed_at(t)
        par = self._k_par
        par[_K.P_VX] = vx
        par[_K.P_VCMD] = v_cmd
        qd = v["joint_qvel"]
        pre, lut, post = self._k_args
        self._step_kernel(
            *pre, d.contact.geom, *lut, a, qd if qd is not None else v["qvel"][self._joint_dof],
            *post, not reset,
        )  # fmt: skip
        out = self._k_out
        roll, pitch = float(out[0]), float(out[1])
        tilt = float(out[_K.O_TILT])
        bad = int(out[_K.O_BAD_GEOM])

        # falls
        fall: str | None = None
        if events.get("unstable"):
            fall = "sim_unstable"
        elif not reset:
            bx, by, bz = self._waist_xpos.tolist()
            if bz - self._height_at(bx, by, t) < self.min_base_height_m:
                fall = "base_height"
            elif tilt > self.max_tilt_rad:
                fall = "tilt"
            elif bad >= 0:
                fall = "non_foot_contact:" + (
                    mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, bad) or str(bad)
                )
        events["fall_reason"] = fall

        # == rpy_from_matrix and the plain reward terms (x ** 2 is pow(x, 2), as there)
        r_track = self.forward_reward_weight * math.exp(
            -(((vx - v_cmd) / self.tracking_sigma_mps) ** 2)
        )
        r_ctrl = float(out[_K.O_R_CTRL])
        r_tilt = -self.tilt_cost_weight * float(roll**2 + pitch**2)
        r_alive = self.healthy_reward if fall is None else 0.0
        r_prog = 0.0
        if not reset:  # the CoM's travel capped at the command's, its growth this step
            self._walked_s += v_cmd * self.dt
            prog = min(float(self._com[0]) - self._com_x0, self._walked_s)
            r_prog = self.progress_reward_weight * (prog - self._progress)
            self._progress = prog
        reward = r_track + r_alive + r_prog + r_ctrl + r_tilt
        if not reset:
            self._return += reward
        if not (full or self.record_trace):
            return _light_info(t, v_cmd, r_track, r_alive, r_prog, r_ctrl, r_tilt), reward
        o = out.copy()
        com = self._com.copy()
        com_vel = self._com_vel.copy()
        contact = (o[_K.O_CONTACT_R] > 0.0, o[_K.O_CONTACT_L] > 0.0)
        zin = self._zmp_in_flat.copy()
        w_meas = (zin[0:6], zin[6:12])
        w_true = (zin[12:18], zin[18:24])
        zmp = o[_K.O_ZMP : _K.O_ZMP + 2]
        push_force = self._pushes.force.copy() if not reset else np.zeros(3)
        if full:
            info = {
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
                "push_force": push_force,
                "command_speed_mps": v_cmd,
                "reward_tracking": r_track,
                "reward_alive": r_alive,
                "reward_progress": r_prog,
                "reward_ctrl": r_ctrl,
                "reward_tilt": r_tilt,
            }
        else:
            info = _light_info(t, v_cmd, r_track, r_alive, r_prog, r_ctrl, r_tilt)
        if self.record_trace:
            tr = self.trace
            tr["time"].append(t)
            tr["com"].append(com)
            tr["com_vel"].append(com_vel)
            tr["zmp"].append(zmp)
            tr["zmp_true"].append(o[_K.O_ZMP_TRUE : _K.O_ZMP_TRUE + 2])
            tr["base_pos"].append(self._waist_xpos.copy())
            tr["base_rpy"].append(o[:3])
            tr["foot_pos_right"].append(v["sole_xpos_r"].copy())
            tr["foot_pos_left"].append(v["sole_xpos_l"].copy())
            tr["contact_right"].append(contact[0])
            tr["contact_left"].append(contact[1])
            tr["ft_right"].append(w_meas[0])
            tr["ft_left"].append(w_meas[1])
            tr["push_force"].append(push_force)
            tr["command_speed"].append(v_cmd)
            tr["reward"].append(0.0 if reset else reward)
        return info, reward

    def episode_metrics(
        self, d: mujoco.MjData, sim_step: int, mass: float, fall_reason: str | None
    ) -> dict[str, Any]:
        """``info["episode_metrics"]`` of the episode so far (``mass``: the robot's [kg])."""
        mt = self.metrics()
        t = sim_step * self.sim_timestep
        com_x = float(d.subtree_com[self._waist][0])
        dist = com_x - self._com_x0
        feet = float(d.site_xpos[self._sole_idx, 0].mean()) - self._feet_x0
        pushes = self._pushes.records(self.sim_timestep, mass)

        def fin(x: float) -> float:
            return float(x) if math.isfinite(x) else math.nan

        scen = self._scenario
        return {
            "scenario": scen.name,
            "terrain": scen.terrain.kind,
            "friction": scen.friction,
            "survived": fall_reason is None,
            "fall_reason": fall_reason,
            "sim_unstable": fall_reason == "sim_unstable",
            "sim_time_s": t,
            "steps": sim_step // self.frame_skip,
            "distance_m": dist,
            "feet_distance_m": feet,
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

    def metrics(self) -> dict[str, float]:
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

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for k in _VIEW_ATTRS:  # views into data and buffers: rebuilt by the env on unpickling
            state.pop(k, None)
        return state


def _light_info(
    t: float, v_cmd: float, r_track: float, r_alive: float, r_prog: float, r_ctrl: float,
    r_tilt: float,
) -> dict[str, Any]:
    """The per-step info of ``info_level="light"``: the time, the command and the reward terms."""
    return {
        "sim_time": t,
        "command_speed_mps": v_cmd,
        "reward_tracking": r_track,
        "reward_alive": r_alive,
        "reward_progress": r_prog,
        "reward_ctrl": r_ctrl,
        "reward_tilt": r_tilt,
    }
