"""WalkingMonitor: each termination reason is detected, latched, and absent in a nominal stance."""

from __future__ import annotations

import numpy as np
import pytest

from leglab.systems.controllers.inverse_dynamics_qp import STATUS_COM_UNACHIEVED, STATUS_OK, STATUS_SOLVER_FAILED
from leglab.systems.estimators.walking_monitor import (FALL, FEET_COLLISION, ID_INFEASIBLE, MPC_FAILURE, NONE,
                                                       PLAN_FINISHED, REASON_NAMES, WalkingMonitor,
                                                       WalkingMonitorConfig, rectangle_gap, sole_corners)

STANCE_FEET = [0.01, 0.118, 0.0, 0.0, 0.01, -0.118, 0.0, 0.0]


def _context(monitor, com=(0.0, 0.0, 0.70, 0, 0, 0), feet=STANCE_FEET, up=(0, 0, 1), mpc=None, id_status=None,
             finished=None):
    ctx = monitor.CreateDefaultContext()
    monitor.get_com_input_port().FixValue(ctx, np.asarray(com, float))
    monitor.get_feet_poses_input_port().FixValue(ctx, np.asarray(feet, float))
    monitor.get_torso_up_input_port().FixValue(ctx, np.asarray(up, float))
    if mpc is not None:
        monitor.get_mpc_status_input_port().FixValue(ctx, [mpc])
    if id_status is not None:
        monitor.get_id_status_input_port().FixValue(ctx, [id_status])
    if finished is not None:
        monitor.get_plan_finished_input_port().FixValue(ctx, [finished])
    return ctx


def _tick(monitor, ctx, n=1):
    for _ in range(n):
        state = monitor.AllocateDiscreteVariables()
        monitor.CalcForcedDiscreteVariableUpdate(ctx, state)
        ctx.SetDiscreteState(state)
    return int(monitor.get_termination_reason_output_port().Eval(ctx)[0])


def test_nominal_stance_is_none():
    m = WalkingMonitor()
    assert _tick(m, _context(m, mpc=0.0, id_status=STATUS_OK, finished=0.0), 5) == NONE


@pytest.mark.parametrize("kwargs, reason", [
    (dict(com=(0.0, 0.0, 0.3, 0, 0, 0)), FALL),
    (dict(up=(np.sin(1.0), 0.0, np.cos(1.0))), FALL),
    (dict(feet=[0.0, 0.03, 0.0, 0.0, 0.0, -0.03, 0.01, 0.0]), FEET_COLLISION),
    (dict(mpc=5.0), MPC_FAILURE),
    (dict(id_status=STATUS_SOLVER_FAILED), ID_INFEASIBLE),
    (dict(finished=1.0), PLAN_FINISHED),
])
def test_each_reason(kwargs, reason):
    m = WalkingMonitor()
    assert _tick(m, _context(m, **kwargs)) == reason
    assert REASON_NAMES[reason] != "none"


def test_feet_apart_in_height_do_not_collide():
    m = WalkingMonitor()
    feet = [0.0, 0.03, 0.0, 0.0, 0.0, -0.03, 0.10, 0.0]  # swing sole 10 cm above: stepping over is fine
    assert _tick(m, _context(m, feet=feet)) == NONE


def test_unachieved_com_must_persist():
    m = WalkingMonitor(WalkingMonitorConfig(period_sec=0.01, id_unachieved_duration=0.05))
    ctx = _context(m, id_status=STATUS_COM_UNACHIEVED)
    assert _tick(m, ctx, 3) == NONE
    assert _tick(m, ctx, 5) == ID_INFEASIBLE


def test_reason_is_latched():
    m = WalkingMonitor()
    ctx = _context(m, com=(0.0, 0.0, 0.3, 0, 0, 0))
    assert _tick(m, ctx) == FALL
    m.get_com_input_port().FixValue(ctx, np.array([0.0, 0.0, 0.7, 0, 0, 0]))
    assert _tick(m, ctx) == FALL


def test_rectangle_gap():
    a = sole_corners(np.array([0.0, 0.0, 0.0, 0.0]), 0.1, 0.03)
    b = sole_corners(np.array([0.0, 0.1, 0.0, 0.0]), 0.1, 0.03)
    assert rectangle_gap(a, b) == pytest.approx(0.04)
    c = sole_corners(np.array([0.0, 0.05, 0.0, np.pi / 2]), 0.1, 0.03)
    assert rectangle_gap(a, c) < 0


def test_mpc_failure_may_be_required_to_persist():
    m = WalkingMonitor(WalkingMonitorConfig(period_sec=0.01, mpc_failure_duration=0.03))
    ctx = _context(m, mpc=3.0)
    assert _tick(m, ctx, 2) == NONE
    m.get_mpc_status_input_port().FixValue(ctx, [0.0])  # recovered: the count restarts
    assert _tick(m, ctx, 1) == NONE
    m.get_mpc_status_input_port().FixValue(ctx, [3.0])
    assert _tick(m, ctx, 3) == NONE
    assert _tick(m, ctx, 1) == MPC_FAILURE
    m2 = WalkingMonitor()
    assert _tick(m2, _context(m2, mpc=2.0)) == NONE  # max iterations is not a failure


@pytest.mark.parametrize("com, feet, stands", [
    ((0.0, 0.0, 0.70, 0.0, 0.0, 0.0), STANCE_FEET, True),
    ((0.0, 0.0, 0.70, 0.2, 0.0, 0.0), STANCE_FEET, False),  # still moving
    ((0.0, 0.0, 0.70, 0.0, 0.0, 0.0), STANCE_FEET[:6] + [0.05, 0.0], False),  # a foot in the air
])
def test_plan_finished_only_when_the_robot_stands(com, feet, stands):
    m = WalkingMonitor()
    assert _tick(m, _context(m, com=com, feet=feet, finished=1.0)) == (PLAN_FINISHED if stands else NONE)


def test_far_apart_feet_skip_the_collision_test_without_changing_the_answer():
    m = WalkingMonitor()
    c = m.config
    reach = 2.0 * np.hypot(c.sole_half_length, c.sole_half_width) + c.feet_margin
    for dy in (reach - 1e-3, reach + 1e-3, 0.05):
        feet = np.array([0.0, dy / 2, 0.0, 0.3, 0.0, -dy / 2, 0.0, -0.3])
        gap = rectangle_gap(*(sole_corners(f, c.sole_half_length, c.sole_half_width) for f in feet.reshape(2, 4)))
        expected = FEET_COLLISION if gap < c.feet_margin else NONE
        assert _tick(m, _context(m, feet=feet)) == expected


def test_a_non_finite_state_is_a_sim_failure_not_a_fall():
    from leglab.systems.estimators.walking_monitor import SIM_FAILURE

    for kwargs in (dict(com=(0.0, 0.0, float("nan"), 0, 0, 0)), dict(up=(0.0, float("inf"), 1.0))):
        m = WalkingMonitor()
        assert _tick(m, _context(m, **kwargs)) == SIM_FAILURE
