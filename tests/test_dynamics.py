"""Pinocchio model (controller) against MuJoCo (simulator): same physics to 1e-8."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from biped_gym import robot
from biped_gym.controllers.dynamics import RobotDynamics, mj_to_pin


@pytest.fixture(scope="module")
def models():
    m = robot.load_model()
    return m, mujoco.MjData(m), RobotDynamics()


def _random_state(m, rng):
    qpos = robot.nominal_qpos(m)
    qpos[:3] += rng.normal(0, 0.3, 3)
    quat = rng.normal(size=4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    lo, hi = m.jnt_range[1:, 0], m.jnt_range[1:, 1]
    qpos[7:] = rng.uniform(lo, hi)
    qvel = rng.normal(0, 1.0, m.nv)
    return qpos, qvel


def test_total_mass_matches(models):
    m, _, dyn = models
    assert dyn.total_mass == pytest.approx(40.58, abs=1e-9)
    assert dyn.total_mass == pytest.approx(m.body_mass.sum(), abs=1e-12)


def test_dynamics_agree_with_mujoco(models):
    m, d, dyn = models
    rng = np.random.default_rng(0)
    site_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in robot.SOLE_SITES]
    worst = {}
    for _ in range(25):
        qpos, qvel = _random_state(m, rng)
        d.qpos[:], d.qvel[:] = qpos, qvel
        d.ctrl[:] = 0
        mujoco.mj_forward(m, d)
        q, v = mj_to_pin(qpos, qvel)
        dyn.update(q, v)
        rot = d.xmat[1].reshape(3, 3)
        # MuJoCo's velocity coordinates differ in the base linear part: qvel_lin = R v_lin.
        T = np.eye(m.nv)
        T[:3, :3] = rot  # qvel = T v
        Mmj = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, Mmj)
        Mpin = T.T @ Mmj @ T
        worst["M"] = max(worst.get("M", 0), np.abs(Mpin - dyn.M).max())
        # bias: Pinocchio h(v) vs MuJoCo; use the smooth acceleration relation
        # M qacc_smooth = qfrc_smooth - qfrc_bias; compare generalized forces at zero torque:
        # h_pin = T^T (qfrc_bias - qfrc_passive) + correction for the base frame acceleration.
        a_smooth_pin = np.linalg.solve(dyn.M, -dyn.h)
        acc_mj = d.qacc_smooth.copy()
        # Pinocchio a -> MuJoCo qacc: base linear acc in world = R a_lin + ω_world × (R v_lin)
        omega_w = rot @ v[3:6]
        acc_from_pin = T @ a_smooth_pin
        acc_from_pin[:3] += np.cross(omega_w, rot @ v[:3])
        worst["acc"] = max(worst.get("acc", 0), np.abs(acc_from_pin - acc_mj).max())
        worst["com"] = max(worst.get("com", 0), np.abs(dyn.com - d.subtree_com[1]).max())
        for i, sid in enumerate(site_ids):
            jp = np.zeros((3, m.nv))
            jr = np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, jp, jr, sid)
            jmj = np.vstack([jp, jr]) @ T
            worst["J"] = max(worst.get("J", 0), np.abs(jmj - dyn.J_sole[i]).max())
            worst["pos"] = max(
                worst.get("pos", 0), np.abs(d.site_xpos[sid] - dyn.sole_pos[i]).max()
            )
            # J̇v: MuJoCo's jacDot applied to qvel, versus Pinocchio's drift.
            jdp = np.zeros((3, m.nv))
            jdr = np.zeros((3, m.nv))
            mujoco.mj_jacDot(m, d, jdp, jdr, d.site_xpos[sid], m.site_bodyid[sid])
            djv_mj = np.concatenate([jdp @ qvel, jdr @ qvel])
            # Pinocchio drift is w.r.t. (q̈ in pin coordinates); convert: J_mj qacc = J_pin a + ...
            # J_pin a = J_mj T a and qacc = T a + [ω×(R v_lin), 0]
            # → drift_pin = drift_mj + J_mj[:, :3] (ω×R v)
            djv_pin_expected = djv_mj + np.vstack([jp, jr])[:, :3] @ np.cross(omega_w, rot @ v[:3])
            worst["dJv"] = max(
                worst.get("dJv", 0), np.abs(djv_pin_expected - dyn.dJv_sole[i]).max()
            )
            # sole-frame Jacobian and sole velocity against MuJoCo's site frame
            srot = d.site_xmat[sid].reshape(3, 3)
            jl = np.vstack([srot.T @ jp, srot.T @ jr]) @ T
            worst["J_local"] = max(worst.get("J_local", 0), np.abs(jl - dyn.J_sole_local[i]).max())
            worst["sole_vel"] = max(
                worst.get("sole_vel", 0), np.abs(np.vstack([jp, jr]) @ qvel - dyn.sole_vel[i]).max()
            )
        # base angular Jacobian (world axes) and its zero drift
        jbp = np.zeros((3, m.nv))
        jbr = np.zeros((3, m.nv))
        mujoco.mj_jacBody(m, d, jbp, jbr, 1)
        worst["J_base"] = max(worst.get("J_base", 0), np.abs(jbr @ T - dyn.J_base_ang).max())
        worst["dJv_base"] = max(worst.get("dJv_base", 0), np.abs(dyn.dJv_base_ang).max())
        jc = np.zeros((3, m.nv))
        mujoco.mj_jacSubtreeCom(m, d, jc, 1)
        worst["Jcom"] = max(worst.get("Jcom", 0), np.abs(jc @ T - dyn.J_com).max())
    print("max abs disagreement over 25 random states:", {k: f"{x:.1e}" for k, x in worst.items()})
    for key, val in worst.items():
        assert val < 1e-8, (key, val)


def test_update_agrees_with_pinocchio_algorithms():
    """RobotDynamics.update (Pinocchio + kernel) against Pinocchio's own algorithms: M = crba,
    h = rnea(q, v, 0) + D v, sole placements, LOCAL_WORLD_ALIGNED and LOCAL frame Jacobians,
    frame velocities, the CoM Jacobian, and the drifts J̇v by finite differences of J v."""
    import pinocchio as pin

    dyn = RobotDynamics()
    model = dyn.model
    data = model.createData()
    lwa, local = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED, pin.ReferenceFrame.LOCAL
    rng = np.random.default_rng(7)
    worst: dict[str, float] = {}

    def err(key: str, a, b) -> None:
        worst[key] = max(worst.get(key, 0.0), float(np.abs(np.asarray(a) - b).max()))

    def frame_jv(q, v):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        jv = [pin.getFrameJacobian(model, data, f, lwa) @ v for f in dyn.sole_frames]
        return np.concatenate(jv), pin.jacobianCenterOfMass(model, data, q) @ v

    for _ in range(20):
        q = pin.randomConfiguration(model, -np.ones(19), np.ones(19))
        v = rng.normal(size=18)
        dyn.update(q, v)
        M = pin.crba(model, data, q)  # noqa: N806
        err("M", dyn.M, np.triu(M) + np.triu(M, 1).T)
        err("h", dyn.h, pin.rnea(model, data, q, v, np.zeros(18)) + dyn.damping * v)
        err("com", dyn.com, pin.centerOfMass(model, data, q))
        err("J_com", dyn.J_com, pin.jacobianCenterOfMass(model, data, q))
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        for i, fid in enumerate(dyn.sole_frames):
            err("sole_pos", dyn.sole_pos[i], data.oMf[fid].translation)
            err("sole_rot", dyn.sole_rot[i], data.oMf[fid].rotation)
            err("sole_vel", dyn.sole_vel[i], pin.getFrameVelocity(model, data, fid, lwa).vector)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for i, fid in enumerate(dyn.sole_frames):
            err("J_sole", dyn.J_sole[i], pin.getFrameJacobian(model, data, fid, lwa))
            err("J_local", dyn.J_sole_local[i], pin.getFrameJacobian(model, data, fid, local))
        err("base_rot", dyn.base_rot, data.oMi[1].rotation)
        err("J_base", dyn.J_base_ang, pin.getJointJacobian(model, data, 1, lwa)[3:])
        err("com_vel", dyn.com_vel, dyn.J_com @ v)
        # drift J̇v = d/dt (J(q) v) at constant v: central differences along q(t) = q + t v
        eps = 1e-6
        jp, cp = frame_jv(pin.integrate(model, q, eps * v), v)
        jm, cm = frame_jv(pin.integrate(model, q, -eps * v), v)
        err("dJv_sole", dyn.dJv_sole.ravel(), (jp - jm) / (2 * eps))
        err("dJv_com", dyn.dJv_com, (cp - cm) / (2 * eps))
    print("max abs disagreement with Pinocchio:", {k: f"{x:.1e}" for k, x in worst.items()})
    fd = {"dJv_sole", "dJv_com"}
    for key, val in worst.items():
        assert val < (1e-5 if key in fd else 1e-10), (key, val)
