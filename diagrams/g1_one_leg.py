"""One-leg balance of the Unitree G1: the RoboCup one-leg thesis's task, for an agent and for a model.

Two builders share the plant, the sensors and the task's measurements:

``make_g1_one_leg_env`` (the agent's diagram, ``leglab/G1OneLeg-v0``)::

    action (velocity commands, [-1, 1]) -> JointVelocityCommand -> plant desired_state (implicit PD, SAP)
    plant -> SoleForceSensors (4 per foot) -> OneLegBalanceFeatures -> OneLegReward
          -> Gyroscope + Accelerometer (imu_in_torso) -> OneLegObservation (normalized to [-1, 1])

``make_g1_one_leg_qp`` (the model-based controller)::

    OneLegBalanceController (time schedule) -> InverseDynamicsQp (torques) -> plant
    plant -> SoleForceSensors -> OneLegBalanceFeatures (the same measurements as the agent's)

``make_g1_one_leg_residual_env`` (``--controller residual``)::

    the QP diagram, with action ([-1, 1]) -> ResidualTorque: tau = tau_QP + action * fraction * effort limit
    (on the agent's action joints) -> plant; observation as the agent's, plus the schedule's phase

Rates: the thesis steps PyBullet at 240 Hz and its agent every 5 steps (48 Hz). Drake-friendly nearest:
the env's plant steps at 250 Hz (4 ms) and the agent every 5 plant steps (20 ms, 50 Hz); the QP diagram's
plant steps at 500 Hz (2 ms, the step the walking stack is tested at) with the QP at 100 Hz.

Reward (the thesis's section 3.5.3, ``reward_terms``), each term times its multiplier from config::

    foot_height        y if y <= h* else 2 h* - y        y: lifted sole height [m], h* = 5 cm
    contact_points     (n / 4)^2                         n: support sole sensors in contact
    com_above_support  1 if the CoM is over the shrunken support polygon else 0
    com_distance       -d                                d: CoM distance to the polygon centre [m]
    torso_upright      cos(tilt)^3
    failure            fail_penalty (-10) instead of the sum, when the torso tilts past 30 deg
                       ("fall") or the support sole rises more than 2 cm ("support_lift")

Frames: W world (z up), F foot body, S sole frame, T torso, I the torso IMU frame (``imu_in_torso``).

Exported ports (env diagram): input ``action``; outputs ``observation``, ``reward`` (1),
``reward_terms`` (5, weighted, ``TERM_NAMES`` order), ``features`` (``FEATURE_NAMES``), ``plant_state``,
``sole_forces`` (8, N), ``velocity_command`` (rad/s). QP diagram: ``features``, ``reward``,
``reward_terms``, ``plant_state``, ``sole_forces``, ``id_status``, ``phase``, ``tau_command``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from pydrake.systems.sensors import Accelerometer, Gyroscope

from leglab.config import validate_config
from leglab.diagrams.recording import add_meshcat
from leglab.errors import check_range
from leglab.models.g1 import SOLE_CENTER_F, SOLE_POINTS_F, G1Handles, G1PlantConfig, effort_limits, make_g1_plant
from leglab.systems.controllers.inverse_dynamics_qp import ContactFoot, InverseDynamicsQp, InverseDynamicsQpConfig
from leglab.systems.controllers.joint_velocity_command import JointVelocityCommand
from leglab.systems.controllers.one_leg_balance import (SIDES, OneLegBalanceConfig,
                                                        OneLegBalanceController, ResidualTorque)
from leglab.systems.disturbances.concatenator import SpatialForceConcatenator
from leglab.systems.disturbances.external_force_source import ExternalForceConfig, ExternalForceSource
from leglab.systems.disturbances.scheduled_push import Push, ScheduledPushSource
from leglab.systems.estimators.one_leg_balance_features import OneLegBalanceFeatures
from leglab.systems.policies.one_leg_observation import OneLegObservation, OneLegObservationConfig
from leglab.systems.rewards.one_leg_reward import OneLegReward, OneLegRewardConfig, failure_reason
from leglab.systems.sensors.sole_force_sensors import SoleForceSensors

GRAVITY_W = np.array([0.0, 0.0, -9.81])
"""Gravity in W [m/s^2] (MultibodyPlant's default)."""

IMU_BODY = "imu_in_torso"
"""The G1's torso IMU link (the thesis reads the Nao's torso IMU)."""

LEG_JOINT_NAMES = ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
SHOULDER_JOINT_NAMES = ("shoulder_pitch", "shoulder_roll")


# --- configs ---------------------------------------------------------------------------------------
SOLE_NEAR_RIGID_THRESHOLD = 0.01
"""SAP near-rigid threshold of both one-leg plants: stiff soles, so that a G1 with its CoM over one sole stands
(with Drake's default, 1.0, the soles are soft enough to tip it over; see ``G1PlantConfig``)."""


def _env_plant() -> G1PlantConfig:
    return G1PlantConfig(variant="full", time_step=0.004, pd_kp=1000.0, pd_kd=20.0,
                         sap_near_rigid_threshold=SOLE_NEAR_RIGID_THRESHOLD)


def _qp_plant() -> G1PlantConfig:
    return G1PlantConfig(variant="full", time_step=0.002, sap_near_rigid_threshold=SOLE_NEAR_RIGID_THRESHOLD)


def _random_pushes() -> ExternalForceConfig:
    return ExternalForceConfig(body_names=["torso_link"], probability_per_period=0.005, period_sec=0.02,
                               magnitude_min_N=10.0, magnitude_max_N=40.0, duration_sec=0.1, horizontal_only=True,
                               start_time_sec=1.0)


@dataclass
class G1OneLegEnvConfig:
    """The agent's diagram: plant, action joints, observation, reward, pushes."""

    g1: G1PlantConfig = field(default_factory=_env_plant)
    """Plant (full 29-dof G1, 4 ms SAP step, implicit joint PD that tracks the velocity commands)."""
    lift_foot: str = "right"
    """The foot to lift ("left" or "right"); the other one supports."""
    shoulders: bool = False
    """Add the shoulder pitch and roll joints to the action joints (the thesis's 14-joint action space)."""
    velocity_fraction: float = 0.1
    """Commanded velocity of |action| = 1, as a fraction of each joint's maximum (thesis: 10 %)."""
    initial_joint_noise_rad: float = 0.01
    """Initial action-joint angles: standing pose + uniform noise in +-this [rad] (seeded reset)."""
    observation: OneLegObservationConfig = field(default_factory=OneLegObservationConfig)
    """Observation normalization."""
    reward: OneLegRewardConfig = field(default_factory=OneLegRewardConfig)
    """Reward multipliers and failure thresholds."""
    random_pushes: bool = False
    """Random horizontal torso pushes (``random_push``), the thesis's planned training noise."""
    random_push: ExternalForceConfig = field(default_factory=_random_pushes)
    """Random pushes: bodies, probability per period, magnitudes [N], duration [s]; reseeded at reset."""
    pushes: list[Push] = field(default_factory=list)
    """Scheduled pushes (start [s], body, force in W [N], duration [s])."""

    def validate(self, check) -> None:
        check.choice("lift_foot", SIDES)
        check.range("velocity_fraction", 1e-3, 1.0)
        check.range("initial_joint_noise_rad", 0.0, 0.2)
        if self.g1.pd_kp <= 0:
            check.fail("g1", "g1.pd_kp must be > 0: the velocity commands are tracked by the plant's joint PD")


@dataclass
class G1OneLegQpConfig:
    """The model-based diagram: plant, schedule, QP, pushes."""

    g1: G1PlantConfig = field(default_factory=_qp_plant)
    """Plant (full 29-dof G1, 2 ms SAP step, torque control)."""
    balance: OneLegBalanceConfig = field(default_factory=OneLegBalanceConfig)
    """The time schedule: CoM shift, lift to 5 cm, hold."""
    id_qp: InverseDynamicsQpConfig = field(default_factory=InverseDynamicsQpConfig)
    """Whole-body inverse-dynamics QP."""
    reward: OneLegRewardConfig = field(default_factory=OneLegRewardConfig)
    """The task's measurements and failure thresholds (the same as the agent's)."""
    initial_joint_noise_rad: float = 0.01
    """Initial leg-joint angles: standing pose + uniform noise in +-this [rad] (seeded)."""
    random_pushes: bool = False
    """Random horizontal torso pushes (``random_push``)."""
    random_push: ExternalForceConfig = field(default_factory=_random_pushes)
    """Random pushes: bodies, probability per period, magnitudes [N], duration [s]."""
    pushes: list[Push] = field(default_factory=list)
    """Scheduled pushes (start [s], body, force in W [N], duration [s])."""

    def validate(self, check) -> None:
        check.range("initial_joint_noise_rad", 0.0, 0.2)
        if self.g1.pd_kp > 0 or self.g1.pd_kd > 0:
            check.fail("g1", "the QP commands torques: g1.pd_kp and g1.pd_kd must be 0")


# --- handles ---------------------------------------------------------------------------------------
@dataclass
class G1OneLegHandles:
    """Named pieces of a one-leg diagram."""

    diagram: Diagram
    g1: G1Handles
    plant: MultibodyPlant
    sensors: SoleForceSensors
    features: OneLegBalanceFeatures
    reward_config: OneLegRewardConfig
    support_foot: int
    """0 (left) or 1 (right): the foot that stays down."""
    noise_joints: np.ndarray
    """Position indices the seeded reset perturbs."""
    noise_rad: float
    command: JointVelocityCommand | None = None
    observation: OneLegObservation | None = None
    controller: OneLegBalanceController | None = None
    id_qp: InverseDynamicsQp | None = None
    random_pushes: ExternalForceSource | None = None
    pushes: ScheduledPushSource | None = None
    action_joints: tuple = ()
    """Names of the action joints (env)."""
    meshcat: object = None
    visualizer: object = None

    def output(self, name: str, root_context) -> np.ndarray:
        """Value of an exported output [units of that port]."""
        return np.array(self.diagram.GetOutputPort(name).Eval(root_context))

    def set_initial_state(self, root_context, rng: np.random.Generator) -> None:
        """Standing pose + seeded uniform joint noise, zero velocity; the velocity targets (env) start at
        the perturbed angles; random pushes reseeded from ``rng``."""
        plant = self.plant
        pc = plant.GetMyMutableContextFromRoot(root_context)
        q = self.g1.q0.copy()
        if self.noise_rad > 0 and len(self.noise_joints):
            q[self.noise_joints] += rng.uniform(-self.noise_rad, self.noise_rad, len(self.noise_joints))
        plant.SetPositions(pc, q)
        plant.SetVelocities(pc, np.zeros(plant.num_velocities()))
        if self.command is not None:
            iq = np.array([plant.get_joint_actuator(i).joint().position_start()
                           for i in plant.GetJointActuatorIndices()])
            self.command.set_targets(self.command.GetMyMutableContextFromRoot(root_context), q[iq])
        if self.random_pushes is not None:
            self.random_pushes.reset(self.random_pushes.GetMyMutableContextFromRoot(root_context), rng)


class OneLegTermination:
    """``fn(diagram, context) -> reason | None`` for DrakeEnv and run loops: ``failure_reason`` of the features."""

    def __init__(self, handles: G1OneLegHandles):
        self._port = handles.diagram.GetOutputPort("features")
        self._config = handles.reward_config

    def __call__(self, diagram, context) -> str | None:
        return failure_reason(self._port.Eval(context), self._config)


# --- builders --------------------------------------------------------------------------------------
def _add_common(builder: DiagramBuilder, g1_config: G1PlantConfig, support_foot: int, reward_config: OneLegRewardConfig,
                random_pushes: bool, random_push: ExternalForceConfig, pushes: list[Push]):
    g1 = make_g1_plant(builder, g1_config)
    plant = g1.plant
    plant.set_name("plant")
    sensors = builder.AddNamedSystem("sole_sensors",
                                     SoleForceSensors(plant, g1.scene_graph, g1.foot_bodies, SOLE_POINTS_F))
    builder.Connect(plant.get_contact_results_output_port(), sensors.get_contact_results_input_port())
    features = builder.AddNamedSystem("features", OneLegBalanceFeatures(
        plant, g1.foot_bodies, SOLE_POINTS_F, SOLE_CENTER_F, g1.torso, support_foot=support_foot,
        support_shrink=reward_config.support_shrink, contact_threshold_N=reward_config.contact_threshold_N))
    builder.Connect(plant.get_state_output_port(), features.get_state_input_port())
    builder.Connect(sensors.get_sole_forces_output_port(), features.get_sole_forces_input_port())
    rew = builder.AddNamedSystem("reward", OneLegReward(reward_config))
    builder.Connect(features.get_features_output_port(), rew.get_features_input_port())

    forces = builder.AddNamedSystem("forces", SpatialForceConcatenator(2))
    builder.Connect(forces.get_spatial_forces_output_port(), plant.get_applied_spatial_force_input_port())
    random_source = scheduled = None
    if random_pushes:
        random_source = builder.AddNamedSystem("random_pushes", ExternalForceSource(random_push, plant))
        builder.Connect(random_source.get_spatial_forces_output_port(), forces.get_spatial_forces_input_port(0))
    if pushes:
        scheduled = builder.AddNamedSystem("pushes", ScheduledPushSource(pushes, plant))
        builder.Connect(scheduled.get_spatial_forces_output_port(), forces.get_spatial_forces_input_port(1))

    builder.ExportOutput(features.get_features_output_port(), "features")
    builder.ExportOutput(rew.GetOutputPort("reward"), "reward")
    builder.ExportOutput(rew.GetOutputPort("reward_terms"), "reward_terms")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(sensors.get_sole_forces_output_port(), "sole_forces")
    return g1, sensors, features, random_source, scheduled


def _finish(builder: DiagramBuilder, g1: G1Handles, meshcat, name: str):
    visualizer = None
    if meshcat is not None:
        meshcat, visualizer = add_meshcat(builder, g1.scene_graph, meshcat)
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram, meshcat, visualizer


def action_joint_names(lift_foot: str, shoulders: bool) -> tuple[str, ...]:
    """The thesis's action joints: the support leg (6), the lifted leg without its ankle (4), optionally the
    shoulders' pitch and roll (4)."""
    support = SIDES[1 - SIDES.index(lift_foot)]
    names = [f"{support}_{j}_joint" for j in LEG_JOINT_NAMES]
    names += [f"{lift_foot}_{j}_joint" for j in LEG_JOINT_NAMES[:4]]
    if shoulders:
        names += [f"{side}_{j}_joint" for side in SIDES for j in SHOULDER_JOINT_NAMES]
    return tuple(names)


def make_g1_one_leg_env(config: G1OneLegEnvConfig | None = None, *, meshcat=None) -> G1OneLegHandles:
    """Builds the agent's diagram (see the module docstring). Never mutates ``config``."""
    config = config or G1OneLegEnvConfig()

    validate_config(config)
    support = 1 - SIDES.index(config.lift_foot)
    builder = DiagramBuilder()
    g1, sensors, features, random_source, scheduled = _add_common(
        builder, config.g1, support, config.reward, config.random_pushes, config.random_push, config.pushes)
    plant = g1.plant

    actuators = list(plant.GetJointActuatorIndices())
    joints = [plant.get_joint_actuator(i).joint() for i in actuators]
    names = action_joint_names(config.lift_foot, config.shoulders)
    by_name = {j.name(): k for k, j in enumerate(joints)}
    act = np.array([by_name[n] for n in names])
    q_lo = np.array([j.position_lower_limits()[0] for j in joints])
    q_hi = np.array([j.position_upper_limits()[0] for j in joints])
    v_max = np.array([j.velocity_upper_limits()[0] for j in joints])
    iq = np.array([j.position_start() for j in joints])
    v_cap = config.velocity_fraction * v_max[act]
    command = builder.AddNamedSystem("velocity_command", JointVelocityCommand(
        act, v_cap, q_lo, q_hi, g1.q0[iq], config.g1.time_step))
    builder.Connect(command.get_desired_state_output_port(), plant.get_desired_state_input_port(g1.model))
    zero = builder.AddNamedSystem("zero_torque", ConstantVectorSource(np.zeros(plant.num_actuators())))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port())

    obs = _add_observation(builder, g1, sensors, act, config.observation)

    builder.ExportInput(command.get_action_input_port(), "action")
    builder.ExportOutput(command.get_velocity_command_output_port(), "velocity_command")
    diagram, meshcat, visualizer = _finish(builder, g1, meshcat, "g1_one_leg_env")
    return G1OneLegHandles(diagram=diagram, g1=g1, plant=plant, sensors=sensors, features=features,
                           reward_config=config.reward, support_foot=support, noise_joints=iq[act],
                           noise_rad=config.initial_joint_noise_rad, command=command, observation=obs,
                           random_pushes=random_source, pushes=scheduled, action_joints=names,
                           meshcat=meshcat, visualizer=visualizer)


