"""WalkingStateEstimator: CoM, measured ZMP, normal forces, momentum and support-frame quantities."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from leglab.models.g1 import SOLE_CENTER_F, SOLE_POINTS_F, make_g1_plant
from leglab.systems.controllers.inverse_dynamics_qp import ContactFoot, InverseDynamicsQp
from leglab.systems.estimators.walking_state_estimator import WalkingStateEstimator, measured_zmp


def test_measured_zmp_formula():
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    forces = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 3.0], [0.0, 0.0, 0.0]])
    zmp, total = measured_zmp(points, forces)
    assert total == 4.0 and np.allclose(zmp, [0.75, 0.0, 0.0])
    # A tangential force at a point above the ZMP plane shifts the ZMP against it.
    zmp, _ = measured_zmp([[0, 0, 0], [0, 0, 0.1]], [[0, 0, 1.0], [1.0, 0, 0.0]])
    assert np.allclose(zmp[:2], [-0.1, 0.0])
    zmp, total = measured_zmp(np.zeros((0, 3)), np.zeros((0, 3)))
    assert total == 0.0 and np.all(np.isnan(zmp))


@pytest.fixture(scope="module")
def standing():
    """G1 held standing by the QP with the CoM shifted 3 cm to the left; estimator wired."""
    builder = DiagramBuilder()
    g1 = make_g1_plant(builder)
    plant = g1.plant
    qp = builder.AddSystem(InverseDynamicsQp(plant, [ContactFoot(b, SOLE_POINTS_F, SOLE_CENTER_F)
                                                     for b in g1.foot_bodies], g1.torso, g1.q0))
    builder.Connect(plant.get_state_output_port(), qp.get_state_input_port())
    builder.Connect(qp.get_tau_output_port(), plant.get_actuation_input_port())
    com0 = plant.CalcCenterOfMassPositionInWorld(plant.CreateDefaultContext())
    src = builder.AddSystem(ConstantVectorSource(np.concatenate([com0 + [0, 0.03, 0], np.zeros(6)])))
    builder.Connect(src.get_output_port(), qp.get_com_desired_input_port())
    est = builder.AddSystem(WalkingStateEstimator(plant, g1.foot_bodies, SOLE_CENTER_F))
    builder.Connect(plant.get_state_output_port(), est.get_state_input_port())
    builder.Connect(plant.get_contact_results_output_port(), est.get_contact_results_input_port())
    support = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(support.get_output_port(), est.get_support_foot_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.5)
    return g1, est, simulator


def test_static_quantities(standing):
    g1, est, simulator = standing
    plant = g1.plant
    root = simulator.get_context()
    pc = plant.GetMyContextFromRoot(root)
    ec = est.GetMyContextFromRoot(root)
    com = est.get_com_output_port().Eval(ec)
    assert np.allclose(com[:3], plant.CalcCenterOfMassPositionInWorld(pc), atol=1e-9)
    assert np.linalg.norm(com[3:]) < 0.01
    # Standing still: the measured ZMP is under the CoM and the feet carry the weight, more on the left.
    zmp = est.get_zmp_output_port().Eval(ec)
    assert np.linalg.norm(zmp[:2] - com[:2]) < 0.01
    assert abs(zmp[2]) < 0.002
    fn = est.get_foot_normal_forces_output_port().Eval(ec)
    weight = plant.CalcTotalMass(pc) * 9.81
    assert abs(fn.sum() - weight) < 0.02 * weight
    assert fn[0] > fn[1] > 0
    assert np.linalg.norm(est.get_angular_momentum_com_output_port().Eval(ec)) < 0.05
    # Support = left sole: the CoM is to its right (negative y in S), the ZMP too.
    sole = est.get_support_sole_pose_output_port().Eval(ec)
    assert np.allclose(sole, est.get_feet_poses_output_port().Eval(ec)[:4])
    assert abs(sole[2]) < 0.003 and abs(sole[3]) < 0.01
    com_s = est.get_com_in_support_output_port().Eval(ec)
    assert np.allclose(com_s[:3], com[:3] - sole[:3], atol=0.01)
    assert -0.12 < com_s[1] < -0.06
    zmp_s = est.get_zmp_in_support_output_port().Eval(ec)
    assert np.allclose(zmp_s[:2], com_s[:2], atol=0.01)


def test_angular_momentum_about_support_includes_linear_part():
    builder = DiagramBuilder()
    g1 = make_g1_plant(builder)
    plant = g1.plant
    est = WalkingStateEstimator(plant, g1.foot_bodies, SOLE_CENTER_F)
    ctx = est.CreateDefaultContext()
    v = np.zeros(plant.num_velocities())
    v[3] = 0.5  # whole robot translating at 0.5 m/s along x (no rotation)
    est.get_state_input_port().FixValue(ctx, np.concatenate([g1.q0, v]))
    from pydrake.multibody.plant import ContactResults
    from pydrake.common.value import AbstractValue
    est.get_contact_results_input_port().FixValue(ctx, AbstractValue.Make(ContactResults()))
    est.get_support_foot_input_port().FixValue(ctx, [1.0])
    L_com = est.get_angular_momentum_com_output_port().Eval(ctx)
    L_sup = est.get_angular_momentum_support_output_port().Eval(ctx)
    com = est.get_com_output_port().Eval(ctx)
    sole = est.get_support_sole_pose_output_port().Eval(ctx)
    mass = plant.CalcTotalMass(plant.CreateDefaultContext())
    assert np.allclose(L_com, 0.0, atol=1e-9)
    expected = np.cross(com[:3] - sole[:3], mass * np.array([0.5, 0.0, 0.0]))
    assert np.allclose(L_sup, expected, atol=1e-6)
    # No contact: ZMP falls back to the CoM projection.
    zmp = est.get_zmp_output_port().Eval(ctx)
    assert np.allclose(zmp[:2], com[:2])
