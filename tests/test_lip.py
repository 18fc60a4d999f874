"""LIP math: exact discretisation against the closed form and the continuous ODE; stability condition."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from leglab.systems.controllers.lip import (bounded_divergent_component, divergent_component, lip_closed_form,
                                            lip_continuous_matrices, lip_discrete_matrices, lip_eta, lip_predict,
                                            stability_weights)


def test_eta():
    assert lip_eta(0.7) == pytest.approx(np.sqrt(9.81 / 0.7))


def test_discrete_matrices_match_matrix_exponential():
    eta, dt = lip_eta(0.7), 0.01
    A, B = lip_continuous_matrices(eta)
    M = np.zeros((4, 4))
    M[:3, :3], M[:3, 3] = A, B
    E = expm(M * dt)
    Ad, Bd = lip_discrete_matrices(eta, dt)
    np.testing.assert_allclose(Ad, E[:3, :3], atol=1e-12)
    np.testing.assert_allclose(Bd, E[:3, 3], atol=1e-12)


def test_prediction_matches_closed_form_and_ode():
    rng = np.random.default_rng(0)
    eta, dt = lip_eta(0.65), 0.01
    for _ in range(5):
        x0 = rng.normal(size=3) * [0.05, 0.2, 0.05]
        u = rng.normal() * 0.3
        states = lip_predict(x0, np.full(50, u), eta, dt)
        exact = lip_closed_form(x0, u, eta, dt * np.arange(51))
        np.testing.assert_allclose(states, exact, atol=1e-10)
        A, B = lip_continuous_matrices(eta)
        sol = solve_ivp(lambda t, x: A @ x + B * u, (0, 0.5), x0, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(sol.y[:, -1], exact[-1], atol=1e-7)


def test_bounded_solution_satisfies_stability_condition():
    """With x_u(0) chosen by the stability condition the CoM stays bounded; off by 1 cm it diverges."""
    eta, dt, n = lip_eta(0.7), 0.01, 600  # 6 s: round-off grows like e^{eta t}
    rng = np.random.default_rng(1)
    zdots = np.zeros(n)
    zdots[:300] = rng.normal(size=300) * 0.2  # ZMP moves for 3 s then stops
    z0 = 0.0
    xu = bounded_divergent_component(z0, zdots, eta, dt)
    c0, v0 = 0.0, (xu - 0.0) * eta  # c0 = 0 -> cdot0 = eta (x_u - c0)
    states = lip_predict(np.array([c0, v0, z0]), zdots, eta, dt)
    assert np.max(np.abs(states[:, 0] - states[:, 2])) < 0.2
    assert abs(states[-1, 0] - states[-1, 2]) < 1e-5
    off = lip_predict(np.array([c0, v0 + 0.01 * eta, z0]), zdots, eta, dt)
    assert abs(off[-1, 0] - off[-1, 2]) > 1.0


def test_divergent_component_and_weights():
    eta, dt = lip_eta(0.7), 0.01
    assert divergent_component(0.1, eta * 0.2, eta) == pytest.approx(0.3)
    w = stability_weights(eta, dt, 100000)
    assert w.sum() == pytest.approx(1.0 / eta, rel=1e-9)  # constant zdot = 1: x_u - z = 1/eta