def _add_qp(builder: DiagramBuilder, config: G1OneLegQpConfig, g1: G1Handles):
    """The schedule and the inverse-dynamics QP, wired to the plant's state (not to its actuation)."""
    plant = g1.plant
    controller = builder.AddNamedSystem("one_leg_balance", OneLegBalanceController(
        plant, g1.foot_bodies, SOLE_CENTER_F, g1.q0, config.balance))
    feet = [ContactFoot(b, SOLE_POINTS_F, SOLE_CENTER_F) for b in g1.foot_bodies]
    id_qp = builder.AddNamedSystem("id_qp", InverseDynamicsQp(plant, feet, g1.torso, g1.q0, config.id_qp))
    builder.Connect(plant.get_state_output_port(), id_qp.get_state_input_port())
    builder.Connect(controller.get_com_desired_output_port(), id_qp.get_com_desired_input_port())
    for i in range(2):
        builder.Connect(controller.get_foot_desired_output_port(i), id_qp.get_foot_desired_input_port(i))
    builder.Connect(controller.get_contact_mode_output_port(), id_qp.get_contact_mode_input_port())
    builder.Connect(controller.get_torso_desired_output_port(), id_qp.get_torso_desired_input_port())
    builder.ExportOutput(id_qp.get_status_output_port(), "id_status")
    builder.ExportOutput(controller.get_phase_output_port(), "phase")
    return controller, id_qp


