"""The reduced-order walking diagram: the G1 walking diagram's planner and IS-MPC on a linear inverted pendulum.

    FootstepPlanner -> IsMpc (100 Hz, closed loop on the LIP's CoM; fixed or adaptive footsteps, as configured)
      -> desired ZMP (position, velocity) -> LipPlant (3D LIP; ZMP clamped to the support polygon of the walked
         plan; optional lag and noise) <- random forces (ExternalForceSource) + scheduled pushes, on the CoM
      -> LipWalkingOutputs (support sole pose, feet poses, support-frame CoM/ZMP, angular momentum, leg_up)
      -> WalkingMonitor (the G1's reason codes: fall, feet_collision, mpc_failure, plan_finished)

It stands in for ``diagrams/humanoid_walking.py`` (the G1 with the whole-body inverse-dynamics QP) wherever a
consumer reads only the walking outputs, e.g. the footstep agent's outer diagram (``make_footstep_diagram`` with
``model: lip``): the planner, IS-MPC, phase and monitor systems are the same classes built from the same
``HumanoidWalkingConfig`` and wired as in the G1 diagram, and the exported outputs in ``EXPORTED_OUTPUTS`` carry
the G1 diagram's names and meanings. The G1-only outputs (inverse-dynamics status, torques, contact forces,
plant state) are not exported; ``lip_state`` is.

Differences from the G1 diagram, on purpose:
  * The whole-body layer is replaced by the ZMP command itself (IS-MPC's desired ZMP and ZMP velocity, applied over
    each interval without delay, see ``systems/plants/lip_plant.py``), optionally through ``lip.plant.zmp_lag_sec``
    and the noise ``zmp_noise_std_m`` / ``zmp_noise_correlation_sec`` (G1-fitted values in their docs).
  * ``lip.period_sec`` can run IS-MPC, the planner, the monitor, the LIP and the random-force sampling at a coarser
    base period than the G1's 0.01 s (0.05 s: 13-15x the G1 env's agent steps per CPU second, 0.01 s: about 3x;
    ``examples/bench_footstep.py``).
  * Random forces and pushes act on the CoM (the G1's protocol also pushes the feet; here every push moves the CoM
    by F / m), horizontal part only.
  * Slope: the ground normal tilts the pendulum and the in-plane gravity component pushes the CoM downhill (see
    ``systems/plants/lip_plant.py``); the feet and the CoM height follow the tilted ground. IS-MPC knows nothing of
    it, as on the G1.
  * Fall: ``WalkingMonitor``'s torso-tilt check reads the LIP's virtual-leg inclination (``leg_up``), with
    ``max_torso_tilt = atan(lip.fall_com_offset_m / h)``: a fall is the CoM leaving the support polygon by more
    than ``fall_com_offset_m``; the CoM-height check never fires (constant height).

Frames: W world (z up); S sole frames; Com centre of mass.

Usage::

    handles = make_humanoid_lip_walking(HumanoidLipWalkingConfig())
    simulator = Simulator(handles.diagram)
    handles.set_initial_state(simulator.get_mutable_context())
    simulator.AdvanceTo(10.0)
    reason = handles.termination_name(simulator.get_context())
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, Demultiplexer

from leglab.config import Check, validate_config
from leglab.diagrams.humanoid_walking import EXPORTED_OUTPUTS as G1_EXPORTED_OUTPUTS
from leglab.diagrams.humanoid_walking import HumanoidWalkingConfig, WalkingDiagramOutputs
from leglab.errors import UsageError
from leglab.systems.controllers.is_mpc import IsMpc, IsMpcConfig
from leglab.systems.disturbances.external_force_source import ExternalForceSource
from leglab.systems.disturbances.scheduled_push import ScheduledPushSource
from leglab.systems.estimators.walking_monitor import WalkingMonitor
from leglab.systems.planners.footstep_planner import FootstepPlanner, PlanPhase
from leglab.systems.planners.nominal_upcoming_footsteps import NominalUpcomingFootsteps
from leglab.systems.plants.lip_plant import LipPlant, LipPlantConfig
from leglab.systems.plants.lip_walking_outputs import LipWalkingOutputs

PUSH_SLOTS = 4
"""Rows of the scheduled-push parameter (``handles.pushes.set_pushes`` takes up to this many per episode)."""


@dataclass
class LipWalkingConfig:
    """What the LIP diagram adds to a HumanoidWalkingConfig (SI units)."""

    plant: LipPlantConfig = field(default_factory=LipPlantConfig)
    """The LIP: mass, sole box, ZMP lag and noise, force and slope gains."""
    fall_com_offset_m: float = 0.25
    """Fall: the CoM farther than this outside the support polygon (horizontally), m."""
    period_sec: float = 0.01
    """Base period of the LIP diagram, s: the LIP's integration, IS-MPC's sampling (its horizon and anticipative
    tail scaled to keep their durations, 1.5 s), the planner's and the monitor's updates, and the random-force
    protocol's sampling (resampled to keep its statistics: probability per period 1 - (1 - p)^(T / T0), each force
    held for its duration rounded to whole periods and scaled to keep its impulse). 0.01 = the G1 diagram's rates.
    The issue allows a coarser IS-MPC on the reduced-order model for speed if the agent still transfers."""

    def validate(self, check: Check) -> None:
        check.range("fall_com_offset_m", 1e-3, 10.0)
        check.range("period_sec", 1e-3, 0.1)


@dataclass
class HumanoidLipWalkingConfig:
    """The LIP walking diagram: the G1 walking config (planner, IS-MPC, monitor, forces, pushes) plus the LIP."""

    walking: HumanoidWalkingConfig = field(default_factory=HumanoidWalkingConfig)
    """Planner, IS-MPC, monitor, random forces and pushes as for the G1 (the plant, swing, inverse-dynamics and
    terrain_follow fields are not used)."""
    lip: LipWalkingConfig = field(default_factory=LipWalkingConfig)
    """The reduced-order plant and its fall bound."""


G1_ONLY_OUTPUTS = ("id_status", "id_solve_time", "id_contact_forces", "tau_command", "plant_state", "contact_force")
"""Outputs of the G1 diagram that a LIP has no counterpart for (the whole-body layer and the plant)."""

EXPORTED_OUTPUTS = {
    # name: (system key, output port name): the names, order and meanings of diagrams/humanoid_walking.py,
    # the CoM, ZMP and "torso up" (the pendulum's leg) from the LIP's systems, plus the LIP's own state
    **{name: {"com": ("lip", "com"), "zmp": ("lip", "zmp"), "torso_up": ("estimator", "leg_up")}.get(name, source)
       for name, source in G1_EXPORTED_OUTPUTS.items() if name not in G1_ONLY_OUTPUTS},
    "lip_state": ("lip", "lip_state"),
}
"""Diagram outputs exported by ``make_humanoid_lip_walking`` (``torso_up`` is the LIP's virtual-leg direction)."""


@dataclass
class HumanoidLipWalkingHandles(WalkingDiagramOutputs):
    """Named pieces of the LIP walking diagram (the attributes the footstep env reads match
    ``HumanoidWalkingHandles``)."""

    diagram: Diagram
    config: HumanoidLipWalkingConfig
    walking_config: HumanoidWalkingConfig
    """The walking config the diagram was built from (at ``lip.period_sec``: see ``walking_at_period``)."""
    plant: LipPlant
    planner: FootstepPlanner
    mpc: IsMpc
    estimator: LipWalkingOutputs
    monitor: WalkingMonitor
    pushes: ScheduledPushSource
    random_forces: ExternalForceSource | None = None
    meshcat: object = None
    visualizer: object = None
    displacement_input: str = "footstep_displacements"
    """Name of the exported planner displacement input (3K: dx, dy, dtheta of the next K footsteps, W)."""
    outputs: tuple = tuple(EXPORTED_OUTPUTS)

    def set_ground_slope(self, root_context, slope_x_rad: float, slope_y_rad: float) -> None:
        """Tilts the LIP's ground in ``root_context`` (rad, ``models/terrain.py`` convention); call
        ``set_initial_state`` after it."""
        self.plant.set_slope(self.plant.GetMyMutableContextFromRoot(root_context), slope_x_rad, slope_y_rad)

    def set_initial_state(self, root_context, seed: int | None = None) -> None:
        """Standing: the CoM at rest above the midpoint of the plan's first two soles, the ZMP under it; reseeds
        the random forces and the LIP noise if ``seed`` is given."""
        F = self.planner.nominal_plan.footsteps
        mid = 0.5 * (F[0, :2] + F[1, :2])
        self.plant.set_state(self.plant.GetMyMutableContextFromRoot(root_context), mid, (0.0, 0.0), mid)
        if seed is not None:
            self.plant.set_seed(self.plant.GetMyMutableContextFromRoot(root_context), int(seed))
            if self.random_forces is not None:
                self.random_forces.set_seed(self.random_forces.GetMyMutableContextFromRoot(root_context), int(seed))


def lip_mpc_config(mpc: IsMpcConfig, period_sec: float) -> IsMpcConfig:
    """IS-MPC's config at another sampling period: dt = period_sec (s), the horizon and the anticipative tail scaled
    to keep their durations; move blocks dropped (they are in samples)."""
    scale = mpc.dt / period_sec
    return dataclasses.replace(mpc, dt=period_sec, horizon=max(2, int(round(mpc.horizon * scale))),
                               anticipative_tail_samples=int(round(mpc.anticipative_tail_samples * scale)),
                               move_blocks=[])


def walking_at_period(wc: HumanoidWalkingConfig, period_sec: float) -> HumanoidWalkingConfig:
    """The walking config with IS-MPC, the planner, the monitor and the random forces at ``period_sec`` (s; see
    ``LipWalkingConfig.period_sec``); ``wc`` itself when that is already its period."""
    if abs(period_sec - wc.mpc.dt) < 1e-12 and abs(period_sec - wc.planner.update_period) < 1e-12:
        return wc
    rf = wc.random_forces
    held_before = max(1, int(round(rf.duration_sec / rf.period_sec))) * rf.period_sec
    held_after = max(1, int(round(held_before / period_sec))) * period_sec
    scale = held_before / held_after  # the same impulse per force
    forces = dataclasses.replace(
        rf, period_sec=period_sec, duration_sec=held_after,
        probability_per_period=1.0 - (1.0 - rf.probability_per_period) ** (period_sec / rf.period_sec),
        magnitude_min_N=rf.magnitude_min_N * scale, magnitude_max_N=rf.magnitude_max_N * scale)
    return dataclasses.replace(wc, mpc=lip_mpc_config(wc.mpc, period_sec),
                               planner=dataclasses.replace(wc.planner, update_period=period_sec),
                               monitor=dataclasses.replace(wc.monitor, period_sec=period_sec), random_forces=forces)


def make_humanoid_lip_walking(config: HumanoidLipWalkingConfig | None = None, *,
                              meshcat=None) -> HumanoidLipWalkingHandles:
    """Builds the LIP walking diagram (see the module docstring). Never mutates ``config``.

    :param meshcat: not supported (a LIP has no geometry); must be None.
    """
    config = config or HumanoidLipWalkingConfig()
    validate_config(config)
    if meshcat is not None:
        raise UsageError("the LIP walking diagram has no geometry to draw; allowed: meshcat=None (use the G1 model)")
    lc = config.lip
    wc = walking_at_period(config.walking, lc.period_sec)
    builder = DiagramBuilder()

    # Planner and MPC, wired as in diagrams/humanoid_walking.py.
    planner = builder.AddNamedSystem("planner", FootstepPlanner(wc.planner))
    mpc = builder.AddNamedSystem("mpc", IsMpc(wc.mpc))
    builder.Connect(planner.get_footstep_plan_output_port(), mpc.get_footstep_plan_input_port())
    adapts = wc.mpc.footsteps == "adaptive" or wc.mpc.step_timing.enabled
    walked = mpc.get_footstep_plan_output_port() if adapts else planner.get_footstep_plan_output_port()
    phase = planner
    if wc.mpc.step_timing.enabled:
        phase = builder.AddNamedSystem("plan_phase", PlanPhase())
        builder.Connect(mpc.get_footstep_plan_output_port(), phase.get_footstep_plan_input_port())

    # The LIP and its disturbances (forces on the CoM, N, W).
    lip = builder.AddNamedSystem("lip", LipPlant(lc.plant, com_height_m=wc.mpc.h, gravity=wc.mpc.g,
                                                 period_sec=lc.period_sec,
                                                 command_lookahead_sec=wc.mpc.reference_lookahead))
    builder.Connect(mpc.get_desired_zmp_position_output_port(), lip.get_zmp_command_input_port())
    builder.Connect(mpc.get_desired_zmp_velocity_output_port(), lip.get_zmp_velocity_command_input_port())
    builder.Connect(walked, lip.get_footstep_plan_input_port())
    forces = builder.AddNamedSystem("forces", Adder(2, 3))
    builder.Connect(forces.get_output_port(), lip.get_external_force_input_port())
    pushes = builder.AddNamedSystem("pushes", ScheduledPushSource(wc.pushes, None,
                                                                  slots=max(PUSH_SLOTS, len(wc.pushes), wc.push_slots)))
    builder.Connect(pushes.GetOutputPort("force_W"), forces.get_input_port(1))
    random_forces = None
    if wc.random_forces_enabled:
        random_forces = builder.AddNamedSystem("random_forces", ExternalForceSource(wc.random_forces,
                                                                                    body_indices=[BodyIndex(0)]))
        builder.Connect(random_forces.get_force_output_port(), forces.get_input_port(0))
    else:
        zero = builder.AddNamedSystem("no_random_forces", ConstantVectorSource(np.zeros(3)))
        builder.Connect(zero.get_output_port(), forces.get_input_port(0))

    # IS-MPC closed loop on the LIP's CoM (and ZMP, for zmp_feedback = "input").
    demux = builder.AddNamedSystem("com_demux", Demultiplexer([3, 3]))
    builder.Connect(lip.get_com_output_port(), demux.get_input_port())
    builder.Connect(demux.get_output_port(0), mpc.get_com_position_input_port())
    builder.Connect(demux.get_output_port(1), mpc.get_com_velocity_input_port())
    builder.Connect(lip.get_zmp_output_port(), mpc.get_zmp_position_input_port())

    # Estimator-like outputs and the monitor.
    pc = lip.config
    estimator = builder.AddNamedSystem("estimator", LipWalkingOutputs(
        mass_kg=pc.mass_kg, com_height_m=wc.mpc.h, sole_half_length=pc.sole_half_length,
        sole_half_width=pc.sole_half_width, step_height=wc.swing.step_height, gravity=wc.mpc.g))
    builder.Connect(lip.get_com_output_port(), estimator.get_com_input_port())
    builder.Connect(lip.get_zmp_output_port(), estimator.get_zmp_input_port())
    builder.Connect(lip.get_ground_normal_output_port(), estimator.get_ground_normal_input_port())
    builder.Connect(walked, estimator.get_footstep_plan_input_port())
    builder.Connect(phase.get_support_foot_output_port(), estimator.get_support_foot_input_port())
    monitor_config = dataclasses.replace(wc.monitor, sole_half_length=pc.sole_half_length,
                                         sole_half_width=pc.sole_half_width,
                                         max_torso_tilt=math.atan(lc.fall_com_offset_m / wc.mpc.h))
    monitor = builder.AddNamedSystem("monitor", WalkingMonitor(monitor_config))
    builder.Connect(lip.get_com_output_port(), monitor.get_com_input_port())
    builder.Connect(estimator.get_feet_poses_output_port(), monitor.get_feet_poses_input_port())
    builder.Connect(estimator.get_leg_up_output_port(), monitor.get_torso_up_input_port())
    builder.Connect(mpc.get_solver_status_output_port(), monitor.get_mpc_status_input_port())
    builder.Connect(phase.get_plan_finished_output_port(), monitor.get_plan_finished_input_port())

    # Exports.
    nominal = builder.AddNamedSystem("nominal_footsteps", NominalUpcomingFootsteps(planner.nominal_plan,
                                                                                   wc.planner.num_displaced))
    systems = {"monitor": monitor, "estimator": estimator, "planner": planner, "mpc": mpc, "lip": lip,
               "nominal": nominal, "phase": phase}
    builder.ExportInput(planner.get_footstep_displacements_input_port(), "footstep_displacements")
    for name, (key, port) in EXPORTED_OUTPUTS.items():
        builder.ExportOutput(systems[key].GetOutputPort(port), name)
    diagram = builder.Build()
    diagram.set_name("humanoid_lip_walking")
    return HumanoidLipWalkingHandles(diagram=diagram, config=config, walking_config=wc, plant=lip, planner=planner, mpc=mpc,
                                     estimator=estimator, monitor=monitor, pushes=pushes,
                                     random_forces=random_forces)
