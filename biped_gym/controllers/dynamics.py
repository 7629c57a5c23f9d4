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
from biped_gym._jit import bind
from biped_gym.controllers.dynamics_kernels import (
    NA,
    NQ,
    NV,
    DynTerms,
    PinViews,
    dynamics_extract,
)

__all__ = ["NA", "NQ", "NV", "RobotDynamics", "mj_to_pin"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED  #: the soles' drift frame (looked up once)
_frame_classical_acc = pin.getFrameClassicalAcceleration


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
        #: The arrays above as the kernels' bundle (the same objects, written in place).
        self.terms = DynTerms(
            M=self.M, h=self.h, v=self.v, com=self.com, com_vel=self.com_vel,
            J_com=self.J_com, dJv_com=self.dJv_com, sole_pos=self.sole_pos,
            sole_rot=self.sole_rot, sole_vel=self.sole_vel, J_sole=self.J_sole,
            J_sole_local=self.J_sole_local, dJv_sole=self.dJv_sole, base_rot=self.base_rot,
            J_base_ang=self.J_base_ang, dJv_base_ang=self.dJv_base_ang,
        )  # fmt: skip
        self._bind_views()

    def _bind_views(self) -> None:
        """Views of the Pinocchio data this class reads each tick (stable buffers)."""
        data, model = self.data, self.model
        self._pin = PinViews(
            M=data.M, nle=data.nle, Jcom=data.Jcom, com=data.com[0], vcom=data.vcom[0],
            acom=data.acom[0], J=data.J,
            t0=data.oMf[self.sole_frames[0]].translation,
            t1=data.oMf[self.sole_frames[1]].translation,
            R0=data.oMf[self.sole_frames[0]].rotation,
            R1=data.oMf[self.sole_frames[1]].rotation,
            R_base=data.oMi[1].rotation,
        )  # fmt: skip
        # columns of each sole's supporting chain (free flyer and the leg's joints)
        self._masks = np.zeros((2, NV))
        for i, fid in enumerate(self.sole_frames):
            for jid in model.supports[model.frames[fid].parentJoint]:
                if jid == 0:
                    continue
                jm = model.joints[jid]
                self._masks[i, jm.idx_v : jm.idx_v + jm.nv] = 1.0
        self._extract = bind(dynamics_extract, self._pin, self.damping, self._masks, self.terms)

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
        self._extract(self._pin, self.damping, self._masks, self.terms)
        f0, f1 = self.sole_frames
        dj = self.dJv_sole
        dj[0] = _frame_classical_acc(model, data, f0, _LWA).vector
        dj[1] = _frame_classical_acc(model, data, f1, _LWA).vector
        # the base's angular drift is zero (a free flyer has no bias acceleration)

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
