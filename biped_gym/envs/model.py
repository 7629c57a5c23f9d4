"""The MuJoCo model behind ``BipedWBC-v0``.

Owns: compiling the robot plus a terrain (:func:`build_model`), the LRU cache of compiled
models with their nominal inertial parameters (:class:`ModelCache`), the robot's ids, index
tables and named ``MjData`` views in one compiled model (:class:`RobotIndex`), and the
per-episode model-error randomisation of link masses and inertias
(:func:`apply_model_error`).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import mujoco
import numpy as np

from biped_gym import robot
from biped_gym.envs import terrain as terrain_mod
from biped_gym.envs.scenario import ModelError

#: Offscreen framebuffer size [px]: the largest frame ``render`` can draw (1080p).
OFFSCREEN_WIDTH: int = 1920
OFFSCREEN_HEIGHT: int = 1080


def build_model(terrain: terrain_mod.Terrain, sim_timestep: float = 0.001) -> mujoco.MjModel:
    """Compile the robot (``biped.xml``) plus ``terrain`` into one ``MjModel``."""
    spec = mujoco.MjSpec.from_file(str(robot.MODEL_PATH))
    terrain_mod.add_visuals(spec)
    terrain.add_to_spec(spec)
    spec.visual.global_.offwidth = OFFSCREEN_WIDTH
    spec.visual.global_.offheight = OFFSCREEN_HEIGHT
    model = spec.compile()
    model.opt.timestep = sim_timestep
    return model


class ModelCache:
    """Compiled models by ``(terrain, sim_timestep)``, least recently used dropped first.

    Each entry keeps the model's nominal ``(body_mass, body_inertia)``, taken before any
    model error: a cached model may still carry the previous episode's model error.
    Pickling keeps only the size (the env re-adds its current model on unpickling).
    """

    def __init__(self, size: int) -> None:
        self.size = int(size)
        self._models: OrderedDict[Any, mujoco.MjModel] = OrderedDict()
        self._nominals: dict[Any, tuple[np.ndarray, np.ndarray]] = {}

    def get(self, terrain: terrain_mod.Terrain, sim_timestep: float) -> mujoco.MjModel:
        """The model of ``terrain`` (compiled on a miss)."""
        key = (terrain, sim_timestep)
        if key in self._models:
            self._models.move_to_end(key)
            return self._models[key]
        model = build_model(terrain, sim_timestep)
        self._models[key] = model
        self._nominals[key] = (model.body_mass.copy(), model.body_inertia.copy())
        while len(self._models) > max(1, self.size):
            old, _ = self._models.popitem(last=False)
            self._nominals.pop(old, None)
        return model

    def nominal(
        self, terrain: terrain_mod.Terrain, sim_timestep: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Nominal ``(body_mass, body_inertia)`` of a cached model."""
        return self._nominals[(terrain, sim_timestep)]

    def put(
        self,
        terrain: terrain_mod.Terrain,
        sim_timestep: float,
        model: mujoco.MjModel,
        nominal: tuple[np.ndarray, np.ndarray],
    ) -> None:
        """Add a model with its nominal inertial parameters (used on unpickling)."""
        key = (terrain, sim_timestep)
        self._models[key] = model
        self._nominals[key] = nominal

    def __getstate__(self) -> dict[str, Any]:
        return {"size": self.size}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.size = state["size"]
        self._models = OrderedDict()
        self._nominals = {}


