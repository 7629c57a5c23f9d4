"""Rendering of ``BipedWBC-v0``.

Owns the ``render_fps`` check (a frame every ``1/(dt*render_fps)`` control steps), the
offscreen renderer with its tracking camera, the passive viewer of ``"human"``, the frames
of ``"rgb_array_list"`` drawn since the last ``render()``, the count of control steps that
says which are due for a frame, and the push arrow drawn into the scene.
"""

from __future__ import annotations

import math
import os
from typing import Any

import mujoco
import numpy as np

from biped_gym.envs.pushes import PushSchedule

#: Tracking camera: view direction around and above the base [deg].
CAMERA_AZIMUTH_DEG: float = 120.0
CAMERA_ELEVATION_DEG: float = -15.0
#: Push arrow: length per newton of push force [m/N] (2 mm per N), shaft width [m], RGBA.
PUSH_ARROW_M_PER_N: float = 0.002
PUSH_ARROW_WIDTH_M: float = 0.02
PUSH_ARROW_RGBA: tuple[float, float, float, float] = (1.0, 0.1, 0.1, 1.0)


def check_render_fps(render_fps: Any, dt: float, rendering: bool) -> int:
    """Control steps per frame, ``1/(dt*render_fps)``; ``ValueError`` names the allowed values.

    The divisibility check only applies when rendering, so that a headless env with an odd
    control rate (e.g. ``frame_skip=3``) keeps the default ``render_fps``.
    """
    if isinstance(render_fps, bool) or not isinstance(render_fps, (int, np.integer)):
        raise ValueError(f"render_fps: must be a positive integer [Hz], got {render_fps!r}")
    rate = 1.0 / dt
    steps = rate / int(render_fps) if render_fps >= 1 else 0.0
    exact = steps >= 1.0 and abs(steps - round(steps)) <= 1e-9 * steps
    if render_fps < 1 or (rendering and not exact):
        n = int(math.floor(rate + 1e-9))
        allowed = [f for f in range(1, n + 1) if abs(rate / f - round(rate / f)) <= 1e-9 * rate]
        raise ValueError(
            f"render_fps: must be a positive integer that divides the control rate "
            f"1/dt = {rate:g} Hz (a frame every 1/(dt*render_fps) control steps); "
            f"allowed: {', '.join(map(str, allowed)) or 'none at this dt'}; got {render_fps!r}"
        )
    return max(1, int(round(steps)))


def draw_push(scene: mujoco.MjvScene, data: mujoco.MjData, pushes: PushSchedule) -> None:
    """Add an arrow of the current push force, ending at the first pushed body's CoM."""
    f = pushes.force
    if not np.any(f) or scene.ngeom >= scene.maxgeom or not pushes.bodies:
        return
    to = data.xipos[pushes.bodies[0]]
    frm = to - f * PUSH_ARROW_M_PER_N
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        g,
        mujoco.mjtGeom.mjGEOM_ARROW,
        np.zeros(3),
        np.zeros(3),
        np.eye(3).flatten(),
        np.array(PUSH_ARROW_RGBA, dtype=np.float32),
    )
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, PUSH_ARROW_WIDTH_M, frm, to)
    scene.ngeom += 1


class EnvRenderer:
    """Frames and viewer of one env; the renderer and viewer are made on first use.

    ``auto`` (``"rgb_array_list"`` and ``"human"``): the env calls :meth:`reset` and
    :meth:`step` and frames are drawn (or the viewer synced) on the due control steps.
    Pickling drops the renderer, camera, viewer and frames.
    """

    def __init__(
        self,
        mode: str | None,
        every: int,
        width: int,
        height: int,
        camera_distance_m: float,
    ) -> None:
        self.mode = mode
        self.every = every  # control steps per due frame
        self.auto = mode is not None and mode != "rgb_array"
        self.width = width
        self.height = height
        self.camera_distance_m = camera_distance_m
        self.renderer: mujoco.Renderer | None = None
        self.camera: mujoco.MjvCamera | None = None
        self.viewer: Any = None
        self.frames: list[np.ndarray] = []  # "rgb_array_list": drawn since the last render()
        self.ctrl_step = 0  # control steps since reset (which ones are due for a frame)

    def render(
        self, model: mujoco.MjModel, data: mujoco.MjData, waist: int, pushes: PushSchedule
    ) -> np.ndarray | list[Any] | None:
        """What ``env.render()`` returns for ``mode`` (not None)."""
        if self.mode == "rgb_array":
            return self.draw(model, data, waist, pushes)
        if self.mode == "rgb_array_list":
            frames, self.frames = self.frames, []
            return frames
        self.sync_viewer(model, data)
        return None

    def reset(
        self, model: mujoco.MjModel, data: mujoco.MjData, waist: int, pushes: PushSchedule
    ) -> None:
        """Episode start (``auto`` only): drop the undelivered frames, draw the first one."""
        self.ctrl_step = 0
        self.frames = []
        self.due(model, data, waist, pushes)

    def step(
        self, model: mujoco.MjModel, data: mujoco.MjData, waist: int, pushes: PushSchedule
    ) -> None:
        """One control step done (``auto`` only): draw a frame if it is due."""
        self.ctrl_step += 1
        if self.ctrl_step % self.every == 0:
            self.due(model, data, waist, pushes)

    def due(
        self, model: mujoco.MjModel, data: mujoco.MjData, waist: int, pushes: PushSchedule
    ) -> None:
        """A due frame (reset, every ``1/(dt*render_fps)`` steps): draw it or sync the viewer."""
        if self.mode == "rgb_array_list":
            self.frames.append(self.draw(model, data, waist, pushes))
        elif self.mode == "human":
            self.sync_viewer(model, data)

    def draw(
        self, model: mujoco.MjModel, data: mujoco.MjData, waist: int, pushes: PushSchedule
    ) -> np.ndarray:
        """Draw the current state with the tracking camera: (height, width, 3) uint8."""
        if self.renderer is None:
            self.renderer = mujoco.Renderer(model, self.height, self.width)
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            cam.trackbodyid = waist
            cam.distance = self.camera_distance_m
            cam.azimuth = CAMERA_AZIMUTH_DEG
            cam.elevation = CAMERA_ELEVATION_DEG
            self.camera = cam
        r = self.renderer
        r.update_scene(data, camera=self.camera)
        draw_push(r.scene, data, pushes)
        return r.render()

    def sync_viewer(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Open the passive viewer (needs a display) on first use, then sync it."""
        if self.viewer is None:
            if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
                raise RuntimeError(
                    "render_mode='human' needs a display (DISPLAY/WAYLAND_DISPLAY unset); "
                    "use render_mode='rgb_array' on a headless machine"
                )
            from mujoco import viewer as mj_viewer

            self.viewer = mj_viewer.launch_passive(model, data)
        if self.viewer.is_running():
            self.viewer.sync()

    def close(self) -> None:
        """Release the renderer and the viewer (made again on the next use)."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
        if self.viewer is not None:
            self.viewer.close()
            self.viewer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["renderer"] = None
        state["camera"] = None
        state["viewer"] = None
        state["frames"] = []
        return state
