"""The inverse-dynamics QP's two solvers agree: on QPs recorded from a G1 walk (initial double support and single
support; tests/data/id_qp_recorded.npz, recorded by ``InverseDynamicsQp.recorded_qps`` with the OSQP path), DAQP
gives the exact optimum's torques (a tightly converged, polished OSQP) and a cost no higher than the OSQP path's
default tolerance."""

from __future__ import annotations

import os

import numpy as np
import osqp
import pytest
import scipy.sparse as sp

from leglab.systems.controllers.inverse_dynamics_qp import InverseDynamicsQpConfig, solve_daqp

DATA = os.path.join(os.path.dirname(__file__), "data", "id_qp_recorded.npz")
NV, NU = 18, 12  # G1 legs-only: generalized velocities, actuators (x = [vdot, tau, f])


def recorded():
    d = np.load(DATA)
    n = len([k for k in d.files if k.startswith("P_")])
    return [tuple(d[f"{k}_{i}"] for k in "PgAlu") for i in range(n)]


def solve_osqp(P, g, A, l, u, eps: float):
    s = osqp.OSQP()
    s.setup(sp.triu(sp.csc_matrix(P), format="csc"), g, sp.csc_matrix(A), l, u, verbose=False, eps_abs=eps,
            eps_rel=eps, max_iter=200000, polishing=eps < 1e-6)
    r = s.solve(raise_error=False)
    assert r.info.status_val in (1, 2)
    return r.x


@pytest.mark.parametrize("index", range(len(recorded())))
def test_daqp_and_osqp_give_the_same_torques(index):
    P, g, A, l, u = recorded()[index]
    x_daqp = solve_daqp(P, g, A, l, u, P.shape[0])
    assert x_daqp is not None
    exact = solve_osqp(P, g, A, l, u, 1e-9)
    tau = slice(NV, NV + NU)
    np.testing.assert_allclose(x_daqp[tau], exact[tau], atol=1e-2)  # N m
    default = solve_osqp(P, g, A, l, u, InverseDynamicsQpConfig().osqp_eps)
    cost = lambda x: 0.5 * x @ P @ x + g @ x  # noqa: E731
    assert cost(x_daqp) <= cost(default) + 1e-9
    # feasible: dynamics and stance rows as equalities, bounds and friction as inequalities
    Ax = A @ x_daqp
    assert np.all(Ax >= l - 1e-6) and np.all(Ax <= u + 1e-6)


def test_daqp_reports_an_infeasible_qp_as_none():
    P, g, A, l, u = recorded()[0]
    l, u = l.copy(), u.copy()
    l[-1], u[-1] = 1.0, 0.0  # an empty bound
    assert solve_daqp(P, g, A, l, u, P.shape[0]) is None
