"""Terrain pieces of ``BipedWBC-v0``, added to the robot's ``mujoco.MjSpec``.

Each terrain is a keyword-only frozen dataclass (hashable, so compiled models
can be cached by terrain) with

* ``add_to_spec(spec)``: adds its geometry (and, for the rocking ground, a body
  on a hinge joint) to the world body, once;
* ``height_at(x, y, t)``: the analytic surface height [m] under a point, used for
  the reset height and the fall test (tests check it against ``mj_ray``).

All terrain geoms are named ``terrain_*``, live in geom group :data:`TERRAIN_GROUP`,
have ``contype=0, conaffinity=1`` (so they collide with the robot but never with
each other) and ``priority=1`` (so a contact's friction is exactly the ground's
friction coefficient, see :func:`set_friction`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar

import mujoco
import numpy as np

#: Geom group of all terrain geoms (used to ray-cast terrain only).
TERRAIN_GROUP: int = 2
#: Name prefix of all terrain geoms.
TERRAIN_PREFIX: str = "terrain"
#: Name of the rocking platform's body and hinge joint.
PLATFORM_BODY: str = "terrain_platform"
PLATFORM_JOINT: str = "terrain_platform_hinge"

_HALF_WIDTH_Y = 2.5  # lateral half width of boxes [m]
_BOX_BOTTOM = -0.1  # boxes reach this far below the lowest level [m]
_FAR = 50.0  # length of "infinite" flat boxes [m]


def _add_geom(spec: mujoco.MjSpec | mujoco.MjsBody, name: str, **kw: object) -> mujoco.MjsGeom:
    body = spec.worldbody if isinstance(spec, mujoco.MjSpec) else spec
    g = body.add_geom(
        name=name,
        contype=0,
        conaffinity=1,
        condim=3,
        priority=1,
        group=TERRAIN_GROUP,
        **kw,
    )
    return g


def _ground(spec: mujoco.MjSpec, z: float) -> None:
    _add_geom(
        spec,
        f"{TERRAIN_PREFIX}_ground",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 0.05],
        pos=[0.0, 0.0, z],
        material="terrain_grid",
    )


def _box(
    spec: mujoco.MjSpec, name: str, x0: float, x1: float, top: float, bottom: float, rgba: list
) -> None:
    _add_geom(
        spec,
        name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[(x1 - x0) / 2, _HALF_WIDTH_Y, (top - bottom) / 2],
        pos=[(x0 + x1) / 2, 0.0, (top + bottom) / 2],
        rgba=rgba,
    )


def add_visuals(spec: mujoco.MjSpec) -> None:
    """Add the ground texture/material and a light (rendering only)."""
    spec.add_texture(
        name="terrain_grid_tex",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.25, 0.3, 0.35],
        rgb2=[0.35, 0.4, 0.45],
        width=256,
        height=256,
    )
    mat = spec.add_material(name="terrain_grid", texrepeat=[4, 4], reflectance=0.05)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "terrain_grid_tex"
    spec.worldbody.add_light(name="sun", pos=[0, 0, 4], dir=[0, 0, -1], castshadow=False)
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]


@dataclass(frozen=True, kw_only=True)
class FlatTerrain:
    """Flat ground at z = 0."""

    kind: ClassVar[str] = "flat"

    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add a ground plane at z = 0."""
        _ground(spec, 0.0)

    def height_at(self, x: float, y: float, t: float = 0.0) -> float:
        """Surface height [m] (always 0)."""
        return 0.0