def make_g1_one_leg_qp(config: G1OneLegQpConfig | None = None, *, meshcat=None) -> G1OneLegHandles:
    """Builds the model-based diagram (see the module docstring). Never mutates ``config``."""
    config = config or G1OneLegQpConfig()

    validate_config(config)
    support = SIDES.index(config.balance.support_foot)
    builder = DiagramBuilder()
    g1, sensors, features, random_source, scheduled = _add_common(
        builder, config.g1, support, config.reward, config.random_pushes, config.random_push, config.pushes)
    plant = g1.plant
    controller, id_qp = _add_qp(builder, config, g1)
    builder.Connect(id_qp.get_tau_output_port(), plant.get_actuation_input_port())
    builder.ExportOutput(id_qp.get_tau_output_port(), "tau_command")
    legs = [plant.GetJointByName(f"{s}_{j}_joint").position_start() for s in SIDES for j in LEG_JOINT_NAMES]
    diagram, meshcat, visualizer = _finish(builder, g1, meshcat, "g1_one_leg_qp")
    return G1OneLegHandles(diagram=diagram, g1=g1, plant=plant, sensors=sensors, features=features,
                           reward_config=config.reward, support_foot=support, noise_joints=np.array(legs),
                           noise_rad=config.initial_joint_noise_rad, controller=controller, id_qp=id_qp,
                           random_pushes=random_source, pushes=scheduled, meshcat=meshcat, visualizer=visualizer)


