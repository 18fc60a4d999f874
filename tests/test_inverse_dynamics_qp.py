"""InverseDynamicsQp: achieves feasible commands with consistent dynamics, reports infeasible ones."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from leglab.models.g1 import SOLE_CENTER_F, SOLE_POINTS_F, make_g1_plant
from leglab.systems.controllers.inverse_dynamics_qp import (STATUS_COM_UNACHIEVED, STATUS_OK,
                                                            STATUS_SOLVER_FAILED, ContactFoot, InverseDynamicsQp,
                                                            InverseDynamicsQpConfig)


@pytest.fixture(scope="module")
def g1():
    builder = DiagramBuilder()
    return make_g1_plant(builder)


def _qp(g1, **changes):
    config = dataclasses.replace(InverseDynamicsQpConfig(), **changes)
    feet = [ContactFoot(b, SOLE_POINTS_F, SOLE_CENTER_F) for b in g1.foot_bodies]
    return InverseDynamicsQp(g1.plant, feet, g1.torso, g1.q0, config)


def _solve_once(qp, g1, a_com, x=None):
    """One update at the standing state with desired CoM = current CoM, zero velocity, acceleration a_com."""
    plant = g1.plant
    ctx = plant.CreateDefaultContext()
    p_com = plant.CalcCenterOfMassPositionInWorld(ctx)
    context = qp.CreateDefaultContext()
    qp.get_state_input_port().FixValue(context, plant.GetPositionsAndVelocities(ctx) if x is None else x)
    qp.get_com_desired_input_port().FixValue(context, np.concatenate([p_com, np.zeros(3), a_com]))
    qp.get_contact_mode_input_port().FixValue(context, [1.0, 1.0])
    state = qp.AllocateDiscreteVariables()
    qp.CalcForcedDiscreteVariableUpdate(context, state)
    context.SetDiscreteState(state)
    out = {name: qp.GetOutputPort(name).Eval(context) for name in
           ("tau_command", "status", "contact_forces", "com_acceleration", "generalized_acceleration")}
    return out, ctx


def test_feasible_com_acceleration_achieved_with_consistent_dynamics(g1):
    qp = _qp(g1, com_kp=0.0, com_kd=0.0, w_posture=1e-4)
    a_cmd = np.array([0.3, -0.2, 0.5])
    out, ctx = _solve_once(qp, g1, a_cmd)
    assert out["status"][0] == STATUS_OK
    assert np.allclose(out["com_acceleration"], a_cmd, atol=0.02)
    plant = g1.plant
    vdot, tau, f = out["generalized_acceleration"], out["tau_command"], out["contact_forces"].reshape(-1, 3)
    M = plant.CalcMassMatrix(ctx)
    Cv = plant.CalcBiasTerm(ctx)
    tau_g = plant.CalcGravityGeneralizedForces(ctx)
    Jt_f = np.zeros(plant.num_velocities())
    for i, body in enumerate(g1.foot_bodies):
        Jp = plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, body.body_frame(),
                                                     SOLE_POINTS_F.T, plant.world_frame(), plant.world_frame())
        Jt_f += Jp.T @ f[4 * i:4 * i + 4].ravel()
    residual = M @ vdot + Cv - tau_g - plant.MakeActuationMatrix() @ tau - Jt_f
    assert np.max(np.abs(residual)) < 1e-2  # N or N*m, against ~330 N of weight
    # Total normal force = m (g + a_z); all normal forces unilateral and inside the friction pyramid.
    mass = plant.CalcTotalMass(ctx)
    assert abs(f[:, 2].sum() - mass * (9.81 + a_cmd[2])) < 2.0
    assert np.all(f[:, 2] >= -1e-3)
    assert np.all(np.abs(f[:, :2]) <= 0.6 * f[:, 2:3] + 1e-3)
    assert np.all(np.abs(tau) <= [88, 139, 88, 139, 35, 35] * 2)


@pytest.mark.parametrize("a_cmd", [[0.0, 0.0, -15.0], [8.0, 0.0, 0.0]],
                         ids=["pull_on_ground", "beyond_friction"])
def test_infeasible_com_acceleration_reported(g1, a_cmd):
    qp = _qp(g1, com_kp=0.0, com_kd=0.0)
    out, _ = _solve_once(qp, g1, np.array(a_cmd))
    assert out["status"][0] == STATUS_COM_UNACHIEVED
    f = out["contact_forces"].reshape(-1, 3)
    assert np.all(f[:, 2] >= -1e-3)  # it did not pull on the ground to try
    assert np.all(np.isfinite(out["tau_command"]))


def test_solver_failure_reported_not_raised(g1):
    qp = _qp(g1)
    x = np.concatenate([g1.q0, np.full(g1.plant.num_velocities(), np.nan)])
    out, _ = _solve_once(qp, g1, np.zeros(3), x=x)
    assert out["status"][0] == STATUS_SOLVER_FAILED
    assert np.all(np.isfinite(out["tau_command"]))


def test_closed_loop_tracks_sideways_com_shift(g1):
    builder = DiagramBuilder()
    h = make_g1_plant(builder)
    plant = h.plant
    qp = builder.AddSystem(_qp(h))
    builder.Connect(plant.get_state_output_port(), qp.get_state_input_port())
    builder.Connect(qp.get_tau_output_port(), plant.get_actuation_input_port())
    com0 = plant.CalcCenterOfMassPositionInWorld(plant.CreateDefaultContext())
    target = com0 + [0.0, 0.04, 0.0]
    src = builder.AddSystem(ConstantVectorSource(np.concatenate([target, np.zeros(6)])))
    builder.Connect(src.get_output_port(), qp.get_com_desired_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(2.0)
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    com = plant.CalcCenterOfMassPositionInWorld(plant_context)
    assert np.linalg.norm(com[:2] - target[:2]) < 0.003
    assert abs(com[2] - target[2]) < 0.005
    qp_context = qp.GetMyContextFromRoot(simulator.get_context())
    assert qp.get_status_output_port().Eval(qp_context)[0] == STATUS_OK
