"""Named layout of the flat observation vector of ``BipedWBC-v0``.

The observation holds sensor readings only (what the real robot measures),
plus the gait clock and the command. Code should never hard-code offsets:
use :data:`OBS_FIELDS`, :func:`obs_slices` or :func:`split_obs`.

Example:
    >>> from biped_gym.envs.observation import split_obs
    >>> parts = split_obs(obs)          # obs of shape (56,) or (n, 56)
    >>> parts["ft_right"][..., 2]       # right-foot vertical ground reaction [N]
"""

from __future__ import annotations

import numpy as np

#: Observation fields in order: (name, size). Frames and units:
#:
#: * ``imu_quat``: IMU (torso) orientation quaternion w, x, y, z in the world
#:   frame (framequat sensor ``imu_quat``) [-].
#: * ``imu_gyro``: angular velocity in the IMU frame [rad/s].
#: * ``imu_acc``: specific force (acceleration minus gravity) in the IMU frame [m/s^2];
#:   standing still it reads about +9.81 on the IMU's z axis.
#: * ``base_lin_vel``: linear velocity of the IMU site in the IMU frame [m/s];
#:   stands in for an onboard velocity estimate (sensor ``imu_vel`` plus noise).
#: * ``joint_pos`` / ``joint_vel``: [rad] / [rad/s] in ``robot.JOINT_NAMES`` order.
#: * ``ft_right`` / ``ft_left``: ground-reaction wrench on the sole, expressed in
#:   the sole frame (sites ``r_ft`` / ``l_ft``) at the sole origin:
#:   Fx, Fy, Fz [N], Mx, My, Mz [N*m]. Standing still Fz > 0 and the two Fz sum to m*g.
#: * ``clock``: time since episode start [s], then sin and cos of the gait phase
#:   ``2*pi*t / (2*step_period)`` [-].
#: * ``command``: forward speed [m/s], step period [s], double-support ratio [-],
#:   number of steps [-].
OBS_FIELDS: tuple[tuple[str, int], ...] = (
    ("imu_quat", 4),
    ("imu_gyro", 3),
    ("imu_acc", 3),
    ("base_lin_vel", 3),
    ("joint_pos", 12),
    ("joint_vel", 12),
    ("ft_right", 6),
    ("ft_left", 6),
    ("clock", 3),
    ("command", 4),
)

#: Length of the observation vector.
OBS_DIM: int = sum(n for _, n in OBS_FIELDS)


def _build_slices() -> dict[str, slice]:
    out: dict[str, slice] = {}
    start = 0
    for name, size in OBS_FIELDS:
        out[name] = slice(start, start + size)
        start += size
    return out


_SLICES: dict[str, slice] = _build_slices()


def obs_slices() -> dict[str, slice]:
    """Return ``{field name: slice}`` into the flat observation (a fresh dict)."""
    return dict(_SLICES)


def obs_slice(name: str) -> slice:
    """Slice of one field; raises ``ValueError`` listing the valid names."""
    try:
        return _SLICES[name]
    except KeyError:
        raise ValueError(
            f"unknown observation field {name!r}; valid fields: {', '.join(_SLICES)}"
        ) from None


def split_obs(obs: np.ndarray) -> dict[str, np.ndarray]:
    """Split an observation of shape ``(56,)`` or ``(n, 56)`` into named views.

    Args:
        obs: One observation or a batch (last axis = :data:`OBS_DIM`).

    Returns:
        ``{field name: array view}``; each view has shape ``(size,)`` or ``(n, size)``.
    """
    obs = np.asarray(obs)
    if obs.shape[-1] != OBS_DIM:
        raise ValueError(f"observation must have last dimension {OBS_DIM}, got shape {obs.shape}")
    return {name: obs[..., sl] for name, sl in _SLICES.items()}


def join_obs(parts: dict[str, np.ndarray]) -> np.ndarray:
    """Inverse of :func:`split_obs` for a single observation (all fields required)."""
    out = np.empty(OBS_DIM)
    for name, sl in _SLICES.items():
        out[sl] = parts[name]
    return out
