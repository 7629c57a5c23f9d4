"""WBCController as a pipeline of stages: the order, what the reference stage writes, and
a replaced planner stage (the hook of a reactive stepping planner)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import biped_gym  # noqa: F401
from biped_gym.controllers import WBCPolicy
from biped_gym.controllers.planner import GaitPlanner

STAND = {"duration_s": 0.3, "command": {"speed_kmh": 0.0, "n_steps": 0}}


def _first_ticks(policy: WBCPolicy, n: int):
    env = gym.make("BipedWBC-v0", scenario=STAND)
    obs, _ = env.reset(seed=0)
    for _ in range(n):
        act, _ = policy.predict(obs)
        obs, *_ = env.step(act)
    env.close()
    return policy.controllers[0]


def test_reference_stage_writes_the_plan_sample_on_the_ground():
    ctrl = _first_ticks(WBCPolicy(), 5)
    plan, ref, k = ctrl.plan, ctrl.ref, ctrl.n_ticks - 1
    g = ctrl.reference.ground
    assert abs(g) < 0.05  # the soles' height at the start
    np.testing.assert_allclose(ref.foot_pos[:, :2], plan.foot_pos[k, :, :2], atol=0, rtol=0)
    np.testing.assert_allclose(ref.foot_pos[:, 2], plan.foot_pos[k, :, 2] + g, atol=1e-12)
    assert ref.com_pos[2] == plan.com_pos[k, 2] + g  # the MPC offsets only x, y
    np.testing.assert_array_equal(ref.contact, ctrl.reference.contact)
    np.testing.assert_allclose(ref.force_z, plan.force_ref_z[k] * ref.contact)


def test_a_replaced_planner_stage_is_followed():
    """A planner with its own gait rule (here a fixed swing window) drops in for GaitPlanner."""

    class MyPlanner(GaitPlanner):
        def swing_window(self, speed, period, ds):
            return (0.2, 0.8)

    from biped_gym.controllers.controller import WBCController

    pol = WBCPolicy()
    pol._controller(0)
    pol.controllers[0] = WBCController(pol.config, planner=MyPlanner(pol.config))
    ctrl = _first_ticks(pol, 3)
    assert isinstance(ctrl.planner, MyPlanner) and ctrl.planner.window == (0.2, 0.8)
    assert ctrl.plan is ctrl.planner.plan and ctrl.plan.params.swing_xy_window == (0.2, 0.8)
    assert ctrl.n_ticks == 3 and bool(ctrl.diag["qp_ok"][:3].all())


def test_no_kernel_has_the_leaky_argument_count():
    """No compiled kernel of the stages or the env hits Numba 0.68's leak at exactly
    LEAKY_ARG_COUNT positional arguments (the stage kernels take bundles; the env's still
    take long lists: step_info 19)."""
    import inspect

    from biped_gym._jit import LEAKY_ARG_COUNT
    from biped_gym.controllers import adaptations, diagnostics, reference, zmp_stage
    from biped_gym.envs import _kernels, metrics, sensors

    mods = (adaptations, diagnostics, reference, zmp_stage, _kernels, metrics, sensors)
    counts = {
        f"{mod.__name__}.{name}": len(inspect.signature(obj.py_func).parameters)
        for mod in mods
        for name, obj in vars(mod).items()
        if hasattr(obj, "py_func") and obj.py_func.__module__ == mod.__name__
    }
    assert len(counts) == 18, counts
    assert not {n: c for n, c in counts.items() if c == LEAKY_ARG_COUNT}


def test_follow_feet_moves_the_zmp_by_the_force_weighted_landing_offsets():
    from biped_gym.controllers.zmp_stage import follow_feet

    plan_feet = np.array([[0.2, -0.08, 0.0], [0.0, 0.08, 0.0]])
    soles = plan_feet + np.array([[-0.10, -0.02, 0.0], [0.02, 0.0, 0.0]])
    out = np.zeros((3, 2))
    zr, lo, hi = np.array([0.15, -0.04]), np.array([0.1, -0.12]), np.array([0.3, 0.0])
    follow_feet(zr, lo, hi, np.array([300.0, 100.0]), plan_feet, soles, out)
    o = 0.75 * (soles[0, :2] - plan_feet[0, :2]) + 0.25 * (soles[1, :2] - plan_feet[1, :2])
    np.testing.assert_allclose(out, [zr + o, lo + o, hi + o], atol=1e-15)
    follow_feet(zr, lo, hi, np.array([0.0, 400.0]), plan_feet, soles, out)  # left stance
    np.testing.assert_allclose(out[0], zr + [0.02, 0.0], atol=1e-15)


def test_the_stepping_controllers_cop_reference_stays_on_a_foot_landed_off_its_foothold():
    """With stepping on, the desired CoP on each sole is where the plan has the ZMP relative
    to that foot, wherever the feet stand; the paper's controller takes the plan's world
    ZMP, so the same offset of the soles moves its desired CoP on them."""
    cops = {}
    for stepping in (False, True):
        ctrl = _first_ticks(WBCPolicy({"footstep_adjustment": stepping}), 5)
        k, est = ctrl.n_ticks - 1, ctrl.est
        args = (k, ctrl.plan, est, ctrl.uneven_cop.cop_box, ctrl.diag["mpc_dx"])
        ctrl.zmp.step(*args)
        before = ctrl.ref.cop.copy()
        est.sole_pos[:, 0] -= 0.03  # both soles 3 cm behind their footholds
        ctrl.zmp.step(*args)
        est.sole_pos[:, 0] += 0.03
        cops[stepping] = (before, ctrl.ref.cop.copy())
    np.testing.assert_allclose(cops[True][1], cops[True][0], atol=1e-12)
    np.testing.assert_allclose(cops[False][1][:, 0], cops[False][0][:, 0] + 0.03, atol=1e-12)
