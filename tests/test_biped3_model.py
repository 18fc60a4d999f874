"""Three-link biped: closed forms vs MultibodyPlant, energy, impact map, heel-strike witness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from leglab.config import validate_config
from leglab.errors import UsageError
from leglab.models.biped3 import (Biped3Params, angular_momentum_about, carnot_energy_loss, coriolis_matrix,
                                  forward_dynamics, gravity_vector, impact_map, kinetic_energy,
                                  make_biped3_multibody, mass_matrix, potential_energy, swing_foot_position,
                                  )

P = Biped3Params()
RNG = np.random.default_rng(3)
STATES = [(RNG.uniform(-1.2, 1.2, 3), RNG.uniform(-3, 3, 3)) for _ in range(5)]


@pytest.mark.parametrize("q,dq", STATES)
def test_mcg_match_multibody_plant(q, dq):
    plant, T = make_biped3_multibody(P)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, T @ q)
    plant.SetVelocities(context, T @ dq)
    # plant coordinates are relative angles: q_plant = T q (linear), so M = T^T M_p T etc.
    np.testing.assert_allclose(T.T @ plant.CalcMassMatrix(context) @ T, mass_matrix(q, P), atol=1e-12)
    np.testing.assert_allclose(T.T @ plant.CalcBiasTerm(context), coriolis_matrix(q, dq, P) @ dq, atol=1e-12)
    np.testing.assert_allclose(-T.T @ plant.CalcGravityGeneralizedForces(context), gravity_vector(q, P), atol=1e-12)


@pytest.mark.parametrize("q,dq", STATES[:2])
def test_forward_dynamics_matches_plant(q, dq):
    plant, T = make_biped3_multibody(P)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, T @ q)
    plant.SetVelocities(context, T @ dq)
    u = np.array([3.0, -7.0])
    F = np.array([20.0, -5.0])
    M, Cv, G = mass_matrix(q, P), coriolis_matrix(q, dq, P) @ dq, gravity_vector(q, P)
    J_hip = np.array([[P.l1 * math.cos(q[0]), 0, 0], [-P.l1 * math.sin(q[0]), 0, 0]])
    tau = np.array([u[0], u[1], -u[0] - u[1]]) + J_hip.T @ F
    expected = np.linalg.solve(M, tau - Cv - G)
    np.testing.assert_allclose(forward_dynamics(q, dq, u, P, F), expected, rtol=1e-10, atol=1e-10)


def test_coriolis_skew_symmetry():
    q, dq = STATES[0]
    h = 1e-7
    Mdot = (mass_matrix(q + h * dq, P) - mass_matrix(q - h * dq, P)) / (2 * h)
    N = Mdot - 2 * coriolis_matrix(q, dq, P)
    np.testing.assert_allclose(N, -N.T, atol=1e-6)


def test_unactuated_swing_phase_conserves_energy():
    from scipy.integrate import solve_ivp

    q0, dq0 = np.array([0.2, -0.4, 0.1]), np.array([0.5, -1.0, 0.3])

    def f(_t, x):
        return [x[3], x[4], x[5], *forward_dynamics(x[:3], x[3:], (0.0, 0.0), P)]

    sol = solve_ivp(f, (0, 0.6), np.concatenate([q0, dq0]), rtol=1e-11, atol=1e-11, dense_output=False)
    E = [kinetic_energy(x[:3], x[3:], P) + potential_energy(x[:3], P) for x in sol.y.T]
    assert max(E) - min(E) < 1e-7 * abs(E[0])
    # and it is not trivially still
    assert np.ptp(sol.y[0]) > 0.05


def test_walker_system_conserves_energy_in_drake():
    from pydrake.systems.analysis import Simulator

    from leglab.systems.biped3.walker import Biped3Walker

    walker = Biped3Walker()
    sim = Simulator(walker)
    context = sim.get_mutable_context()
    context.SetAccuracy(1e-10)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    # swing foot behind the stance foot for the whole 0.3 s: no heel strike, pure swing phase
    walker.set_state(context, [-0.05, 0.4, 0.0], [-0.2, 0.5, 0.1])
    E0 = walker.GetOutputPort("energy").Eval(context)[2]
    sim.AdvanceTo(0.3)
    E1 = walker.GetOutputPort("energy").Eval(context)[2]
    assert walker.GetOutputPort("step_count").Eval(context)[0] == 0
    assert abs(E1 - E0) < 1e-6 * abs(E0)


def test_impact_map_energy_loss_matches_closed_form():
    for q, dq in [([0.3, -0.3, 0.1], [1.2, -0.4, 0.2]), ([math.pi / 6, -math.pi / 6, math.pi / 10], [1.0, 0.2, 0.0])]:
        r = impact_map(q, dq, P)
        assert r.ke_loss == pytest.approx(carnot_energy_loss(q, dq, P), rel=1e-10)
        assert 0.0 < r.ke_loss_fraction < 1.0
        # angular momentum about the impact point is conserved (the impulse acts there)
        L_minus = angular_momentum_about(q, dq, P, swing_foot_position(q, P))
        L_plus = angular_momentum_about(r.q_plus, r.dq_plus, P, (0.0, 0.0))
        assert L_plus == pytest.approx(L_minus, rel=1e-10)
        # relabelling, and positions (hence potential energy) unchanged
        np.testing.assert_allclose(r.q_plus, [q[1], q[0], q[2]])
        assert potential_energy(r.q_plus, P) == pytest.approx(potential_energy(q, P), abs=1e-12)
        # the new swing foot leaves the ground (positive vertical impulse on the new stance foot)
        assert r.impulse_W[1] > 0


def test_impact_energy_loss_seed_value():
    # Seed 001 reports 39.4 % for q- = (pi/6, -pi/6, 0), q'- = (1, 0.2, 0) (its energy-loss sweep).
    r = impact_map([math.pi / 6, -math.pi / 6, 0.0], [1.0, 0.2, 0.0], P)
    assert r.ke_loss_fraction == pytest.approx(0.394, abs=0.0005)


def test_impact_matches_multibody_plant_impulse():
    q, dq = np.array([0.3, -0.3, 0.15]), np.array([1.3, -0.2, 0.4])
    plant, T = make_biped3_multibody(P, floating=True)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, T @ np.concatenate([q, [0.0, 0.0]]))
    De = T.T @ plant.CalcMassMatrix(context) @ T
    foot = plant.GetBodyByName("swing_leg").body_frame()
    from pydrake.multibody.tree import JacobianWrtVariable

    J = plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kV, foot, [0, 0, -P.l2],
                                                plant.world_frame(), plant.world_frame())
    E = J[[0, 2], :] @ T
    A = np.block([[De, -E.T], [E, np.zeros((2, 2))]])
    rhs = np.concatenate([De @ np.concatenate([dq, [0, 0]]), [0, 0]])
    ve = np.linalg.solve(A, rhs)[:5]
    r = impact_map(q, dq, P)
    np.testing.assert_allclose(r.dq_plus, [ve[1], ve[0], ve[2]], atol=1e-10)


def test_params_validation():
    with pytest.raises(UsageError, match="identical"):
        validate_config(Biped3Params(m2=8.0))
    with pytest.raises(UsageError, match="m3"):
        validate_config(Biped3Params(m3=-1.0))


def test_heel_strike_witness_locates_impact():
    from pydrake.systems.analysis import Simulator

    from leglab.systems.biped3.walker import Biped3Walker

    walker = Biped3Walker()
    sim = Simulator(walker)
    context = sim.get_mutable_context()
    accuracy = 1e-6
    context.SetAccuracy(accuracy)
    sim.get_mutable_integrator().set_target_accuracy(accuracy)
    # Unactuated fall forward from a step start: the swing foot is ahead, high, and comes down.
    q0, dq0 = [0.05, -0.35, 0.0], [1.0, 0.0, 0.0]
    walker.set_state(context, q0, dq0)
    h_before = []

    def monitor(root):
        x = root.get_continuous_state_vector().CopyToVector()
        h_before.append((root.get_time(), x.copy(), int(root.get_discrete_state(0).get_value()[1])))
        from pydrake.systems.framework import EventStatus

        return EventStatus.Succeeded()

    sim.set_monitor(monitor)
    sim.AdvanceTo(1.0)
    steps = walker.GetOutputPort("step_count").Eval(context)[0]
    assert steps >= 1
    t_imp, ke_minus, ke_plus, frac, length = walker.GetOutputPort("impact").Eval(context)
    assert length > 0.05 and ke_plus < ke_minus
    # Reconstruct the pre-impact state: the last monitored state before the event, integrated to
    # t_imp with a tight tolerance, has the swing foot at the ground.
    t_prev, x_prev, _ = [h for h in h_before if h[2] == 0][-1]
    from scipy.integrate import solve_ivp

    sol = solve_ivp(lambda _t, x: [x[3], x[4], x[5], *forward_dynamics(x[:3], x[3:], (0, 0), P)],
                    (t_prev, t_imp), x_prev, rtol=1e-11, atol=1e-11)
    x_minus = sol.y[:, -1]
    z_swf = P.l1 * math.cos(x_minus[0]) - P.l2 * math.cos(x_minus[1])
    assert abs(z_swf) < 1e-4
    # the post-impact (relabelled) state is the impact map of that pre-impact state
    r = impact_map(x_minus[:3], x_minus[3:], P)
    assert r.ke_loss_fraction == pytest.approx(frac, abs=1e-3)


def test_foot_entering_the_guard_from_below_ground_strikes():
    # After a scuff the swing foot is below the ground; it must strike once it is min_step ahead.
    from pydrake.systems.analysis import Simulator

    from leglab.systems.biped3.walker import Biped3Walker, Biped3WalkerConfig

    walker = Biped3Walker(Biped3WalkerConfig(min_step_length_m=0.05))
    sim = Simulator(walker)
    context = sim.get_mutable_context()
    context.SetAccuracy(1e-7)
    sim.get_mutable_integrator().set_target_accuracy(1e-7)
    walker.set_state(context, [0.1, 0.05, 0.0], [0.5, -3.0, 0.0])  # foot 2.5 cm ahead, 2 mm below ground
    assert swing_foot_position([0.1, 0.05, 0.0], P)[1] < 0
    sim.AdvanceTo(0.1)
    assert walker.GetOutputPort("step_count").Eval(context)[0] == 1
    assert walker.GetOutputPort("impact").Eval(context)[4] == pytest.approx(0.05, abs=1e-4)
