"""The Ant quadruped with the sensor suite of Mock and Muknahallipatna 2023 (their Table 1), as one Diagram.

``make_ant(config)`` wires:

    action (8, [-1, 1]) -> joint targets q_d = mid + a * half_range, v_d = 0 -> plant desired state (SAP PD)
                           (torque mode: u = gear * a -> plant actuation)
    plant -> FloatingBaseSensor (torso p_WB, quaternion)    plant -> JointStateSensor (8 angles, 8 rates)
    plant net_actuation (8 loads, PD included)               plant contact_results -> FootContactSensor (4)
    plant -> 9 Accelerometers + 9 Gyroscopes (torso centre; middle of each hip link and each lower leg)
    all of them -> Multiplexer -> SensorNoise (held Gaussian noise, resampled every sensor_period_sec)
                -> "sensors" (89) -> selection of the configuration's groups -> "observation"
    JointFriction (Coulomb friction loss) + StiffnessOffset (servo stiffness change) -> applied_generalized_force

Exported ports:
  input  ``action``       8   normalized targets (or torques) in [-1, 1], actuator order ``ACTUATED_JOINTS``
  output ``observation``  n   the configuration's sensor groups, in ``SENSOR_GROUPS`` order (see ``CONFIGURATIONS``)
  output ``sensors``      89  every noisy sensor, ``SENSOR_GROUPS`` order
  output ``state``        29  the plant state [q (15); v (14)] (ground truth for reward and termination)

IMUs: Drake's ``Accelerometer`` reads the proper acceleration R_SW (a_WS - g) (at rest +9.81 m/s^2 along the
sensor's up axis) and ``Gyroscope`` w_WS expressed in S. With a discrete plant the body accelerations are
those of the last step (they lag the state by one plant step, 10 ms by default).
Frames: W world, B torso, S an IMU frame (axes of the body it is fixed to).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, AffineSystem, ConstantVectorSource, Gain, MatrixGain, Multiplexer
from pydrake.systems.sensors import Accelerometer, Gyroscope

from leglab.models.ant import (ACTUATED_JOINTS, FOOT_POINT_L, HIP_BODIES, HIP_LINK_END_B, LOWER_LEG_BODIES,
                               TORSO_BODY, AntModelConfig, AntPlant, make_ant_plant)
from leglab.systems.actuators.joint_friction import JointFriction
from leglab.systems.actuators.stiffness_offset import StiffnessOffset
from leglab.systems.disturbances.sensor_noise import SensorNoise
from leglab.systems.sensors.floating_base import FloatingBaseSensor
from leglab.systems.sensors.foot_contact import FootContactSensor
from leglab.systems.sensors.joint_state import JointStateSensor
from leglab.systems.sensors.noise_config import SensorNoiseConfig

IMU_BODIES = (TORSO_BODY,) + HIP_BODIES + LOWER_LEG_BODIES
"""The 9 IMUs: torso centre, then the middle of each hip link (legs 1-4), then of each lower leg (legs 1-4)."""
IMU_POSITIONS = np.vstack([np.zeros(3), 0.5 * HIP_LINK_END_B, 0.5 * FOOT_POINT_L])
"""p_BS of each IMU in its body's frame [m]."""

SENSOR_GROUPS = (("body_position", 3), ("body_quaternion", 4), ("actuator_position", 8), ("actuator_velocity", 8),
                 ("actuator_load", 8), ("foot_force", 4), ("accelerometer", 27), ("gyroscope", 27))
"""Sensor groups of the "sensors" port, in order, with their sizes."""

CONFIGURATIONS = {
    "v0": ("body_quaternion",),
    "v1": ("body_quaternion", "actuator_position"),
    "v2": ("body_quaternion", "actuator_position", "actuator_velocity"),
    "v3": ("body_quaternion", "actuator_position", "actuator_velocity", "actuator_load"),
    "v4": ("body_quaternion", "actuator_position", "actuator_velocity", "actuator_load", "foot_force"),
    "v5": ("body_quaternion", "actuator_position", "actuator_velocity", "actuator_load", "foot_force",
           "accelerometer"),
    "v6": ("body_quaternion", "actuator_position", "actuator_velocity", "actuator_load", "foot_force",
           "accelerometer", "gyroscope"),
}
"""The paper's Table 1: cumulative state-space configurations (observation sizes 4, 12, 20, 28, 32, 59, 86)."""