@dataclass(frozen=True, kw_only=True)
class StairsTerrain:
    """``n_up`` steps up then ``n_down`` steps down, each ``step_height_m`` high.

    The first riser is at ``x = start_x_m``; each tread (including the top
    landing) is ``tread_m`` long; after the last riser the level
    ``(n_up - n_down) * step_height_m`` continues. Steps span the whole width.
    """

    kind: ClassVar[str] = "stairs"
    step_height_m: float = 0.04  #: riser height [m]
    tread_m: float = 0.4  #: tread length along x [m]
    n_up: int = 2  #: steps up [-]
    n_down: int = 2  #: steps down [-] (<= n_up)
    start_x_m: float = 0.47  #: x of the first riser [m]

    def _levels(self) -> list[tuple[float, float, float]]:
        """Segments ``(x0, x1, level)``; the last one extends to ``+_FAR``."""
        segs = []
        n = self.n_up + self.n_down
        for j in range(n):
            lvl = (j + 1) if j < self.n_up else (2 * self.n_up - j - 1)
            x0 = self.start_x_m + j * self.tread_m
            x1 = x0 + self.tread_m if j < n - 1 else x0 + _FAR
            segs.append((x0, x1, lvl * self.step_height_m))
        return segs

    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add the ground plane and one static box per tread."""
        _ground(spec, 0.0)
        for i, (x0, x1, top) in enumerate(self._levels()):
            if top > 0.0:
                shade = 0.55 + 0.1 * (i % 2)
                _box(spec, f"{TERRAIN_PREFIX}_stair{i}", x0, x1, top, _BOX_BOTTOM,
                     [shade, shade * 0.9, 0.7, 1.0])  # fmt: skip

    @functools.cached_property
    def _level_table(self) -> tuple[tuple[float, float, float], ...]:
        """:meth:`_levels`, computed once (the dataclass is frozen)."""
        return tuple(self._levels())

    def height_at(self, x: float, y: float, t: float = 0.0) -> float:
        """Surface height [m] at ``x`` (independent of ``y`` and ``t``)."""
        h = 0.0
        for x0, _x1, top in self._level_table:
            if x >= x0:
                h = top
        return h


@dataclass(frozen=True, kw_only=True)
class SlopeTerrain:
    """A ramp of ``angle_deg`` (positive = uphill along +x) with flat lead-in and run-out.

    Flat at z = 0 for ``x < start_x_m``, then the ramp over ``length_m`` of
    horizontal distance, then flat at ``length_m * tan(angle)``. A downhill
    slope starts on a flat top at z = 0 (a box) and the ground plane lies at the
    bottom level.
    """

    kind: ClassVar[str] = "slope"
    angle_deg: float = 10.0  #: inclination [deg], positive = uphill
    start_x_m: float = 0.5  #: x where the ramp starts [m]
    length_m: float = 3.0  #: horizontal length of the ramp [m]

    @property
    def rise_m(self) -> float:
        """Signed height change over the ramp [m]."""
        return self.length_m * math.tan(math.radians(self.angle_deg))

    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add the ground plane, the ramp box and the flat top box."""
        th = math.radians(self.angle_deg)
        rise = self.rise_m
        x0, x1 = self.start_x_m, self.start_x_m + self.length_m
        if rise >= 0.0:
            _ground(spec, 0.0)
            if rise > 0.0:
                _box(spec, f"{TERRAIN_PREFIX}_plateau", x1, x1 + _FAR, rise, _BOX_BOTTOM,
                     [0.6, 0.55, 0.45, 1.0])  # fmt: skip
        else:
            _ground(spec, rise)
            _box(spec, f"{TERRAIN_PREFIX}_plateau", x0 - _FAR, x0, 0.0, rise + _BOX_BOTTOM,
                 [0.6, 0.55, 0.45, 1.0])  # fmt: skip
        if rise == 0.0:
            return
        half_len = self.length_m / (2.0 * math.cos(th))
        half_thick = 0.1
        normal = np.array([-math.sin(th), 0.0, math.cos(th)])
        top_center = np.array([(x0 + x1) / 2, 0.0, rise / 2])
        center = top_center - half_thick * normal
        phi = -th  # rotation about +y that maps +x onto the ramp direction
        _add_geom(
            spec,
            f"{TERRAIN_PREFIX}_ramp",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[half_len, _HALF_WIDTH_Y, half_thick],
            pos=center.tolist(),
            quat=[math.cos(phi / 2), 0.0, math.sin(phi / 2), 0.0],
            rgba=[0.55, 0.5, 0.4, 1.0],
        )

    def height_at(self, x: float, y: float, t: float = 0.0) -> float:
        """Surface height [m] at ``x``."""
        if x <= self.start_x_m:
            return 0.0
        if x >= self.start_x_m + self.length_m:
            return self.rise_m
        return (x - self.start_x_m) * self._tan

    @functools.cached_property
    def _tan(self) -> float:
        """``tan(angle)`` [-], computed once (the dataclass is frozen)."""
        return math.tan(math.radians(self.angle_deg))