def _add_observation(builder: DiagramBuilder, g1: G1Handles, sensors: SoleForceSensors, act: np.ndarray,
                     config: OneLegObservationConfig, *, with_phase: bool = False) -> OneLegObservation:
    """IMU (gyro, accelerometer in ``imu_in_torso``) and the normalized observation of the action joints ``act``
    (actuator indices)."""
    plant = g1.plant
    joints = [plant.get_joint_actuator(i).joint() for i in plant.GetJointActuatorIndices()]
    q_lo = np.array([j.position_lower_limits()[0] for j in joints])
    q_hi = np.array([j.position_upper_limits()[0] for j in joints])
    v_max = np.array([j.velocity_upper_limits()[0] for j in joints])
    iq = np.array([j.position_start() for j in joints])
    iv = np.array([j.velocity_start() for j in joints])
    imu_body = plant.GetBodyByName(IMU_BODY)
    gyro = builder.AddNamedSystem("gyroscope", Gyroscope(imu_body, RigidTransform()))
    accel = builder.AddNamedSystem("accelerometer", Accelerometer(imu_body, RigidTransform(), GRAVITY_W))
    for sensor in (gyro, accel):
        builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        builder.Connect(plant.get_body_spatial_velocities_output_port(), sensor.get_body_velocities_input_port())
    builder.Connect(plant.get_body_spatial_accelerations_output_port(), accel.get_body_accelerations_input_port())
    obs = builder.AddNamedSystem("observation", OneLegObservation(
        plant, iq[act], iv[act], q_lo[act], q_hi[act], config.velocity_range_fraction * v_max[act], config,
        with_phase=with_phase))
    builder.Connect(gyro.get_measurement_output_port(), obs.GetInputPort("angular_velocity"))
    builder.Connect(accel.get_measurement_output_port(), obs.GetInputPort("specific_force"))
    builder.Connect(plant.get_state_output_port(), obs.GetInputPort("plant_state"))
    builder.Connect(sensors.get_sole_forces_output_port(), obs.GetInputPort("sole_forces"))
    builder.ExportOutput(obs.get_output_port(), "observation")
    return obs


