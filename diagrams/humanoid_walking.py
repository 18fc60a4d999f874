"""The G1 walking diagram: footstep planner -> IS-MPC -> swing trajectories -> inverse-dynamics QP -> plant.

    plant (G1 legs-only, SAP, 2 ms; ground from models/terrain.py) <- random forces + scheduled pushes
      -> WalkingStateEstimator (CoM, measured ZMP, angular momentum, sole poses)
      -> IsMpc (100 Hz; CoM/ZMP reference for the FootstepPlanner's plan, closed loop on the measured CoM)
      -> SwingFootTrajectory -> WalkingReference (swing soles lifted onto the plane of the support sole, contact
                           mode, torso yaw)
      -> InverseDynamicsQp (100 Hz; torques) -> plant
      -> WalkingMonitor (termination reason)

The controllers know nothing of the ground but the support sole they stand on (its height and tilt), so a
slope is a disturbance to them. Exported ports: the planner's ``footstep_displacements`` input (3K: dx, dy,
dtheta of the next K footsteps, W) and the outputs in ``EXPORTED_OUTPUTS`` (CoM, measured ZMP, support foot,
remaining swing time, MPC references, angular momentum, next footsteps displaced and nominal, statuses, ...).

Frames: W world (z up); S sole frames (sole centre, foot yaw); Com centre of mass.

Usage::

    handles = make_humanoid_walking(HumanoidWalkingConfig())
    simulator = Simulator(handles.diagram)
    simulator.AdvanceTo(10.0)
    reason = handles.termination_reason(simulator.get_context())
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, LogVectorOutput

from leglab.config import Check, validate_config
from leglab.errors import ConfigError, check_range
from leglab.diagrams.recording import add_meshcat
from leglab.models.g1 import (SOLE_CENTER_F, SOLE_HALF_LENGTH, SOLE_HALF_WIDTH, SOLE_POINTS_F, G1Handles,
                              G1PlantConfig, make_g1_plant, standing_positions_on_ground)
from leglab.models.terrain import ground_pose_in_context, set_ground_pose
from leglab.systems.controllers.inverse_dynamics_qp import ContactFoot, InverseDynamicsQp, InverseDynamicsQpConfig
from leglab.systems.controllers.is_mpc import IsMpc, IsMpcConfig
from leglab.systems.controllers.walking_reference import WalkingReference
from leglab.systems.disturbances.concatenator import SpatialForceConcatenator
from leglab.systems.disturbances.external_force_source import ExternalForceConfig, ExternalForceSource
from leglab.systems.disturbances.scheduled_push import Push, ScheduledPushSource
from leglab.systems.estimators.torso_up import TorsoUp
from leglab.systems.estimators.walking_monitor import REASON_NAMES, WalkingMonitor, WalkingMonitorConfig
from leglab.systems.estimators.walking_state_estimator import SharedPlantContext, WalkingStateEstimator
from leglab.systems.planners.footstep_planner import FootstepPlanner, FootstepPlannerConfig, PlanPhase
from leglab.systems.planners.nominal_upcoming_footsteps import NominalUpcomingFootsteps
from leglab.systems.planners.swing_foot_trajectory import SwingFootConfig, SwingFootTrajectory

STANDING_SOLE_X = 0.009
"""Sole-centre x of the standing pose, m."""
STANDING_SOLE_Y = 0.1185
"""Sole-centre |y| of the standing pose, m."""

PUSH_BODIES = ["torso_link", "pelvis", "left_ankle_roll_link", "right_ankle_roll_link"]
"""Bodies the random-force protocol pushes (IS-MPC report: torso, body, feet)."""


def _default_planner() -> FootstepPlannerConfig:
    return FootstepPlannerConfig(
        ss_duration=0.6, ds_duration=0.2, initial_ds_duration=2.0, final_ds_duration=1.0,
        initial_left=[STANDING_SOLE_X, STANDING_SOLE_Y, 0.0], initial_right=[STANDING_SOLE_X, -STANDING_SOLE_Y, 0.0],
        lateral_offset=STANDING_SOLE_Y, velocity_segments=[[16.0, 0.2, 0.0, 0.0]])


G1_COM_HEIGHT = 0.66
"""IS-MPC CoM height h of the G1 walking stack (the LIP's, and the CoM height reference above the support plane), m:
the one place this robot value is set (``mpc.h`` of `HumanoidWalkingConfig`, shown by the resolved config)."""


def _default_mpc() -> IsMpcConfig:
    # the G1's values where they differ from IsMpcConfig's generic defaults
    return IsMpcConfig(h=G1_COM_HEIGHT, reference_lookahead=0.0)


def _default_random_forces() -> ExternalForceConfig:
    return ExternalForceConfig(body_names=list(PUSH_BODIES), start_time_sec=1.0)


@dataclass
class HumanoidWalkingConfig:
    """Everything the walking diagram is built from (nested sub-configs; SI units)."""

    g1: G1PlantConfig = field(default_factory=G1PlantConfig)
    """Plant: variant, time step, contact, ground friction and slope."""
    planner: FootstepPlannerConfig = field(default_factory=_default_planner)
    """Footstep plan (velocity profile or explicit list) and gait timing."""
    mpc: IsMpcConfig = field(default_factory=_default_mpc)
    """IS-MPC gait generator: IsMpcConfig's defaults with the G1's h = G1_COM_HEIGHT and reference_lookahead 0
    (``mpc.h`` is also the CoM height reference of the inverse-dynamics QP)."""
    swing: SwingFootConfig = field(default_factory=lambda: SwingFootConfig(step_height=0.06))
    """Swing-foot trajectory shape."""
    id_qp: InverseDynamicsQpConfig = field(default_factory=InverseDynamicsQpConfig)
    """Whole-body inverse-dynamics QP."""
    monitor: WalkingMonitorConfig = field(default_factory=WalkingMonitorConfig)
    """Termination checks."""
    random_forces_enabled: bool = False
    """Apply the IS-MPC report's random-force protocol (``random_forces``)."""
    random_forces: ExternalForceConfig = field(default_factory=_default_random_forces)
    """Random forces (bodies, probability per period, magnitudes, seed)."""
    pushes: list[Push] = field(default_factory=list)
    """Scheduled pushes (start, body, force in W, duration)."""
    push_slots: int = 0
    """Rows of the push schedule beyond ``pushes``, for schedules drawn per episode (``pushes.set_pushes``); the
    push source is built when ``pushes`` or this is non-empty."""
    push_bodies: list[str] = field(default_factory=lambda: ["torso_link"])
    """Bodies that schedules drawn per episode may push (with ``push_slots``)."""
    terrain_follow: bool = True
    """Swing targets and CoM height follow the measured support-sole height and tilt (the controllers'
    only knowledge of the ground); False uses the plan's z = 0 and flat feet."""

    def validate(self, check: Check) -> None:
        check.range("push_slots", 0, 10_000)
        if abs(self.mpc.dt - self.planner.update_period) > 1e-12 and self.planner.update_period > self.mpc.dt:
            key = check.key("planner") + ".update_period"
            raise ConfigError(key, f"{key}={self.planner.update_period} must be <= mpc.dt={self.mpc.dt}")
        Check(self.mpc, check.key("mpc") + ".").range("h", 0.45, 0.75)  # the G1's reachable CoM heights


EXPORTED_OUTPUTS = {
    # name: (system key, output port name)
    "termination_reason": ("monitor", "termination_reason"),
    "com": ("estimator", "com"),
    "zmp": ("estimator", "zmp"),
    "com_in_support": ("estimator", "com_in_support"),
    "zmp_in_support": ("estimator", "zmp_in_support"),
    "support_sole_pose": ("estimator", "support_sole_pose"),
    "feet_poses": ("estimator", "feet_poses"),
    "foot_normal_forces": ("estimator", "foot_normal_forces"),
    "contact_force": ("estimator", "contact_force"),
    "angular_momentum_com": ("estimator", "angular_momentum_com"),
    "angular_momentum_support": ("estimator", "angular_momentum_support"),
    "support_foot": ("phase", "support_foot"),
    "phase": ("phase", "phase"),
    "remaining_swing_time": ("phase", "remaining_swing_time"),
    "step_index": ("phase", "step_index"),
    "plan_finished": ("phase", "plan_finished"),
    "upcoming_footsteps": ("planner", "upcoming_footsteps"),
    "footstep_plan": ("planner", "footstep_plan"),
    "nominal_upcoming_footsteps": ("nominal", "nominal_upcoming_footsteps"),
    "torso_up": ("torso_up", "torso_up"),
    "desired_com_position": ("mpc", "desired_com_position"),
    "desired_com_velocity": ("mpc", "desired_com_velocity"),
    "desired_zmp_position": ("mpc", "desired_zmp_position"),
    "mpc_status": ("mpc", "solver_status"),
    "mpc_solve_time": ("mpc", "solve_time"),
    "chosen_footsteps": ("mpc", "chosen_footsteps"),
    "mpc_time_shift": ("mpc", "time_shift"),
    "id_status": ("id_qp", "status"),
    "id_solve_time": ("id_qp", "solve_time"),
    "id_contact_forces": ("id_qp", "contact_forces"),
    "tau_command": ("id_qp", "tau_command"),
    "plant_state": ("plant", "state"),
}
"""Diagram outputs exported by ``make_humanoid_walking`` (for runs, plots and the footstep agent)."""


class WalkingDiagramOutputs:
    """Reads of a walking diagram's exported outputs, shared by the G1 and LIP walking handles (``self.diagram``)."""

    def output(self, name: str, root_context) -> np.ndarray:
        """Value of an exported output in the diagram's root context."""
        return np.array(self.diagram.GetOutputPort(name).Eval(root_context))

    def termination_reason(self, root_context) -> int:
        return int(self.output("termination_reason", root_context)[0])

    def termination_name(self, root_context) -> str:
        return REASON_NAMES[self.termination_reason(root_context)]


@dataclass
class HumanoidWalkingHandles(WalkingDiagramOutputs):
    """Named pieces of the walking diagram."""

    diagram: Diagram
    config: HumanoidWalkingConfig
    g1: G1Handles
    plant: object
    planner: FootstepPlanner
    mpc: IsMpc
    swing: SwingFootTrajectory
    reference: WalkingReference
    id_qp: InverseDynamicsQp
    estimator: WalkingStateEstimator
    monitor: WalkingMonitor
    random_forces: ExternalForceSource | None = None
    pushes: ScheduledPushSource | None = None
    meshcat: object = None
    visualizer: object = None
    displacement_input: str = "footstep_displacements"
    """Name of the exported planner displacement input (3K: dx, dy, dtheta of the next K footsteps, W)."""
    outputs: tuple = tuple(EXPORTED_OUTPUTS)
    """Names of the exported outputs."""
    loggers: dict = field(default_factory=dict)
    """VectorLogSinks by exported-output name (when built with log_period_sec)."""

    def set_ground_slope(self, root_context, slope_x_rad: float, slope_y_rad: float) -> None:
        """Tilts the ground in ``root_context`` (rad, ``models/terrain.py`` convention); call
        ``set_initial_state`` after it to stand on the new ground."""
        set_ground_pose(self.plant, self.plant.GetMyMutableContextFromRoot(root_context), slope_x_rad=slope_x_rad,
                        slope_y_rad=slope_y_rad)

    def set_initial_state(self, root_context, seed: int | None = None) -> None:
        """Standing pose with the soles flat on the ground of ``root_context`` (possibly sloped), the pelvis
        upright and the CoM above the soles' midpoint (an IK from the flat standing pose); reseeds the random
        forces if given.
        """
        plant = self.plant
        pc = plant.GetMyMutableContextFromRoot(root_context)
        plant.SetPositions(pc, self.g1.q0)
        plant.SetVelocities(pc, np.zeros(plant.num_velocities()))
        X_WG = ground_pose_in_context(plant, pc)
        if not X_WG.IsExactlyIdentity():
            plant.SetPositions(pc, standing_positions_on_ground(plant, X_WG, self.g1.q0))
        if seed is not None and self.random_forces is not None:
            self.random_forces.set_seed(self.random_forces.GetMyMutableContextFromRoot(root_context), int(seed))


LOGGED_OUTPUTS = ("com", "zmp", "desired_zmp_position", "desired_com_position", "mpc_solve_time", "id_solve_time",
                  "foot_normal_forces", "feet_poses", "mpc_status", "id_status", "step_index")
"""Exported outputs recorded when ``make_humanoid_walking(..., log_period_sec=...)`` is given."""


def make_humanoid_walking(config: HumanoidWalkingConfig | None = None, *, meshcat=None,
                          log_period_sec: float | None = None,
                          logged_outputs: tuple[str, ...] = LOGGED_OUTPUTS) -> HumanoidWalkingHandles:
    """Builds the walking diagram (see the module docstring). Never mutates ``config``.

    :param meshcat: a Meshcat to visualize into (adds a MeshcatVisualizer; see diagrams/recording.py).
    :param log_period_sec: if given, VectorLogSinks record ``logged_outputs`` at this period (s);
        ``handles.loggers[name]``. A log is taken after the discrete updates of its time, so logging an output of the
        estimator (com, zmp, feet poses, foot forces) evaluates it, and the plant's contact results, once more per
        period (about 0.5 ms of CPU per 10 ms period on the G1); the solve times, statuses and step index are cheap.
    :param logged_outputs: names from ``EXPORTED_OUTPUTS`` to log (default ``LOGGED_OUTPUTS``).
    """
    config = config or HumanoidWalkingConfig()
    validate_config(config)
    builder = DiagramBuilder()
    g1 = make_g1_plant(builder, config.g1)
    plant = g1.plant
    plant.set_name("plant")

    # Disturbances.
    forces = builder.AddNamedSystem("forces", SpatialForceConcatenator(2))
    builder.Connect(forces.get_spatial_forces_output_port(), plant.get_applied_spatial_force_input_port())
    random_forces = None
    if config.random_forces_enabled:
        random_forces = builder.AddNamedSystem("random_forces", ExternalForceSource(config.random_forces, plant))
        builder.Connect(random_forces.get_spatial_forces_output_port(), forces.get_spatial_forces_input_port(0))
    pushes = None
    if config.pushes or config.push_slots:
        pushes = builder.AddNamedSystem("pushes", ScheduledPushSource(
            config.pushes, plant, slots=max(len(config.pushes), config.push_slots),
            body_names=config.push_bodies if config.push_slots else ()))
        builder.Connect(pushes.get_spatial_forces_output_port(), forces.get_spatial_forces_input_port(1))

    # Planner, MPC, swing trajectories.
    planner = builder.AddNamedSystem("planner", FootstepPlanner(config.planner))
    mpc = builder.AddNamedSystem("mpc", IsMpc(config.mpc))
    swing = builder.AddNamedSystem("swing", SwingFootTrajectory(config.swing))
    builder.Connect(planner.get_footstep_plan_output_port(), mpc.get_footstep_plan_input_port())
    # with adaptive footsteps or timing the feet walk the plan IS-MPC chose; the phase signals (support foot,
    # plan finished, ...) follow IS-MPC's timeline when it can change
    adapts = config.mpc.footsteps == "adaptive" or config.mpc.step_timing.enabled
    walked = mpc.get_footstep_plan_output_port() if adapts else planner.get_footstep_plan_output_port()
    builder.Connect(walked, swing.get_footstep_plan_input_port())
    phase = planner
    if config.mpc.step_timing.enabled:
        phase = builder.AddNamedSystem("plan_phase", PlanPhase())
        builder.Connect(mpc.get_footstep_plan_output_port(), phase.get_footstep_plan_input_port())

    # Estimator. The systems that compute kinematics from the plant state share one scratch plant Context, so the
    # kinematics of a state is computed once per control period (not once per system).
    kinematics = SharedPlantContext(plant)
    estimator = builder.AddNamedSystem("estimator", WalkingStateEstimator(plant, g1.foot_bodies, SOLE_CENTER_F,
                                                                          plant_context=kinematics))
    builder.Connect(plant.get_state_output_port(), estimator.get_state_input_port())
    builder.Connect(plant.get_contact_results_output_port(), estimator.get_contact_results_input_port())
    builder.Connect(phase.get_support_foot_output_port(), estimator.get_support_foot_input_port())
    demux = builder.AddNamedSystem("com_demux", Demultiplexer([3, 3]))
    builder.Connect(estimator.get_com_output_port(), demux.get_input_port())
    builder.Connect(demux.get_output_port(0), mpc.get_com_position_input_port())
    builder.Connect(demux.get_output_port(1), mpc.get_com_velocity_input_port())
    builder.Connect(estimator.get_zmp_output_port(), mpc.get_zmp_position_input_port())

    # References for the QP.
    reference = builder.AddNamedSystem("reference", WalkingReference(plant, g1.foot_bodies, config.mpc.h,
                                                                     config.terrain_follow, plant_context=kinematics))
    builder.Connect(swing.get_foot_references_output_port(), reference.GetInputPort("foot_references"))
    builder.Connect(mpc.get_desired_com_position_output_port(), reference.GetInputPort("com_position"))
    builder.Connect(mpc.get_desired_com_velocity_output_port(), reference.GetInputPort("com_velocity"))
    builder.Connect(mpc.get_desired_com_acceleration_output_port(), reference.GetInputPort("com_acceleration"))
    builder.Connect(phase.get_support_foot_output_port(), reference.GetInputPort("support_foot"))
    builder.Connect(plant.get_state_output_port(), reference.GetInputPort("plant_state"))

    # Inverse dynamics.
    feet = [ContactFoot(b, SOLE_POINTS_F, SOLE_CENTER_F) for b in g1.foot_bodies]
    id_qp = builder.AddNamedSystem("id_qp", InverseDynamicsQp(plant, feet, g1.torso, g1.q0, config.id_qp,
                                                              plant_context=kinematics))
    builder.Connect(plant.get_state_output_port(), id_qp.get_state_input_port())
    builder.Connect(reference.get_com_desired_output_port(), id_qp.get_com_desired_input_port())
    builder.Connect(reference.get_foot_desired_output_port(0), id_qp.get_foot_desired_input_port(0))
    builder.Connect(reference.get_foot_desired_output_port(1), id_qp.get_foot_desired_input_port(1))
    builder.Connect(reference.get_contact_mode_output_port(), id_qp.get_contact_mode_input_port())
    builder.Connect(reference.get_torso_desired_output_port(), id_qp.get_torso_desired_input_port())
    builder.Connect(id_qp.get_tau_output_port(), plant.get_actuation_input_port())

    # Monitor.
    monitor_config = dataclasses.replace(config.monitor, sole_half_length=SOLE_HALF_LENGTH,
                                         sole_half_width=SOLE_HALF_WIDTH)
    monitor = builder.AddNamedSystem("monitor", WalkingMonitor(monitor_config))
    torso_up = builder.AddNamedSystem("torso_up", TorsoUp(plant, g1.torso, plant_context=kinematics))
    builder.Connect(plant.get_state_output_port(), torso_up.get_input_port())
    builder.Connect(estimator.get_com_output_port(), monitor.get_com_input_port())
    builder.Connect(estimator.get_feet_poses_output_port(), monitor.get_feet_poses_input_port())
    builder.Connect(torso_up.get_output_port(), monitor.get_torso_up_input_port())
    builder.Connect(mpc.get_solver_status_output_port(), monitor.get_mpc_status_input_port())
    builder.Connect(id_qp.get_status_output_port(), monitor.get_id_status_input_port())
    builder.Connect(phase.get_plan_finished_output_port(), monitor.get_plan_finished_input_port())

    # Exports.
    nominal = builder.AddNamedSystem("nominal_footsteps", NominalUpcomingFootsteps(planner.nominal_plan,
                                                                                   config.planner.num_displaced))
    systems = {"monitor": monitor, "estimator": estimator, "planner": planner, "mpc": mpc, "id_qp": id_qp,
               "plant": plant, "nominal": nominal, "torso_up": torso_up, "phase": phase}
    builder.ExportInput(planner.get_footstep_displacements_input_port(), "footstep_displacements")
    for name, (key, port) in EXPORTED_OUTPUTS.items():
        builder.ExportOutput(systems[key].GetOutputPort(port), name)
    loggers = {}
    if log_period_sec is not None:
        check_range("log_period_sec", log_period_sec, 1e-4, 10.0)
        for name in logged_outputs:
            if name not in EXPORTED_OUTPUTS:
                raise ConfigError("logged_outputs", f"unknown output {name!r}; allowed: {', '.join(EXPORTED_OUTPUTS)}")
            key, port = EXPORTED_OUTPUTS[name]
            loggers[name] = LogVectorOutput(systems[key].GetOutputPort(port), builder, log_period_sec)

    visualizer = None
    if meshcat is not None:
        meshcat, visualizer = add_meshcat(builder, g1.scene_graph, meshcat)
    diagram = builder.Build()
    diagram.set_name("humanoid_walking")
    return HumanoidWalkingHandles(diagram=diagram, config=config, g1=g1, plant=plant, planner=planner, mpc=mpc,
                                  swing=swing, reference=reference, id_qp=id_qp, estimator=estimator, monitor=monitor,
                                  random_forces=random_forces, pushes=pushes, meshcat=meshcat, visualizer=visualizer,
                                  loggers=loggers)
