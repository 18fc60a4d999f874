"""FootstepDisplacement: each approach moves the right footsteps, commits at touchdown, saturations hold."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from leglab.config import validate_config
from leglab.errors import UsageError
from leglab.systems.planners.footstep_planner import FootstepPlannerConfig, plan_footsteps
from leglab.systems.policies.footstep_displacement import (FootstepDisplacement, FootstepDisplacementConfig,
                                                           saturate_next, weights)

K = 4


def _plan():
    return plan_footsteps(FootstepPlannerConfig(ss_duration=0.6, ds_duration=0.2, initial_ds_duration=1.0,
                                                velocity_segments=[[8.0, 0.1, 0.0, 0.0]]))


def _system(**kw):
    plan = _plan()
    kw.setdefault("max_rate_xy", 1e3)  # instantaneous unless a test says otherwise
    kw.setdefault("max_rate_theta", 1e3)
    sys = FootstepDisplacement(FootstepDisplacementConfig(**kw), plan, K)
    ctx = sys.CreateDefaultContext()
    feet = np.zeros(8)
    for i in range(2):
        f = int(plan.feet[i])
        feet[4 * f: 4 * f + 4] = plan.footsteps[i]
    sys.get_feet_poses_input_port().FixValue(ctx, feet)
    return plan, sys, ctx


def _offsets(sys, ctx, dt=0.02):
    """The sent offsets after dt of updates (from the context time)."""
    Simulator(sys, ctx).AdvanceTo(ctx.get_time() + dt)
    return sys.get_footstep_displacements_output_port().Eval(ctx).reshape(K, 3)


@pytest.mark.parametrize("approach, expected_w", [(1, [1, 0, 0, 0]), (2, [1, 1, 1, 1]), (3, [1, 0.9, 0.81, 0.729])])
def test_each_approach_spreads_the_action(approach, expected_w):
    plan, sys, ctx = _system(approach=approach)
    sys.get_action_input_port().FixValue(ctx, [0.25, 0.0, 0.0])  # dx = 0.05 m
    O = _offsets(sys, ctx)
    np.testing.assert_allclose(O[:, 0], 0.05 * np.array(expected_w), atol=1e-12)
    np.testing.assert_allclose(O[:, 1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(weights(approach, 0.9, K), expected_w)


def test_learned_xi_is_the_fourth_action():
    plan, sys, ctx = _system(approach=3, learn_xi=True)
    sys.get_action_input_port().FixValue(ctx, [0.25, 0.0, 0.0, 0.0])  # xi = 0.5
    assert sys.get_xi_output_port().Eval(ctx)[0] == pytest.approx(0.5)
    np.testing.assert_allclose(_offsets(sys, ctx)[:, 0], 0.05 * 0.5 ** np.arange(K))
    with pytest.raises(UsageError):
        validate_config(FootstepDisplacementConfig(approach=1, learn_xi=True))


@pytest.mark.parametrize("approach", [1, 2, 3])
def test_touchdown_commits_and_shifts(approach):
    """After one touchdown the window moves on: approach 1 forgets, 2 keeps the whole shift, 3 keeps xi^i."""
    plan, sys, ctx = _system(approach=approach)
    sys.get_action_input_port().FixValue(ctx, [0.25, 0.0, 0.0])
    sim = Simulator(sys, ctx)
    base0 = sys.base_index(ctx)
    t_touch = plan.step_start_time(1) + plan.ss_duration  # F_2 lands
    sim.AdvanceTo(t_touch + 0.005)
    assert sys.base_index(ctx) == base0 + 1 == plan.first_unlanded(ctx.get_time())
    sys.get_action_input_port().FixValue(ctx, [0.0, 0.0, 0.0])
    O = _offsets(sys, ctx)
    expected = {1: [0, 0, 0, 0], 2: [0.05] * 4, 3: list(0.05 * 0.9 ** np.arange(1, K + 1))}[approach]
    np.testing.assert_allclose(O[:, 0], expected, atol=1e-12)


def test_next_footstep_total_offset_is_saturated():
    plan, sys, ctx = _system(approach=2, max_dx=0.5, max_dy=0.5)
    sys.get_action_input_port().FixValue(ctx, [1.0, 1.0, 1.0])
    _offsets(sys, ctx)
    nxt = sys.get_next_offset_output_port().Eval(ctx)
    assert np.hypot(nxt[0], nxt[1]) <= 0.2 + 1e-12
    assert abs(nxt[2]) <= 0.3 + 1e-12
    O = _offsets(sys, ctx)
    assert np.all(np.hypot(O[1:, 0], O[1:, 1]) <= 0.3 + 1e-12)


def test_feet_never_cross():
    """A right footstep pushed far to the left stays >= min separation to the right of the left sole."""
    c = FootstepDisplacementConfig(min_lateral_separation=0.14)
    stance = np.array([0.0, 0.12, 0.0, 0.0])  # left sole
    nominal = np.array([0.1, -0.12, 0.0, 0.0])  # next right footstep
    o = saturate_next(np.array([0.0, 0.2, 0.0]), nominal, stance, swing_is_left=False, c=c)
    y_S = nominal[1] + o[1] - stance[1]
    assert y_S == pytest.approx(-0.14)
    # rotated stance sole: the constraint holds in its frame
    stance = np.array([0.0, 0.0, 0.0, np.pi / 2])  # facing +y: its left is -x
    nominal = np.array([-0.24, 0.0, 0.0, np.pi / 2])  # left footstep 0.24 m to its left
    o = saturate_next(np.array([0.2, 0.0, 0.0]), nominal, stance, swing_is_left=True, c=c)
    p = nominal[:2] + o[:2] - stance[:2]
    y_S = -p[0]  # lateral coordinate in the stance frame
    assert y_S >= 0.14 - 1e-12
    # relative yaw saturation
    o = saturate_next(np.array([0.0, 0.0, 0.3]), np.array([0.1, 0.24, 0.0, 0.5]), np.array([0, 0, 0, 0.0]),
                      swing_is_left=True, c=FootstepDisplacementConfig(max_relative_yaw=0.6))
    assert 0.5 + o[2] == pytest.approx(0.6)


def test_zero_action_leaves_the_plan_nominal():
    plan, sys, ctx = _system(approach=3)
    sys.get_action_input_port().FixValue(ctx, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(_offsets(sys, ctx), 0.0)


def test_rate_limit_and_freeze_before_touchdown():
    plan, sys, ctx = _system(approach=1, max_rate_xy=0.3, freeze_before_touchdown_sec=0.15)
    sys.get_action_input_port().FixValue(ctx, [0.5, 0.0, 0.0])  # target dx = 0.1 m
    O = _offsets(sys, ctx, dt=0.1)  # 10 updates at 0.3 m/s: 3 mm each
    assert O[0, 0] == pytest.approx(0.03, abs=1e-9)
    assert _offsets(sys, ctx, dt=0.3)[0, 0] == pytest.approx(0.1)
    # in the last 0.15 s of the swing the target does not move
    t_touch = plan.step_start_time(1) + plan.ss_duration
    Simulator(sys, ctx).AdvanceTo(t_touch - 0.1)
    before = sys.get_next_offset_output_port().Eval(ctx).copy()
    sys.get_action_input_port().FixValue(ctx, [-0.5, 0.0, 0.0])
    Simulator(sys, ctx).AdvanceTo(t_touch - 0.005)
    np.testing.assert_allclose(sys.get_next_offset_output_port().Eval(ctx), before)
