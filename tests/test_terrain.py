"""Terrain geometry (ray casts), the rocking platform and collision filtering."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from biped_gym import robot
from biped_gym.envs.biped_env import BipedWBCEnv
from biped_gym.envs.terrain import PLATFORM_JOINT, TERRAIN_GROUP, terrain_geom_ids

_TERRAIN_ONLY = np.zeros(6, dtype=np.uint8)
_TERRAIN_ONLY[TERRAIN_GROUP] = 1


def ray_height(model, data, x, y=0.0, z0=2.0):
    """Terrain height under (x, y) found by ray casting terrain geoms only."""
    geomid = np.zeros(1, dtype=np.int32)
    dist = mujoco.mj_ray(
        model, data, np.array([x, y, z0]), np.array([0.0, 0.0, -1.0]), _TERRAIN_ONLY, 1, -1, geomid
    )
    assert dist >= 0, f"ray at x={x} hit nothing"
    return z0 - dist


def _env(scenario):
    env = BipedWBCEnv(scenario=scenario)
    env.reset(seed=0)
    return env


def test_stairs_sit_where_configured():
    h, tread, x0 = 0.04, 0.4, 0.47
    env = _env("stairs")
    m, d = env.model, env.data
    # expected profile written out independently: up, up, down, down
    expected = [(x0 - 0.2, 0.0), (x0 + 0.01, h), (x0 + tread - 0.01, h),
                (x0 + tread + 0.01, 2 * h), (x0 + 2 * tread - 0.01, 2 * h),
                (x0 + 2 * tread + 0.01, h), (x0 + 3 * tread - 0.01, h),
                (x0 + 3 * tread + 0.01, 0.0), (x0 + 5.0, 0.0)]  # fmt: skip
    for x, z in expected:
        for y in (-0.3, 0.0, 0.3):
            assert ray_height(m, d, x, y) == pytest.approx(z, abs=1e-9), (x, y)
        assert env.scenario.terrain.height_at(x, 0.0) == pytest.approx(z, abs=1e-12)


@pytest.mark.parametrize("name, angle", [("slope_up", 10.0), ("slope_down", -10.0)])
def test_slopes_sit_where_configured(name, angle):
    env = _env(name)
    m, d = env.model, env.data
    start, length = 0.5, 3.0
    tan = math.tan(math.radians(angle))
    for x in (-1.0, 0.0, 0.4, 0.6, 1.0, 2.0, 3.4, 3.6, 5.0):
        xs = min(max(x - start, 0.0), length)
        z = xs * tan
        assert ray_height(m, d, x) == pytest.approx(z, abs=1e-9), x
        assert env.scenario.terrain.height_at(x, 0.0) == pytest.approx(z, abs=1e-12)
    # the slope's surface normal is tilted by the angle
    geomid = np.zeros(1, dtype=np.int32)
    mujoco.mj_ray(m, d, np.array([2.0, 0, 2.0]), np.array([0, 0, -1.0]), _TERRAIN_ONLY, 1, -1,
                  geomid)  # fmt: skip
    rot = d.geom_xmat[geomid[0]].reshape(3, 3)
    assert math.degrees(math.acos(rot[2, 2])) == pytest.approx(abs(angle), abs=1e-9)


def test_robot_starts_on_the_terrain_surface():
    for name in ("slope_down", "stairs", "rocking", "flat_walk"):
        env = _env(name)
        d = env.data
        for names in robot.FOOT_GEOMS:
            for g in names:
                gid = env.model.geom(g).id
                assert d.geom_xpos[gid, 2] - env.model.geom_size[gid, 0] == pytest.approx(
                    0.0, abs=1e-9
                )


def test_rocking_platform_follows_its_sine_and_carries_the_feet(hold_pd):
    env = _env("rocking")
    m, d = env.model, env.data
    ter = env.scenario.terrain
    qadr = m.jnt_qposadr[m.joint(PLATFORM_JOINT).id]
    dadr = m.jnt_dofadr[m.joint(PLATFORM_JOINT).id]
    amp, period = math.radians(5.0), 2.5
    hold = hold_pd(env)
    spheres = [[m.geom(g).id for g in names] for names in robot.FOOT_GEOMS]
    worst = 0.0
    for k in range(1, 1201):
        env.step(hold())
        t = k * env.dt
        assert d.qpos[qadr] == pytest.approx(amp * math.sin(2 * math.pi * t / period), abs=1e-12)
        assert d.qvel[dadr] == pytest.approx(
            amp * 2 * math.pi / period * math.cos(2 * math.pi * t / period), abs=1e-12
        )
        if k % 100 == 0:
            # the surface (ray cast) is where the sine puts it, 1 m from the hinge
            x = ter.center_x_m + 1.0
            z = -math.tan(amp * math.sin(2 * math.pi * t / period))
            assert ray_height(m, d, x, 0.3) == pytest.approx(z, abs=1e-6)
            # each foot of the (rigidly held, slowly tipping) robot keeps touching the
            # moving surface: its lowest sphere stays on it
            for ids in spheres:
                gap = min(
                    d.geom_xpos[g, 2] - 0.005 - ter.height_at(*d.geom_xpos[g, :2], t) for g in ids
                )
                worst = max(worst, abs(gap))
    assert worst < 0.003


def test_platform_never_collides_with_ground():
    env = _env("rocking")
    m = env.model
    ids = terrain_geom_ids(m)
    for a in ids:
        for b in ids:
            if a != b:
                assert not (
                    (m.geom_contype[a] & m.geom_conaffinity[b])
                    or (m.geom_contype[b] & m.geom_conaffinity[a])
                )
    ground = m.geom("terrain_ground").id
    # the ground lies below anything the platform's tilt can reach
    reach = max(abs(m.geom("terrain_platform").size[0]) * 2, 9.0)
    assert m.geom_pos[ground][2] < -math.sin(math.radians(5.0)) * reach / 2


def test_models_are_cached_by_terrain():
    env = BipedWBCEnv(scenario="flat_walk")
    env.reset(seed=0)
    flat_model = env.model
    env.reset(seed=0, options={"scenario": "stairs"})
    assert env.model is not flat_model
    env.reset(seed=0, options={"scenario": "push_walk"})
    assert env.model is flat_model


def test_model_cache_drops_the_least_recently_used_and_pickles_empty():
    import pickle

    from biped_gym.envs.model import ModelCache
    from biped_gym.envs.terrain import FlatTerrain, SlopeTerrain

    cache = ModelCache(size=1)
    flat, slope = FlatTerrain(), SlopeTerrain()
    m_flat = cache.get(flat, 0.001)
    assert cache.get(flat, 0.001) is m_flat
    mass, inertia = cache.nominal(flat, 0.001)
    np.testing.assert_array_equal(mass, m_flat.body_mass)
    assert mass is not m_flat.body_mass and inertia.shape == m_flat.body_inertia.shape
    cache.get(slope, 0.001)  # size 1: the flat model goes
    with pytest.raises(KeyError):
        cache.nominal(flat, 0.001)
    assert cache.get(flat, 0.001) is not m_flat
    clone = pickle.loads(pickle.dumps(cache))
    assert clone.size == 1
    with pytest.raises(KeyError):
        clone.nominal(flat, 0.001)
