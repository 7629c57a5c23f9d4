"""The env's optimized hot path equals the plain computation, bit for bit.

``BipedWBCEnv.step`` computes its info, reward and metrics with cached views,
Python floats and batched numpy calls. These tests recompute the same values the
plain way (the helpers of :mod:`biped_gym.envs.metrics` on the MuJoCo state, the
straightforward sensor model) and require exact equality, so speed work cannot
change behaviour.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from biped_gym import robot
from biped_gym.envs import terrain as terrain_mod
from biped_gym.envs.biped_env import BipedWBCEnv
from biped_gym.envs.metrics import (
    _chain,
    _hull_margin,
    convex_hull,
    cop_in_sole,
    rpy_from_matrix,
    sum12,
    support_margin,
    zmp_from_world_wrenches,
    zmp_world,
)
from biped_gym.envs.observation import OBS_DIM, obs_slice
from biped_gym.envs.sensors import PAPER_SENSORS, SensorConfig, SensorModel, _quat_exp, _quat_mul

# --------------------------------------------------------------------------- plain references


def _plain_hull(points: np.ndarray) -> list[tuple[float, float]]:
    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) <= 2:
        return pts
    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def _plain_margin(px: float, py: float, hull: list) -> float:
    def seg(a, b):
        ex, ey = b[0] - a[0], b[1] - a[1]
        den = ex * ex + ey * ey
        t = 0.0 if den == 0.0 else min(1.0, max(0.0, ((px - a[0]) * ex + (py - a[1]) * ey) / den))
        return math.hypot(px - a[0] - t * ex, py - a[1] - t * ey)

    n = len(hull)
    if n == 1:
        return -math.hypot(px - hull[0][0], py - hull[0][1])
    if n == 2:
        return -seg(hull[0], hull[1])
    inside, dmin = True, math.inf
    for i in range(n):
        a, b = hull[i], hull[(i + 1) % n]
        if (b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0]) < 0.0:
            inside = False
        dmin = min(dmin, seg(a, b))
    return dmin if inside else -dmin


class PlainSensorModel:
    """The sensor model written the straightforward way (one numpy call per formula)."""

    def __init__(self, config: SensorConfig, dt: float) -> None:
        ref = SensorModel(config, dt)
        self.config, self._std, self._alpha = config, ref._std, ref._alpha
        self._fidx = np.flatnonzero(self._alpha < 1.0)
        self._state = np.zeros(OBS_DIM)
        self._quat = obs_slice("imu_quat")
        self._noisy = bool(np.any(self._std > 0.0)) or config.quat_std_rad > 0.0

    def reset(self, raw: np.ndarray) -> None:
        self._state[:] = raw

    def apply(self, raw: np.ndarray, rng: np.random.Generator, out: np.ndarray) -> None:
        x = out
        x[:] = raw
        if self._noisy:
            x += rng.standard_normal(OBS_DIM) * self._std
        if self._fidx.size:
            i = self._fidx
            st = self._state[i]
            st += self._alpha[i] * (x[i] - st)
            self._state[i] = st
            x[i] = st
        if self.config.quat_std_rad > 0.0:
            dq = rng.standard_normal(3) * self.config.quat_std_rad
            x[self._quat] = _quat_mul(raw[self._quat], _quat_exp(dq))


class PlainMetrics:
    """Contacts, support margins, foot slip and energy recomputed from the MuJoCo state."""

    def __init__(self, env: BipedWBCEnv) -> None:
        m = env.model
        self.env = env
        self.spheres = [m.geom(g).id for names in robot.FOOT_GEOMS for g in names]
        self.terrain = set(terrain_mod.terrain_geom_ids(m).tolist())
        self.waist = m.body(robot.BASE_BODY).id
        self.sites = [m.site(s).id for s in robot.SOLE_SITES]
        self.dof = np.array([m.jnt_dofadr[m.joint(j).id] for j in robot.JOINT_NAMES])
        self.tau_max = robot.torque_limits(m)
        self.margin = [math.inf, math.inf]
        self.slip = [0.0, 0.0]
        self.energy = 0.0
        self.prev: dict[int, tuple[int, float, float]] = {}

    def contacts(self) -> tuple[np.ndarray, list[tuple[int, int]]]:
        d = self.env.data
        mask = np.zeros(8, dtype=bool)
        pairs: list[tuple[int, int]] = []
        for i in range(d.ncon):
            g1, g2 = int(d.contact[i].geom[0]), int(d.contact[i].geom[1])
            ter, other = (g1, g2) if g1 in self.terrain else (g2, g1)
            if ter not in self.terrain or other not in self.spheres:
                continue
            s = self.spheres.index(other)
            if not mask[s]:
                mask[s] = True
                pairs.append((s, ter))
        return mask, pairs

    def update(self, a: np.ndarray, info: dict) -> np.ndarray:
        d, m = self.env.data, self.env.model
        tau = a * self.tau_max
        self.energy += float(np.sum(np.abs(tau * d.qvel[self.dof]))) * self.env.dt
        mask, pairs = self.contacts()
        if pairs:
            hull = convex_hull(d.geom_xpos[[self.spheres[s] for s, _ in pairs], :2])
            for k, key in enumerate(("zmp", "zmp_true")):
                if math.isfinite(info[key][0]):
                    self.margin[k] = min(self.margin[k], support_margin(info[key], hull))
        cur: dict[int, tuple[int, float, float]] = {}
        moved, count = [0.0, 0.0], [0, 0]
        for s, g in pairs:
            b = int(m.geom_bodyid[g])
            p = d.geom_xpos[self.spheres[s]]
            if b == 0:
                lx, ly = float(p[0]), float(p[1])
            else:
                r, dx = d.xmat[b], p - d.xpos[b]
                lx = float(r[0] * dx[0] + r[3] * dx[1] + r[6] * dx[2])
                ly = float(r[1] * dx[0] + r[4] * dx[1] + r[7] * dx[2])
            cur[s] = (b, lx, ly)
            prev = self.prev.get(s)
            if prev is not None and prev[0] == b:
                moved[s // 4] += math.hypot(lx - prev[1], ly - prev[2])
                count[s // 4] += 1
        for side in (0, 1):
            if count[side]:
                self.slip[side] += moved[side] / count[side]
        self.prev = cur
        return mask


def _same(a, b) -> bool:
    """Bit-for-bit equality of floats or float arrays (NaN equal to NaN)."""
    return np.asarray(a, dtype=float).tobytes() == np.asarray(b, dtype=float).tobytes()


# --------------------------------------------------------------------------- helper functions


def test_hull_and_margin_match_the_plain_code():
    rng = np.random.default_rng(0)
    for trial in range(3000):
        n = int(rng.integers(1, 9))
        pts = rng.normal(size=(n, 2)) * 0.1
        if trial % 5 == 0:  # duplicates and collinear points
            pts[n // 2 :] = pts[0] + np.outer(rng.integers(0, 3, n - n // 2), [0.01, 0.02])
        hull = convex_hull(pts)
        assert hull == _plain_hull(pts)
        srt = sorted({(float(x), float(y)) for x, y in pts})
        if len(srt) > 2:
            assert _chain(srt) == hull
        for px, py in rng.normal(size=(4, 2)) * 0.15:
            ref = _plain_margin(float(px), float(py), hull)
            assert _same(_hull_margin(float(px), float(py), hull), ref)
            assert _same(support_margin(np.array([px, py]), pts), ref)


def test_sum12_is_numpys_sum():
    rng = np.random.default_rng(5)
    for _ in range(20000):
        x = rng.uniform(-1.0, 1.0, 12) * 10.0 ** rng.integers(-8, 9, 12)
        for v in (x, x * x, np.abs(x)):
            assert _same(sum12(v.tolist()), float(np.sum(v)))
            assert _same(sum12(v.tolist()) / 12, float(np.mean(v)))


def test_zmp_from_world_wrenches_matches_zmp_world():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        w = (rng.normal(size=6) * 100, rng.normal(size=6) * 100)
        w[0][2] = abs(w[0][2]) * rng.choice([0.01, 1.0, 5.0])
        p = (rng.normal(size=3), rng.normal(size=3))
        r = tuple(np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(2))
        zmp, fz = zmp_world(w, p, r)
        f = [(r[k] @ w[k][:3]).tolist() for k in (0, 1)]
        mo = [(r[k] @ w[k][3:]).tolist() for k in (0, 1)]
        pl = [q.tolist() for q in p]
        zx, zy, fz2 = zmp_from_world_wrenches(f[0], mo[0], f[1], mo[1], pl[0], pl[1])
        assert _same([zx, zy, fz2], [*zmp, fz])


@pytest.mark.parametrize(
    "config",
    [
        SensorConfig(**PAPER_SENSORS),
        SensorConfig(),
        SensorConfig(ft_lag_s=0.02),
        SensorConfig(quat_std_rad=0.01),
        SensorConfig(joint_vel_std_rad_s=0.1, imu_lag_s=0.004, base_vel_lag_s=0.01),
    ],
)
def test_sensor_model_matches_the_plain_code(config):
    fast, plain = SensorModel(config, 0.001), PlainSensorModel(config, 0.001)
    rng_data = np.random.default_rng(2)
    r1, r2 = np.random.default_rng(3), np.random.default_rng(3)
    raw = rng_data.normal(size=OBS_DIM)
    raw[:4] /= np.linalg.norm(raw[:4])
    fast.reset(raw)
    plain.reset(raw)
    o1, o2 = np.zeros(OBS_DIM), np.zeros(OBS_DIM)
    for _ in range(300):
        raw = raw + rng_data.normal(size=OBS_DIM) * 0.01
        fast.apply(raw, r1, o1)
        plain.apply(raw, r2, o2)
        assert _same(o1, o2)
    assert r1.bit_generator.state == r2.bit_generator.state


# --------------------------------------------------------------------------- the env


@pytest.mark.parametrize(
    ("scenario", "seed", "controller"),
    [
        ("push_walk", 0, "hold"),
        ("rocking", 1, "hold"),
        ("stairs", 2, "hold"),
        ("flat_walk", 0, "wbc"),
    ],
)
def test_step_info_and_metrics_match_the_plain_computation(scenario, seed, controller, hold_pd):
    """Standing (a PD hold, then shaken) or walking (WBCPolicy: single/double support)."""
    env = BipedWBCEnv(scenario=scenario)
    obs, _ = env.reset(seed=seed)
    hold = hold_pd(env)
    plain = PlainMetrics(env)
    rng = np.random.default_rng(seed)
    d = env.data
    if controller == "wbc":
        from biped_gym.controllers import WBCPolicy

        policy = WBCPolicy()
    n = 700 if controller == "hold" else 1500
    for k in range(n):
        if controller == "hold":
            a = hold() + (0.4 if k > 300 else 0.05) * rng.uniform(-1.0, 1.0, 12)
        else:
            a = policy.predict(obs, None, np.array([k == 0]))[0]
        obs, r, term, trunc, info = env.step(a)
        ac = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
        mask = plain.update(ac, info)
        rpy = rpy_from_matrix(d.xmat[env._waist].reshape(3, 3))
        assert _same(info["base_rpy"], rpy)
        pos = tuple(d.site_xpos[s] for s in plain.sites)
        rot = tuple(d.site_xmat[s].reshape(3, 3) for s in plain.sites)
        for key, side in (("zmp", ""), ("zmp_true", "_true")):
            w = (info[f"foot_wrench_right{side}"], info[f"foot_wrench_left{side}"])
            assert _same(info[key], zmp_world(w, pos, rot)[0]), key
        assert _same(info["foot_wrench_right"], obs[obs_slice("ft_right")])
        assert _same(info["cop_right"], cop_in_sole(info["foot_wrench_right"]))
        assert _same(info["cop_left"], cop_in_sole(info["foot_wrench_left"]))
        assert _same(info["reward_ctrl"], -0.1 * float(np.mean(ac * ac)))
        assert _same(info["reward_tilt"], -1.0 * float(rpy[0] ** 2 + rpy[1] ** 2))
        assert info["foot_contact"].tolist() == [bool(mask[:4].any()), bool(mask[4:].any())]
        assert _same(r, sum(v for key, v in info.items() if key.startswith("reward_")))
        if term or trunc:
            break
    em = info["episode_metrics"] if (term or trunc) else env._episode_metrics(None)

    def fin(x: float) -> float:
        return x if math.isfinite(x) else math.nan

    assert _same(em["min_zmp_margin_m"], fin(plain.margin[0]))
    assert _same(em["min_zmp_margin_true_m"], fin(plain.margin[1]))
    assert _same([em["foot_slip_m"]["right"], em["foot_slip_m"]["left"]], plain.slip)
    assert _same(em["energy_j"], plain.energy)
    assert plain.slip[0] > 0.0 and math.isfinite(plain.margin[0])


def test_pickled_env_keeps_its_views(hold_pd):
    """Cached data views and buffer views are rebuilt on unpickling (same trajectory)."""
    import pickle

    env = BipedWBCEnv(scenario="push_walk")
    env.reset(seed=4)
    hold = hold_pd(env)
    for _ in range(10):
        env.step(hold())
    clone = pickle.loads(pickle.dumps(env))
    hold2 = hold_pd(clone)
    for _ in range(20):
        o1, r1, _, _, i1 = env.step(hold())
        o2, r2, _, _, i2 = clone.step(hold2())
        assert _same(o1, o2) and _same(r1, r2) and _same(i1["zmp"], i2["zmp"])
    mujoco.mj_forward(clone.model, clone.data)
    assert np.shares_memory(clone._v["qpos"], clone.data.qpos)


def test_instability_check_matches_the_plain_rule():
    """``_is_unstable`` == warning counters moved, or not (finite sum(qpos) and max|qvel| < 1e3)."""
    from biped_gym.envs.biped_env import MAX_SANE_VELOCITY

    env = BipedWBCEnv()
    env.reset(seed=0)
    d = env.data
    q0, v0 = d.qpos.copy(), d.qvel.copy()

    def plain() -> bool:
        vmax = float(np.max(np.abs(d.qvel)))
        return not (math.isfinite(float(np.sum(d.qpos))) and vmax < MAX_SANE_VELOCITY)

    cases = [
        ("qvel", 7, 999.999),
        ("qvel", 7, -1000.0),
        ("qvel", 3, 1000.0),
        ("qvel", 0, np.nan),
        ("qvel", 0, np.inf),
        ("qvel", slice(None), 600.0),  # sum of squares large, every entry below the limit
        ("qpos", 9, 1e200),  # huge but finite sum
        ("qpos", slice(7, 19), 1e308),  # the sum overflows
        ("qpos", 8, np.nan),
        ("qpos", 8, -np.inf),
    ]
    for field, idx, val in cases:
        d.qpos[:], d.qvel[:] = q0, v0
        getattr(d, field)[idx] = val
        with np.errstate(over="ignore", invalid="ignore"):
            assert env._is_unstable() == plain(), (field, idx, val)
    d.qpos[:], d.qvel[:] = q0, v0
    assert not env._is_unstable()
