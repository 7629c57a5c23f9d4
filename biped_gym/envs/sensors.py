"""Sensor model of ``BipedWBC-v0``: Gaussian noise and first-order low-pass lags.

The paper (§4) adds Gaussian noise and a low-pass filter to joint velocity,
IMU and contact force, and the F/T signal lags by about 50 ms. Here every
reading is ``y_k = y_{k-1} + alpha * (x_k + n_k - y_{k-1})`` with
``n_k ~ N(0, std^2)`` and ``alpha = dt / (lag + dt)`` (a first-order low-pass
of time constant ``lag`` [s]; ``lag = 0`` means no filtering). The orientation
quaternion gets a small random rotation of ``quat_std_rad`` per axis and is
not filtered. The filter state starts at the true reading at reset.

Also here: which MuJoCo sensors give the true readings (:data:`RAW_SENSORS`) and
:class:`Readout`, which assembles each step's observation (true readings, this model,
then the gait clock and the command).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import mujoco
import numpy as np
from numba import njit

from biped_gym import robot
from biped_gym._jit import bind
from biped_gym.envs.observation import OBS_DIM, obs_slice


@dataclass(frozen=True, kw_only=True)
class SensorConfig:
    """Noise standard deviations and low-pass time constants (all default 0 = ideal)."""

    joint_pos_std_rad: float = 0.0  #: encoder noise [rad]
    joint_vel_std_rad_s: float = 0.0  #: joint velocity noise [rad/s]
    quat_std_rad: float = 0.0  #: IMU orientation noise per axis [rad]
    gyro_std_rad_s: float = 0.0  #: gyro noise [rad/s]
    acc_std_m_s2: float = 0.0  #: accelerometer noise [m/s^2]
    base_vel_std_m_s: float = 0.0  #: base velocity estimate noise [m/s]
    ft_force_std_n: float = 0.0  #: F/T force noise [N]
    ft_torque_std_nm: float = 0.0  #: F/T torque noise [N*m]
    joint_vel_lag_s: float = 0.0  #: joint velocity low-pass time constant [s]
    imu_lag_s: float = 0.0  #: gyro and accelerometer low-pass time constant [s]
    base_vel_lag_s: float = 0.0  #: base velocity low-pass time constant [s]
    ft_lag_s: float = 0.0  #: F/T low-pass (lag) time constant [s]

    @property
    def is_ideal(self) -> bool:
        """True when no noise and no filtering is configured."""
        return all(v == 0.0 for v in asdict(self).values())


#: Names of the configurable sensor keys.
SENSOR_KEYS: tuple[str, ...] = tuple(f.name for f in fields(SensorConfig))

#: The paper's sensor model with small, realistic levels (used by the paper scenarios
#: through ``sensors: paper``). Change the numbers here to change them everywhere.
PAPER_SENSORS: dict[str, float] = {
    "joint_pos_std_rad": 1.0e-4,
    "joint_vel_std_rad_s": 0.01,
    "quat_std_rad": 1.0e-3,
    "gyro_std_rad_s": 0.005,
    "acc_std_m_s2": 0.05,
    "base_vel_std_m_s": 0.01,
    "ft_force_std_n": 1.0,
    "ft_torque_std_nm": 0.1,
    "joint_vel_lag_s": 0.002,
    "imu_lag_s": 0.002,
    "base_vel_lag_s": 0.005,
    "ft_lag_s": 0.05,
}

#: Named presets usable as ``sensors: <name>`` or ``sensors: {preset: <name>, ...}``.
SENSOR_PRESETS: dict[str, dict[str, float]] = {"ideal": {}, "paper": PAPER_SENSORS}


class SensorModel:
    """Applies a :class:`SensorConfig` to raw readings in the observation layout.

    Args:
        config: Noise and lag settings.
        dt: Sampling period [s] (the control period).
    """

    def __init__(self, config: SensorConfig, dt: float) -> None:
        self.config = config
        std = np.zeros(OBS_DIM)
        lag = np.zeros(OBS_DIM)
        c = config
        for name, s, tau in (
            ("imu_gyro", c.gyro_std_rad_s, c.imu_lag_s),
            ("imu_acc", c.acc_std_m_s2, c.imu_lag_s),
            ("base_lin_vel", c.base_vel_std_m_s, c.base_vel_lag_s),
            ("joint_pos", c.joint_pos_std_rad, 0.0),
            ("joint_vel", c.joint_vel_std_rad_s, c.joint_vel_lag_s),
        ):
            std[obs_slice(name)] = s
            lag[obs_slice(name)] = tau
        for side in ("ft_right", "ft_left"):
            sl = obs_slice(side)
            std[sl.start : sl.start + 3] = c.ft_force_std_n
            std[sl.start + 3 : sl.stop] = c.ft_torque_std_nm
            lag[sl] = c.ft_lag_s
        self._std = std
        self._alpha = dt / (lag + dt)
        self._quat = obs_slice("imu_quat")
        self._quat_std = float(c.quat_std_rad)
        self._noisy = bool(np.any(std > 0.0)) or c.quat_std_rad > 0.0
        self._fidx = np.flatnonzero(self._alpha < 1.0)
        self._falpha = self._alpha[self._fidx]
        #: filter state of the filtered entries ``_fidx`` (the others pass through)
        self._fstate = np.zeros(self._fidx.size)
        # one draw per step: OBS_DIM reading noises, then 3 orientation noises (the
        # same numbers as two draws in that order)
        self._draw = np.zeros(OBS_DIM + 3)
        self._bind_views()

    def _bind_views(self) -> None:
        self._noise = self._draw[:OBS_DIM]
        self._dq = self._draw[OBS_DIM:]
        # the kernel bound to its arguments' types (raw and out: flat float64 like _std)
        self._kernel = bind(
            _apply_kernel, self._std, self._draw, self._std, self._fidx, self._falpha,
            self._fstate, self._quat.start, 0.0, self._noisy, True, self._std,
        )  # fmt: skip

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        # views of _draw and the bound kernel: rebuilt on unpickling
        del state["_noise"], state["_dq"], state["_kernel"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

    def reset(self, raw: np.ndarray) -> None:
        """Start the filters at the true readings ``raw`` (observation layout)."""
        np.take(raw, self._fidx, out=self._fstate)

    def apply(self, raw: np.ndarray, rng: np.random.Generator, out: np.ndarray) -> None:
        """Write the measured readings for the true readings ``raw`` into ``out``.

        Only the sensor fields are touched; draws come from ``rng`` in a fixed order
        (56 standard normals, then 3 for the orientation). No array is allocated.
        """
        quat = self._quat_std > 0.0
        norm = 0.0
        if self._noisy:
            if quat:
                rng.standard_normal(out=self._draw)
                dq = self._dq
                dq *= self._quat_std
                norm = math.sqrt(float(dq.dot(dq)))  # == np.linalg.norm(dq), same rounding
            else:
                rng.standard_normal(out=self._noise)
        self._kernel(
            raw, self._draw, self._std, self._fidx, self._falpha, self._fstate, self._quat.start,
            norm, self._noisy, quat, out,
        )  # fmt: skip


#: MuJoCo sensors read into the observation, in observation order: (sensor name, sign).
#: The force/torque sensors at the sole sites measure the wrench the sole receives from
#: the foot, i.e. minus the ground reaction: they are negated.
RAW_SENSORS: tuple[tuple[str, float], ...] = (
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
#: Length of the sensor part of the observation (everything before ``clock``).
N_RAW: int = 4 + 3 + 3 + 3 + 12 + 12 + 12
_CLOCK = obs_slice("clock")
_COMMAND = obs_slice("command")


def raw_sensor_index(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """``(index into sensordata, sign)`` per entry of the sensor part of the observation."""
    idx: list[int] = []
    sign: list[float] = []
    for name, sg in RAW_SENSORS:
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
        if sid < 0:
            raise RuntimeError(f"robot model lacks sensor {name!r}")
        adr, dim = int(m.sensor_adr[sid]), int(m.sensor_dim[sid])
        idx.extend(range(adr, adr + dim))
        sign.extend([sg] * dim)
    raw_idx = np.array(idx, dtype=np.intp)
    assert raw_idx.size == N_RAW
    return raw_idx, np.array(sign)


class Readout:
    """Each step's observation of one model: true readings into :attr:`raw`, the
    episode's :class:`SensorModel` into :attr:`obs`, then clock and command.

    ``bind_views`` (per ``MjData``, again on unpickling), ``begin`` per episode, then
    ``observe`` per step. Hot path: nothing is allocated but the returned copy.
    """

    def __init__(self, m: mujoco.MjModel, sim_timestep: float) -> None:
        self.sim_timestep = sim_timestep
        self._raw_idx, self._raw_sign = raw_sensor_index(m)
        self.raw = np.zeros(OBS_DIM)  # true readings, observation layout
        self.obs = np.zeros(OBS_DIM)  # measured readings, clock and command

    def bind_views(self, sensordata: np.ndarray) -> None:
        """Views into ``sensordata`` (of the env's ``MjData``) and :attr:`raw`."""
        self._sensordata = sensordata
        self._raw_head = self.raw[:N_RAW]

    def begin(self, config: SensorConfig, dt: float, command: Any) -> None:
        """Episode start: sensor model of ``config`` started at the current true readings,
        ``command`` (a scenario ``Command``) for the clock and the command fields."""
        self._step_period = command.step_period_s
        self._command_obs = np.array(
            (
                command.speed_mps,
                command.step_period_s,
                command.double_support_ratio,
                float(command.n_steps),
            )
        )
        self._sensors = SensorModel(config, dt)
        self.read_raw()
        self._sensors.reset(self.raw)

    def read_raw(self) -> None:
        """True sensor readings (observation layout) into :attr:`raw`."""
        head = self._raw_head
        self._sensordata.take(self._raw_idx, 0, head, "clip")  # indices valid: no buffering
        np.multiply(head, self._raw_sign, out=head)

    def observe(self, sim_step: int, rng: np.random.Generator) -> np.ndarray:
        """The observation after physics step ``sim_step`` (a copy of :attr:`obs`)."""
        head = self._raw_head
        self._sensordata.take(self._raw_idx, 0, head, "clip")  # == self.read_raw(), inlined
        np.multiply(head, self._raw_sign, out=head)
        buf = self.obs
        self._sensors.apply(self.raw, rng, buf)
        self._fill_clock(buf, sim_step)
        return buf.copy()

    def observe_safe(self, sim_step: int) -> np.ndarray:
        """The last measured readings with this step's clock (after a blow-up: no new
        readings, no draws)."""
        obs = self.obs.copy()
        self._fill_clock(obs, sim_step)
        return obs

    def _fill_clock(self, obs: np.ndarray, sim_step: int) -> None:
        t = sim_step * self.sim_timestep
        ph = 2.0 * math.pi * t / (2.0 * self._step_period)
        i = _CLOCK.start
        obs[i] = t
        obs[i + 1] = math.sin(ph)
        obs[i + 2] = math.cos(ph)
        obs[_COMMAND] = self._command_obs

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.pop("_sensordata", None)  # views: rebuilt by the env on unpickling
        state.pop("_raw_head", None)
        return state


@njit(cache=True, nogil=True)
def _apply_kernel(
    raw: np.ndarray,
    draw: np.ndarray,
    std: np.ndarray,
    fidx: np.ndarray,
    falpha: np.ndarray,
    fstate: np.ndarray,
    q0: int,
    norm: float,
    noisy: bool,
    quat: bool,
    out: np.ndarray,
) -> None:
    """:meth:`SensorModel.apply` after the draws (the same operations as the plain code).

    ``draw`` holds the standard normals of the readings (``OBS_DIM``) and, when ``quat``,
    the orientation noise already scaled (3), of norm ``norm`` [rad].
    """
    n = raw.size
    if noisy:
        for i in range(n):
            out[i] = raw[i] + draw[i] * std[i]
    else:
        for i in range(n):
            out[i] = raw[i]
    # y += alpha * (x - y) on the filtered entries
    for j in range(fidx.size):
        i = fidx[j]
        y = fstate[j] + falpha[j] * (out[i] - fstate[j])
        fstate[j] = y
        out[i] = y
    if quat:
        v0, v1, v2 = draw[n], draw[n + 1], draw[n + 2]
        if norm < 1e-12:
            ew, ex, ey, ez = 1.0, v0 / 2, v1 / 2, v2 / 2
        else:
            sa = math.sin(norm / 2) / norm
            ew, ex, ey, ez = math.cos(norm / 2), v0 * sa, v1 * sa, v2 * sa
        pw, px, py, pz = raw[q0], raw[q0 + 1], raw[q0 + 2], raw[q0 + 3]
        out[q0] = pw * ew - px * ex - py * ey - pz * ez
        out[q0 + 1] = pw * ex + px * ew + py * ez - pz * ey
        out[q0 + 2] = pw * ey - px * ez + py * ew + pz * ex
        out[q0 + 3] = pw * ez + px * ey - py * ex + pz * ew


def _quat_exp(v: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the rotation vector ``v`` [rad]."""
    a = float(np.linalg.norm(v))
    if a < 1e-12:
        return np.array([1.0, v[0] / 2, v[1] / 2, v[2] / 2])
    s = np.sin(a / 2) / a
    return np.array([np.cos(a / 2), v[0] * s, v[1] * s, v[2] * s])


def _quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product of two (w, x, y, z) quaternions."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )
