"""Robot description shared by the environment and the controller.

Everything here is read from the one MJCF file, ``biped_gym/assets/biped.xml``
(package data); nothing about the robot is written twice.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

#: Path of the robot's MJCF file (package data).
MODEL_PATH: Path = Path(str(resources.files("biped_gym") / "assets" / "biped.xml"))
#: The robot on the env's flat ground with a ``home`` keyframe (:func:`nominal_qpos`), for
#: opening in MuJoCo directly; it includes :data:`MODEL_PATH`.
SCENE_PATH: Path = Path(str(resources.files("biped_gym") / "assets" / "scene.xml"))

#: Actuated joints, in MuJoCo/Pinocchio joint order (= actuator order).
JOINT_NAMES: tuple[str, ...] = (
    "r_hip_roll", "r_hip_pitch", "r_knee", "r_ankle_pitch", "r_ankle_roll",
    "l_hip_roll", "l_hip_pitch", "l_knee", "l_ankle_pitch", "l_ankle_roll",
    "r_shoulder_pitch", "l_shoulder_pitch",
)  # fmt: skip
N_JOINTS: int = len(JOINT_NAMES)

#: Sole frames (sites) where the ankle force/torque sensors measure, right then left.
SOLE_SITES: tuple[str, str] = ("r_ft", "l_ft")
#: Bodies carrying the contact spheres, right then left.
SOLE_BODIES: tuple[str, str] = ("r_sole", "l_sole")
#: Foot-contact geoms per side (sole corners), right then left.
FOOT_GEOMS: tuple[tuple[str, ...], tuple[str, ...]] = (
    ("r_toe_out", "r_toe_in", "r_heel_out", "r_heel_in"),
    ("l_toe_out", "l_toe_in", "l_heel_out", "l_heel_in"),
)
#: Sole rectangle in the sole frame [m]: x from heel to toe, y half width.
#: Support region of the four contact spheres' centres.
SOLE_X_MIN: float = -0.119
SOLE_X_MAX: float = 0.15
SOLE_Y_HALF: float = 0.05
#: Base body (waist) that carries the free joint, the IMU and where pushes act.
BASE_BODY: str = "waist"
#: Site of the IMU (orientation, gyro, accelerometer) on the base body.
IMU_SITE: str = "imu"

#: Nominal standing crouch [rad]: hip pitch, knee, ankle pitch (feet flat, torso upright).
NOMINAL_HIP_PITCH: float = -0.55
NOMINAL_KNEE: float = 1.1
NOMINAL_ANKLE_PITCH: float = -0.55


def load_model() -> mujoco.MjModel:
    """Load the robot alone (no ground) from :data:`MODEL_PATH`."""
    return mujoco.MjModel.from_xml_path(str(MODEL_PATH))


def torque_limits(model: mujoco.MjModel) -> np.ndarray:
    """Per-actuated-joint torque limits [N*m] in :data:`JOINT_NAMES` order.

    Read from the actuators' ``ctrlrange`` and mapped through ``actuator_trnid``
    (actuator order need not be joint order).
    """
    tau = np.zeros(N_JOINTS)
    for a in range(model.nu):
        j = int(model.actuator_trnid[a, 0])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        tau[JOINT_NAMES.index(name)] = model.actuator_ctrlrange[a, 1]
    return tau


def nominal_joint_positions() -> np.ndarray:
    """Nominal standing joint angles [rad] in :data:`JOINT_NAMES` order."""
    q = np.zeros(N_JOINTS)
    for side in (0, 5):
        q[side + 1] = NOMINAL_HIP_PITCH
        q[side + 2] = NOMINAL_KNEE
        q[side + 3] = NOMINAL_ANKLE_PITCH
    return q


def nominal_qpos(model: mujoco.MjModel, ground_height: float = 0.0) -> np.ndarray:
    """Full MuJoCo ``qpos`` [m, quaternion w-first, rad] of the nominal stance.

    The base is upright, placed so that the mid-point of the two sole centres
    (sites ``SOLE_SITES``) is at x = y = 0, at the height where the bottoms of
    the sole spheres touch a ground at ``ground_height`` [m]. (The sole centres
    are the origin of the controller's odometry frame, and scenario coordinates
    such as ``terrain.start_x_m`` are given in that frame.)
    """
    data = mujoco.MjData(model)
    qpos = np.zeros(model.nq)
    qpos[3] = 1.0
    qpos[7 : 7 + N_JOINTS] = nominal_joint_positions()
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    qpos[:2] -= np.mean([data.site(name).xpos[:2] for name in SOLE_SITES], axis=0)
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FOOT_GEOMS[0][0])
    lowest = data.geom_xpos[gid, 2] - model.geom_size[gid, 0]
    qpos[2] = qpos[2] - lowest + ground_height
    return qpos
