"""The prepared Go2: loads in Drake, 12 actuators with URDF limits, stands 5 s under SAP's implicit PD, falls are
detected; leg kinematics match Drake's."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from leglab.models.go2 import LEGS, P_BH, Go2PlantConfig, make_go2_plant
from leglab.systems.quadruped.fall_detector import FallDetector, base_tilt
from leglab.systems.quadruped.observation import rotation_wb
from leglab.systems.quadruped.leg_kinematics import foot_jacobian, foot_position, leg_ik, side_sign


def _standing_diagram(time_step: float):
    builder = DiagramBuilder()
    go2 = make_go2_plant(builder, Go2PlantConfig(time_step=time_step))
    targets = builder.AddSystem(ConstantVectorSource(np.concatenate([go2.q_nominal_joints, np.zeros(12)])))
    builder.Connect(targets.get_output_port(), go2.plant.get_desired_state_input_port(go2.model))
    nx = go2.plant.num_positions() + go2.plant.num_velocities()
    fall = builder.AddSystem(FallDetector(nx, period_sec=0.02))
    builder.Connect(go2.plant.get_state_output_port(), fall.get_plant_state_input_port())
    return builder.Build(), go2, fall


def test_model_loads_with_actuators_limits_and_hip_collisions():
    builder = DiagramBuilder()
    go2 = make_go2_plant(builder)
    plant = go2.plant
    assert plant.num_actuators() == 12
    assert plant.num_positions() == 19 and plant.num_velocities() == 18
    np.testing.assert_allclose(go2.effort_limits, [23.7, 23.7, 45.43] * 4)
    context = plant.CreateDefaultContext()
    assert plant.CalcTotalMass(context) == pytest.approx(16.085, abs=1e-3)
    inspector = go2.scene_graph.model_inspector()
    for leg in LEGS:  # every hip has a collision cylinder (upstream the front hips have none)
        hip = plant.GetBodyByName(f"{leg}_hip")
        assert len(plant.GetCollisionGeometriesForBody(hip)) == 1
        foot = plant.GetCollisionGeometriesForBody(plant.GetBodyByName(f"{leg}_foot"))
        assert inspector.GetShape(foot[0]).radius() == pytest.approx(0.022)
    assert plant.get_discrete_contact_approximation().name == "kSap"


@pytest.mark.parametrize("time_step", [0.005, 0.01])
def test_stands_five_seconds(time_step):
    diagram, go2, fall = _standing_diagram(time_step)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(5.0)
    context = simulator.get_context()
    pc = go2.plant.GetMyContextFromRoot(context)
    q, v = go2.plant.GetPositions(pc), go2.plant.GetVelocities(pc)
    assert 0.2 < q[6] < 0.35  # base height, m
    assert base_tilt(q[0:4]) < np.deg2rad(3)
    assert np.abs(v).max() < 0.05
    assert np.linalg.norm(q[4:6]) < 0.05  # settles under the soft PD (sags ~0.2 rad) with a few cm of slide
    assert fall.get_fallen_output_port().Eval(fall.GetMyContextFromRoot(context))[0] == 0.0


def test_fall_is_detected_after_the_hold_time():
    diagram, go2, fall = _standing_diagram(0.01)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    pc = go2.plant.GetMyMutableContextFromRoot(context)
    q = go2.q0.copy()
    q[0:4] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]  # rolled 90 deg onto its side
    q[6] = 0.25
    go2.plant.SetPositions(pc, q)
    fc = fall.GetMyContextFromRoot(context)
    simulator.AdvanceTo(0.5)
    assert fall.get_fallen_output_port().Eval(fc)[0] == 0.0  # tilted, but not yet for 1 s
    simulator.AdvanceTo(1.6)
    assert fall.get_tilt_output_port().Eval(fc)[0] > np.deg2rad(60)
    assert fall.get_fallen_output_port().Eval(fc)[0] == 1.0


def test_a_tumbling_base_drifts_its_state_quaternion_and_tilt_and_rotation_ignore_the_length():
    """A discrete plant does not renormalize the state's quaternion (drake#14800): base_tilt and rotation_wb
    must agree with Drake's own (normalized) base pose whatever the length."""
    diagram, go2, _ = _standing_diagram(0.01)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    pc = go2.plant.GetMyMutableContextFromRoot(context)
    q = go2.q0.copy()
    q[6] = 0.6
    go2.plant.SetPositions(pc, q)
    v = np.zeros(go2.plant.num_velocities())
    v[0:3] = [6.0, 2.0, 1.0]  # w_WB: tumbling as it drops
    go2.plant.SetVelocities(pc, v)
    simulator.AdvanceTo(0.8)
    quat = go2.plant.GetPositions(pc)[0:4]
    assert abs(np.linalg.norm(quat) - 1.0) > 0.01  # the drift this test is about
    R = go2.plant.EvalBodyPoseInWorld(pc, go2.base).rotation().matrix()
    assert np.allclose(rotation_wb(quat), R, atol=1e-9)
    assert base_tilt(quat) == pytest.approx(np.arccos(np.clip(R[2, 2], -1, 1)), abs=1e-9)


def test_leg_kinematics_match_drake():
    builder = DiagramBuilder()
    go2 = make_go2_plant(builder)
    plant = go2.plant
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    q = plant.GetPositions(context)
    angles = rng.uniform([-0.5, 0.3, -2.4], [0.5, 1.4, -1.0], (4, 3))
    for i in range(4):
        q[go2.q_indices[3 * i:3 * i + 3]] = angles[i]
    plant.SetPositions(context, q)
    X_WB = plant.EvalBodyPoseInWorld(context, go2.base)
    for i, leg in enumerate(LEGS):
        p_BF = X_WB.inverse().multiply(plant.EvalBodyPoseInWorld(context, go2.feet[i]).translation())
        sign = side_sign(leg)
        np.testing.assert_allclose(foot_position(angles[i], sign), p_BF - P_BH[leg], atol=1e-9)
        np.testing.assert_allclose(leg_ik(p_BF - P_BH[leg], sign), angles[i], atol=1e-9)
        eps = 1e-6
        numeric = np.column_stack([(foot_position(angles[i] + d, sign) - foot_position(angles[i] - d, sign)) / (2 * eps)
                                   for d in np.eye(3) * eps])
        np.testing.assert_allclose(foot_jacobian(angles[i], sign), numeric, atol=1e-7)