def sensor_slices() -> dict[str, slice]:
    """Where each group lies in the "sensors" vector."""
    slices, start = {}, 0
    for name, size in SENSOR_GROUPS:
        slices[name] = slice(start, start + size)
        start += size
    return slices


def observation_indices(configuration: str) -> np.ndarray:
    """Indices into the "sensors" vector of a configuration's observation."""
    slices = sensor_slices()
    return np.concatenate([np.arange(slices[g].start, slices[g].stop) for g in CONFIGURATIONS[configuration]])


@dataclass
class AntConfig:
    """The Ant diagram: plant, sensor configuration and noise."""

    model: AntModelConfig = field(default_factory=AntModelConfig)
    """Plant, actuation and the MJCF fixes."""
    sensors: str = "v6"
    """Observation configuration of the paper's Table 1: v0 ... v6."""
    noise: SensorNoiseConfig = field(default_factory=SensorNoiseConfig)
    """Gaussian noise of each sensor."""
    noise_period_sec: float = 0.05
    """The noise sample is drawn anew every this long [s] (one agent step)."""
    joint_friction_Nm: float = 0.0
    """Default Coulomb friction loss of each actuated joint [N m] (randomized per episode by the task)."""
    randomizable: bool = True
    """Add the systems domain randomization needs (JointFriction, StiffnessOffset: two Python systems evaluated
    every plant step, ~9 % of a step); without them joint friction is 0 and the servo stiffness is kp."""

    def validate(self, check) -> None:
        check.choice("sensors", tuple(CONFIGURATIONS))
        check.range("noise_period_sec", 1e-4, None)
        check.range("joint_friction_Nm", 0.0, None)


@dataclass
class AntDiagram:
    """Handles returned by ``make_ant``."""

    diagram: Diagram
    ant: AntPlant
    noise: SensorNoise
    joint_friction: JointFriction | None
    """Joint friction loss (None unless ``config.randomizable``)."""
    stiffness_offset: StiffnessOffset | None
    """Servo stiffness change for domain randomization (position mode and ``config.randomizable`` only)."""
    config: AntConfig
    action_port: str = "action"
    observation_port: str = "observation"
    sensors_port: str = "sensors"
    state_port: str = "state"

    @property
    def plant(self):
        return self.ant.plant


def noise_sigma(noise: SensorNoiseConfig) -> np.ndarray:
    """The per-coordinate standard deviations of the "sensors" vector."""
    per_group = {"body_position": noise.body_position_m, "body_quaternion": noise.body_quaternion,
                 "actuator_position": noise.actuator_position_rad,
                 "actuator_velocity": noise.actuator_velocity_rad_per_s, "actuator_load": noise.actuator_load_Nm,
                 "foot_force": noise.foot_force_N, "accelerometer": noise.accelerometer_m_per_s2,
                 "gyroscope": noise.gyroscope_rad_per_s}
    return np.concatenate([per_group[name] * np.ones(size) for name, size in SENSOR_GROUPS])


