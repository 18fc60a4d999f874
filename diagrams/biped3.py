"""Builders and a step-counting simulation loop for the three-link biped (the three-link biped study).

``make_biped3(config, controller="pd"|"agent", actor=None, meshcat=None) -> Biped3Handles`` wires

    Biped3Walker --state--> [StateNoise] --> VirtualConstraintPD | MlpPolicy --u--> Biped3Walker

feeds the walker's hip force ``F_Hip_W`` (world x/z [N]) from a ``ScheduledPushSource`` (``handles.push``),
exports the walker's outputs, and optionally a Meshcat visualizer (visualization-only plant posed from the state).

``simulate_walk(handles, n_steps, push=..., ...) -> WalkResult`` runs the Simulator until
``n_steps`` heel strikes, a fall (hip below ground, |q_i| > pi/2 as in the study's 2.2.3), a stall (no heel
strike for ``stall_time_sec``) or ``max_time_sec``; a ``StepPush`` is scheduled on the push source at heel
strike ``at_step`` and acts on the hip for ``duration_sec`` (the study's 2.3.1). Falls are outcomes, never
exceptions.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.systems.analysis import ApplySimulatorConfig, GetIntegrationSchemes, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import Gain, LogVectorOutput, MatrixGain
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from leglab.config import Check, validate_config
from leglab.diagrams.monitors import NON_FINITE_MESSAGE
from leglab.diagrams.recording import add_meshcat, start_recording
from leglab.errors import UsageError, check_choice, check_range
from leglab.systems.biped3.pd_controller import VirtualConstraintPD, VirtualConstraintPDConfig
from leglab.systems.biped3.policy import MlpPolicy
from leglab.systems.biped3.state_noise import StateNoise
from leglab.systems.biped3.visual_pose import Biped3VisualPose, make_biped3_visual_plant
from leglab.systems.biped3.walker import Biped3Walker, Biped3WalkerConfig
from leglab.systems.disturbances.scheduled_push import Push, ScheduledPushSource


@dataclass
class Biped3SimConfig:
    """Integrator and logging settings."""

    integration_scheme: str = "runge_kutta3"
    """Drake integrator name (error-controlled)."""
    accuracy: float = 1e-5
    """Integrator target accuracy; also sets witness (heel strike) isolation [-]."""
    max_step_size: float = 0.02
    """Largest integrator step [s]."""
    log_period_sec: float = 0.005
    """Sampling period of the trajectory logs [s] (0 disables logging)."""
    stall_time_sec: float = 3.0
    """No heel strike for this long counts as a failure ("stall") [s]."""

    def validate(self, check: Check) -> None:
        check.choice("integration_scheme", GetIntegrationSchemes())
        check.range("accuracy", 1e-12, 0.1)
        check.range("max_step_size", 1e-6, 1.0)
        check.range("log_period_sec", 0.0, 1.0)
        check.range("stall_time_sec", 0.01, 1e4)


@dataclass
class Biped3Config:
    """Everything ``leglab run biped3`` needs."""

    walker: Biped3WalkerConfig = field(default_factory=Biped3WalkerConfig)
    """Model parameters and initial state."""
    pd: VirtualConstraintPDConfig = field(default_factory=VirtualConstraintPDConfig)
    """Virtual-constraint PD controller."""
    sim: Biped3SimConfig = field(default_factory=Biped3SimConfig)
    """Simulation settings."""
    control_period_sec: float = 0.01
    """Agent control period (action held) and noise sample period [s]."""
    noise_sigma: list[float] = field(default_factory=lambda: [0.0] * 6)
    """Std of the Gaussian noise on each measured coordinate q1..q3 [rad], q1'..q3' [rad/s]."""
    seed: int = 0
    """Root seed (noise)."""

    def validate(self, check: Check) -> None:
        check.range("control_period_sec", 1e-4, 1.0)
        check.range("noise_sigma", 0.0, 100.0)
        if len(self.noise_sigma) != 6:
            check.fail("noise_sigma", f"needs 6 entries (q1..q3, q1'..q3'), got {len(self.noise_sigma)}")
        check.range("seed", 0, 2**32 - 1)


@dataclass
class Biped3Handles:
    """Named pieces of a built biped diagram."""

    diagram: object
    walker: Biped3Walker
    controller: object
    noise: StateNoise | None
    loggers: dict
    meshcat: object = None
    visualizer: object = None
    config: Biped3Config | None = None
    push: ScheduledPushSource | None = None
    """The hip push source (force_W x, z -> the walker's F_Hip_W); None: no pushes."""


def make_biped3(config: Biped3Config | None = None, *, controller: str = "pd", actor=None,
                meshcat=None, log: bool = True) -> Biped3Handles:
    """Builds walker + (noise) + controller; see the module docstring. Never mutates ``config``.

    ``controller``: "pd" (virtual constraints), "agent" (``actor`` in the loop) or "action" (the torques come from
    an exported input ``action`` in [-1, 1]^2, scaled by the torque limit: the gym env's diagram).
    """
    config = config or Biped3Config()
    check_choice("controller", controller, ("pd", "agent", "action"))
    validate_config(config)
    builder = DiagramBuilder()
    walker = builder.AddNamedSystem("walker", Biped3Walker(config.walker))
    state_out = walker.get_state_output_port()
    noise = None
    if any(s > 0 for s in config.noise_sigma):
        noise = builder.AddNamedSystem("noise", StateNoise(config.noise_sigma, period_sec=config.control_period_sec,
                                                           seed=config.seed))
        builder.Connect(state_out, noise.get_state_input_port())
        state_out = noise.get_noisy_state_output_port()
    if controller == "pd":
        ctrl = builder.AddNamedSystem("controller", VirtualConstraintPD(config.pd))
        builder.Connect(state_out, ctrl.get_state_input_port())
    elif controller == "action":
        ctrl = builder.AddNamedSystem("action_scale", Gain(config.pd.torque_limit, 2))
        builder.ExportInput(ctrl.get_input_port(), "action")
    else:
        if actor is None:
            raise UsageError("controller 'agent' needs a policy (--policy FILE.zip)")

        ctrl = builder.AddNamedSystem("controller", MlpPolicy(actor, torque_limit=config.pd.torque_limit,
                                                              period_sec=config.control_period_sec))
        builder.Connect(state_out, ctrl.get_observation_input_port())
    u_port = ctrl.get_output_port() if controller == "action" else ctrl.get_u_output_port()
    builder.Connect(u_port, walker.get_u_input_port())
    push = builder.AddNamedSystem("hip_push", ScheduledPushSource(slots=1))
    to_xz = builder.AddNamedSystem("push_xz", MatrixGain(np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])))
    builder.Connect(push.get_force_output_port(), to_xz.get_input_port())
    builder.Connect(to_xz.get_output_port(), walker.get_force_input_port())
    for name in ("state", "hybrid_state", "p_WHip", "v_WHip", "p_WSw", "p_WSt", "step_count", "energy", "impact",
                 "post_impact_state"):
        builder.ExportOutput(walker.GetOutputPort(name), name)
    builder.ExportOutput(u_port, "u")
    loggers = {}
    if log and config.sim.log_period_sec > 0:
        period = config.sim.log_period_sec
        loggers["hybrid_state"] = LogVectorOutput(walker.get_hybrid_state_output_port(), builder, period)
        loggers["p_WHip"] = LogVectorOutput(walker.GetOutputPort("p_WHip"), builder, period)
        loggers["v_WHip"] = LogVectorOutput(walker.GetOutputPort("v_WHip"), builder, period)
        loggers["p_WSw"] = LogVectorOutput(walker.GetOutputPort("p_WSw"), builder, period)
        loggers["energy"] = LogVectorOutput(walker.GetOutputPort("energy"), builder, period)
        loggers["u"] = LogVectorOutput(u_port, builder, period)
    visualizer = None
    if meshcat is not None:
        meshcat, visualizer = add_biped3_visualizer(builder, walker, config.walker.biped, meshcat)
    diagram = builder.Build()
    diagram.set_name("biped3")
    return Biped3Handles(diagram=diagram, walker=walker, controller=ctrl, noise=noise, loggers=loggers,
                         meshcat=meshcat, visualizer=visualizer, config=config, push=push)


