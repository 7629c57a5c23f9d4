"""State estimation from the observation only (IMU, encoders, ankle F/T).

No simulator state is read. The floating base is estimated as on a real robot:

* orientation from the IMU quaternion, angular velocity from the gyro
  (the IMU frame is the base frame);
* joint angles from the encoders, joint velocities from the encoders through
  a first-order low-pass filter (paper §4: low-pass on joint velocity);
* base position and linear velocity by leg odometry fused with the IMU: a sole
  in contact is assumed not to move, so ``p_base = anchor_i − r_i(q)`` and
  ``v_base = −u_i(q, q̇, ω)`` where ``r_i`` and ``u_i`` are the sole's position and
  velocity relative to the base. The velocity is predicted from the accelerometer
  and corrected toward the odometry of the soles that pass an innovation gate around
  the prediction, each weighted by its measured normal force, so a sole that already
  moves while its lagged F/T still reads load is not an anchor. A sole of low weight
  carries its anchor along, so the anchor is re-set wherever it lands. The odometry
  frame is the robot's own: at reset the feet's midpoint is at x = y = 0 on the
  ground plane z = 0;
* contact weights and the measured ZMP from the F/T wrenches (eq. 18).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from biped_gym import robot
from biped_gym._jit import bind
from biped_gym.controllers.config import EstimatorConfig
from biped_gym.controllers.dynamics import NV, RobotDynamics
from biped_gym.controllers.estimator_kernels import (
    EstFk,
    EstKin,
    EstObs,
    EstOut,
    KinViews,
    estimator_post,
    estimator_pre,
    sole_kinematics,
)


#: Observation fields the kernels read, in :class:`EstObs` order.
_OBS_KEYS = ("imu_quat", "joint_pos", "joint_vel", "imu_gyro", "imu_acc", "ft_right", "ft_left")


def _alpha(cutoff_hz: float, dt: float) -> float:
    if cutoff_hz <= 0:
        return 1.0
    tau = 1.0 / (2 * np.pi * cutoff_hz)
    return dt / (dt + tau)


class StateEstimator:
    """Floating-base state from IMU, encoders and F/T (see module docstring)."""

    def __init__(self, dynamics: RobotDynamics, config: EstimatorConfig | None = None) -> None:
        self.dyn = dynamics
        self.cfg = config or EstimatorConfig()
        self._model = dynamics.model
        self._data = self._model.createData()
        self._a_jv = _alpha(self.cfg.joint_vel_cutoff_hz, self.cfg.dt)
        self._a_bv = _alpha(self.cfg.base_vel_cutoff_hz, self.cfg.dt)
        self.q = pin.neutral(self._model)
        self.v = np.zeros(NV)
        # views of the shoulders' angles and velocities (the QP's arm task reads them)
        self.q_arm, self.v_arm = self.q[-2:], self.v[-2:]
        self.joint_vel = np.zeros(NV - 6)
        self.base_pos = np.zeros(3)
        self.base_vel = np.zeros(3)  # world frame
        self.base_rot = np.eye(3)
        self.anchor = np.zeros((2, 3))
        self.contact = np.zeros(2)
        self.wrench = np.zeros((2, 6))
        self.sole_pos = np.zeros((2, 3))
        self.site_vel = np.zeros(3)  # IMU site velocity, world frame
        self.weight = np.zeros(2)  # odometry weight of each sole
        self.gate_var = np.zeros(1)  # variance gathered by the IMU prediction [m^2/s^2]
        self.sole_rot = np.zeros((2, 3, 3))
        self.zmp = np.full(2, np.nan)
        self._r = np.zeros((2, 3))
        self._u = np.zeros((2, 3))
        self._qk = pin.neutral(self._model)
        self._vk = np.zeros(NV)
        self._quat = np.zeros(4)
        data = self._data
        sf = dynamics.sole_frames
        self._pin = KinViews(
            data.J, data.oMf[sf[0]].translation, data.oMf[sf[1]].translation,
            data.oMf[sf[0]].rotation, data.oMf[sf[1]].rotation, data.oMi[1].rotation,
        )  # fmt: skip
        # The kernels' bundles: the arrays above (the same objects, written in place).
        self._kin = EstKin(self._quat, self.joint_vel, self._qk, self._vk)
        self._fkb = EstFk(self._r, self._u, self.sole_rot, self.base_rot)
        self._est = EstOut(
            self.wrench, self.contact, self.anchor, self.base_pos, self.base_vel, self.sole_pos,
            self.site_vel, self.weight, self.gate_var, self.q, self.v, self.zmp,
        )  # fmt: skip
        c = self.cfg
        imu = self._model.frames[self._model.getFrameId(robot.IMU_SITE)]
        assert imu.parentJoint == 1, "the IMU must sit on the floating base"
        self._imu_offset = imu.placement.translation.copy()  # in the base frame [m]
        self._params = np.array([
            self._a_bv, c.contact_force_lo, c.contact_force_hi, c.dt, c.sole_rest_sigma_mps,
            *self._imu_offset, c.imu_vel_walk_mps**2,
        ])  # fmt: skip
        n = NV - 6
        z = np.zeros
        self._obs = EstObs(z(4), z(n), z(n), z(3), z(3), z(6), z(6))
        self._obs_src: object = None  # see _views_of
        self._obs_views = self._obs
        zmin = float(c.zmp_min_force)
        self._pre = bind(estimator_pre, self._obs, self._a_jv, self._kin)
        self._post = bind(
            estimator_post, self._obs, self._params, zmin, self._kin, self._fkb, self._est
        )
        self._sole_kin = bind(sole_kinematics, self._pin, self.dyn._masks, self._vk, self._fkb)

    def _kinematics(self, quat_wxyz: np.ndarray, qj: np.ndarray, gyro: np.ndarray) -> None:
        """Sole positions/velocities relative to the base, with world-aligned axes."""
        qk, vk = self._qk, self._vk
        qk[:3] = 0.0
        qk[3:6] = quat_wxyz[1:4]
        qk[6] = quat_wxyz[0]
        qk[7:] = qj
        vk[:3] = 0.0
        vk[3:6] = gyro
        vk[6:] = self.joint_vel
        self._fk()

    def _fk(self) -> None:
        """Forward kinematics at the base-at-origin state ``(_qk, _vk)``.

        Joint Jacobians and frame placements from Pinocchio, then one kernel reads them
        through cached views.
        """
        model, data = self._model, self._data
        pin.computeJointJacobians(model, data, self._qk)
        pin.updateFramePlacements(model, data)
        self._sole_kin(self._pin, self.dyn._masks, self._vk, self._fkb)

    def reset(self, obs: Mapping[str, np.ndarray]) -> None:
        """Initialise from the first observation.

        The odometry frame puts the feet on the ground z = 0 with their midpoint at x = y = 0.
        """
        quat = obs["imu_quat"] / np.linalg.norm(obs["imu_quat"])
        self.joint_vel[:] = obs["joint_vel"]
        self._kinematics(quat, obs["joint_pos"], obs["imu_gyro"])
        mid = self._r.mean(axis=0)
        lowest = self._r[:, 2].min()
        self.base_pos[:] = [-mid[0], -mid[1], -lowest]
        self.base_vel[:] = 0.0
        # the IMU site's velocity at rest: w x l (world axes)
        rot = self.base_rot
        self.site_vel[:] = np.cross(rot @ obs["imu_gyro"], rot @ self._imu_offset)
        self.anchor[:] = self.base_pos + self._r
        self.gate_var[0] = 0.0
        gain_sigma = self._params[[0, 4]].copy()
        self._params[[0, 4]] = (1.0, 0.0)  # the first velocity: the odometry alone
        self.update(obs)
        self._params[[0, 4]] = gain_sigma

    def __getstate__(self) -> dict[str, object]:
        # the remembered observation mapping is the policy's (views of its buffer): a copy
        # of the estimator starts from its own arrays
        state = self.__dict__.copy()
        state["_obs_src"], state["_obs_views"] = None, state["_obs"]
        return state

    def _views_of(self, obs: Mapping[str, np.ndarray]) -> EstObs:
        """The kernels' readings for the observation mapping ``obs``: its own arrays when
        it is read-only (a ``MappingProxyType``, so they cannot be swapped: the policy's
        views of its buffer, passed every tick) and each is a flat float64 C array of the
        kernels' size (no copies; remembered for the next tick), else copies into the
        estimator's arrays."""
        arrs = [obs[k] for k in _OBS_KEYS]
        if type(obs) is MappingProxyType and all(
            type(a) is np.ndarray and a.dtype == np.float64 and a.ndim == 1
            and a.flags.c_contiguous and a.shape == b.shape
            for a, b in zip(arrs, self._obs, strict=True)
        ):  # fmt: skip
            self._obs_src, self._obs_views = obs, EstObs(*arrs)
            return self._obs_views
        self._obs_src = None
        o = self._obs
        for dst, a in zip(o, arrs, strict=True):
            dst[:] = a
        return o

    def update(self, obs: Mapping[str, np.ndarray]) -> None:
        """Estimate the state for this tick; results in ``q``, ``v`` (Pinocchio) and attributes.

        Compiled (:mod:`biped_gym.controllers.estimator_kernels`).
        """
        if obs is self._obs_src:  # the same read-only mapping of views as last tick
            o = self._obs_views
        else:
            o = self._views_of(obs)
        self._pre(o, self._a_jv, self._kin)
        self._fk()
        zmin = float(self.cfg.zmp_min_force)
        self._post(o, self._params, zmin, self._kin, self._fkb, self._est)
