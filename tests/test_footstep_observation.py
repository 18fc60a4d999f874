"""FootstepObservation: layout and support-sole frame on hand-built inputs (FixValue)."""

from __future__ import annotations

import numpy as np
import pytest

from leglab.systems.planners.footstep_planner import FootstepPlannerConfig, plan_footsteps
from leglab.systems.policies.footstep_observation import OBSERVATION_NAMES, FootstepObservation

K = 3


def _fixed(sys, ctx, yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])  # R_WS
    o = np.array([1.0, 2.0, 0.05])
    vals = {
        "support_foot": [1.0],  # right
        "remaining_swing_time": [0.25],
        "com": np.concatenate([o + R @ [0.1, 0.02, 0.66], R @ [0.3, -0.1, 0.0]]),
        "support_sole_pose": [o[0], o[1], o[2], yaw],
        "zmp": o + R @ [0.03, -0.01, 0.0],
        "desired_com_velocity": R @ [0.2, 0.05, 0.0],
        "desired_zmp_position": o + R @ [0.02, 0.01, 0.0],
        "angular_momentum_support": R @ [0.5, -0.4, 0.1],
        "upcoming_footsteps": np.tile(np.concatenate([o[:2] + (R @ [0.15, 0.24, 0.0])[:2], [0.0, yaw + 0.2]]), K),
    }
    for name, v in vals.items():
        sys.get_input(name).FixValue(ctx, np.asarray(v, float))


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_observation_in_support_frame(yaw):
    plan = plan_footsteps(FootstepPlannerConfig(initial_ds_duration=1.0))
    sys = FootstepObservation(plan, K)
    ctx = sys.CreateDefaultContext()
    _fixed(sys, ctx, yaw)
    obs = sys.get_observation_output_port().Eval(ctx)
    assert obs.size == len(OBSERVATION_NAMES) == 25
    o = dict(zip(OBSERVATION_NAMES, obs))
    assert o["sigma"] == -1.0 and o["dt_r"] == pytest.approx(0.25)
    np.testing.assert_allclose(obs[2:5], [0.1, 0.02, 0.66], atol=1e-12)
    np.testing.assert_allclose(obs[5:8], [0.3, -0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(obs[8:10], [0.03, -0.01], atol=1e-12)
    np.testing.assert_allclose(obs[10:12], [0.2, 0.05], atol=1e-12)
    np.testing.assert_allclose(obs[12:14], [0.02, 0.01], atol=1e-12)
    np.testing.assert_allclose(obs[14:17], [0.5, -0.4, 0.1], atol=1e-12)
    np.testing.assert_allclose(obs[17:21], [0.15, 0.24, np.cos(0.2), np.sin(0.2)], atol=1e-12)
    # nominal next footstep at t = 0: F_2 of the plan, expressed in S
    F2 = plan.footsteps[2]
    c, s = np.cos(yaw), np.sin(yaw)
    d = F2[:2] - [1.0, 2.0]
    np.testing.assert_allclose(obs[21:23], [c * d[0] + s * d[1], -s * d[0] + c * d[1]], atol=1e-12)
    assert obs[23] == pytest.approx(np.cos(F2[3] - yaw)) and obs[24] == pytest.approx(np.sin(F2[3] - yaw))


def test_angular_momentum_error_entries():
    plan = plan_footsteps(FootstepPlannerConfig(initial_ds_duration=1.0))
    sys = FootstepObservation(plan, K, angular_momentum_reference=(np.array([0.0, 1.0]),
                                                                   np.array([[1.0, 0.0], [3.0, 2.0]])))
    ctx = sys.CreateDefaultContext()
    _fixed(sys, ctx, 0.3)
    ctx.SetTime(0.5)
    obs = sys.get_observation_output_port().Eval(ctx)
    assert obs.size == 27 and sys.names[-2:] == ["e_L_x", "e_L_y"]
    np.testing.assert_allclose(obs[25:27], [2.0 - 0.5, 1.0 + 0.4], atol=1e-12)


def test_live_offset_entries_in_support_frame():
    """observe_next_delta: the live offset (W) is appended, rotated into S; theta as it is."""
    plan = plan_footsteps(FootstepPlannerConfig(initial_ds_duration=1.0))
    yaw = 0.7
    sys = FootstepObservation(plan, K, observe_next_delta=True)
    ctx = sys.CreateDefaultContext()
    _fixed(sys, ctx, yaw)
    c, s = np.cos(yaw), np.sin(yaw)
    sys.get_input("next_delta").FixValue(ctx, np.array([c * 0.03 - s * 0.01, s * 0.03 + c * 0.01, -0.05]))
    obs = sys.get_observation_output_port().Eval(ctx)
    assert obs.size == 28 and sys.names[-3:] == ["delta_x", "delta_y", "delta_theta"]
    np.testing.assert_allclose(obs[25:28], [0.03, 0.01, -0.05], atol=1e-12)
    plain = FootstepObservation(plan, K)
    pctx = plain.CreateDefaultContext()
    _fixed(plain, pctx, yaw)
    np.testing.assert_array_equal(obs[:25], plain.get_observation_output_port().Eval(pctx))


def test_external_force_entries_in_support_frame_before_the_live_offset():
    """observe_external_force: the force estimate (W) enters rotated into S (x, y), before the live offset's three."""
    plan = plan_footsteps(FootstepPlannerConfig(initial_ds_duration=1.0))
    yaw = -2.5
    sys = FootstepObservation(plan, K, observe_next_delta=True, observe_external_force=True)
    ctx = sys.CreateDefaultContext()
    _fixed(sys, ctx, yaw)
    c, s = np.cos(yaw), np.sin(yaw)
    sys.get_input("next_delta").FixValue(ctx, np.zeros(3))
    sys.get_input("external_force").FixValue(ctx, np.array([c * 40.0 - s * -25.0, s * 40.0 + c * -25.0, 7.0]))
    obs = sys.get_observation_output_port().Eval(ctx)
    assert obs.size == 30 and sys.names[25:] == ["f_ext_x", "f_ext_y", "delta_x", "delta_y", "delta_theta"]
    np.testing.assert_allclose(obs[25:27], [40.0, -25.0], atol=1e-12)
