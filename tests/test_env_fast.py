"""The env's compiled hot path against independent oracles.

``BipedWBCEnv.step`` computes its info, reward and metrics in one compiled kernel. These
tests check its values on MuJoCo's state by what they mean: the base rotation rebuilt
from roll, pitch and yaw, zero horizontal moment of the summed wrenches about the ZMP
and of each sole wrench about its CoP, the support margins against scipy's convex hull
(Qhull), energy and foot slip recomputed from MuJoCo, sums against numpy; the sensor
model against its straightforward version, bit for bit.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from biped_gym import robot
from biped_gym.envs import terrain as terrain_mod
from biped_gym.envs.biped_env import BipedWBCEnv
from biped_gym.envs.metrics import FZ_MIN_N, convex_hull, sum12, support_margin
from biped_gym.envs.observation import OBS_DIM, obs_slice
from biped_gym.envs.sensors import PAPER_SENSORS, SensorConfig, SensorModel, _quat_exp, _quat_mul

# --------------------------------------------------------------------------- plain references


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    e = b - a
    den = float(e @ e)
    t = 0.0 if den == 0.0 else float(np.clip((p - a) @ e / den, 0.0, 1.0))
    return float(np.linalg.norm(p - a - t * e))


def _oracle_margin(point, pts) -> float:
    """Signed distance of ``point`` to the convex hull of ``pts`` from Qhull (scipy):
    positive inside; a point or a segment (fewer than three non-collinear points) has no
    interior."""
    from scipy.spatial import ConvexHull, QhullError

    p = np.asarray(point, dtype=float)
    u = np.unique(np.asarray(pts, dtype=float), axis=0)
    try:
        h = ConvexHull(u)
    except (QhullError, ValueError):  # degenerate: the lexicographic extremes
        order = np.lexsort(u.T[::-1])
        a, b = u[order[0]], u[order[-1]]
        return -_seg_dist(p, a, b)
    v = u[h.vertices]
    d = min(_seg_dist(p, v[i], v[(i + 1) % len(v)]) for i in range(len(v)))
    inside = bool(np.all(h.equations[:, :2] @ p + h.equations[:, 2] <= 0.0))
    return d if inside else -d


def _hull_oracle(pts) -> set[tuple[float, float]] | None:
    """Qhull's hull vertices, None for fewer than three non-collinear points."""
    from scipy.spatial import ConvexHull, QhullError

    u = np.unique(np.asarray(pts, dtype=float), axis=0)
    try:
        h = ConvexHull(u)
    except (QhullError, ValueError):
        return None
    return {(float(x), float(y)) for x, y in u[h.vertices]}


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
            pts = d.geom_xpos[[self.spheres[s] for s, _ in pairs], :2]
            for k, key in enumerate(("zmp", "zmp_true")):
                if math.isfinite(info[key][0]):
                    self.margin[k] = min(self.margin[k], _oracle_margin(info[key], pts))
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


def _rot_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr, cp, sp, cy, sy = (f(x) for x in (roll, pitch, yaw) for f in (math.cos, math.sin))
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def _same(a, b) -> bool:
    """Bit-for-bit equality of floats or float arrays (NaN equal to NaN)."""
    return np.asarray(a, dtype=float).tobytes() == np.asarray(b, dtype=float).tobytes()


# --------------------------------------------------------------------------- helper functions


