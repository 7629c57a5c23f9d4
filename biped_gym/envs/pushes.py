"""External pushes of one ``BipedWBC-v0`` episode.

Owns the push schedule (each scenario push as an integer window of physics steps, so that
the applied impulse is exact), applying it to ``xfrc_applied`` step by step, the total
push force of the current step, the number of steps each push acted, and the per-push
records of the episode metrics.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from biped_gym.envs.scenario import Push


class PushSchedule:
    """The pushes of one episode (empty before the first reset).

    Attributes:
        windows: per push ``(body id, first step, end step, force (3,) [N], Push)``; the
            push acts on physics steps ``first <= k < end``.
        bodies: ids of the pushed bodies, sorted, without repeats.
        steps: per push, the physics steps it has acted so far.
        force: total push force of the current physics step [N] (3,).
    """

    def __init__(
        self,
        m: mujoco.MjModel | None = None,
        pushes: Sequence[Push] = (),
        sim_timestep: float = 0.001,
    ) -> None:
        ts = sim_timestep
        self.windows: list[tuple[int, int, int, np.ndarray, Push]] = []
        for p in pushes:
            assert m is not None
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, p.body)
            k0 = int(round(p.t_s / ts))
            k1 = k0 + max(1, int(round(p.duration_s / ts)))
            self.windows.append((bid, k0, k1, np.array(p.force_n, dtype=float), p))
        self.bodies = sorted({b for b, *_ in self.windows})
        self.steps = [0] * len(self.windows)
        self.force = np.zeros(3)

    def apply(self, xfrc_applied: np.ndarray, k: int) -> None:
        """Set ``xfrc_applied`` (and :attr:`force`) for the physics step starting at ``k``."""
        if not self.windows:
            return
        xfrc_applied[self.bodies, :3] = 0.0
        self.force[:] = 0.0
        for i, (bid, k0, k1, f, _p) in enumerate(self.windows):
            if k0 <= k < k1:
                xfrc_applied[bid, :3] += f
                self.force += f
                self.steps[i] += 1

    def records(self, sim_timestep: float, mass: float) -> list[dict[str, Any]]:
        """Per push: time, body, force, the duration it acted, impulse and the robot's
        ``delta_v = impulse / mass``."""
        out = []
        for (_b, _k0, _k1, f, p), n in zip(self.windows, self.steps, strict=True):
            dur = n * sim_timestep
            imp = [float(x) * dur for x in f]
            out.append(
                {
                    "t_s": p.t_s,
                    "body": p.body,
                    "force_n": [float(x) for x in f],
                    "duration_s": dur,
                    "impulse_ns": imp,
                    "delta_v_mps": [x / mass for x in imp],
                }
            )
        return out