def add_biped3_visualizer(builder, walker, biped, meshcat):
    """Draws the walker in Meshcat (2D view): a visual-only plant posed from the hybrid state.

    Returns (meshcat, visualizer) from ``leglab.diagrams.recording.add_meshcat``.
    """
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    vis_plant, index = make_biped3_visual_plant(biped, scene_graph)
    pose = builder.AddNamedSystem("visual_pose", Biped3VisualPose(biped, index))
    to_pose = builder.AddNamedSystem("to_geometry_pose", MultibodyPositionToGeometryPose(vis_plant))
    builder.Connect(walker.get_hybrid_state_output_port(), pose.get_hybrid_state_input_port())
    builder.Connect(pose.get_positions_output_port(), to_pose.get_input_port())
    builder.Connect(to_pose.get_output_port(), scene_graph.get_source_pose_port(vis_plant.get_source_id()))
    meshcat, visualizer = add_meshcat(builder, scene_graph, meshcat)
    meshcat.Set2dRenderMode(xmin=-1.0, xmax=3.0, ymin=-0.2, ymax=1.3)
    return meshcat, visualizer


@dataclass
class StepPush:
    """A hip force applied for ``duration_sec`` from heel strike ``at_step`` (the study's 2.3.1)."""

    force_N: float = 0.0
    """Horizontal force on the hip [N]; positive pushes forward, negative pulls back."""
    at_step: int = 10
    """Heel strike at which the push starts [-]."""
    duration_sec: float = 0.2
    """Push duration [s]."""


