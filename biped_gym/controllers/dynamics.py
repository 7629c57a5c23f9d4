"""Rigid-body dynamics of the biped for the controller, from Pinocchio.

The Pinocchio model is built from the same MJCF file as the simulator
(:data:`biped_gym.robot.MODEL_PATH`); nothing is written by hand twice.

Conventions (checked against MuJoCo in ``tests/test_dynamics.py``):

* Pinocchio ``q`` = MuJoCo ``qpos`` with the base quaternion reordered from
  w-first to w-last; ``v[0:3]`` is the base linear velocity in the *base*
  frame (MuJoCo's free joint uses the world frame); angular and joint
  velocities are identical.
* The free flyer's joint placement is reset to identity so that ``q[0:3]`` is
  the base position in the world, exactly as MuJoCo's ``qpos[0:3]``.
* Joint damping (MuJoCo ``qfrc_passive``) is added to the bias forces, so
  ``M q̈ + h = S^T τ + J^T F`` holds with ``h = C v + g + D v``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from biped_gym import robot
from biped_gym.controllers._kernels import dynamics_extract

NQ = 19
NV = 18
NA = robot.N_JOINTS


def mj_to_pin(qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convert MuJoCo ``(qpos, qvel)`` to Pinocchio ``(q, v)``.

    Args:
        qpos: MuJoCo positions (19,) [m, quaternion w-first, rad].
        qvel: MuJoCo velocities (18,) [m/s world frame, rad/s].

    Returns:
        Pinocchio ``q`` (19,) (quaternion w-last) and ``v`` (18,) with the base
        linear velocity in the base frame.
    """
    q = np.asarray(qpos, dtype=float).copy()
    q[3:7] = qpos[[4, 5, 6, 3]]
    v = np.asarray(qvel, dtype=float).copy()
    rot = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    v[0:3] = rot.T @ qvel[0:3]
    return q, v


