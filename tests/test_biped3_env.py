"""leglab/Biped3Link-v0: gymnasium checks, seeded resets, reward terms, terminations."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import leglab  # noqa: F401  (registers the ids)
from leglab.systems.biped3.pd_controller import virtual_constraint_torques
from leglab.training.tasks.biped3 import Biped3RewardConfig, make_env, reward_terms


@pytest.fixture(scope="module")
def env():
    e = gym.make("leglab/Biped3Link-v0").unwrapped
    yield e
    e.close()


def test_check_env(env):
    from gymnasium.utils.env_checker import check_env

    check_env(env, skip_render_check=True)


def test_seeded_resets_repeat(env):
    o1, _ = env.reset(seed=7)
    a = np.array([0.2, -0.1], dtype=np.float32)
    s1 = env.step(a)
    o2, _ = env.reset(seed=7)
    s2 = env.step(a)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(s1[0], s2[0])
    assert s1[1] == s2[1]
    o3, _ = env.reset(seed=8)
    assert not np.array_equal(o1, o3)


def test_pd_actions_reach_success_and_random_falls(env):
    obs, info = env.reset(seed=0)
    pd = env.task.config.model.pd
    while True:
        a = np.array(virtual_constraint_torques(obs, pd)) / pd.torque_limit
        obs, r, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    assert truncated and not terminated and info["reason"] == "success" and info["steps"] == 10
    obs, info = env.reset(seed=1)
    for _ in range(2000):
        obs, r, terminated, truncated, info = env.step(np.array([1.0, -1.0], dtype=np.float32))
        if terminated or truncated:
            break
    assert terminated and info["reason"].startswith(("fall", "stall"))


def test_reward_terms_on_hand_built_states():
    cfg = Biped3RewardConfig(w_effort=0.002, w_step=25.0, w_impact=0.5, w_mimic=0.002)
    x = [0.1, -0.1, math.pi / 6, 1.0, -1.0, 0.0]
    terms = reward_terms(x, p_hip=[0.0, 0.48], v_hip=[2.0, 0.0], p_swf=[0.2, 0.01], u=[3.0, 4.0],
                         u_pd=[3.0, 4.0], impact=False, step_length=0.0, cfg=cfg)
    assert terms["speed"] == pytest.approx(0.5 * 1.0)  # capped at max_speed
    assert terms["torso"] == pytest.approx(0.0)
    assert terms["survival"] == 0.5
    assert terms["hip_height"] == pytest.approx(0.0)
    assert terms["swing_height"] == pytest.approx(-0.03)
    assert terms["symmetry"] == pytest.approx(0.0)
    assert terms["effort"] == pytest.approx(-0.002 * 25.0)
    assert terms["step_length"] == 0.0 and terms["impact"] == 0.0
    assert terms["mimic"] == pytest.approx(0.0)
    terms = reward_terms([0.2, 0.1, 0.0, 0, 0, 0], p_hip=[0.0, 0.4], v_hip=[0.3, 0.0], p_swf=[0.3, 0.0],
                         u=[0.0, 0.0], u_pd=[2.0, 2.0], impact=True, step_length=0.3, cfg=cfg)
    assert terms["speed"] == pytest.approx(0.15)
    assert terms["torso"] == pytest.approx(-0.125 * (math.pi / 6) ** 2)
    assert terms["hip_height"] == pytest.approx(-1.5 * 0.08)
    assert terms["symmetry"] == pytest.approx(-4.0 * 0.3)
    assert terms["step_length"] == pytest.approx(25 * 0.3)
    assert terms["impact"] == pytest.approx(-0.5)
    assert terms["mimic"] == pytest.approx(-0.002 * 2.0)


def test_make_env_rejects_unknown_kwargs():
    with pytest.raises(TypeError, match="unknown"):
        make_env(not_a_field=1)