def make_g1_one_leg_residual_env(config: G1OneLegQpConfig | None = None, *, lift_foot: str = "right",
                                 torque_fraction: float = 0.1,
                                 observation: OneLegObservationConfig | None = None,
                                 meshcat=None) -> G1OneLegHandles:
    """The residual agent's diagram: the model-based diagram (schedule + QP, torque control) with a learned
    residual added to the QP's torques of the thesis's action joints (``ResidualTorque``: ``torque_fraction``
    of each joint's effort limit at |action| = 1). Observation: the agent's (``OneLegObservation``) plus the
    QP schedule's phase. Exported ports: the QP diagram's plus input ``action`` and output ``observation``.
    The support foot is ``config.balance.support_foot`` (``lift_foot`` must be the other one)."""
    config = config or G1OneLegQpConfig()
    observation = observation or OneLegObservationConfig()
    validate_config(config)
    check_range("torque_fraction", torque_fraction, 0.0, 1.0)
    support = SIDES.index(config.balance.support_foot)
    if SIDES.index(lift_foot) == support:
        raise ValueError(f"lift_foot={lift_foot!r} is the QP's support foot; lift the other one")
    builder = DiagramBuilder()
    g1, sensors, features, random_source, scheduled = _add_common(
        builder, config.g1, support, config.reward, config.random_pushes, config.random_push, config.pushes)
    plant = g1.plant
    controller, id_qp = _add_qp(builder, config, g1)
    joints = [plant.get_joint_actuator(i).joint() for i in plant.GetJointActuatorIndices()]
    by_name = {j.name(): k for k, j in enumerate(joints)}
    names = action_joint_names(lift_foot, False)
    act = np.array([by_name[n] for n in names])
    effort = effort_limits(plant)
    residual = builder.AddNamedSystem("residual", ResidualTorque(act, torque_fraction * effort[act], effort))
    builder.Connect(id_qp.get_tau_output_port(), residual.get_tau_qp_input_port())
    builder.Connect(residual.get_tau_command_output_port(), plant.get_actuation_input_port())
    obs = _add_observation(builder, g1, sensors, act, observation, with_phase=True)
    builder.Connect(controller.get_phase_output_port(), obs.GetInputPort("phase"))
    builder.ExportInput(residual.get_action_input_port(), "action")
    builder.ExportOutput(residual.get_tau_command_output_port(), "tau_command")
    legs = [plant.GetJointByName(f"{s}_{j}_joint").position_start() for s in SIDES for j in LEG_JOINT_NAMES]
    diagram, meshcat, visualizer = _finish(builder, g1, meshcat, "g1_one_leg_residual")
    return G1OneLegHandles(diagram=diagram, g1=g1, plant=plant, sensors=sensors, features=features,
                           reward_config=config.reward, support_foot=support, noise_joints=np.array(legs),
                           noise_rad=config.initial_joint_noise_rad, observation=obs, controller=controller,
                           id_qp=id_qp, random_pushes=random_source, pushes=scheduled, action_joints=names,
                           meshcat=meshcat, visualizer=visualizer)


def with_pushes(config, pushes: list[Push]):
    """``config`` (either diagram config) with its scheduled pushes replaced."""
    return dataclasses.replace(config, pushes=list(pushes))