@dataclass
class WalkResult:
    """Outcome and logs of one walk."""

    steps: int
    """Heel strikes reached."""
    reason: str
    """"steps" (reached n_steps), "fall: ...", "stall", "time_limit" or "sim_failure: ..."."""
    sim_time_sec: float
    wall_time_sec: float
    impacts: np.ndarray
    """Per heel strike (K, 12): time [s], KE before [J], KE after [J], lost fraction [-], step length [m],
    x_St after [m], then the post-impact state (q+, q'+) [rad, rad/s]."""
    logs: dict = field(default_factory=dict)
    """name -> (times (N,), values (N, n)) sampled every log period."""

    @property
    def success(self) -> bool:
        return self.reason == "steps"


def fall_reason(x_hybrid, l1: float) -> str | None:
    """Seed 2.2.3 failure tests on (q, q', ...): hip below ground, any |q_i| > pi/2."""
    q = x_hybrid[:3]
    if l1 * math.cos(q[0]) < 0.0:
        return "fall: hip below ground"
    if max(abs(q[0]), abs(q[1]), abs(q[2])) > math.pi / 2:
        return "fall: |q| > pi/2"
    return None


def set_initial_state(handles: Biped3Handles, context, q=None, dq=None) -> None:
    wc = handles.walker.GetMyMutableContextFromRoot(context)
    cfg = handles.walker.config
    handles.walker.set_state(wc, cfg.initial_q if q is None else q, cfg.initial_dq if dq is None else dq)


