"""The controller's adaptation stages (``controllers/adaptations.py``), each on its own:
yielding base task, uneven-ground CoP range, ankle settle; and the touch-down rules'
named parameters. Stubs stand in for the QP and the estimator (no simulation)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from biped_gym import robot
from biped_gym.controllers.adaptations import (
    COP_BOX_MARGIN_M,
    AnkleSettle,
    BaseRelax,
    UnevenCop,
    ramp,
    schedule_fraction,
)
from biped_gym.controllers.config import (
    AnkleSettleConfig,
    BaseRelaxConfig,
    UnevenCopConfig,
    WbcGains,
)
from biped_gym.controllers.reference import (
    PAR_LEN,
    PAR_TD,
    RefOut,
    RefPlan,
    RefSensed,
    RefState,
    touchdown_logic,
)

DT = 0.001


class StubQP:
    """The WholeBodyQP setters the adaptations use, recording what they were given."""

    def __init__(self) -> None:
        self._base = np.r_[1.5, 10.0, 50.0, 50.0, 6.32, 14.14, 14.14]
        self.cop = (robot.SOLE_X_MIN + 0.01, robot.SOLE_X_MAX - 0.01)
        self.tau_max = np.arange(1.0, 13.0)
        self.torque_limits = self.tau_max.copy()

    def base_gains(self) -> np.ndarray:
        return self._base.copy()

    def set_base_gains(self, values: np.ndarray) -> None:
        self._base[:] = values

    def cop_x_range(self) -> tuple[float, float]:
        return (robot.SOLE_X_MIN + 0.01, robot.SOLE_X_MAX - 0.01)

    def set_cop_x(self, xmin: float, xmax: float) -> None:
        self.cop = (xmin, xmax)

    def set_torque_limits(self, values: np.ndarray) -> None:
        self.torque_limits = values.copy()


def _est(tilt_deg: float = 0.0, rate_dps: float = 0.0, dz: float = 0.0, force: float = 300.0):
    a = math.radians(tilt_deg)
    base_rot = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(a), -math.sin(a)],
                         [0.0, math.sin(a), math.cos(a)]])  # fmt: skip
    v = np.zeros(18)
    v[3] = math.radians(rate_dps)
    wrench = np.zeros((2, 6))
    wrench[:, 2] = force
    sole_pos = np.array([[0.0, -0.08, 0.0], [0.0, 0.08, dz]])
    return SimpleNamespace(base_rot=base_rot, v=v, wrench=wrench, sole_pos=sole_pos,
                           sole_rot=np.tile(np.eye(3), (2, 1, 1)))  # fmt: skip


def test_ramp_and_schedule_fraction():
    assert ramp(0.0, True, 0.01, 0.5, DT) == pytest.approx(0.1)
    assert ramp(1.0, False, 0.01, 0.5, DT) == pytest.approx(1.0 - DT / 0.5)
    assert ramp(0.0, True, 0.0, 0.0, DT) == 1.0  # at least one tick
    assert schedule_fraction((0.6, 1.2), 0.4) == 0.0
    assert schedule_fraction((0.6, 1.2), 0.9) == pytest.approx(0.5)
    assert schedule_fraction((0.6, 1.2), 2.0) == 1.0


def test_base_relax_yields_to_a_tilt_and_returns():
    qp, cfg = StubQP(), BaseRelaxConfig()
    stage = BaseRelax(cfg, qp, DT)
    stiff, table2 = qp.base_gains(), WbcGains()
    soft = np.r_[table2.w_base, table2.kp_base, table2.kd_base]
    stage.reset(table2)
    assert stage.enabled and stage.s == 0.0
    t = 0.0
    for _ in range(100):  # calm: nothing changes
        stage.step(t, _est(tilt_deg=0.5))
        t += DT
    np.testing.assert_array_equal(qp.base_gains(), stiff)
    for _ in range(10):  # tilted past 1 deg: relaxed within attack_s
        stage.step(t, _est(tilt_deg=2.0))
        t += DT
    np.testing.assert_allclose(qp.base_gains(), soft, atol=1e-12)
    assert stage.n_events == 1
    n_hold = int(cfg.hold_s / DT) + int(cfg.return_s / DT) + 5
    for _ in range(n_hold):
        stage.step(t, _est())
        t += DT
    assert stage.s == 0.0
    np.testing.assert_allclose(qp.base_gains(), stiff, atol=1e-12)
    stage.step(t, _est(rate_dps=10.0))  # a roll rate alone relaxes it too
    assert stage.s > 0.0 and stage.n_events == 2


def test_base_relax_is_off_without_a_tilt_or_a_difference():
    qp = StubQP()
    off = BaseRelax(BaseRelaxConfig(tilt_deg=None), qp, DT)
    off.reset(WbcGains())
    assert not off.enabled
    same = BaseRelax(BaseRelaxConfig(), qp, DT)
    w, kp, kd = 1.5, np.array([10.0, 50.0, 50.0]), np.array([6.32, 14.14, 14.14])
    same.reset(WbcGains(w_base=w, kp_base=kp, kd_base=kd))
    assert not same.enabled


def test_uneven_cop_narrows_while_the_soles_disagree():
    qp, cfg = StubQP(), UnevenCopConfig()
    stage = UnevenCop(cfg, qp, DT, 60.0, (0.6, 1.2))
    stage.reset(0.4)
    full = qp.cop_x_range()
    assert stage.enabled and qp.cop == full
    m = COP_BOX_MARGIN_M
    np.testing.assert_allclose(
        stage.cop_box,
        [robot.SOLE_X_MIN + m, robot.SOLE_X_MAX - m, -robot.SOLE_Y_HALF + m, robot.SOLE_Y_HALF - m],
    )
    t = 0.0
    stage.step(t, _est(dz=0.01), 0.0)  # 1 cm apart: even
    assert stage.s == 0.0
    for _ in range(25):  # a 4 cm step: narrowed over blend_s
        stage.step(t, _est(dz=0.04), 0.0)
        t += DT
    assert stage.s == 1.0 and stage.n_events == 1
    assert qp.cop == pytest.approx(cfg.cop_x_m)
    assert stage.cop_box[0] == pytest.approx(cfg.cop_x_m[0])
    assert stage.cop_box[1] == pytest.approx(cfg.cop_x_m[1])
    for _ in range(int(cfg.hold_s / DT) + 30):  # held, then released
        stage.step(t, _est(), 0.0)
        t += DT
    assert stage.s == 0.0 and qp.cop == pytest.approx(full)


def test_uneven_cop_waits_while_the_base_task_yields_and_is_off_when_fast():
    qp = StubQP()
    stage = UnevenCop(UnevenCopConfig(), qp, DT, 60.0, (0.6, 1.2))
    stage.reset(0.4)
    stage.step(0.0, _est(dz=0.04), 0.5)  # a push tips the feet: not uneven ground
    assert stage.s == 0.0 and stage.n_events == 0
    calm_off = UnevenCop(UnevenCopConfig(calm_only=False), qp, DT, 60.0, (0.6, 1.2))
    calm_off.reset(0.4)
    calm_off.step(0.0, _est(dz=0.04), 0.5)
    assert calm_off.s > 0.0
    stage.reset(1.5)  # faster than the schedule: the narrowed range is the full one
    assert not stage.enabled
    off = UnevenCop(UnevenCopConfig(cop_x_m=None), qp, DT, 60.0, (0.6, 1.2))
    off.reset(0.4)
    assert not off.enabled


def test_ankle_settle_bounds_the_ankles_after_a_touch_down():
    qp, cfg = StubQP(), AnkleSettleConfig()
    stage = AnkleSettle(cfg, qp)
    stage.reset()
    np.testing.assert_array_equal(qp.torque_limits, qp.tau_max)
    on, off = np.array([1.0, 1.0]), np.array([1.0, 0.0])
    stage.step(0.0, on)  # both feet were down from the start: no bound
    np.testing.assert_array_equal(qp.torque_limits, qp.tau_max)
    stage.step(0.1, off)  # left foot lifts off
    stage.step(0.2, on)  # ... and touches down
    lim = qp.torque_limits
    np.testing.assert_allclose(lim[[8, 9]], cfg.torque_frac * qp.tau_max[[8, 9]])
    others = [j for j in range(12) if j not in (8, 9)]
    np.testing.assert_array_equal(lim[others], qp.tau_max[others])
    stage.step(0.2 + cfg.free_s + 1e-6, on)  # restored after free_s
    np.testing.assert_array_equal(qp.torque_limits, qp.tau_max)
    assert not AnkleSettle(AnkleSettleConfig(free_s=0.0), qp).enabled


def test_late_touchdown_waits_the_configured_time():
    """A planned contact without force: the foot descends for ``late_wait_s`` (par[4]),
    then the wait restarts; ``late_force_frac`` (par[5]) sets what counts as no force
    (touchdown_logic's ``par[PAR_TD : PAR_TD + 6]``)."""
    n = 10
    plan_contact = np.ones((n, 2), dtype=bool)
    swing_s = np.full(n, -1.0)
    swing_s[0] = 0.9  # the previous sample was a swing
    wrench = np.zeros((2, 6))
    wrench[:, 2] = 10.0  # < 0.3 * 60 N: late
    ramp_w = np.ones((n, 2))
    force_ref = np.full((n, 2), 200.0)

    def run(td_par, ts):
        z = np.zeros
        plan = RefPlan(*(z((n, 3)),) * 3, *(z((n, 2, 3)),) * 3, plan_contact, swing_s, ramp_w,
                       force_ref, z((n, 3, 2)))  # fmt: skip
        sensed = RefSensed(wrench, z((2, 3)), z((2, 3, 3)))
        par = np.zeros(PAR_LEN)
        par[PAR_TD : PAR_TD + 6] = td_par
        late = np.full(2, np.nan)
        tick = np.array([1.0, 0.0, 0.0])  # plan sample 1
        out = []
        for t in ts:
            tick[1] = t
            contact = np.array([0.5, 1.0])
            pos, vel, acc = np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3))
            st = RefState(contact, z(2), z(2, bool), z((2, 3)), z(2), late)
            ref = RefOut(z(3), z(3), z(3), pos, vel, acc, z(2), z(2), z(2), z(2), z(2))
            touchdown_logic(tick, par, plan, sensed, st, ref)
            out.append((pos[0, 2], contact[0], late[0]))
        return out

    par = np.array([0.7, 60.0, 0.01, 0.3, 0.3, 0.3])
    res = run(par, [0.0, 0.2, 0.31])
    assert res[1][0] == pytest.approx(-0.3 * 0.2) and res[1][1] == 0.0
    assert math.isnan(res[2][2])  # waited past 0.3 s: restarts
    res = run(np.array([0.7, 60.0, 0.01, 0.3, 0.1, 0.3]), [0.0, 0.15])
    assert math.isnan(res[1][2])  # a 0.1 s wait ends sooner
    res = run(np.array([0.7, 60.0, 0.01, 0.3, 0.3, 0.1]), [0.0, 0.2])
    assert res[1][1] == 0.5 and res[1][0] == 0.0  # 10 N > 0.1 * 60 N: not late
