"""Gait metrics on synthetic trajectories with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from leglab.systems.biped3 import gait_metrics as gm


def test_mean_velocity_and_period_of_sinusoid():
    t = np.linspace(0, 10, 2001)
    x = 0.8 * t + 0.05 * np.sin(2 * np.pi * 2.5 * t)  # 0.8 m/s with a 2.5 Hz sway
    assert gm.mean_velocity(t, x) == pytest.approx(0.8, abs=1e-3)
    assert gm.dominant_period(t, x - 0.8 * t) == pytest.approx(0.4, rel=0.01)


def test_step_frequency_and_velocity():
    times = np.arange(10) * 0.25  # 4 steps/s
    stance_x = np.arange(10) * 0.3  # 0.3 m steps
    np.testing.assert_allclose(gm.step_frequencies(times), 4.0)
    np.testing.assert_allclose(gm.step_velocities(times, stance_x), 1.2)


def test_mechanical_work_and_cost_of_transport():
    t = np.linspace(0, 2, 4001)
    x = np.zeros((len(t), 6))
    x[:, 3] = 1.0  # theta1' = q1' - q3' = 1 rad/s
    u = np.zeros((len(t), 2))
    u[:, 0] = 10.0 * np.sign(np.sin(2 * np.pi * t))  # |u1 theta1'| = 10 W
    assert gm.mechanical_work(t, u, x) == pytest.approx(20.0, rel=1e-2)
    x_hip = 0.5 * t  # 1 m in 2 s
    assert gm.cost_of_transport(t, u, x, x_hip, total_mass=2.0, g=10.0) == pytest.approx(1.0, rel=1e-2)
    assert gm.cost_of_transport(t, u, x, np.zeros_like(t), 2.0) == float("inf")


def test_effort_metrics():
    t = np.linspace(0, 1, 101)
    u = np.full((101, 2), 15.0)  # half of U_max on both joints
    assert gm.normalized_mean_effort(u, 30.0) == pytest.approx(0.25)
    assert gm.effort_per_distance(t, u, 2.0 * t, 30.0) == pytest.approx(0.125)


def test_steps_to_steady_state():
    v = np.concatenate([[0.5, 0.6, 0.7, 0.75], np.full(10, 0.8)])
    assert gm.steps_to_steady_state(v) == 4
    assert gm.steps_to_steady_state(np.full(8, 1.0)) == 0
    assert gm.steps_to_steady_state(np.arange(10.0)) is None  # never settles


def test_limit_cycle_spread():
    pts = np.tile([0.1, -0.1, 0.2, 1.0, -1.0, 0.5], (5, 1))
    assert gm.limit_cycle_spread(pts, 0) == 0.0
    pts[0, 0] += 0.3
    assert gm.limit_cycle_spread(pts, 0) == pytest.approx(0.3)
    assert gm.limit_cycle_spread(pts, 1) == 0.0


def test_summarize_on_synthetic_walk():
    # 20 steps of 0.3 m every 0.4 s (0.75 m/s), a sinusoidal hip sway, constant torque
    k = 20
    times = 0.4 * np.arange(1, k + 1)
    impacts = np.zeros((k, 12))
    impacts[:, 0] = times
    impacts[:, 3] = 0.25
    impacts[:, 4] = 0.3
    impacts[:, 5] = 0.3 * np.arange(1, k + 1)
    t = np.linspace(0, 8, 1601)
    x = np.zeros((len(t), 6))
    u = np.full((len(t), 2), 2.0)
    s = gm.summarize(t, x, 0.75 * t, u, impacts, total_mass=31.0)
    assert s.steps == k
    assert s.mean_velocity == pytest.approx(0.75)
    assert s.step_length == pytest.approx(0.3)
    assert s.step_frequency == pytest.approx(2.5)
    assert s.steps_to_steady_state == 0
    assert s.impact_loss_fraction == pytest.approx(0.25)
    assert s.mean_abs_torque == pytest.approx(2.0)