def _in_subtree(m: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(m.body_parentid[body])
    return root == 0


class RobotIndex:
    """Ids and index arrays of the robot in one compiled model (rebuilt with the model).

    Actuators to joints, joint dofs, the base body and sole sites, the robot's bodies (the
    waist subtree), geom classes (terrain, contact spheres, non-foot robot geoms) and the
    rocking platform's joint addresses (-1 without one); :meth:`data_views` names the
    ``MjData`` arrays read per step.
    """

    def __init__(self, m: mujoco.MjModel) -> None:
        name2id = mujoco.mj_name2id
        obj = mujoco.mjtObj
        # actuators -> joint order
        self.tau_max = robot.torque_limits(m)
        self.act_to_joint = np.zeros(m.nu, dtype=np.intp)
        for a in range(m.nu):
            j = int(m.actuator_trnid[a, 0])
            self.act_to_joint[a] = robot.JOINT_NAMES.index(
                mujoco.mj_id2name(m, obj.mjOBJ_JOINT, j)
            )
        self.ctrl_scale = self.tau_max[self.act_to_joint]
        if self.tau_max.size != 12:  # sum12 (reward and energy) sums 12 joints
            raise RuntimeError(f"robot model has {self.tau_max.size} joints, expected 12")
        jids = [name2id(m, obj.mjOBJ_JOINT, j) for j in robot.JOINT_NAMES]
        self.joint_dof = np.array([m.jnt_dofadr[j] for j in jids], dtype=np.intp)
        dof = self.joint_dof
        # the joint dofs as one slice of qvel when contiguous (a view, no gather per step)
        self.joint_dof_slice = (
            slice(int(dof[0]), int(dof[0]) + dof.size)
            if np.array_equal(dof, np.arange(dof[0], dof[0] + dof.size))
            else None
        )
        self.waist = name2id(m, obj.mjOBJ_BODY, robot.BASE_BODY)
        self.sole_sites = [name2id(m, obj.mjOBJ_SITE, s) for s in robot.SOLE_SITES]
        # robot bodies: subtree of the waist
        self.robot_bodies = np.array(
            [b for b in range(m.nbody) if _in_subtree(m, b, self.waist)], dtype=np.intp
        )
        # geoms
        self.terrain_geoms = terrain_mod.terrain_geom_ids(m)
        is_terrain = np.zeros(m.ngeom, dtype=bool)
        is_terrain[self.terrain_geoms] = True
        self.geom_is_terrain = is_terrain
        self.geom_sphere = np.full(m.ngeom, -1, dtype=np.intp)  # contact sphere 0..7, or -1
        self.sphere_geoms: list[int] = []
        for side, names in enumerate(robot.FOOT_GEOMS):
            for k, gname in enumerate(names):
                g = name2id(m, obj.mjOBJ_GEOM, gname)
                self.geom_sphere[g] = side * 4 + k
                self.sphere_geoms.append(g)
        foot_bodies = {
            name2id(m, obj.mjOBJ_BODY, b) for b in ("r_foot", "l_foot", *robot.SOLE_BODIES)
        }
        robot_set = set(self.robot_bodies.tolist())
        self.geom_nonfoot = np.array(
            [
                (int(m.geom_bodyid[g]) in robot_set) and (int(m.geom_bodyid[g]) not in foot_bodies)
                for g in range(m.ngeom)
            ]
        )
        pj = name2id(m, obj.mjOBJ_JOINT, terrain_mod.PLATFORM_JOINT)
        self.platform_qadr = int(m.jnt_qposadr[pj]) if pj >= 0 else -1
        self.platform_dadr = int(m.jnt_dofadr[pj]) if pj >= 0 else -1

    def data_views(self, d: mujoco.MjData) -> dict[str, Any]:
        """Named numpy views into ``d`` that the env reads per step (rebuilt on unpickling);
        ``"joint_qvel"`` is None unless the joint dofs are contiguous."""
        s_r, s_l = self.sole_sites
        dofs = self.joint_dof_slice
        return {
            "qpos": d.qpos,
            "qvel": d.qvel,
            "ctrl": d.ctrl,
            "sensordata": d.sensordata,
            "warning": d.warning.number,
            "xpos": d.xpos,
            "xmat": d.xmat,
            "waist_xpos": d.xpos[self.waist],
            "waist_xmat": d.xmat[self.waist],
            "com": d.subtree_com[self.waist],
            "com_vel": d.subtree_linvel[self.waist],
            "site_xpos": d.site_xpos,
            "site_xmat": d.site_xmat,
            "sole_xpos_r": d.site_xpos[s_r],
            "sole_xpos_l": d.site_xpos[s_l],
            "geom_xpos": d.geom_xpos,
            "joint_qvel": d.qvel[dofs] if dofs is not None else None,
        }


def apply_model_error(
    m: mujoco.MjModel,
    bodies: np.ndarray,
    nominal: tuple[np.ndarray, np.ndarray],
    me: ModelError,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Scale the masses and inertias of ``bodies`` by random factors; returns the factors.

    One factor per link ~ ``U(1 - pct/100, 1 + pct/100)``, drawn mass then inertia, link by
    link (no draw for a zero percentage); the other bodies keep their nominal values.
    """
    nominal_mass, nominal_inertia = nominal
    m.body_mass[:] = nominal_mass
    m.body_inertia[:] = nominal_inertia
    mass_factors = np.ones(m.nbody)
    inertia_factors = np.ones(m.nbody)
    for b in bodies:
        fm = 1.0 + rng.uniform(-1.0, 1.0) * me.mass_pct / 100.0 if me.mass_pct else 1.0
        fi = 1.0 + rng.uniform(-1.0, 1.0) * me.inertia_pct / 100.0 if me.inertia_pct else 1.0
        mass_factors[b] = fm
        inertia_factors[b] = fi
    m.body_mass[:] = nominal_mass * mass_factors
    m.body_inertia[:] = nominal_inertia * inertia_factors[:, None]
    return mass_factors, inertia_factors
