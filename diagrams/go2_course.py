"""The Go2 on a QRC-like course under the behaviour layer of the QRC 2024 Go2 paper (Secs. 5.2 and 6).

    plant_state -> RangeScan -> PathFollower (10 Hz) -> navigation command
    plant_state, foot contacts -> LegOdometry -> StuckDetector (2 s) -> EscapeStrategy -> command
    command -> PolicySwitcher (50 Hz) -> policy index          command -> TrottingGenerator (the gait prior)
    plant_state -> FallDetector (60 deg, 1 s) -> RecoverySequence (relax, stand, retry)
    LocomotionSelector: RELAX/ROLL/RISE targets | stationary slot (StandController) | low / high slot (TrottingGenerator)
      -> desired_state [q_target, 0] -> plant (SAP implicit PD, Kp 28, Kd 0.7)

Locomotion slots (``slots``: stationary, low speed, high speed), each one of
  ``stand``   the scripted ``StandController`` (righting, then the nominal pose),
  ``prior``   the trotting prior alone (``leglab.systems.quadruped.trotting_generator``),
  ``policy``  a trained prior + residual policy (``policy`` argument: observation -> action, e.g. the shipped
              low-speed policy): Go2Observation as in ``leglab.diagrams.go2`` (nominal privileged inputs), its
              action held by ``PolicyAction``; targets = prior + action_scale * residual, and its frequency offset
              drives the prior (so ``prior`` and ``policy`` do not mix among the slots),
  ``stationary_policy``  a trained stationary (stand-up) policy (``stationary_policy`` argument, prior none): its
              own Go2Observation (zero command, no phase, its EMAs) and PolicyAction at 50 Hz; targets = nominal
              pose + its action_scale * action. In the stationary slot it is also the STAND phase of recovery.
The defaults put the same walking controller in the low- and high-speed slots and the scripted stand in the
stationary one (there is no trained high-speed policy). The switcher still decides, and its index is logged.
Neither policy sees the env's actuation latency (the action applies from the agent step it is computed at).

Exported outputs (all sampled by ``leglab run go2-course`` for its timeline):

| port | size | what |
|---|---|---|
| ``command`` | 3 | the command applied (escape or navigation), [vx, vy (m/s), wz (rad/s)] |
| ``navigation_command`` | 3 | the path follower's command |
| ``policy_index`` | 1 | the switcher's choice: 0 stationary, 1 low speed, 2 high speed |
| ``active_policy`` | 1 | the slot applied (3: recovery RELAX, ROLL or RISE) |
| ``fallen`` | 1 | FallDetector |
| ``recovery_mode`` | 1 | 0 normal, 1 relax, 2 stand, 3 roll, 4 rise |
| ``recovery_attempts`` | 1 | RELAX entries so far |
| ``stuck`` | 1 | StuckDetector |
| ``odometry_speed`` | 1 | filtered leg-odometry speed, m/s |
| ``odometry_velocity`` | 3 | v_WB_B from LegOdometry, m/s |
| ``escaping`` | 1 | an escape runs |
| ``escape_count`` | 1 | escapes started |
| ``ranges`` | N | the range scan, m |
| ``progress`` | 1 | arc length reached along the path, m |
| ``plant_state`` | nq + nv | the plant state (ground truth for the experiments) |

Frames: W world (the course runs along +x), B base.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, Demultiplexer, Gain, Multiplexer

from leglab.diagrams.go2 import PRIVILEGED_NOMINAL, StationaryPolicy, add_policy_action, add_stationary_policy
from leglab.diagrams.recording import add_meshcat
from leglab.errors import UsageError
from leglab.models.course import COURSE_FILES, CourseConfig, load_course, obstacle_rectangles, terrain_boxes
from leglab.models.go2 import Go2Handles, Go2PlantConfig, make_go2_plant
from leglab.systems.autonomy.escape_strategy import EscapeConfig, EscapeStrategy
from leglab.systems.autonomy.foot_contact import FootContact
from leglab.systems.autonomy.leg_odometry import LegOdometry
from leglab.systems.autonomy.locomotion_selector import LocomotionSelector
from leglab.systems.autonomy.path_follower import PathFollower, PathFollowerConfig
from leglab.systems.autonomy.policy_action import PolicyAction
from leglab.systems.autonomy.policy_switcher import PolicySwitcher, PolicySwitcherConfig
from leglab.systems.autonomy.range_scan import RangeScan
from leglab.systems.autonomy.recovery_sequence import RecoveryConfig, RecoverySequence
from leglab.systems.autonomy.stand_controller import StandController, StandControllerConfig
from leglab.systems.autonomy.stuck_detector import StuckDetector, StuckDetectorConfig
from leglab.systems.quadruped.fall_detector import FallDetector
from leglab.systems.quadruped.observation import BaseVelocityInBase, Go2Observation
from leglab.systems.quadruped.trotting_generator import TrottingGenerator, TrottingGeneratorConfig


SLOT_KINDS = ("stand", "prior", "policy", "stationary_policy")


def _plant_default() -> Go2PlantConfig:
    return Go2PlantConfig(time_step=0.01)


@dataclass
class RangeScanConfig:
    """The simulated planar range scan."""

    rays: int = 37
    """Number of rays, spread evenly over the field of view."""
    fov_deg: float = 180.0
    """Field of view centred on the heading, deg."""
    max_range_m: float = 2.0
    """m."""

    def validate(self, check) -> None:
        check.range("rays", 2, 3600)
        check.range("fov_deg", 1.0, 360.0)
        check.range("max_range_m", 0.1, 100.0)

    def angles_rad(self) -> np.ndarray:
        half = np.deg2rad(self.fov_deg) / 2
        return np.linspace(-half, half, self.rays)


@dataclass
class Go2CourseConfig:
    """The Go2 course diagram."""

    course: str = "qrc"
    """The course: a shipped name (qrc) or a YAML file (leglab.models.course.CourseConfig)."""
    plant: Go2PlantConfig = field(default_factory=_plant_default)
    """The plant; the course's boxes are added to its terrain_boxes (10 ms step: the low-speed policy's)."""
    slots: list[str] = field(default_factory=lambda: ["stand", "prior", "prior"])
    """Controllers of the stationary, low-speed and high-speed slots: stand, prior, policy or stationary_policy."""
    tg: TrottingGeneratorConfig = field(default_factory=TrottingGeneratorConfig)
    """The trotting prior (the ``prior`` slots, and under a ``policy``'s residual)."""
    agent_period_sec: float = 0.02
    """Policy period, s (50 Hz)."""
    action_scale: float = 0.25
    """Residual joint target per unit action, rad (as the policy was trained)."""
    frequency_scale_hz: float = 1.0
    """Gait frequency offset per unit of the frequency action, Hz."""
    ema_alphas: list[float] = field(default_factory=lambda: [0.5, 0.8, 0.95])
    """The observation's EMA coefficients (as the policy was trained)."""
    stand: StandControllerConfig = field(default_factory=StandControllerConfig)
    """The scripted stationary controller, in the stationary slot."""
    switcher: PolicySwitcherConfig = field(default_factory=PolicySwitcherConfig)
    """Policy switching by command magnitude."""
    fall_tilt_deg: float = 60.0
    """Fall: tilt beyond this, deg (the paper: 60)."""
    fall_hold_sec: float = 1.0
    """... held this long, s (the paper: 1)."""
    fall_period_sec: float = 0.02
    """Fall detector period, s."""
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    """Relax, stand, retry."""
    contact_threshold_n: float = 10.0
    """A foot is in contact for the odometry above this force, N."""
    stuck: StuckDetectorConfig = field(default_factory=StuckDetectorConfig)
    """Stuck detection from leg odometry."""
    escape: EscapeConfig = field(default_factory=EscapeConfig)
    """The randomized escape."""
    path: PathFollowerConfig = field(default_factory=PathFollowerConfig)
    """Path following and lateral obstacle avoidance."""
    scan: RangeScanConfig = field(default_factory=RangeScanConfig)
    """The range scan."""

    def validate(self, check) -> None:
        check.range("fall_tilt_deg", 1.0, 180.0)
        check.range("fall_hold_sec", 0.0, 10.0)
        check.range("fall_period_sec", 0.001, 1.0)
        check.range("contact_threshold_n", 0.0, 1000.0)
        check.range("agent_period_sec", 0.001, 0.1)
        check.range("action_scale", 0.0, 2.0)
        check.range("frequency_scale_hz", 0.0, 5.0)
        check.range("ema_alphas", 0.0, 0.9999)
        check.choice("slots", SLOT_KINDS)
        if len(self.slots) != 3:
            check.fail("slots", "needs three entries: stationary, low speed, high speed")
        if "policy" in self.slots and "prior" in self.slots:
            check.fail("slots", "prior and policy do not mix (the policy's frequency offset drives the prior)")
        if len(self.ema_alphas) != 3:
            check.fail("ema_alphas", "needs three values")
        if not self.course:
            check.fail("course", f"needs a shipped name ({', '.join(COURSE_FILES)}) or a YAML file")


def course_of(config: Go2CourseConfig) -> CourseConfig:
    """The course a config names (UsageError for a bad one)."""
    return load_course(COURSE_FILES.get(config.course, config.course))


@dataclass
class Go2CourseHandles:
    """Named systems of the Go2 course diagram."""

    diagram: Diagram
    go2: Go2Handles
    config: Go2CourseConfig
    course: CourseConfig
    tg: TrottingGenerator
    stand: StandController
    switcher: PolicySwitcher
    fall: FallDetector
    recovery: RecoverySequence
    contact: FootContact
    odometry: LegOdometry
    stuck: StuckDetector
    escape: EscapeStrategy
    scan: RangeScan
    path: PathFollower
    selector: LocomotionSelector
    observation: Go2Observation | None = None
    policy: PolicyAction | None = None
    stationary_observation: Go2Observation | None = None
    """The ``stationary_policy`` slot's observation (prior none: no phase, zero command)."""
    stationary_action: PolicyAction | None = None
    """The ``stationary_policy`` slot's held action (12, normalized)."""
    meshcat: object = None
    visualizer: object = None

    @property
    def plant(self):
        return self.go2.plant

    def plant_context(self, root_context):
        return self.go2.plant.GetMyMutableContextFromRoot(root_context)

    def set_seed(self, root_context, seed: int) -> None:
        """Seeds the escape draws (the only randomness of the diagram)."""
        self.escape.set_seed(self.escape.GetMyMutableContextFromRoot(root_context), seed)

    def initialize(self, root_context) -> None:
        """After the plant state is set: the observations' EMAs start from the current state."""
        for observation in (self.observation, self.stationary_observation):
            if observation is not None:
                observation.reset(observation.GetMyMutableContextFromRoot(root_context))

    def output(self, root_context, name: str) -> np.ndarray:
        """The value of an exported output port now."""
        return self.diagram.GetOutputPort(name).Eval(root_context)


def make_go2_course(config: Go2CourseConfig | None = None, *, meshcat=None, course: CourseConfig | None = None,
                    policy: Callable | None = None,
                    stationary_policy: StationaryPolicy | None = None) -> Go2CourseHandles:
    """Builds the course diagram (see the module docstring); ``course`` overrides ``config.course`` (tests);
    ``policy`` (observation -> action) fills the ``policy`` slots, ``stationary_policy`` the ``stationary_policy``
    slot."""
    config = config or Go2CourseConfig()
    if "policy" in config.slots and policy is None:
        raise UsageError("slots name a policy but none was given (e.g. --policy training/policies/go2/low_speed_tg.zip)")
    if "stationary_policy" in config.slots and stationary_policy is None:
        raise UsageError("slots name stationary_policy but no stationary policy was given")
    course = course if course is not None else course_of(config)
    builder = DiagramBuilder()
    plant_config = dataclasses.replace(config.plant, terrain_boxes=list(config.plant.terrain_boxes)
                                       + terrain_boxes(course))
    go2 = make_go2_plant(builder, plant_config)
    plant = go2.plant
    nq, nv = plant.num_positions(), plant.num_velocities()
    state = plant.get_state_output_port()
    angles = config.scan.angles_rad()

    scan = builder.AddNamedSystem("range_scan", RangeScan(obstacle_rectangles(course), nq=nq, nv=nv,
                                                          angles_rad=angles, max_range_m=config.scan.max_range_m))
    builder.Connect(state, scan.get_plant_state_input_port())
    path = builder.AddNamedSystem("path_follower", PathFollower(course.waypoints_m, config.path, nq=nq, nv=nv,
                                                                angles_rad=angles))
    builder.Connect(state, path.get_plant_state_input_port())
    builder.Connect(scan.get_ranges_output_port(), path.get_ranges_input_port())

    contact = builder.AddNamedSystem("foot_contact", FootContact([f.index() for f in go2.feet],
                                                                 threshold_n=config.contact_threshold_n))
    builder.Connect(plant.get_contact_results_output_port(), contact.get_contact_results_input_port())
    odometry = builder.AddNamedSystem("leg_odometry", LegOdometry(nq=nq, nv=nv, q_indices=go2.q_indices,
                                                                  v_indices=go2.v_indices))
    builder.Connect(state, odometry.get_plant_state_input_port())
    builder.Connect(contact.get_foot_contact_output_port(), odometry.get_foot_contact_input_port())
    stuck = builder.AddNamedSystem("stuck_detector", StuckDetector(config.stuck))
    builder.Connect(odometry.get_base_velocity_output_port(), stuck.get_base_velocity_input_port())
    builder.Connect(path.get_command_output_port(), stuck.get_command_input_port())
    escape = builder.AddNamedSystem("escape", EscapeStrategy(config.escape))
    builder.Connect(stuck.get_stuck_output_port(), escape.get_stuck_input_port())
    builder.Connect(stuck.get_speed_output_port(), escape.get_speed_input_port())
    builder.Connect(path.get_command_output_port(), escape.get_navigation_command_input_port())
    command = escape.get_command_output_port()

    switcher = builder.AddNamedSystem("policy_switcher", PolicySwitcher(config.switcher))
    builder.Connect(command, switcher.get_command_input_port())
    tg = builder.AddNamedSystem("trotting_generator", TrottingGenerator(config.tg, period_sec=plant_config.time_step))
    builder.Connect(command, tg.get_command_input_port())
    velocity = builder.AddNamedSystem("base_velocity_B", BaseVelocityInBase(nq, nv))
    builder.Connect(state, velocity.get_input_port())
    builder.Connect(velocity.get_output_port(), tg.get_base_velocity_input_port())
    stand = builder.AddNamedSystem("stand_controller", StandController(config.stand, nq=nq, nv=nv,
                                                                       q_nominal=go2.q_nominal_joints))
    builder.Connect(state, stand.get_plant_state_input_port())

    fall = builder.AddNamedSystem("fall_detector", FallDetector(
        nq + nv, period_sec=config.fall_period_sec, tilt_limit_rad=np.deg2rad(config.fall_tilt_deg),
        hold_sec=config.fall_hold_sec))
    builder.Connect(state, fall.get_plant_state_input_port())
    recovery = builder.AddNamedSystem("recovery", RecoverySequence(config.recovery, nq=nq, nv=nv,
                                                                   q_indices=go2.q_indices))
    builder.Connect(fall.get_fallen_output_port(), recovery.get_fallen_input_port())
    builder.Connect(state, recovery.get_plant_state_input_port())
    paused = builder.AddNamedSystem("stuck_paused", Adder(2, 1))  # escaping + recovery mode (> 0.5: paused)
    builder.Connect(escape.get_escaping_output_port(), paused.get_input_port(0))
    builder.Connect(recovery.get_mode_output_port(), paused.get_input_port(1))
    builder.Connect(paused.get_output_port(), stuck.get_paused_input_port())

    observation = policy_system = stationary_observation = stationary_system = None
    slot_ports = {"stand": stand.get_joint_targets_output_port(), "prior": tg.get_joint_targets_output_port()}
    if "policy" in config.slots:
        n_a = 13
        observation = builder.AddNamedSystem("observation", Go2Observation(
            nq=nq, nv=nv, q_indices=go2.q_indices, v_indices=go2.v_indices, q_nominal=go2.q_nominal_joints,
            action_size=n_a, phase_size=2, period_sec=config.agent_period_sec, alphas=tuple(config.ema_alphas)))
        builder.Connect(command, observation.get_command_input_port())
        builder.Connect(tg.get_phase_output_port(), observation.get_phase_input_port())
        policy_system = add_policy_action(builder, "", policy, observation, state, nq=nq, nv=nv,
                                    observation_size=observation.size + 3 + len(PRIVILEGED_NOMINAL),
                                    period_sec=config.agent_period_sec)
        split = builder.AddNamedSystem("action_split", Demultiplexer([12, 1]))
        builder.Connect(policy_system.get_action_output_port(), split.get_input_port())
        residual = builder.AddNamedSystem("residual_scale", Gain(config.action_scale, 12))
        builder.Connect(split.get_output_port(0), residual.get_input_port())
        policy_targets = builder.AddNamedSystem("policy_targets", Adder(2, 12))
        builder.Connect(tg.get_joint_targets_output_port(), policy_targets.get_input_port(0))
        builder.Connect(residual.get_output_port(), policy_targets.get_input_port(1))
        frequency = builder.AddNamedSystem("frequency_scale", Gain(config.frequency_scale_hz, 1))
        builder.Connect(split.get_output_port(1), frequency.get_input_port())
        builder.Connect(frequency.get_output_port(), tg.get_frequency_offset_input_port())
        slot_ports["policy"] = policy_targets.get_output_port()
    else:
        zero_offset = builder.AddNamedSystem("frequency_offset", ConstantVectorSource(np.zeros(1)))
        builder.Connect(zero_offset.get_output_port(), tg.get_frequency_offset_input_port())
    if "stationary_policy" in config.slots:
        stationary_observation, stationary_system, slot_ports["stationary_policy"] = add_stationary_policy(
            builder, stationary_policy, go2, period_sec=config.agent_period_sec)

    selector = builder.AddNamedSystem("locomotion_selector", LocomotionSelector())
    builder.Connect(switcher.get_policy_index_output_port(), selector.get_policy_index_input_port())
    builder.Connect(recovery.get_mode_output_port(), selector.get_recovery_mode_input_port())
    builder.Connect(recovery.get_joint_targets_output_port(), selector.get_recovery_targets_input_port())
    for slot, kind in enumerate(config.slots):
        builder.Connect(slot_ports[kind], selector.get_slot_targets_input_port(slot))
    zeros = builder.AddNamedSystem("zero_velocity_targets", ConstantVectorSource(np.zeros(12)))
    desired = builder.AddNamedSystem("desired_state", Multiplexer([12, 12]))
    builder.Connect(selector.get_joint_targets_output_port(), desired.get_input_port(0))
    builder.Connect(zeros.get_output_port(), desired.get_input_port(1))
    builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(go2.model))

    for port, name in ((command, "command"), (path.get_command_output_port(), "navigation_command"),
                       (switcher.get_policy_index_output_port(), "policy_index"),
                       (selector.get_active_policy_output_port(), "active_policy"),
                       (fall.get_fallen_output_port(), "fallen"), (recovery.get_mode_output_port(), "recovery_mode"),
                       (recovery.get_attempts_output_port(), "recovery_attempts"),
                       (stuck.get_stuck_output_port(), "stuck"), (stuck.get_speed_output_port(), "odometry_speed"),
                       (odometry.get_base_velocity_output_port(), "odometry_velocity"),
                       (escape.get_escaping_output_port(), "escaping"),
                       (escape.get_escape_count_output_port(), "escape_count"),
                       (scan.get_ranges_output_port(), "ranges"), (path.get_progress_output_port(), "progress"),
                       (contact.get_foot_contact_output_port(), "foot_contact"), (state, "plant_state")):
        builder.ExportOutput(port, name)

    visualizer = None
    if meshcat is not None:
        meshcat, visualizer = add_meshcat(builder, go2.scene_graph, meshcat)
    diagram = builder.Build()
    diagram.set_name("go2_course")
    return Go2CourseHandles(diagram=diagram, go2=go2, config=config, course=course, tg=tg, stand=stand,
                            switcher=switcher, fall=fall, recovery=recovery, contact=contact, odometry=odometry,
                            stuck=stuck, escape=escape, scan=scan, path=path, selector=selector, observation=observation,
                            policy=policy_system, stationary_observation=stationary_observation,
                            stationary_action=stationary_system, meshcat=meshcat, visualizer=visualizer)