def simulate_walk(handles: Biped3Handles, n_steps: int, *, q0=None, dq0=None, push: StepPush | None = None,
                  max_time_sec: float | None = None, meshcat_record: bool = False) -> WalkResult:
    """Simulates until n_steps heel strikes or a failure; see the module docstring."""
    check_range("n_steps", n_steps, 1, None)
    config = handles.config or Biped3Config()
    diagram, walker = handles.diagram, handles.walker
    simulator = Simulator(diagram)
    sc = config.sim
    ApplySimulatorConfig(SimulatorConfig(integration_scheme=sc.integration_scheme, accuracy=sc.accuracy,
                                         max_step_size=sc.max_step_size, use_error_control=True), simulator)
    context = simulator.get_mutable_context()
    context.SetAccuracy(sc.accuracy)
    set_initial_state(handles, context, q0, dq0)
    if push is not None and handles.push is None:
        raise UsageError("this biped diagram has no push source; build it with make_biped3")
    push_context = handles.push.GetMyMutableContextFromRoot(context) if handles.push is not None else None
    if push_context is not None:
        handles.push.set_pushes(push_context, [])
    wc = walker.GetMyContextFromRoot(context)
    hybrid_port = walker.get_hybrid_state_output_port()
    impact_port = walker.GetOutputPort("impact")
    post_port = walker.GetOutputPort("post_impact_state")
    l1 = config.walker.biped.l1
    impacts: list[list[float]] = []
    status = {"reason": "", "last_step": 0, "last_t": 0.0, "stop_at": n_steps}

    def monitor(root_context):
        x = hybrid_port.Eval(wc)
        steps = int(round(x[7]))
        t = root_context.get_time()
        if steps > status["last_step"]:
            rec = impact_port.Eval(wc)
            impacts.append([rec[0], rec[1], rec[2], rec[3], rec[4], x[6], *post_port.Eval(wc)])
            status["last_step"], status["last_t"] = steps, t
        why = fall_reason(x, l1) if np.isfinite(x).all() else "sim_failure: " + NON_FINITE_MESSAGE
        if why:
            status["reason"] = why
            return EventStatus.ReachedTermination(diagram, why)
        if t - status["last_t"] > sc.stall_time_sec:
            status["reason"] = "stall"
            return EventStatus.ReachedTermination(diagram, "stall")
        if steps >= status["stop_at"]:
            return EventStatus.ReachedTermination(diagram, "steps")
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    if meshcat_record and handles.visualizer is not None:
        start_recording(handles.visualizer)
    t_max = max_time_sec if max_time_sec is not None else 3.0 * n_steps + 10.0
    wall0 = time.perf_counter()
    simulator.Initialize()

    def advance(t_end: float) -> bool:
        """True while walking goes on (no failure, step target not reached)."""
        try:
            simulator.AdvanceTo(t_end)
        except RuntimeError as e:
            status["reason"] = "sim_failure: " + (str(e).strip().splitlines() or [""])[0]
            return False
        return not status["reason"] and status["last_step"] < status["stop_at"]

    going = True
    if push is not None and push.force_N != 0.0 and push.at_step < n_steps:
        status["stop_at"] = push.at_step
        going = advance(t_max)
        if going or (not status["reason"] and status["last_step"] >= push.at_step):
            status["stop_at"] = n_steps
            t_push = context.get_time()
            handles.push.set_pushes(push_context, [Push(start_sec=t_push, force_W=[push.force_N, 0.0, 0.0],
                                                        duration_sec=push.duration_sec)])
            going = advance(min(t_max, t_push + push.duration_sec))
            going = not status["reason"] and status["last_step"] < n_steps
    if going:
        status["stop_at"] = n_steps
        advance(t_max)
    if not status["reason"]:
        status["reason"] = "steps" if status["last_step"] >= n_steps else "time_limit"
    wall = time.perf_counter() - wall0
    logs = {}
    for name, logger in handles.loggers.items():
        log = logger.FindLog(context)
        logs[name] = (log.sample_times().copy(), log.data().T.copy())
    return WalkResult(steps=status["last_step"], reason=status["reason"], sim_time_sec=context.get_time(),
                      wall_time_sec=wall, impacts=np.array(impacts).reshape(-1, 12), logs=logs)
