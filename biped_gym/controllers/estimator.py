"""State estimation from the observation only (IMU, encoders, ankle F/T).

No simulator state is read. The floating base is estimated as on a real robot:

* orientation from the IMU quaternion, angular velocity from the gyro
  (the IMU frame is the base frame);
* joint angles from the encoders, joint velocities from the encoders through
  a first-order low-pass filter (paper §4: low-pass on joint velocity);
* base position and linear velocity by leg odometry: a sole in contact
  (weighted by its measured normal force) is assumed not to move, so
  ``p_base = anchor_i − r_i(q)`` and ``v_base = −u_i(q, q̇, ω)`` where ``r_i`` and
  ``u_i`` are the sole's position and velocity relative to the base; a sole
  out of contact carries its anchor along, so the anchor is re-set wherever
  it lands. The odometry frame is the robot's own: at reset the feet's
  midpoint is at x = y = 0 on the ground plane z = 0;
* contact weights and the measured ZMP from the F/T wrenches (eq. 18).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from biped_gym.controllers._kernels import estimator_post, estimator_pre, sole_kinematics
from biped_gym.controllers.config import EstimatorConfig
from biped_gym.controllers.dynamics import NV, RobotDynamics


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
        self.joint_vel = np.zeros(NV - 6)
        self.base_pos = np.zeros(3)
        self.base_vel = np.zeros(3)  # world frame
        self.base_rot = np.eye(3)
        self.anchor = np.zeros((2, 3))
        self.contact = np.zeros(2)
        self.wrench = np.zeros((2, 6))
        self.sole_pos = np.zeros((2, 3))
        self.sole_rot = np.zeros((2, 3, 3))
        self.zmp = np.full(2, np.nan)
        self._r = np.zeros((2, 3))
        self._u = np.zeros((2, 3))
        self._qk = pin.neutral(self._model)
        self._zmp_acc = np.zeros(2)
        self._cop = np.zeros(3)
        self._vk = np.zeros(NV)
        self._quat = np.zeros(4)
        data = self._data
        self._v_J = data.J
        self._v_t = [data.oMf[f].translation for f in dynamics.sole_frames]
        self._v_R = [data.oMf[f].rotation for f in dynamics.sole_frames]
        self._v_Rbase = data.oMi[1].rotation
        c = self.cfg
        self._params = np.array([self._a_bv, c.contact_force_lo, c.contact_force_hi, c.dt])

    def _kinematics(
        self, quat_wxyz: np.ndarray, qj: np.ndarray, gyro: np.ndarray, reference: bool = False
    ) -> None:
        """Sole positions/velocities relative to the base, with world-aligned axes."""
        qk, vk = self._qk, self._vk
        qk[:3] = 0.0
        qk[3:6] = quat_wxyz[1:4]
        qk[6] = quat_wxyz[0]
        qk[7:] = qj
        vk[:3] = 0.0
        vk[3:6] = gyro
        vk[6:] = self.joint_vel
        if reference:
            self._fk_reference()
        else:
            self._fk()

    def _fk(self) -> None:
        """Forward kinematics at the base-at-origin state ``(_qk, _vk)``.

        Joint Jacobians and frame placements from Pinocchio, then one kernel reads them
        through cached views (the same numbers as :meth:`_fk_reference`, tested).
        """
        model, data = self._model, self._data
        pin.computeJointJacobians(model, data, self._qk)
        pin.updateFramePlacements(model, data)
        vt, vr = self._v_t, self._v_R
        sole_kinematics(
            self._v_J, self.dyn._masks, vt[0], vt[1], vr[0], vr[1], self._v_Rbase, self._vk,
            self._r, self._u, self.sole_rot, self.base_rot,
        )  # fmt: skip

    def _fk_reference(self) -> None:
        """Plain Pinocchio version of :meth:`_fk`."""
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, self._qk, self._vk)
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for i, fid in enumerate(self.dyn.sole_frames):
            oMf = pin.updateFramePlacement(model, data, fid)
            self._r[i] = oMf.translation
            self.sole_rot[i] = oMf.rotation
            self._u[i] = pin.getFrameVelocity(model, data, fid, lwa).linear
        self.base_rot[:] = data.oMi[1].rotation

    def _contact_weights(self) -> None:
        c = self.cfg
        fz = self.wrench[:, 2]
        self.contact[:] = np.clip(
            (fz - c.contact_force_lo) / (c.contact_force_hi - c.contact_force_lo), 0, 1
        )

    def reset(self, obs: dict[str, np.ndarray]) -> None:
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
        self.anchor[:] = self.base_pos + self._r
        self.update(obs)

    def update(self, obs: dict[str, np.ndarray]) -> None:
        """Estimate the state for this tick; results in ``q``, ``v`` (Pinocchio) and attributes.

        Compiled; the same steps in plain NumPy are :meth:`update_reference`.
        """
        estimator_pre(
            obs["imu_quat"], obs["joint_pos"], obs["joint_vel"], obs["imu_gyro"], self._a_jv,
            self._quat, self.joint_vel, self._qk, self._vk,
        )  # fmt: skip
        self._fk()
        estimator_post(
            self._quat, obs["joint_pos"], obs["imu_gyro"], obs["ft_right"], obs["ft_left"],
            self.joint_vel, self._r, self._u, self.sole_rot, self.base_rot, self._params,
            self.cfg.zmp_min_force,
            self.wrench, self.contact, self.anchor, self.base_pos, self.base_vel,
            self.sole_pos, self.q, self.v, self.zmp,
        )  # fmt: skip

    def update_reference(self, obs: dict[str, np.ndarray]) -> None:
        """Plain NumPy version of :meth:`update` (the reference for tests)."""
        quat = obs["imu_quat"] / np.linalg.norm(obs["imu_quat"])
        a = self._a_jv
        self.joint_vel += a * (obs["joint_vel"] - self.joint_vel)
        self._kinematics(quat, obs["joint_pos"], obs["imu_gyro"], reference=True)
        self.wrench[0] = obs["ft_right"]
        self.wrench[1] = obs["ft_left"]
        self._contact_weights()
        cs = self.contact.sum()
        dt = self.cfg.dt
        if cs > 1e-6:
            w = self.contact / cs
            pos = w @ (self.anchor - self._r)
            vel = -(w @ self._u)
            self.base_pos[:] = pos
            self.base_vel += self._a_bv * (vel - self.base_vel)
        else:  # ballistic: no foot on the ground
            self.base_vel[2] -= 9.81 * dt
            self.base_pos += self.base_vel * dt
        for i in range(2):
            if self.contact[i] < 0.5:
                self.anchor[i] = self.base_pos + self._r[i]
        self.sole_pos[:] = self.base_pos + self._r
        # Pinocchio state
        q, v = self.q, self.v
        q[:3] = self.base_pos
        q[3:6] = quat[1:4]
        q[6] = quat[0]
        q[7:] = obs["joint_pos"]
        v[:3] = self.base_rot.T @ self.base_vel
        v[3:6] = obs["imu_gyro"]
        v[6:] = self.joint_vel
        # Measured ZMP (eq. 18 per foot, combined by normal force), world frame.
        fz = self.wrench[:, 2]
        tot = 0.0
        acc = self._zmp_acc
        acc[:] = 0.0
        for i in range(2):
            if fz[i] > 1.0:
                cop = self._cop
                cop[0] = -self.wrench[i, 4] / fz[i]
                cop[1] = self.wrench[i, 3] / fz[i]
                pw = self.sole_pos[i] + self.sole_rot[i] @ cop
                acc += fz[i] * pw[:2]
                tot += fz[i]
        if tot > self.cfg.zmp_min_force:
            self.zmp[:] = acc / tot
        else:
            self.zmp[:] = np.nan