class RobotDynamics:
    """Pinocchio model of the biped with the quantities the whole-body QP needs.

    Call :meth:`update` once per control tick; the attributes then hold (all in
    SI units, world-aligned axes unless stated otherwise):

    * ``M`` (18, 18) joint-space inertia [kg, kg*m, kg*m^2] including armature,
    * ``h`` (18,) bias forces C v + g + D v [N, N*m],
    * ``com`` (3,), ``com_vel`` (3,) [m, m/s], ``J_com`` (3, 18), ``dJv_com`` (3,) [m/s^2],
    * ``sole_pos`` (2, 3), ``sole_rot`` (2, 3, 3) of sole frame i (0 right, 1 left),
    * ``sole_vel`` (2, 6) LOCAL_WORLD_ALIGNED sole velocities [m/s, rad/s],
    * ``J_sole`` (2, 6, 18) LOCAL_WORLD_ALIGNED Jacobians (linear; angular),
    * ``dJv_sole`` (2, 6) classical acceleration drift J̇v [m/s^2, rad/s^2],
    * ``J_sole_local`` (2, 6, 18) Jacobians in the sole frame (for wrench mapping),
    * ``base_rot`` (3, 3), ``J_base_ang`` (3, 18), ``dJv_base_ang`` (3,) (always 0: a free
      flyer has no angular drift).
    """

    def __init__(self, model_path: str | None = None) -> None:
        path = str(model_path or robot.MODEL_PATH)
        self.model: pin.Model = pin.buildModelFromMJCF(path)
        # The waist's <body pos> would otherwise become a constant offset of the free flyer.
        self.model.jointPlacements[1] = pin.SE3.Identity()
        self.data: pin.Data = self.model.createData()
        if self.model.nq != NQ or self.model.nv != NV:
            raise ValueError(
                f"expected nq={NQ}, nv={NV}; the MJCF gives {self.model.nq}, {self.model.nv}"
            )
        self.damping = np.asarray(self.model.damping, dtype=float).copy()
        self.total_mass = float(pin.computeTotalMass(self.model))
        self.sole_frames = tuple(self.model.getFrameId(s) for s in robot.SOLE_SITES)
        self.base_frame = self.model.getFrameId(robot.BASE_BODY)
        self._a0 = np.zeros(NV)
        self.M = np.zeros((NV, NV))
        self.h = np.zeros(NV)
        self.com = np.zeros(3)
        self.com_vel = np.zeros(3)
        self.J_com = np.zeros((3, NV))
        self.dJv_com = np.zeros(3)
        self.sole_pos = np.zeros((2, 3))
        self.sole_rot = np.tile(np.eye(3), (2, 1, 1))
        self.sole_vel = np.zeros((2, 6))
        self.J_sole = np.zeros((2, 6, NV))
        self.J_sole_local = np.zeros((2, 6, NV))
        self.dJv_sole = np.zeros((2, 6))
        self.base_rot = np.eye(3)
        self.J_base_ang = np.zeros((3, NV))
        self.dJv_base_ang = np.zeros(3)
        self.q = pin.neutral(self.model)
        self.v = np.zeros(NV)
        self._bind_views()

    def _bind_views(self) -> None:
        """Views of the Pinocchio data this class reads each tick (stable buffers)."""
        data, model = self.data, self.model
        self._v_M = data.M
        self._v_nle = data.nle
        self._v_Jcom = data.Jcom
        self._v_com = data.com[0]
        self._v_vcom = data.vcom[0]
        self._v_acom = data.acom[0]
        self._v_J = data.J
        self._v_t = [data.oMf[f].translation for f in self.sole_frames]
        self._v_R = [data.oMf[f].rotation for f in self.sole_frames]
        self._v_Rbase = data.oMi[1].rotation
        # columns of each sole's supporting chain (free flyer and the leg's joints)
        self._masks = np.zeros((2, NV))
        for i, fid in enumerate(self.sole_frames):
            for jid in model.supports[model.frames[fid].parentJoint]:
                if jid == 0:
                    continue
                jm = model.joints[jid]
                self._masks[i, jm.idx_v : jm.idx_v + jm.nv] = 1.0

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Compute every quantity at Pinocchio state ``(q, v)``."""
        model, data = self.model, self.data
        self.q[:] = q
        self.v[:] = v
        pin.computeAllTerms(model, data, q, v)  # M (upper), nle, J, com, Jcom, kinematics
        # computeAllTerms leaves data.a at the zero-q̈ (drift) accelerations, so the
        # COM drift and the frames' classical accelerations below are the J̇v terms.
        pin.centerOfMass(model, data, pin.KinematicLevel.ACCELERATION, False)
        pin.updateFramePlacements(model, data)
        vt, vr = self._v_t, self._v_R
        dynamics_extract(
            self._v_M, self._v_nle, self.damping, v, self._v_Jcom, self._v_com, self._v_vcom,
            self._v_acom, self._v_J, self._masks, vt[0], vt[1], vr[0], vr[1], self._v_Rbase,
            self.M, self.h, self.J_com, self.com, self.com_vel, self.dJv_com, self.sole_pos,
            self.sole_rot, self.J_sole, self.J_sole_local, self.sole_vel, self.base_rot,
            self.J_base_ang,
        )  # fmt: skip
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for i, fid in enumerate(self.sole_frames):
            self.dJv_sole[i] = pin.getFrameClassicalAcceleration(model, data, fid, lwa).vector
        # the base's angular drift is zero (a free flyer has no bias acceleration)

    def update_reference(self, q: np.ndarray, v: np.ndarray) -> None:
        """Plain Pinocchio/NumPy version of :meth:`update` (the reference for tests)."""
        model, data = self.model, self.data
        self.q[:] = q
        self.v[:] = v
        pin.computeAllTerms(model, data, q, v)
        pin.centerOfMass(model, data, pin.KinematicLevel.ACCELERATION, False)
        pin.updateFramePlacements(model, data)
        M = np.triu(data.M)
        self.M[:] = M + np.triu(M, 1).T
        self.h[:] = data.nle + self.damping * v
        self.J_com[:] = data.Jcom
        self.com[:] = data.com[0]
        self.com_vel[:] = data.vcom[0]
        self.dJv_com[:] = data.acom[0]
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        local = pin.ReferenceFrame.LOCAL
        for i, fid in enumerate(self.sole_frames):
            self.sole_pos[i] = data.oMf[fid].translation
            self.sole_rot[i] = data.oMf[fid].rotation
            self.J_sole[i] = pin.getFrameJacobian(model, data, fid, lwa)
            self.J_sole_local[i] = pin.getFrameJacobian(model, data, fid, local)
            self.dJv_sole[i] = pin.getFrameClassicalAcceleration(model, data, fid, lwa).vector
            self.sole_vel[i] = pin.getFrameVelocity(model, data, fid, lwa).vector
        self.base_rot[:] = data.oMi[1].rotation
        self.J_base_ang[:] = pin.getJointJacobian(model, data, 1, lwa)[3:]
        self.dJv_base_ang[:] = pin.getFrameClassicalAcceleration(
            model, data, self.base_frame, lwa
        ).angular

    def forward_kinematics_soles(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Sole positions [m] and LOCAL_WORLD_ALIGNED 6-D velocities at ``(q, v)``.

        Cheap (kinematics only); a convenience for scripts. Returns copies.
        """
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, v)
        pos, vel = [], []
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for fid in self.sole_frames:
            pos.append(pin.updateFramePlacement(model, data, fid).translation.copy())
            vv = pin.getFrameVelocity(model, data, fid, lwa)
            vel.append(np.concatenate([vv.linear, vv.angular]))
        return pos, vel