@dataclass(frozen=True, kw_only=True)
class RockingTerrain:
    """A rigid platform rocking as ``amplitude * sin(2*pi*t/period)`` about a hinge.

    The platform is a real body on a hinge joint (axis y for ``pitch``, x for
    ``roll``) through ``(center_x_m, 0, 0)`` on its top surface. The environment
    overwrites the hinge's ``qpos``/``qvel`` before every physics step, so
    contacts feel the surface velocity. The platform's huge inertia keeps the
    robot from disturbing it within a step. It does not collide with the ground
    plane, which lies below the platform's reach.
    """

    kind: ClassVar[str] = "rocking"
    amplitude_deg: float = 5.0  #: rocking amplitude [deg]
    period_s: float = 2.5  #: rocking period [s]
    axis: str = "pitch"  #: "pitch" (about y) or "roll" (about x)
    center_x_m: float = 0.0  #: x of the hinge axis [m]

    x_min: ClassVar[float] = -3.0  #: platform extent along x [m] (world)
    x_max: ClassVar[float] = 6.0
    half_thickness: ClassVar[float] = 0.05

    def angle_at(self, t: float) -> float:
        """Platform angle [rad] at time ``t`` [s]."""
        return math.radians(self.amplitude_deg) * math.sin(2.0 * math.pi * t / self.period_s)

    def rate_at(self, t: float) -> float:
        """Platform angular rate [rad/s] at time ``t`` [s]."""
        w = 2.0 * math.pi / self.period_s
        return math.radians(self.amplitude_deg) * w * math.cos(w * t)

    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add the (lowered) ground plane and the hinged platform."""
        reach = max(self.x_max - self.center_x_m, self.center_x_m - self.x_min, _HALF_WIDTH_Y)
        _ground(spec, -(reach * math.sin(math.radians(self.amplitude_deg)) + 0.3))
        body = spec.worldbody.add_body(name=PLATFORM_BODY, pos=[self.center_x_m, 0.0, 0.0])
        body.mass = 1.0e4
        body.inertia = [1.0e5, 1.0e5, 1.0e5]
        body.explicitinertial = True
        axis = [0.0, 1.0, 0.0] if self.axis == "pitch" else [1.0, 0.0, 0.0]
        body.add_joint(
            name=PLATFORM_JOINT,
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=axis,
            armature=1.0e5,
            damping=0.0,
        )
        cx = (self.x_min + self.x_max) / 2 - self.center_x_m
        _add_geom(
            body,
            f"{TERRAIN_PREFIX}_platform",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[(self.x_max - self.x_min) / 2, _HALF_WIDTH_Y, self.half_thickness],
            pos=[cx, 0.0, -self.half_thickness],
            material="terrain_grid",
            density=0.0,
        )

    def height_at(self, x: float, y: float, t: float = 0.0) -> float:
        """Top-surface height [m] above ``(x, y)`` at time ``t`` [s] (platform region)."""
        a = self.angle_at(t)
        if self.axis == "pitch":
            return -(x - self.center_x_m) * math.tan(a)
        return y * math.tan(a)


Terrain = FlatTerrain | StairsTerrain | SlopeTerrain | RockingTerrain

#: Terrain classes by ``kind``.
TERRAIN_KINDS: dict[str, type] = {
    c.kind: c for c in (FlatTerrain, StairsTerrain, SlopeTerrain, RockingTerrain)
}


def terrain_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    """Ids of all terrain geoms of a compiled model."""
    ids = []
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name.startswith(TERRAIN_PREFIX):
            ids.append(g)
    return np.array(ids, dtype=int)


def set_friction(model: mujoco.MjModel, mu: float) -> None:
    """Set the sliding friction coefficient of every terrain geom to ``mu`` [-].

    Terrain geoms have ``priority=1`` above the robot's, so a contact's
    ``friction[0]`` (and ``friction[1]``) equals ``mu`` exactly.
    """
    for g in terrain_geom_ids(model):
        model.geom_friction[g, 0] = mu
