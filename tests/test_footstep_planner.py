"""Footstep planner: geometry from velocity commands, explicit lists, phases, online displacements, resets."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from leglab.errors import UsageError
from leglab.systems.planners.footstep_plan import DOUBLE_SUPPORT, LEFT, RIGHT, SINGLE_SUPPORT
from leglab.systems.planners.footstep_planner import FootstepPlanner, FootstepPlannerConfig, plan_footsteps


def test_straight_walk_step_length_and_lateral_offset():
    cfg = FootstepPlannerConfig(velocity_segments=[[6.0, 0.15, 0.0, 0.0]], lateral_offset=0.11)
    plan = plan_footsteps(cfg)
    T = cfg.ss_duration + cfg.ds_duration
    F = plan.footsteps
    n_steps = int(6.0 / T)
    assert plan.num_footsteps == 2 + n_steps + 1
    # first swing = right; feet alternate
    assert plan.feet[0] == RIGHT and plan.feet[1] == LEFT
    assert np.all(np.diff(plan.feet) != 0)
    for j in range(2, 2 + n_steps):
        assert F[j, 0] - F[j - 1, 0] == pytest.approx(0.15 * T, abs=1e-9)
        assert F[j, 1] == pytest.approx(0.11 if plan.feet[j] == LEFT else -0.11, abs=1e-12)
        assert F[j, 3] == 0.0
    # closing step: side by side with the last one
    assert F[-1, 0] == pytest.approx(F[-2, 0]) and abs(F[-1, 1] - F[-2, 1]) == pytest.approx(0.22)


@pytest.mark.parametrize("vx,vy,omega", [(0.1, 0.0, 0.2), (0.05, 0.03, -0.3), (0.0, 0.0, 0.25)])
def test_turning_geometry(vx, vy, omega):
    cfg = FootstepPlannerConfig(velocity_segments=[[5.0, vx, vy, omega]], lateral_offset=0.1)
    plan = plan_footsteps(cfg)
    T = cfg.ss_duration + cfg.ds_duration
    F = plan.footsteps
    for j in range(2, plan.num_footsteps - 1):
        assert F[j, 3] == pytest.approx(omega * T * (j - 1), abs=1e-9)
    # the unicycle centre (footstep minus its lateral offset) moves like the exact unicycle
    th = F[2:-1, 3]
    sign = np.where(plan.feet[2:-1] == LEFT, 1.0, -1.0)
    centre = F[2:-1, :2] - 0.1 * sign[:, None] * np.stack([-np.sin(th), np.cos(th)], axis=1)
    for j, c in enumerate(centre):
        t = (j + 1) * T
        if abs(omega) > 0:
            # exact integral of the body-frame velocity with constant yaw rate
            x = (vx * np.sin(omega * t) + vy * (np.cos(omega * t) - 1)) / omega
            y = (vx * (1 - np.cos(omega * t)) + vy * np.sin(omega * t)) / omega
        else:
            x, y = vx * t, vy * t
        np.testing.assert_allclose(c, [x, y], atol=1e-6)


def test_explicit_list_and_validation():
    steps = [[0.1, -0.12, 0.0], [0.2, 0.12, 0.1], [0.2, -0.12, 0.1]]
    plan = plan_footsteps(FootstepPlannerConfig(mode="explicit", explicit_footsteps=steps))
    np.testing.assert_allclose(plan.footsteps[2:, [0, 1, 3]], steps)
    np.testing.assert_allclose(plan.footsteps[:2, :2], [[0, -0.12], [0, 0.12]])
    with pytest.raises(UsageError, match="first_swing"):
        plan_footsteps(FootstepPlannerConfig(first_swing="middle"))
    with pytest.raises(UsageError, match="velocity_segments"):
        plan_footsteps(FootstepPlannerConfig(velocity_segments=[[1.0, 0.1]]))


def test_phase_outputs():
    cfg = FootstepPlannerConfig(velocity_segments=[[3.0, 0.1, 0.0, 0.0]])
    planner = FootstepPlanner(cfg)
    context = planner.CreateDefaultContext()
    plan = planner.nominal_plan
    t1 = cfg.initial_ds_duration

    def read(t):
        context.SetTime(t)
        return [planner.GetOutputPort(n).Eval(context)[0] for n in
                ("support_foot", "phase", "time_in_phase", "remaining_swing_time", "step_index", "plan_finished")]

    assert read(0.5) == pytest.approx([LEFT, DOUBLE_SUPPORT, 0.5, 0.0, 0, 0])
    assert read(t1 + 0.2) == pytest.approx([LEFT, SINGLE_SUPPORT, 0.2, cfg.ss_duration - 0.2, 1, 0])
    assert read(t1 + cfg.ss_duration + 0.1) == pytest.approx([LEFT, DOUBLE_SUPPORT, 0.1, 0.0, 1, 0])
    T = cfg.ss_duration + cfg.ds_duration
    assert read(t1 + T + 0.3) == pytest.approx([RIGHT, SINGLE_SUPPORT, 0.3, cfg.ss_duration - 0.3, 2, 0])
    assert read(plan.t_end + 0.1)[5] == 1.0
    up = planner.get_upcoming_footsteps_output_port().Eval(context)
    assert up.size == 4 * cfg.num_displaced


@pytest.mark.parametrize("commit", ["touchdown", "accumulate"])
def test_displacement_moves_exactly_the_intended_footsteps(commit):
    cfg = FootstepPlannerConfig(velocity_segments=[[8.0, 0.1, 0.0, 0.0]], num_displaced=3, commit=commit)
    planner = FootstepPlanner(cfg)
    sim = Simulator(planner)
    context = sim.get_mutable_context()
    port = planner.get_footstep_displacements_input_port()
    nominal = planner.nominal_plan.footsteps
    port.FixValue(context, np.zeros(9))
    s = 2
    t_ss = planner.nominal_plan.step_start_time(s)
    sim.AdvanceTo(t_ss + 0.1)  # single support of step 2: upcoming = F_3, F_4, F_5
    disp = np.array([0.03, -0.02, 0.1, 0.01, 0.0, 0.0, 0.0, 0.02, 0.0])
    port.FixValue(context, disp)
    F = planner.get_footstep_plan_output_port().Eval(context).footsteps
    changed = np.nonzero(np.any(np.abs(F - nominal) > 1e-12, axis=1))[0]
    assert list(changed) == [3, 4, 5]
    np.testing.assert_allclose(F[3, [0, 1, 3]] - nominal[3, [0, 1, 3]], disp[:3])
    np.testing.assert_allclose(F[5, [0, 1, 3]] - nominal[5, [0, 1, 3]], disp[6:])
    # through touchdown of F_3 (start of the double support of step 2), then remove the input
    sim.AdvanceTo(t_ss + cfg.ss_duration + 0.05)
    port.FixValue(context, np.zeros(9))
    F = planner.get_footstep_plan_output_port().Eval(context).footsteps
    changed = list(np.nonzero(np.any(np.abs(F - nominal) > 1e-12, axis=1))[0])
    if commit == "touchdown":
        assert changed == [3]
    else:
        assert changed == [3, 4, 5]
    np.testing.assert_allclose(F[3, [0, 1, 3]] - nominal[3, [0, 1, 3]], disp[:3])
    # in double support the input now addresses F_4.. (F_3 has landed)
    port.FixValue(context, np.array([0.05, 0, 0, 0, 0, 0, 0, 0, 0]))
    F2 = planner.get_footstep_plan_output_port().Eval(context).footsteps
    assert F2[4, 0] - F[4, 0] == pytest.approx(0.05) and F2[3, 0] == F[3, 0]
    # a reset restores the nominal plan
    fresh = planner.CreateDefaultContext()
    np.testing.assert_allclose(planner.get_footstep_plan_output_port().Eval(fresh).footsteps, nominal)


def test_zmp_reference_moves_linearly_in_double_support():
    plan = plan_footsteps(FootstepPlannerConfig(velocity_segments=[[4.0, 0.2, 0.0, 0.2]]))
    s = 2
    t_ds = plan.step_start_time(s) + plan.ss_duration
    ref = plan.zmp_reference([t_ds - 0.05, t_ds + 0.5 * plan.ds_duration, t_ds + plan.ds_duration])
    np.testing.assert_allclose(ref[0], plan.footsteps[s], atol=1e-12)
    np.testing.assert_allclose(ref[1], 0.5 * (plan.footsteps[s] + plan.footsteps[s + 1]), atol=1e-12)
    np.testing.assert_allclose(ref[2], plan.footsteps[s + 1], atol=1e-12)
