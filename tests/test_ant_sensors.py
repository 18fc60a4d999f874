"""Each Ant sensor against ground truth, at rest and in a known motion (systems/sensors/, diagrams/ant.py)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.analysis import Simulator

from leglab.diagrams.ant import (CONFIGURATIONS, IMU_BODIES, IMU_POSITIONS, SENSOR_GROUPS, AntConfig, make_ant,
                                 noise_sigma, observation_indices, sensor_slices)
from leglab.models.ant import ACTUATED_JOINTS, LOWER_LEG_BODIES, TORSO_BODY, default_positions
from leglab.systems.sensors.floating_base import canonical_quaternion
from leglab.systems.sensors.noise_config import SensorNoiseConfig

G = 9.81
EXACT = SensorNoiseConfig(*([0.0] * 8))
S = sensor_slices()


def _diagram(noise: SensorNoiseConfig = EXACT):
    h = make_ant(AntConfig(noise=noise, noise_period_sec=0.005))
    context = h.diagram.CreateDefaultContext()
    pc = h.plant.GetMyMutableContextFromRoot(context)
    h.plant.SetPositions(pc, default_positions(h.ant))
    return h, context, pc


def _hold_pose_action(h, pc) -> np.ndarray:
    mid, half = 0.5 * (h.ant.joint_upper + h.ant.joint_lower), 0.5 * (h.ant.joint_upper - h.ant.joint_lower)
    q = np.array([h.plant.GetJointByName(n).get_angle(pc) for n in ACTUATED_JOINTS])
    return (q - mid) / half


@pytest.fixture(scope="module")
def at_rest():
    h, context, pc = _diagram()
    h.diagram.GetInputPort("action").FixValue(context, _hold_pose_action(h, pc))
    Simulator(h.diagram, context).AdvanceTo(3.0)
    return h, context, pc, h.diagram.GetOutputPort("sensors").Eval(context)


def test_sensor_vector_layout():
    assert sum(size for _, size in SENSOR_GROUPS) == 89
    sizes = {k: observation_indices(k).size for k in CONFIGURATIONS}
    assert sizes == {"v0": 4, "v1": 12, "v2": 20, "v3": 28, "v4": 32, "v5": 59, "v6": 86}  # the paper's Table 1


def test_at_rest_base_encoders_loads(at_rest):
    h, context, pc, s = at_rest
    plant = h.plant
    X_WB = plant.EvalBodyPoseInWorld(pc, plant.GetBodyByName(TORSO_BODY))
    assert s[S["body_position"]] == pytest.approx(X_WB.translation(), abs=1e-12)
    assert s[S["body_quaternion"]] == pytest.approx([1, 0, 0, 0], abs=1e-6)
    q = np.array([plant.GetJointByName(n).get_angle(pc) for n in ACTUATED_JOINTS])
    assert s[S["actuator_position"]] == pytest.approx(q, abs=1e-12)
    assert np.abs(s[S["actuator_velocity"]]).max() < 1e-3
    # Load = the plant's net actuation (PD included), small when standing.
    assert s[S["actuator_load"]] == pytest.approx(plant.get_net_actuation_output_port().Eval(pc), abs=1e-12)
    assert np.abs(s[S["actuator_load"]]).max() < 1.0


def test_at_rest_foot_forces_carry_the_weight(at_rest):
    h, context, pc, s = at_rest
    weight = h.plant.CalcTotalMass(pc) * G
    feet = s[S["foot_force"]]
    assert feet.sum() == pytest.approx(weight, rel=1e-3)
    assert feet == pytest.approx(weight / 4 * np.ones(4), rel=0.02)  # symmetric stance


def test_at_rest_imus_read_gravity_and_no_rotation(at_rest):
    h, context, pc, s = at_rest
    acc = s[S["accelerometer"]].reshape(9, 3)
    gyro = s[S["gyroscope"]].reshape(9, 3)
    assert acc[0] == pytest.approx([0, 0, G], abs=1e-3)  # torso IMU, axes of the upright torso
    for k, name in enumerate(IMU_BODIES):
        R_WS = h.plant.EvalBodyPoseInWorld(pc, h.plant.GetBodyByName(name)).rotation()
        assert acc[k] == pytest.approx(R_WS.inverse().multiply(np.array([0, 0, G])), abs=1e-3)  # R_SW (-g)
    assert np.abs(gyro).max() < 1e-4


def test_known_motion_spinning_free_fall():
    """The Ant in the air, spinning about W_z at 2 rad/s and moving at 1 m/s along W_x, in free fall."""
    h, context, pc = _diagram()
    plant = h.plant
    torso = plant.GetBodyByName(TORSO_BODY)
    X_WB = RigidTransform(RotationMatrix.MakeZRotation(0.3), [0.0, 0.0, 3.0])
    plant.SetFreeBodyPose(pc, torso, X_WB)
    q_joints = np.array([plant.GetJointByName(n).get_angle(pc) for n in ACTUATED_JOINTS])
    h.diagram.GetInputPort("action").FixValue(context, _hold_pose_action(h, pc))
    w, v = 2.0, 1.0
    # Every body rotates with the torso (joints held at rest): the whole Ant is one rigid body spinning about
    # the torso's vertical axis.
    plant.SetFreeBodySpatialVelocity(pc, torso, SpatialVelocity([0, 0, w], [v, 0, 0]))
    s = h.diagram.GetOutputPort("sensors").Eval(context)
    assert s[S["body_position"]] == pytest.approx([0, 0, 3.0], abs=1e-12)
    assert s[S["body_quaternion"]] == pytest.approx(canonical_quaternion(X_WB.rotation().ToQuaternion().wxyz()))
    assert s[S["actuator_position"]] == pytest.approx(q_joints)
    gyro = s[S["gyroscope"]].reshape(9, 3)
    for k, name in enumerate(IMU_BODIES):
        R_WS = plant.EvalBodyPoseInWorld(pc, plant.GetBodyByName(name)).rotation()
        assert gyro[k] == pytest.approx(R_WS.inverse().multiply(np.array([0, 0, w])), abs=1e-9)
    # After a few steps (accelerations lag one discrete step): the torso IMU on the spin axis is in free
    # fall and reads ~0; a lower-leg IMU at radius r from the axis reads the centripetal w^2 r towards it.
    Simulator(h.diagram, context).AdvanceTo(0.02)
    s = h.diagram.GetOutputPort("sensors").Eval(context)
    acc = s[S["accelerometer"]].reshape(9, 3)
    assert np.linalg.norm(acc[0]) < 0.05
    assert np.abs(s[S["foot_force"]]).max() == 0.0  # in the air
    X_WT = plant.EvalBodyPoseInWorld(pc, torso)
    k = 1 + 4  # first lower-leg IMU
    X_WS = plant.EvalBodyPoseInWorld(pc, plant.GetBodyByName(IMU_BODIES[k])).multiply(RigidTransform(IMU_POSITIONS[k]))
    r_W = X_WS.translation() - X_WT.translation()
    r_W[2] = 0.0  # distance from the vertical spin axis through the torso centre
    w_now = plant.EvalBodySpatialVelocityInWorld(pc, torso).rotational()[2]
    expected_W = -w_now**2 * r_W
    assert X_WS.rotation().multiply(acc[k]) == pytest.approx(expected_W, abs=0.05 * np.linalg.norm(expected_W) + 0.02)
    # And the torso has moved 2 cm along x at 1 m/s.
    assert s[S["body_position"]][0] == pytest.approx(v * 0.02, abs=1e-3)


def test_known_motion_joint_rate():
    h, context, pc = _diagram()
    plant = h.plant
    joint = plant.GetJointByName("ankle_1")
    joint.set_angular_rate(pc, 0.7)
    s = h.diagram.GetOutputPort("sensors").Eval(context)
    assert s[S["actuator_velocity"]][ACTUATED_JOINTS.index("ankle_1")] == pytest.approx(0.7)


def test_foot_contact_equals_contact_results_per_foot():
    """Standing: each foot's reading is the normal force of its own contact points (flat floor: along W_z)."""
    h, context, pc = _diagram()
    plant = h.plant
    h.diagram.GetInputPort("action").FixValue(context, _hold_pose_action(h, pc))
    Simulator(h.diagram, context).AdvanceTo(2.0)
    s = h.diagram.GetOutputPort("sensors").Eval(context)
    results = plant.get_contact_results_output_port().Eval(pc)
    feet = {int(plant.GetBodyByName(n).index()): i for i, n in enumerate(LOWER_LEG_BODIES)}
    expected = np.zeros(4)
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        for body in (info.bodyA_index(), info.bodyB_index()):
            if int(body) in feet:
                expected[feet[int(body)]] += abs(info.contact_force()[2])  # flat floor: normal = W_z
    assert s[S["foot_force"]] == pytest.approx(expected, rel=1e-9)


def test_noise_is_seeded_and_has_the_configured_spread():
    noise = SensorNoiseConfig()
    h, context, pc = _diagram(noise)
    sigma = noise_sigma(noise)
    samples = []
    h.diagram.GetInputPort("action").FixValue(context, _hold_pose_action(h, pc))
    sim = Simulator(h.diagram, context)
    for k in range(1, 201):
        sim.AdvanceTo(k * 0.005)
        samples.append(h.noise.get_noise_output_port().Eval(h.noise.GetMyContextFromRoot(context)))
    samples = np.array(samples)
    measured = samples.std(axis=0)
    assert measured == pytest.approx(sigma, rel=0.25)
    h2, context2, pc2 = _diagram(noise)
    h2.diagram.GetInputPort("action").FixValue(context2, _hold_pose_action(h2, pc2))
    sim2 = Simulator(h2.diagram, context2)
    sim2.AdvanceTo(0.005 * 200)
    assert h2.noise.get_noise_output_port().Eval(h2.noise.GetMyContextFromRoot(context2)) == pytest.approx(samples[-1])
