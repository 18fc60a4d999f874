"""Swing-foot trajectory: endpoints, zero end velocities, apex height, stance foot fixed, derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from leglab.systems.planners.footstep_plan import LEFT, RIGHT
from leglab.systems.planners.footstep_planner import FootstepPlannerConfig, plan_footsteps
from leglab.systems.planners.swing_foot_trajectory import SwingFootConfig, SwingFootTrajectory, foot_references


@pytest.fixture
def plan():
    return plan_footsteps(FootstepPlannerConfig(velocity_segments=[[5.0, 0.2, 0.05, 0.3]]))


@pytest.mark.parametrize("horizontal,height", [("quintic", "sextic"), ("cubic", "quartic")])
def test_swing_endpoints_apex_and_derivatives(plan, horizontal, height):
    cfg = SwingFootConfig(step_height=0.07, horizontal_profile=horizontal, height_profile=height)
    for s in (1, 2, 3):
        ts = plan.step_start_time(s)
        T = plan.ss_duration
        swing = int(plan.feet[s - 1])
        a, b = plan.footsteps[s - 1], plan.footsteps[s + 1]
        start = foot_references(plan, ts + 1e-9, cfg)[swing]
        end = foot_references(plan, ts + T - 1e-9, cfg)[swing]
        np.testing.assert_allclose(start[0][[0, 1, 2, 5]], a, atol=1e-6)
        np.testing.assert_allclose(end[0][[0, 1, 2]], b[:3], atol=1e-6)
        assert abs(np.angle(np.exp(1j * (end[0][5] - b[3])))) < 1e-6
        np.testing.assert_allclose(start[1], 0, atol=1e-6)
        np.testing.assert_allclose(end[1], 0, atol=1e-6)
        assert start[3] is False and end[3] is False
        mid = foot_references(plan, ts + 0.5 * T, cfg)[swing]
        assert mid[0][2] == pytest.approx(0.07, abs=1e-9)
        zs = [foot_references(plan, ts + f * T, cfg)[swing][0][2] for f in np.linspace(0.01, 0.99, 50)]
        assert max(zs) <= 0.07 + 1e-9 and min(zs) > 0
        # stance foot fixed on F_s
        stance = foot_references(plan, ts + 0.3 * T, cfg)[int(plan.feet[s])]
        np.testing.assert_allclose(stance[0][[0, 1, 2, 5]], plan.footsteps[s])
        assert stance[3] is True and not np.any(stance[1])
        # velocity and acceleration are the time derivatives of the pose
        t, h = ts + 0.37 * T, 1e-5
        p0, p1, p2 = (foot_references(plan, t + d, cfg)[swing] for d in (-h, 0.0, h))
        np.testing.assert_allclose(p1[1][3:], (p2[0][:3] - p0[0][:3]) / (2 * h), rtol=1e-5, atol=1e-7)
        assert p1[1][2] == pytest.approx((p2[0][5] - p0[0][5]) / (2 * h), rel=1e-5, abs=1e-7)
        np.testing.assert_allclose(p1[2][3:], (p2[1][3:] - p0[1][3:]) / (2 * h), rtol=1e-4, atol=1e-5)


def test_double_support_both_feet_still(plan):
    cfg = SwingFootConfig()
    t = plan.step_start_time(2) + plan.ss_duration + 0.5 * plan.ds_duration
    refs = foot_references(plan, t, cfg)
    assert refs[LEFT][3] and refs[RIGHT][3]
    feet = {int(plan.feet[2]): plan.footsteps[2], int(plan.feet[3]): plan.footsteps[3]}
    for foot, pose in feet.items():
        np.testing.assert_allclose(refs[foot][0][[0, 1, 2, 5]], pose)


def test_system_ports(plan):
    system = SwingFootTrajectory(SwingFootConfig(step_height=0.05))
    context = system.CreateDefaultContext()
    system.get_footstep_plan_input_port().FixValue(context, plan)
    s = 2
    context.SetTime(plan.step_start_time(s) + 0.5 * plan.ss_duration)
    swing = int(plan.feet[s - 1])
    pose = system.get_foot_pose_output_port(swing).Eval(context)
    assert pose[2] == pytest.approx(0.05)
    X = system.get_foot_transform_output_port(swing).Eval(context)
    np.testing.assert_allclose(X.translation(), pose[:3])
    assert system.get_foot_in_contact_output_port(swing).Eval(context)[0] == 0.0
    assert system.get_foot_in_contact_output_port(1 - swing).Eval(context)[0] == 1.0
    assert system.GetOutputPort("left_foot_velocity").size() == 6
