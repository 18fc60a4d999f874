"""The Go2 locomotion diagram: policy action -> latency -> (trotting prior +) residual joint targets -> SAP's
implicit PD in the plant; observation, privileged critic inputs, reward terms and fall detection.

    action (exported input, normalized)
      -> ActionLatency (per-episode delay, a Context parameter)
      -> [residual (12), frequency (1, prior only)]
    q_target = base + action_scale * residual,   base = TrottingGenerator joint targets (prior "tg"),
                                                        the nominal pose (prior "none"), or the
                                                        RecoverySequence's targets (prior "recovery": relax,
                                                        roll over, rise and hold the stance; the stationary
                                                        policy's prior)
      -> [IdleSwitch, with an idle policy: its targets during an idle period (set_idle)]
      -> desired_state [q_target, 0] -> [PdTorqueScale, with torque_scaling: the PD torque x m]
      -> plant (Kp 28, Kd 0.7, clamped to the effort limits)

Exported ports (names are the contract of ``leglab/Go2Velocity-v0``):

| port | size | what |
|---|---|---|
| ``action`` (input) | 12 or 13 | residual joint targets in [-1, 1] (x action_scale rad); with the prior + the   |
|                    |          | frequency offset (x frequency_scale_hz)                                       |
| ``observation`` | actor + 10 | [actor (4 x 45 or 4 x 48, see Go2Observation), base velocity in B x 2 (3),     |
|                 | (+ N)      | friction, added mass (kg), payload (kg), payload position (3, m), latency (s), |
|                 |            | with ``heights`` the N encoded terrain heights around the base (HeightScan)]   |
| ``reward_terms`` | len(TERMS) | Go2RewardTerms, unweighted |
| ``fallen`` | 1 | FallDetector (tilt > fall_tilt_deg for fall_hold_sec) |
| ``tilt`` | 1 | base tilt, rad |
| ``joint_targets`` | 12 | q_target applied to the PD, rad (the idle policy's during an idle period) |
| ``push_force`` | 3 | the push on the base now, N (only with push_slots > 0) |

The command (3: vx, vy in m/s, wz in rad/s) comes from a CommandSchedule whose commands are a Context
parameter (``set_command``); with ``max_command_rate`` a CommandRateLimiter after it gives the prior, the
observation and the reward the rate-limited command (``reset_followed_command``; ``get_command`` stays the
schedule's); the domain-randomization values shown to the critic are another (``set_privileged``).
HeightScan computes the terrain heights from the plant's terrain boxes and the ground body's pose (X_WG, a
Context parameter of the plant re-tilted per episode), so they follow every terrain the plant holds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, Demultiplexer, Gain, Multiplexer

from leglab.diagrams.recording import add_meshcat
from leglab.models.go2 import P_BH, LEGS, Go2Handles, Go2PlantConfig, make_go2_plant
from leglab.errors import UsageError
from leglab.models.terrain import TerrainSurface
from leglab.systems.actuators.pd_torque_scale import PdTorqueScale
from leglab.systems.autonomy.policy_action import PolicyAction
from leglab.systems.autonomy.recovery_sequence import RecoveryConfig, RecoverySequence
from leglab.systems.disturbances.scheduled_push import ScheduledPushSource
from leglab.systems.quadruped.action_latency import ActionLatency
from leglab.systems.quadruped.command_rate_limiter import CommandRateLimiter
from leglab.systems.quadruped.command_schedule import CommandSchedule
from leglab.systems.quadruped.fall_detector import FallDetector
from leglab.systems.quadruped.height_scan import HeightScan, HeightScanConfig
from leglab.systems.quadruped.idle_switch import IdleSwitch
from leglab.systems.quadruped.observation import BaseVelocityInBase, Go2Observation
from leglab.systems.quadruped.reward_terms import Go2RewardTerms
from leglab.systems.quadruped.trotting_generator import TrottingGenerator, TrottingGeneratorConfig

PRIORS = ("tg", "none", "recovery")
PRIVILEGED_NAMES = ("friction", "added_mass_kg", "payload_kg", "payload_x_m", "payload_y_m", "payload_z_m",
                    "latency_sec")
"""The domain-randomization values in the critic's observation (after the base velocity)."""
PRIVILEGED_NOMINAL = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.015]
"""PRIVILEGED_NAMES at nominal: what a trained policy's critic part is given where nothing is randomized."""
BASE_VELOCITY_SCALE = 2.0
"""legged_gym's lin_vel scale, applied to the privileged base velocity."""


