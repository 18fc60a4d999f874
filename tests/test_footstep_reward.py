"""Footstep reward terms on hand-built states, and the slope curriculum."""

from __future__ import annotations

import numpy as np
import pytest

from leglab.training.footstep_reward import (CurriculumConfig, FootstepRewardConfig, RewardInputs, SlopeCurriculum,
                                             checkpoint_reward, com_velocity_reward, footstep_reward, kernel,
                                             phase_reward, reward_terms, state_reward)

C = FootstepRewardConfig()


def test_state_term_per_cause():
    p = C.penalty
    assert state_reward(0, 0, C) == C.alive_bonus
    assert state_reward(0, 1, C) == p            # MPC inaccurate
    assert state_reward(0, 2, C) == 0.5 * p      # MPC max iterations
    assert state_reward(4, 0, C) == 3 * p        # inverse dynamics infeasible
    assert state_reward(2, 0, C) == 5 * p        # feet collision
    assert state_reward(3, 0, C) == p            # MPC failure
    assert state_reward(1, 0, C) == C.fall_factor * p


def test_phase_terms():
    a = np.array([0.5, -0.5, 0.0])
    r_sw = phase_reward(True, C.com_height + 0.1, 0.2, a, C)
    assert r_sw == pytest.approx(-C.w_h * 0.01 + C.w_a_swing * 0.5 / 0.201)
    # the action penalty grows towards touchdown
    assert phase_reward(True, C.com_height, 0.0, a, C) < phase_reward(True, C.com_height, 0.5, a, C)
    assert phase_reward(False, 0.3, 0.0, a, C) == pytest.approx(-C.w_a_ds * 0.5)


def test_checkpoints_and_end_bonus():
    assert checkpoint_reward(2, 3, False, False, C) == C.checkpoint_bonus
    assert checkpoint_reward(3, 4, False, False, C) == 0.0
    assert checkpoint_reward(3, 3, False, False, C) == 0.0
    assert checkpoint_reward(8, 9, True, False, C) == 2 * C.checkpoint_bonus + C.end_bonus
    assert checkpoint_reward(9, 9, True, True, C) == 0.0


def test_kernels():
    assert kernel(0.0, 2.0, 0.1) == 2.0
    assert kernel(0.1, 2.0, 0.1) == pytest.approx(2.0 / np.e)
    assert com_velocity_reward([0.2, 0.0], [0.2, 0.0], C) == pytest.approx(C.w_vx + C.w_vy)
    assert com_velocity_reward([0.3, 0.0], [0.2, 0.0], C) == pytest.approx(C.w_vx / np.e + C.w_vy)
    # footsteps: far from the nominal earns less than on it
    assert footstep_reward([0, 0], [0.15, 0.0], C) < footstep_reward([0, 0], [0.0, 0.0], C)


def test_total_is_the_sum_and_L_term_is_optional():
    x = RewardInputs(reason=0, mpc_status=0, single_support=True, com_z_in_support=C.com_height,
                     remaining_swing_time=0.3, action=np.zeros(3), v_com_S=np.zeros(2), v_ref_S=np.zeros(2),
                     delta_f=np.zeros(2), delta_f_ref=np.zeros(2))
    t = reward_terms(x, C)
    assert t["L"] == 0.0
    assert t["total"] == pytest.approx(sum(v for k, v in t.items() if k != "total"))
    x.e_L = np.array([0.0, 0.0])
    assert reward_terms(x, C)["L"] == pytest.approx(C.w_L)


def test_curriculum_levels():
    cur = SlopeCurriculum(CurriculumConfig())
    assert cur.slope_range_rad() == (0.0, 0.0)
    for _ in range(3):
        cur.update("success")
    assert cur.level == 1 and cur.points == 0
    cur.update("success"), cur.update("failure"), cur.update("failure"), cur.update("failure")
    assert cur.level == 1 and cur.points == 0
    lo, hi = cur.slope_range_rad()
    assert lo == pytest.approx(np.deg2rad(3.4) / 100) and hi == pytest.approx(np.deg2rad(6.8) / 100)
    cur.level = 100
    sx, sy = cur.sample_slope(np.random.default_rng(0))
    assert np.deg2rad(3.4) <= abs(sx) <= np.deg2rad(6.8) and np.deg2rad(3.4) <= abs(sy) <= np.deg2rad(6.8)


def test_push_curriculum_opens_the_magnitude_range_with_the_level():
    assert SlopeCurriculum(CurriculumConfig()).push_range_fraction() == 1.0  # default: no push curriculum
    cur = SlopeCurriculum(CurriculumConfig(push_start_fraction=0.25))
    assert cur.push_range_fraction() == pytest.approx(0.25)
    cur.level = 50
    assert cur.push_range_fraction() == pytest.approx(0.625)
    cur.level = 100
    assert cur.push_range_fraction() == pytest.approx(1.0)
    off = SlopeCurriculum(CurriculumConfig(enabled=False, push_start_fraction=0.25))
    assert off.push_range_fraction() == 1.0  # no curriculum: the whole range