def make_ant(config: AntConfig | None = None, *, seed: int = 0) -> AntDiagram:
    """Builds the Ant diagram (see the module docstring); ``seed`` is the noise's default seed."""
    config = config or AntConfig()
    builder = DiagramBuilder()
    ant = make_ant_plant(builder, config.model)
    plant, model = ant.plant, ant.model_instance
    n = len(ACTUATED_JOINTS)
    joints = [plant.GetJointByName(name, model) for name in ACTUATED_JOINTS]

    # --- actuation
    if config.model.actuation == "position":
        mid, half = 0.5 * (ant.joint_upper + ant.joint_lower), 0.5 * (ant.joint_upper - ant.joint_lower)
        D = np.vstack([np.diag(half), np.zeros((n, n))])
        targets = builder.AddNamedSystem("joint_targets", AffineSystem(
            np.zeros((0, 0)), np.zeros((0, n)), np.zeros(0), np.zeros((2 * n, 0)), D, np.r_[mid, np.zeros(n)]))
        builder.Connect(targets.get_output_port(), plant.get_desired_state_input_port(model))
        zero = builder.AddNamedSystem("feedforward_torque", ConstantVectorSource(np.zeros(n)))
        builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(model))
        builder.ExportInput(targets.get_input_port(), "action")
    else:
        gear = ant.gear if config.model.scale_torque_by_gear else np.ones(n)
        torque = builder.AddNamedSystem("motor_gear", Gain(gear))
        builder.Connect(torque.get_output_port(), plant.get_actuation_input_port(model))
        builder.ExportInput(torque.get_input_port(), "action")
    friction = stiffness = None
    if config.randomizable:
        friction = builder.AddNamedSystem("joint_friction", JointFriction(plant, joints, config.joint_friction_Nm))
        builder.Connect(plant.get_state_output_port(), friction.get_state_input_port())
        if config.model.actuation == "position":
            stiffness = builder.AddNamedSystem("stiffness_offset", StiffnessOffset(plant, joints))
            builder.Connect(plant.get_state_output_port(), stiffness.get_state_input_port())
            builder.Connect(targets.get_output_port(), stiffness.get_desired_state_input_port())
            forces = builder.AddNamedSystem("joint_torque_sum", Adder(2, plant.num_velocities()))
            builder.Connect(friction.get_generalized_force_output_port(), forces.get_input_port(0))
            builder.Connect(stiffness.get_generalized_force_output_port(), forces.get_input_port(1))
            builder.Connect(forces.get_output_port(), plant.get_applied_generalized_force_input_port())
        else:
            builder.Connect(friction.get_generalized_force_output_port(),
                            plant.get_applied_generalized_force_input_port())

    # --- sensors
    torso = plant.GetBodyByName(TORSO_BODY, model)
    base = builder.AddNamedSystem("base_sensor", FloatingBaseSensor(plant, torso))
    builder.Connect(plant.get_body_poses_output_port(), base.get_body_poses_input_port())
    encoders = builder.AddNamedSystem("joint_sensor", JointStateSensor(plant, joints))
    builder.Connect(plant.get_state_output_port(), encoders.get_state_input_port())
    feet = builder.AddNamedSystem("foot_contact", FootContactSensor(
        plant, [plant.GetBodyByName(name, model) for name in LOWER_LEG_BODIES]))
    builder.Connect(plant.get_contact_results_output_port(), feet.get_contact_results_input_port())
    gravity = plant.gravity_field().gravity_vector()
    accelerometers, gyroscopes = [], []
    for k, (name, p_BS) in enumerate(zip(IMU_BODIES, IMU_POSITIONS)):
        body = plant.GetBodyByName(name, model)
        acc = builder.AddNamedSystem(f"accelerometer_{k}", Accelerometer(body, RigidTransform(p_BS), gravity))
        gyro = builder.AddNamedSystem(f"gyroscope_{k}", Gyroscope(body, RigidTransform(p_BS)))
        for imu in (acc, gyro):
            builder.Connect(plant.get_body_poses_output_port(), imu.get_body_poses_input_port())
            builder.Connect(plant.get_body_spatial_velocities_output_port(), imu.get_body_velocities_input_port())
        builder.Connect(plant.get_body_spatial_accelerations_output_port(), acc.get_body_accelerations_input_port())
        accelerometers.append(acc)
        gyroscopes.append(gyro)

    sizes = [size for _, size in SENSOR_GROUPS[:6]] + [3] * 18
    mux = builder.AddNamedSystem("sensor_mux", Multiplexer(sizes))
    sources = [base.get_position_output_port(), base.get_quaternion_output_port(), encoders.get_position_output_port(),
               encoders.get_velocity_output_port(), plant.get_net_actuation_output_port(model),
               feet.get_normal_force_output_port()]
    sources += [a.get_measurement_output_port() for a in accelerometers]
    sources += [g.get_measurement_output_port() for g in gyroscopes]
    for i, source in enumerate(sources):
        builder.Connect(source, mux.get_input_port(i))
    noise = builder.AddNamedSystem("sensor_noise", SensorNoise(noise_sigma(config.noise),
                                                               period_sec=config.noise_period_sec, seed=seed))
    builder.Connect(mux.get_output_port(), noise.get_signal_input_port())
    total = sum(sizes)
    index = observation_indices(config.sensors)
    select = np.zeros((index.size, total))
    select[np.arange(index.size), index] = 1.0
    observation = builder.AddNamedSystem("observation_select", MatrixGain(select))
    builder.Connect(noise.get_noisy_signal_output_port(), observation.get_input_port())
    builder.ExportOutput(observation.get_output_port(), "observation")
    builder.ExportOutput(noise.get_noisy_signal_output_port(), "sensors")
    builder.ExportOutput(plant.get_state_output_port(), "state")
    diagram = builder.Build()
    diagram.set_name("ant")
    return AntDiagram(diagram, ant, noise, friction, stiffness, config)