def test_hull_and_margin_match_qhull():
    rng = np.random.default_rng(0)
    for trial in range(3000):
        n = int(rng.integers(1, 9))
        pts = rng.normal(size=(n, 2)) * 0.1
        if trial % 5 == 0:  # duplicates and collinear points
            pts[n // 2 :] = pts[0] + np.outer(rng.integers(0, 3, n - n // 2), [0.01, 0.02])
        hull = convex_hull(pts)
        ref = _hull_oracle(pts)
        if ref is not None and trial % 5:
            assert set(hull) == ref and len(hull) == len(ref)
            hx, hy = np.array(hull).T
            assert np.dot(hx, np.roll(hy, -1)) - np.dot(hy, np.roll(hx, -1)) > 0.0  # ccw
        for px, py in rng.normal(size=(4, 2)) * 0.15:
            m = support_margin(np.array([px, py]), pts)
            assert abs(m - _oracle_margin([px, py], pts)) < 1e-12, (pts, px, py)
            assert support_margin(np.array([px, py]), hull) == m
    assert math.isnan(support_margin(np.array([math.nan, 0.0]), pts))
    assert math.isnan(support_margin(np.zeros(2), []))


def test_sum12_is_numpys_sum():
    rng = np.random.default_rng(5)
    for _ in range(20000):
        x = rng.uniform(-1.0, 1.0, 12) * 10.0 ** rng.integers(-8, 9, 12)
        for v in (x, x * x, np.abs(x)):
            assert _same(sum12(*v.tolist()), float(np.sum(v)))
            assert _same(sum12(*v.tolist()) / 12, float(np.mean(v)))


def _zmp_moment(z, wrenches, pos, rot) -> tuple[float, float, float]:
    """Total normal force, and the largest horizontal moment of the summed world wrenches
    about the ZMP ``z`` at the force-weighted sole height (zero for the true ZMP)."""
    f_tot, m_tot, wz = np.zeros(3), np.zeros(3), 0.0
    for w, p, r in zip(wrenches, pos, rot, strict=True):
        f = r @ w[:3]
        f_tot += f
        m_tot += r @ w[3:] + np.cross(p, f)
        wz += max(f[2], 0.0) * p[2]
    if not f_tot[2] >= FZ_MIN_N:
        return f_tot[2], math.nan, 0.0
    at = np.array([z[0], z[1], wz / f_tot[2]])
    m = m_tot - np.cross(at, f_tot)
    return f_tot[2], float(np.abs(m[:2]).max()), float(np.abs(m_tot).max())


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
        rpy = info["base_rpy"]
        assert np.abs(_rot_zyx(*rpy) - d.xmat[env._waist].reshape(3, 3)).max() < 1e-12
        pos = tuple(d.site_xpos[s] for s in plain.sites)
        rot = tuple(d.site_xmat[s].reshape(3, 3) for s in plain.sites)
        for key, side in (("zmp", ""), ("zmp_true", "_true")):
            w = (info[f"foot_wrench_right{side}"], info[f"foot_wrench_left{side}"])
            fz, m_at, m_scale = _zmp_moment(info[key], w, pos, rot)
            if math.isnan(m_at):
                assert np.all(np.isnan(info[key])), key
            else:
                assert m_at <= 1e-12 * max(1.0, m_scale), (key, m_at)
        assert _same(info["foot_wrench_right"], obs[obs_slice("ft_right")])
        for side in ("right", "left"):
            w, cop = info[f"foot_wrench_{side}"], info[f"cop_{side}"]
            if not w[2] >= FZ_MIN_N:
                assert np.all(np.isnan(cop))
                continue
            # the sole wrench has no moment about x, y at its CoP (sole frame, z = 0)
            m_cop = w[3:] - np.cross([cop[0], cop[1], 0.0], w[:3])
            assert np.abs(m_cop[:2]).max() <= 1e-12 * max(1.0, float(np.abs(w).max()))
        assert _same(info["reward_ctrl"], -0.1 * float(np.mean(ac * ac)))
        assert _same(info["reward_tilt"], -1.0 * float(rpy[0] ** 2 + rpy[1] ** 2))
        assert info["foot_contact"].tolist() == [bool(mask[:4].any()), bool(mask[4:].any())]
        assert _same(r, sum(v for key, v in info.items() if key.startswith("reward_")))
        if term or trunc:
            break
    em = info["episode_metrics"] if (term or trunc) else env._episode_metrics(None)

    def fin(x: float) -> float:
        return x if math.isfinite(x) else math.nan

    for key, k in (("min_zmp_margin_m", 0), ("min_zmp_margin_true_m", 1)):
        assert abs(em[key] - fin(plain.margin[k])) < 1e-12, key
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
