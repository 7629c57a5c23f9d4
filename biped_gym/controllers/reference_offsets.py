"""Offsets on the whole-body QP's references, set from outside the controller (residual RL).

A :class:`ReferenceOffsets` holds a *target* offset for each of :data:`REFERENCE_FIELDS`
and a smoothed *value* that follows it with a first-order low pass at the control rate
(time constant ``tau_s``; ``value += dt / tau_s * (target - value)`` each tick). The
controller applies the value right after :meth:`ReferenceStage.step` and before the ZMP
stage adds the MPC's CoM offsets (see :mod:`biped_gym.controllers.controller`):

==================  =====  ==========================================================
``com_dx``          [m]    added to the CoM reference ``ref.com_pos[0]`` (world x, forward)
``com_dy``          [m]    added to the CoM reference ``ref.com_pos[1]`` (world y, left)
``torso_pitch``     [rad]  torso (base) orientation reference: ``R0 @ Ry(pitch) @ Rx(roll)``
``torso_roll``      [rad]  with ``R0`` the reference stage's ``ref.base_rot`` at reset
==================  =====  ==========================================================

Only positions and the orientation are offset (not the CoM velocity or acceleration): the
low pass keeps them continuous (a step in the target becomes an exponential of time
constant ``tau_s``), which is what the QP's PD tasks need.

While the target and the value are both exactly zero nothing is written, so a controller
whose offsets are never set, or set to zero, computes bit for bit what it did before.
``reset`` (each episode start) zeroes the value and keeps the target: an agent sets the
target for the first tick before that tick resets the controller.
"""

from __future__ import annotations

import numpy as np

#: The references an offset moves, in the order of :attr:`ReferenceOffsets.target`.
REFERENCE_FIELDS: tuple[str, ...] = ("com_dx", "com_dy", "torso_pitch", "torso_roll")
#: Units of :data:`REFERENCE_FIELDS`.
REFERENCE_UNITS: tuple[str, ...] = ("m", "m", "rad", "rad")
#: Default time constant [s] of the low pass from target to applied value.
DEFAULT_TAU_S: float = 0.02


class ReferenceOffsets:
    """Target and low-passed value of the reference offsets of one controller."""

    def __init__(self, dt: float, tau_s: float = DEFAULT_TAU_S) -> None:
        self.dt = float(dt)
        self.target = np.zeros(len(REFERENCE_FIELDS))
        self.value = np.zeros(len(REFERENCE_FIELDS))
        self.active = False  # a nonzero target was set since the last reset
        self._rot0 = np.eye(3)
        self._alpha = 1.0
        self.set_tau(tau_s)

    def set_tau(self, tau_s: float) -> None:
        """Low-pass time constant [s] (>= 0; at most one control period: no smoothing)."""
        tau = float(tau_s)
        if not np.isfinite(tau) or tau < 0.0:
            raise ValueError(f"tau_s: must be a finite number of seconds >= 0, got {tau_s!r}")
        self._alpha = 1.0 if tau <= self.dt else self.dt / tau

    def set_target(self, target: np.ndarray) -> None:
        """The offsets to move toward, one per :data:`REFERENCE_FIELDS` (SI units)."""
        arr = np.asarray(target, dtype=np.float64).reshape(-1)
        if arr.shape != self.target.shape or not np.all(np.isfinite(arr)):
            raise ValueError(
                f"reference offsets: {len(REFERENCE_FIELDS)} finite numbers "
                f"{list(REFERENCE_FIELDS)} expected, got {target!r}"
            )
        self.target[:] = arr
        if arr.any():
            self.active = True

    def reset(self, base_rot: np.ndarray) -> None:
        """A new episode: the value restarts at zero; ``base_rot`` is the torso reference."""
        self.value[:] = 0.0
        self._rot0[:] = base_rot
        self.active = bool(self.target.any())

    def apply(self, com_pos: np.ndarray, base_rot: np.ndarray) -> None:
        """One tick: move the value toward the target, add it to the references in place."""
        v = self.value
        v += self._alpha * (self.target - v)
        if not v.any():
            base_rot[:] = self._rot0
            return
        com_pos[0] += v[0]
        com_pos[1] += v[1]
        cp, sp = np.cos(v[2]), np.sin(v[2])
        cr, sr = np.cos(v[3]), np.sin(v[3])
        rot = np.array(
            [[cp, sp * sr, sp * cr], [0.0, cr, -sr], [-sp, cp * sr, cp * cr]]
        )  # Ry(pitch) @ Rx(roll)
        base_rot[:] = self._rot0 @ rot


__all__ = ["DEFAULT_TAU_S", "REFERENCE_FIELDS", "REFERENCE_UNITS", "ReferenceOffsets"]