@dataclass
class Go2LocomotionConfig:
    """The Go2 locomotion diagram."""

    plant: Go2PlantConfig = field(default_factory=Go2PlantConfig)
    """The plant (time step, PD gains, ground friction)."""
    agent_period_sec: float = 0.02
    """Policy period, s (the QRC 2024 Go2 paper: 50 Hz)."""
    prior: str = "tg"
    """"tg": the trotting trajectory generator under the residual; "none": residual around the nominal pose;
    "recovery": the scripted recovery (RecoverySequence) under the residual, for the stationary policy."""
    tg: TrottingGeneratorConfig = field(default_factory=TrottingGeneratorConfig)
    """The trotting prior."""
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    """The recovery prior (prior "recovery"); its fall input is this diagram's fall detector."""
    action_scale: float = 0.25
    """Joint target per unit action, rad (legged_gym: 0.25)."""
    frequency_scale_hz: float = 1.0
    """Gait frequency offset per unit of the frequency action, Hz (prior only)."""
    ema_alphas: list[float] = field(default_factory=lambda: [0.5, 0.8, 0.95])
    """Smoothing coefficients of the three observation EMAs, per agent step (not given in the paper)."""
    max_latency_sec: float = 0.035
    """Largest actuation latency the diagram can hold, s."""
    fall_tilt_deg: float = 60.0
    """Fall: tilt from upright beyond this, deg (the paper: 60)."""
    fall_hold_sec: float = 1.0
    """... held this long, s (the paper: 1)."""
    command_period_sec: float = 10.0
    """Commands change every this many seconds of an episode (legged_gym: 10), s."""
    command_count: int = 4
    """Commands held per episode (the last one stays after command_count periods)."""
    max_command_rate: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Rate limit of the command the prior, the policy and the reward follow, [vx (m/s^2), vy (m/s^2), wz
    (rad/s^2)] (a CommandRateLimiter after the schedule, starting from rest); all 0: none, the schedule's command
    as it is. A blind trot that sets off at the commanded speed at once slips on a low-friction floor."""
    push_slots: int = 0
    """Pushes on the base one episode can hold (0: no push source in the diagram)."""
    torque_scaling: bool = False
    """Put a PdTorqueScale before the plant's desired state: the PD torque times a per-episode factor (the paper's
    stage-2 torque multiplier, ``set_torque_scale``); off, the desired state goes to the plant unchanged."""

    def validate(self, check) -> None:
        check.range("agent_period_sec", 0.001, 0.1)
        check.choice("prior", PRIORS)
        check.range("action_scale", 0.0, 2.0)
        check.range("frequency_scale_hz", 0.0, 5.0)
        check.range("ema_alphas", 0.0, 0.9999)
        check.range("max_latency_sec", 0.0, 0.2)
        check.range("fall_tilt_deg", 1.0, 180.0)
        check.range("fall_hold_sec", 0.0, 10.0)
        check.range("command_period_sec", 0.1, None)
        check.range("command_count", 1, 100)
        check.range("push_slots", 0, 1000)
        check.range("max_command_rate", 0.0, 100.0)
        if len(self.max_command_rate) != 3:
            check.fail("max_command_rate", "needs 3 rates [vx (m/s^2), vy (m/s^2), wz (rad/s^2)]")
        if any(r > 0 for r in self.max_command_rate) and not all(r > 0 for r in self.max_command_rate):
            check.fail("max_command_rate", "needs all three rates > 0, or all 0 (no limit)")
        if len(self.ema_alphas) != 3:
            check.fail("ema_alphas", "needs three values (the paper's three EMAs)")
        ratio = self.agent_period_sec / self.plant.time_step
        if abs(ratio - round(ratio)) > 1e-6:
            check.fail("agent_period_sec", f"must be a whole number of plant steps ({self.plant.time_step:g} s)")

    @property
    def action_size(self) -> int:
        return 13 if self.prior == "tg" else 12


@dataclass
class StationaryPolicy:
    """A trained stationary (stand-up) policy of ``leglab train go2 --policy stationary --prior none``, as its
    env ran it: targets = nominal pose + action_scale * action (12 joints), zero command, no gait phase."""

    act: Callable
    """Observation (observation_size, the env's layout, unnormalized) -> action (12, in [-1, 1])."""
    action_scale: float
    """Joint target per unit action, rad (its env.locomotion.action_scale)."""
    ema_alphas: list[float]
    """Its observation EMA coefficients, per agent step (env.locomotion.ema_alphas)."""
    observation_size: int
    """Entries of its observation: actor 4 x 45, base velocity (3), privileged (7), any critic heights."""


def add_policy_action(builder: DiagramBuilder, prefix: str, act: Callable, observation: Go2Observation, state, *,
                      nq: int, nv: int, observation_size: int, period_sec: float, gated: bool = False) -> PolicyAction:
    """Feeds ``observation`` (its command and phase inputs connected by the caller) with the plant state and
    closes its previous-action loop through a PolicyAction of ``act`` on the env's observation layout: [actor,
    base velocity in B x BASE_VELOCITY_SCALE (3), PRIVILEGED_NOMINAL, zeros up to ``observation_size`` (critic-only
    entries such as terrain heights: the actor does not see them)]. Systems are named ``prefix`` + their role."""
    n_privileged = observation_size - observation.size - 3
    if n_privileged < len(PRIVILEGED_NOMINAL):
        raise UsageError(f"policy observation size {observation_size} < actor {observation.size} + 3 + "
                         f"{len(PRIVILEGED_NOMINAL)} privileged entries: not a Go2 policy of this layout")
    builder.Connect(state, observation.get_plant_state_input_port())
    base_velocity = builder.AddNamedSystem(f"{prefix}base_velocity_scaled",
                                           BaseVelocityInBase(nq, nv, scale=BASE_VELOCITY_SCALE))
    builder.Connect(state, base_velocity.get_input_port())
    values = np.r_[PRIVILEGED_NOMINAL, np.zeros(n_privileged - len(PRIVILEGED_NOMINAL))]
    privileged = builder.AddNamedSystem(f"{prefix}privileged", ConstantVectorSource(values))
    obs_mux = builder.AddNamedSystem(f"{prefix}observation_mux", Multiplexer([observation.size, 3, n_privileged]))
    builder.Connect(observation.get_observation_output_port(), obs_mux.get_input_port(0))
    builder.Connect(base_velocity.get_output_port(), obs_mux.get_input_port(1))
    builder.Connect(privileged.get_output_port(), obs_mux.get_input_port(2))
    system = builder.AddNamedSystem(f"{prefix}policy", PolicyAction(
        act, observation_size=observation_size, action_size=observation.action_size, period_sec=period_sec,
        gated=gated))
    builder.Connect(obs_mux.get_output_port(), system.get_observation_input_port())
    builder.Connect(system.get_action_output_port(), observation.get_action_input_port())
    return system


def add_stationary_policy(builder: DiagramBuilder, sp: StationaryPolicy, go2: Go2Handles, *, period_sec: float,
                          gated: bool = False):
    """The ``stationary_`` systems running ``sp`` on ``go2``: its own Go2Observation (zero command, no phase, its
    EMAs), PolicyAction and targets = nominal pose + its action_scale * action; with ``gated`` both have an
    ``enabled`` input (the caller connects it). Returns (observation, policy action, joint targets output port)."""
    plant = go2.plant
    nq, nv = plant.num_positions(), plant.num_velocities()
    observation = builder.AddNamedSystem("stationary_observation", Go2Observation(
        nq=nq, nv=nv, q_indices=go2.q_indices, v_indices=go2.v_indices, q_nominal=go2.q_nominal_joints,
        action_size=12, phase_size=0, period_sec=period_sec, alphas=tuple(sp.ema_alphas), gated=gated))
    zero_command = builder.AddNamedSystem("stationary_command", ConstantVectorSource(np.zeros(3)))
    builder.Connect(zero_command.get_output_port(), observation.get_command_input_port())
    action = add_policy_action(builder, "stationary_", sp.act, observation, plant.get_state_output_port(), nq=nq,
                               nv=nv, observation_size=sp.observation_size, period_sec=period_sec, gated=gated)
    scale = builder.AddNamedSystem("stationary_action_scale", Gain(sp.action_scale, 12))
    builder.Connect(action.get_action_output_port(), scale.get_input_port())
    nominal = builder.AddNamedSystem("stationary_nominal_pose", ConstantVectorSource(go2.q_nominal_joints))
    targets = builder.AddNamedSystem("stationary_targets", Adder(2, 12))
    builder.Connect(nominal.get_output_port(), targets.get_input_port(0))
    builder.Connect(scale.get_output_port(), targets.get_input_port(1))
    return observation, action, targets.get_output_port()


@dataclass
class Go2LocomotionHandles:
    """Named systems of the Go2 locomotion diagram."""

    diagram: Diagram
    go2: Go2Handles
    config: Go2LocomotionConfig
    command: CommandSchedule
    privileged: ConstantVectorSource
    latency: ActionLatency
    observation: Go2Observation
    rewards: Go2RewardTerms
    fall: FallDetector
    tg: TrottingGenerator | None = None
    recovery: RecoverySequence | None = None
    """The recovery prior (prior "recovery")."""
    command_limiter: CommandRateLimiter | None = None
    """The command's rate limit (only with ``max_command_rate``)."""
    pushes: ScheduledPushSource | None = None
    torque_scale: PdTorqueScale | None = None
    """The PD torque multiplier (only with ``torque_scaling``)."""
    height_scan: HeightScan | None = None
    """The critic's terrain heights (only with ``heights`` enabled)."""
    idle_switch: IdleSwitch | None = None
    """Joint targets of the policy or, during an idle period, of ``idle_policy`` (only with one)."""
    idle_observation: Go2Observation | None = None
    idle_action: PolicyAction | None = None
    meshcat: object = None
    visualizer: object = None
    actor_size: int = 0
    """Entries of ``observation`` the actor sees (the rest is the critic's privileged part)."""
    privileged_size: int = 0
    """Entries of ``observation`` after the actor's: the base velocity (3), PRIVILEGED_NAMES, the heights (N)."""

    @property
    def plant(self):
        return self.go2.plant

    def plant_context(self, root_context):
        return self.go2.plant.GetMyMutableContextFromRoot(root_context)

    def set_command(self, root_context, commands) -> None:
        """Sets one [vx (m/s), vy (m/s), wz (rad/s)] for the whole episode, or K x 3 commands, one per
        command_period_sec."""
        self.command.set_commands(self.command.GetMyMutableContextFromRoot(root_context), commands)

    def get_command(self, root_context) -> np.ndarray:
        """The command at the context's time (the schedule's, before any rate limit)."""
        return self.command.get_command_output_port().Eval(self.command.GetMyContextFromRoot(root_context))

    def reset_followed_command(self, root_context) -> None:
        """The rate-limited command starts again from rest (zero); nothing without ``max_command_rate``."""
        if self.command_limiter is not None:
            self.command_limiter.set_command(self.command_limiter.GetMyMutableContextFromRoot(root_context))

    def set_torque_scale(self, root_context, scale: float) -> None:
        """Scales the joint PD torque by ``scale`` (needs ``torque_scaling``)."""
        if self.torque_scale is None:
            raise ValueError("set_torque_scale needs a diagram built with torque_scaling=True")
        self.torque_scale.set_scale(self.torque_scale.GetMyMutableContextFromRoot(root_context), scale)

    def set_idle(self, root_context, active: bool) -> None:
        """Starts (the idle policy's observation EMAs from the current state, its held action zero) or ends an
        idle period: while it lasts the idle policy moves the robot (needs a diagram built with ``idle_policy``)."""
        if self.idle_switch is None:
            raise ValueError("set_idle needs a diagram built with an idle_policy")
        if active:
            self.idle_observation.reset(self.idle_observation.GetMyMutableContextFromRoot(root_context))
            self.idle_action.set_action(self.idle_action.GetMyMutableContextFromRoot(root_context), np.zeros(12))
        self.idle_switch.set_active(self.idle_switch.GetMyMutableContextFromRoot(root_context), active)

    def set_privileged(self, root_context, values) -> None:
        """Sets the PRIVILEGED_NAMES values shown to the critic."""
        ctx = self.privileged.GetMyMutableContextFromRoot(root_context)
        self.privileged.get_mutable_source_value(ctx).SetFromVector(np.asarray(values, float))


def make_go2_locomotion(config: Go2LocomotionConfig | None = None, *, meshcat=None,
                        heights: HeightScanConfig | None = None,
                        idle_policy: StationaryPolicy | None = None) -> Go2LocomotionHandles:
    """Builds the Go2 locomotion diagram (see the module docstring); ``meshcat`` adds a visualizer, an enabled
    ``heights`` the terrain heights to the observation, ``idle_policy`` an IdleSwitch to it for idle periods
    (``set_idle``; the policy is called only during them)."""
    config = config or Go2LocomotionConfig()
    builder = DiagramBuilder()
    go2 = make_go2_plant(builder, config.plant)
    plant = go2.plant
    nq, nv = plant.num_positions(), plant.num_velocities()
    n_a = config.action_size
    dt = config.agent_period_sec

    command = builder.AddNamedSystem("command", CommandSchedule(period_sec=config.command_period_sec,
                                                                count=config.command_count))
    command_port, limiter = command.get_output_port(), None
    if any(r > 0 for r in config.max_command_rate):
        limiter = builder.AddNamedSystem("command_rate_limiter", CommandRateLimiter(
            config.max_command_rate, period_sec=config.plant.time_step))
        builder.Connect(command_port, limiter.get_command_input_port())
        command_port = limiter.get_command_output_port()
    latency = builder.AddNamedSystem("latency", ActionLatency(n_a, period_sec=dt, max_delay_sec=config.max_latency_sec))
    builder.ExportInput(latency.get_action_input_port(), "action")
    split = builder.AddNamedSystem("action_split", Demultiplexer([12, n_a - 12] if n_a > 12 else [12]))
    builder.Connect(latency.get_delayed_action_output_port(), split.get_input_port())
    residual = builder.AddNamedSystem("residual_scale", Gain(config.action_scale, 12))
    builder.Connect(split.get_output_port(0), residual.get_input_port())
    fall = builder.AddNamedSystem("fall_detector", FallDetector(
        nq + nv, period_sec=dt, tilt_limit_rad=np.deg2rad(config.fall_tilt_deg), hold_sec=config.fall_hold_sec))
    builder.Connect(plant.get_state_output_port(), fall.get_plant_state_input_port())
    tg = recovery = None
    if config.prior == "recovery":
        recovery = builder.AddNamedSystem("recovery_prior", RecoverySequence(
            config.recovery, nq=nq, nv=nv, q_indices=go2.q_indices, stance_when_normal=True))
        builder.Connect(fall.get_fallen_output_port(), recovery.get_fallen_input_port())
        builder.Connect(plant.get_state_output_port(), recovery.get_plant_state_input_port())
        base_port = recovery.get_joint_targets_output_port()
    elif config.prior == "tg":
        tg = builder.AddNamedSystem("trotting_generator",
                                    TrottingGenerator(config.tg, period_sec=config.plant.time_step))
        builder.Connect(command_port, tg.get_command_input_port())
        freq = builder.AddNamedSystem("frequency_scale", Gain(config.frequency_scale_hz, 1))
        builder.Connect(split.get_output_port(1), freq.get_input_port())
        builder.Connect(freq.get_output_port(), tg.get_frequency_offset_input_port())
        velocity_estimate = builder.AddNamedSystem("velocity_estimate", BaseVelocityInBase(nq, nv))
        builder.Connect(plant.get_state_output_port(), velocity_estimate.get_input_port())
        builder.Connect(velocity_estimate.get_output_port(), tg.get_base_velocity_input_port())
        base_port = tg.get_joint_targets_output_port()
    else:
        nominal = builder.AddNamedSystem("nominal_pose", ConstantVectorSource(go2.q_nominal_joints))
        base_port = nominal.get_output_port()
    targets = builder.AddNamedSystem("joint_targets", Adder(2, 12))
    builder.Connect(base_port, targets.get_input_port(0))
    builder.Connect(residual.get_output_port(), targets.get_input_port(1))
    zeros = builder.AddNamedSystem("zero_velocity_targets", ConstantVectorSource(np.zeros(12)))
    targets_port = targets.get_output_port()
    idle_switch = idle_observation = idle_action = None
    if idle_policy is not None:
        idle_observation, idle_action, idle_targets = add_stationary_policy(builder, idle_policy, go2,
                                                                            period_sec=dt, gated=True)
        idle_switch = builder.AddNamedSystem("idle_switch", IdleSwitch(12))
        builder.Connect(targets_port, idle_switch.get_policy_targets_input_port())
        builder.Connect(idle_targets, idle_switch.get_idle_targets_input_port())
        for gated in (idle_action, idle_observation):  # both work only during idle periods
            builder.Connect(idle_switch.get_idle_active_output_port(), gated.get_enabled_input_port())
        targets_port = idle_switch.get_joint_targets_output_port()
    desired = builder.AddNamedSystem("desired_state", Multiplexer([12, 12]))
    builder.Connect(targets_port, desired.get_input_port(0))
    builder.Connect(zeros.get_output_port(), desired.get_input_port(1))
    desired_port, torque_scale = desired.get_output_port(), None
    if config.torque_scaling:
        torque_scale = builder.AddNamedSystem("pd_torque_scale", PdTorqueScale(go2.q_indices, go2.v_indices, nq, nv))
        builder.Connect(desired_port, torque_scale.get_desired_state_input_port())
        builder.Connect(plant.get_state_output_port(), torque_scale.get_plant_state_input_port())
        desired_port = torque_scale.get_scaled_desired_state_output_port()
    builder.Connect(desired_port, plant.get_desired_state_input_port(go2.model))
    builder.ExportOutput(targets_port, "joint_targets")

    observation = builder.AddNamedSystem("observation", Go2Observation(
        nq=nq, nv=nv, q_indices=go2.q_indices, v_indices=go2.v_indices, q_nominal=go2.q_nominal_joints,
        action_size=n_a, phase_size=2 if tg is not None else 0, period_sec=dt, alphas=tuple(config.ema_alphas)))
    builder.Connect(plant.get_state_output_port(), observation.get_plant_state_input_port())
    builder.Connect(command_port, observation.get_command_input_port())
    builder.ConnectInput("action", observation.get_action_input_port())
    if tg is not None:
        builder.Connect(tg.get_phase_output_port(), observation.get_phase_input_port())
    base_velocity = builder.AddNamedSystem("base_velocity_B", BaseVelocityInBase(nq, nv, scale=BASE_VELOCITY_SCALE))
    builder.Connect(plant.get_state_output_port(), base_velocity.get_input_port())
    privileged = builder.AddNamedSystem("privileged", ConstantVectorSource(np.zeros(len(PRIVILEGED_NAMES))))
    parts = [observation.get_observation_output_port(), base_velocity.get_output_port(), privileged.get_output_port()]
    scan = None
    if heights is not None and heights.enabled:
        scan = builder.AddNamedSystem("height_scan", HeightScan(
            heights, TerrainSurface(config.plant.terrain_boxes), base_body=go2.base.index(),
            ground_body=plant.GetBodyByName("ground").index(), poses_model=plant.get_body_poses_output_port().Allocate()))
        builder.Connect(plant.get_body_poses_output_port(), scan.get_body_poses_input_port())
        parts.append(scan.get_heights_output_port())
    obs_mux = builder.AddNamedSystem("observation_mux", Multiplexer([port.size() for port in parts]))
    for i, port in enumerate(parts):
        builder.Connect(port, obs_mux.get_input_port(i))
    builder.ExportOutput(obs_mux.get_output_port(), "observation")

    penalized = [plant.GetBodyByName(f"{leg}_{kind}", go2.model).index() for leg in LEGS for kind in ("thigh", "calf")]
    rewards = builder.AddNamedSystem("reward_terms", Go2RewardTerms(
        nq=nq, nv=nv, q_indices=go2.q_indices, v_indices=go2.v_indices, q_nominal=go2.q_nominal_joints,
        position_lower=go2.position_lower, position_upper=go2.position_upper, effort_limits=go2.effort_limits,
        foot_bodies=[f.index() for f in go2.feet], penalized_bodies=penalized, base_body=go2.base.index(),
        hip_offsets_B=[P_BH[leg] for leg in LEGS], action_size=n_a, period_sec=dt,
        poses_model=plant.get_body_poses_output_port().Allocate(),
        velocities_model=plant.get_body_spatial_velocities_output_port().Allocate()))
    builder.Connect(plant.get_state_output_port(), rewards.get_plant_state_input_port())
    builder.Connect(plant.get_body_poses_output_port(), rewards.get_body_poses_input_port())
    builder.Connect(plant.get_body_spatial_velocities_output_port(), rewards.get_body_spatial_velocities_input_port())
    builder.Connect(plant.get_contact_results_output_port(), rewards.get_contact_results_input_port())
    builder.Connect(plant.get_net_actuation_output_port(go2.model), rewards.get_net_actuation_input_port())
    builder.Connect(command_port, rewards.get_command_input_port())
    builder.ConnectInput("action", rewards.get_action_input_port())
    builder.ExportOutput(rewards.get_reward_terms_output_port(), "reward_terms")

    builder.ExportOutput(fall.get_fallen_output_port(), "fallen")
    builder.ExportOutput(fall.get_tilt_output_port(), "tilt")

    pushes = None
    if config.push_slots > 0:
        pushes = builder.AddNamedSystem("base_push", ScheduledPushSource(
            plant=plant, slots=config.push_slots, body_names=[go2.base.name()], model_instance=go2.model))
        builder.Connect(pushes.get_spatial_forces_output_port(), plant.get_applied_spatial_force_input_port())
        builder.ExportOutput(pushes.get_force_output_port(), "push_force")

    visualizer = None
    if meshcat is not None:
        meshcat, visualizer = add_meshcat(builder, go2.scene_graph, meshcat)
    diagram = builder.Build()
    diagram.set_name("go2_locomotion")
    return Go2LocomotionHandles(diagram=diagram, go2=go2, config=config, command=command, privileged=privileged,
                                latency=latency, observation=observation, rewards=rewards, fall=fall, tg=tg, recovery=recovery,
                                command_limiter=limiter,
                                pushes=pushes, torque_scale=torque_scale, height_scan=scan, idle_switch=idle_switch,
                                idle_observation=idle_observation, idle_action=idle_action, meshcat=meshcat,
                                visualizer=visualizer,
                                actor_size=observation.size, privileged_size=sum(port.size() for port in parts[1:]))

