r"""The footstep-agent outer diagram of the Sapienza RL-augmented IS-MPC report, one plan per diagram.

``make_footstep_diagram(config, plan)`` wraps the G1 walking diagram
(``leglab.diagrams.humanoid_walking.make_humanoid_walking``), or with ``model: lip`` the reduced-order LIP walking
diagram (``leglab.diagrams.humanoid_lip_walking.make_humanoid_lip_walking``, the same exported names)::

    action [-1, 1]^n -> (ResidualGate: hybrid b / energy residual) -> FootstepDisplacement
        -> walking.footstep_displacements                 (FootstepPlanner input: next K footsteps)
    walking outputs -> FootstepObservation -> observation  (IS-MPC report layout, support-sole frame)
    (walking com, contact_force -> ExternalForceObserver -> observation's f_ext: with observe_external_force)
    walking com/zmp/support_foot -> EnergyObserver -> residual, disturbance_detected

Exported: input ``action``; outputs ``observation``, ``residual``, ``disturbance_detected``, ``xi``,
``next_offset``, ``next_delta`` (and with ``expert`` the imitation label ``expert_action`` and the shadow adaptive
IS-MPC's ``expert_footsteps``). Plans: ``PLANS`` (velocity profiles on the spot, forward, backward, sideways,
turning; ``validation`` = examples/validation_route.yaml, defined there once). A FootstepPlanner's plan is
fixed when it is built, so there is one diagram per plan. The gym env over these diagrams is
``leglab.training.tasks.humanoid_footstep``.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field

import yaml
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

from leglab.config import Check
from leglab.diagrams.humanoid_lip_walking import HumanoidLipWalkingConfig, LipWalkingConfig, make_humanoid_lip_walking
from leglab.diagrams.humanoid_walking import HumanoidWalkingConfig, make_humanoid_walking
from leglab.systems.controllers.is_mpc import IsMpc, IsMpcConfig
from leglab.systems.disturbances.scheduled_push import StrongPushConfig
from leglab.systems.planners.footstep_planner import plan_footsteps
from leglab.systems.estimators.energy_observer import EnergyObserver, EnergyObserverConfig
from leglab.systems.estimators.external_force_observer import ExternalForceObserver
from leglab.systems.policies.expert_footstep_action import ExpertCandidatePlan, ExpertFootstepAction
from leglab.systems.policies.footstep_displacement import FootstepDisplacement, FootstepDisplacementConfig
from leglab.systems.policies.footstep_observation import FootstepObservation
from leglab.systems.policies.residual_gate import ResidualGate

SCENARIO_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples")
"""Where the walking scenarios live (examples/*.yaml): the validation route is defined there once."""


def _scenario_segments(name: str) -> list[list[float]]:
    """planner.velocity_segments of a walking scenario YAML."""
    with open(os.path.join(SCENARIO_DIR, f"{name}.yaml")) as f:
        return [[float(v) for v in seg] for seg in yaml.safe_load(f)["planner"]["velocity_segments"]]


PLANS: dict[str, list[list[float]]] = {
    "spot": [[6.4, 0.0, 0.0, 0.0]],
    "forward": [[6.4, 0.2, 0.0, 0.0]],
    "backward": [[6.4, -0.1, 0.0, 0.0]],
    "left": [[6.4, 0.0, 0.06, 0.0]],
    "right": [[6.4, 0.0, -0.06, 0.0]],
    "turn_left": [[6.4, 0.15, 0.0, 0.2]],
    "turn_right": [[6.4, 0.15, 0.0, -0.2]],
    "validation": _scenario_segments("validation_route"),
}
"""Velocity profiles [duration s, vx, vy (m/s), omega (rad/s)] of the plans; 8 steps each for training
(plus a closing step); "validation" = examples/validation_route.yaml (24 steps), held out. The route turns
at 0.2 rad/s for 4 s between other segments; turn_left / turn_right train that turn rate over a whole plan."""
TRAINING_PLANS = ["spot", "forward", "backward", "left", "right", "turn_left", "turn_right"]


@dataclass
class FootstepMpcConfig:
    """Which IS-MPC the agent works with (the walking config's ``mpc.footsteps`` / ``mpc.step_timing.enabled``)."""

    footsteps: str = "fixed"
    """"fixed": IS-MPC walks the planner's (displaced) footsteps; "adaptive": it places them itself around the
    displaced plan (the agent is then a residual on the model-based stepping controller)."""
    step_timing: bool = False
    """Feasibility-driven step timing adaptation."""
    failure_sec: float = 0.0
    """How long IS-MPC may stay infeasible before the episode ends as ``mpc_failure``, s (the walking monitor's
    ``mpc_failure_duration``). Meanwhile it walks its softened plan (``on_infeasible: soften``), so a footstep
    displacement can restore feasibility; 0 (the push battery's rule): the first infeasible solve ends it, which
    a strong push causes within one IS-MPC tick, before any displacement can act."""

    def validate(self, check: Check) -> None:
        check.choice("footsteps", ("fixed", "adaptive"))
        check.range("failure_sec", 0.0, 100.0)


@dataclass
class FootstepDiagramConfig:
    """The outer diagram: displacement approach, policy type, gates, random forces, energy observer (SI units)."""

    approach: int = 3
    """Footstep displacement approach: 1 next footstep, 2 whole plan, 3 geometric xi^(i-1)."""
    xi: float = 0.9
    """Scaling factor of approach 3, -."""
    learn_xi: bool = False
    """Approach 3 with xi learned as a 4th action component."""
    policy_type: str = "gaussian"
    """"gaussian" (SB3 MlpPolicy) or "hybrid" (Gaussian displacement + Bernoulli act decision)."""
    residual_gate: bool = False
    """Pass the action only while the energy observer detects a disturbance."""
    control_period_sec: float = 0.01
    """Control period, s (= the IS-MPC period)."""
    num_displaced: int = 6
    """K: footsteps the planner lets the agent displace."""
    max_rate_xy: float = 0.3
    """Largest rate of change of a sent xy footstep offset, m/s (`FootstepDisplacementConfig.max_rate_xy`; 0.3: the
    IS-MPC report's channel). At 3 m/s with a 100 Hz agent (``action_repeat`` 1) the expert's footsteps recover 50-56 N
    lateral pushes at mid single support on the G1, 1.8-2x IS-MPC fixed (``leglab eval humanoid-footstep --expert
    --battery``, README)."""
    random_forces: bool = True
    """The IS-MPC report random forces (30-87 N, 3 % per period, torso/pelvis/feet)."""
    force_probability: float = 0.03
    """Probability per control period that a force starts, -."""
    energy_gain: float = 20.0
    """Energy observer gain G, 1/s."""
    energy_threshold: float = 0.004
    """Energy observer detection threshold on |r|, m^2/s."""
    energy_hold_sec: float = 0.5
    """Detection held on this long after |r| falls below the threshold, s."""
    initial_ds_duration: float = 2.0
    """Initial double support of the plans, s."""
    model: str = "g1"
    """Walking model: "g1" (the full G1 walking diagram, diagrams/humanoid_walking.py) or "lip" (the reduced-order
    LIP diagram with the same planner and IS-MPC, diagrams/humanoid_lip_walking.py: for fast pretraining)."""
    lip: LipWalkingConfig = field(default_factory=LipWalkingConfig)
    """The LIP model's plant (lag, noise, force and slope gains) and fall bound (model "lip" only)."""
    strong_pushes: StrongPushConfig = field(default_factory=StrongPushConfig)
    """The random strong-push protocol, a new schedule per episode (``enabled``); on the G1 at ``body_name``, on
    the LIP at its CoM."""
    mpc: FootstepMpcConfig = field(default_factory=FootstepMpcConfig)
    """IS-MPC with fixed or adaptive footsteps, step timing on or off."""
    expert: bool = False
    """Add the footstep-imitation expert: a shadow IS-MPC with adaptive footsteps beside the walking controller (same
    state, same displaced plan; it walks nothing), exported as ``expert_action``, the agent action that puts the next
    footstep where it places it (`ExpertFootstepAction`). Changes nothing that walks."""
    observe_next_delta: bool = False
    """Add the live part of the next footstep's offset (`FootstepDisplacement.next_delta`, in the support frame) to
    the observation (3 entries, last): with it the offset committed at earlier touchdowns is observable too, so the
    action that places the next footstep at a given point is a function of the observation (imitation of the expert
    needs that)."""
    observe_external_force: bool = False
    """Add the estimate of the external force on the robot (`ExternalForceObserver`: the centroidal momentum's change
    less the feet's contact forces and gravity, at the plant's step) to the observation, in the support frame (2
    entries, before ``delta``): a push shows there within a few plant steps, long before it moves the state much.
    G1 only (the LIP diagram has no contact forces)."""

    def validate(self, check: Check) -> None:
        check.range("control_period_sec", 1e-3, 1.0)
        if self.expert and self.learn_xi:
            check.fail("expert", "needs learn_xi false (the expert has no xi)")
        check.choice("model", ("g1", "lip"))
        if self.observe_external_force and self.model != "g1":
            check.fail("observe_external_force", f"needs model g1 (got {self.model!r}): the LIP diagram has no "
                                                 f"contact forces")
        check.range("energy_gain", 0.0, 1e6)
        check.range("energy_threshold", 0.0, 1e6)
        check.range("energy_hold_sec", 0.0, 100.0)
        check.range("initial_ds_duration", 0.0, 100.0)
        check.choice("approach", (1, 2, 3))
        check.range("xi", 0.0, 1.0)
        if self.learn_xi and self.approach != 3:
            check.fail("learn_xi", f"needs approach 3 (got {self.approach})")
        check.choice("policy_type", ("gaussian", "hybrid"))
        check.range("num_displaced", 1, 20)
        check.range("max_rate_xy", 1e-6, 1e6)
        check.range("force_probability", 0.0, 1.0)

    @property
    def displacement_size(self) -> int:
        return 4 if self.learn_xi else 3

    @property
    def action_size(self) -> int:
        return self.displacement_size + (1 if self.policy_type == "hybrid" else 0)

@dataclass
class FootstepHandles:
    """Outer diagram of one plan."""

    diagram: object
    walking: object
    """HumanoidWalkingHandles of the inner walking diagram."""
    walking_system: object
    """The walking Diagram as a subsystem of ``diagram``."""
    observation: object
    displacement: object
    observer: object
    plan_name: str
    nominal_plan: object
    obs_size: int


def walking_config(config: FootstepDiagramConfig, plan: str):
    """HumanoidWalkingConfig of a plan (random forces per the env config)."""
    base = HumanoidWalkingConfig()
    planner = dataclasses.replace(base.planner, velocity_segments=[list(s) for s in PLANS[plan]],
                                  initial_ds_duration=config.initial_ds_duration,
                                  num_displaced=config.num_displaced, commit="touchdown")
    forces = dataclasses.replace(base.random_forces, probability_per_period=config.force_probability)
    sp = config.strong_pushes
    slots = sp.max_pushes(plan_footsteps(planner).t_end) if sp.enabled else 0
    mpc = dataclasses.replace(base.mpc, footsteps=config.mpc.footsteps, step_timing=dataclasses.replace(
        base.mpc.step_timing, enabled=bool(config.mpc.step_timing)))
    monitor = dataclasses.replace(base.monitor, mpc_failure_duration=config.mpc.failure_sec)
    return dataclasses.replace(base, planner=planner, mpc=mpc, monitor=monitor,
                               random_forces_enabled=bool(config.random_forces),
                               random_forces=forces, push_slots=slots, push_bodies=[sp.body_name])


def _add_expert(builder: DiagramBuilder, ws, mpc: IsMpcConfig, com_demux, disp, dc: FootstepDisplacementConfig,
                nominal) -> None:
    """The shadow adaptive IS-MPC on `ExpertCandidatePlan` and `ExpertFootstepAction` (``FootstepDiagramConfig.expert``); exports
    ``expert_action`` and ``expert_footsteps``."""
    shadow_config = dataclasses.replace(
        mpc, footsteps="adaptive", step_timing=dataclasses.replace(mpc.step_timing, enabled=False),
        adaptation=dataclasses.replace(mpc.adaptation, landed_footsteps="plan"))
    shadow = builder.AddNamedSystem("expert_mpc", IsMpc(shadow_config))
    candidates = builder.AddNamedSystem("expert_candidates", ExpertCandidatePlan(nominal))
    builder.Connect(ws.GetOutputPort("footstep_plan"), candidates.get_walked_plan_input_port())
    builder.Connect(candidates.get_candidate_plan_output_port(), shadow.get_footstep_plan_input_port())
    builder.Connect(com_demux.get_output_port(0), shadow.get_com_position_input_port())
    builder.Connect(com_demux.get_output_port(1), shadow.get_com_velocity_input_port())
    builder.Connect(ws.GetOutputPort("zmp"), shadow.get_zmp_position_input_port())
    expert = builder.AddNamedSystem("expert_action", ExpertFootstepAction(dc, nominal,
                                                                          shadow_config.adaptation.max_footsteps,
                                                                          disp.num_displaced))
    builder.Connect(shadow.get_chosen_footsteps_output_port(), expert.get_expert_footsteps_input_port())
    builder.Connect(shadow.get_chosen_first_index_output_port(), expert.get_expert_first_index_input_port())
    builder.Connect(disp.get_footstep_displacements_output_port(), expert.get_footstep_displacements_input_port())
    builder.Connect(disp.get_next_delta_output_port(), expert.get_next_delta_input_port())
    builder.Connect(disp.get_next_index_output_port(), expert.get_next_index_input_port())
    builder.ExportOutput(expert.get_action_output_port(), "expert_action")
    builder.ExportOutput(shadow.get_chosen_footsteps_output_port(), "expert_footsteps")


def make_footstep_diagram(config: FootstepDiagramConfig, plan: str, *, meshcat=None,
                          angular_momentum_reference=None) -> FootstepHandles:
    """Builds the outer diagram of one plan (see the module docstring). ``config.model`` picks the walking diagram
    inside: the G1 (``make_humanoid_walking``) or the LIP (``make_humanoid_lip_walking``, same exported names)."""
    wc = walking_config(config, plan)
    if config.model == "lip":
        walking = make_humanoid_lip_walking(HumanoidLipWalkingConfig(walking=wc, lip=config.lip), meshcat=meshcat)
    else:
        walking = make_humanoid_walking(wc, meshcat=meshcat)
    nominal = walking.planner.nominal_plan
    builder = DiagramBuilder()
    ws = builder.AddNamedSystem("walking", walking.diagram)
    K = config.num_displaced
    obs = builder.AddNamedSystem("observation", FootstepObservation(
        nominal, K, angular_momentum_reference, observe_next_delta=config.observe_next_delta,
        observe_external_force=config.observe_external_force))
    for name in ("support_foot", "remaining_swing_time", "com", "support_sole_pose", "zmp", "desired_com_velocity",
                 "desired_zmp_position", "angular_momentum_support", "upcoming_footsteps"):
        builder.Connect(ws.GetOutputPort(name), obs.get_input(name))
    dc = FootstepDisplacementConfig(approach=config.approach, xi=config.xi, learn_xi=config.learn_xi,
                                    max_rate_xy=config.max_rate_xy, update_period=walking.planner.config.update_period)
    disp = builder.AddNamedSystem("displacement", FootstepDisplacement(dc, nominal, K))
    builder.Connect(ws.GetOutputPort("feet_poses"), disp.get_feet_poses_input_port())
    builder.Connect(disp.get_footstep_displacements_output_port(), ws.GetInputPort(walking.displacement_input))
    if config.observe_next_delta:
        builder.Connect(disp.get_next_delta_output_port(), obs.get_input("next_delta"))
    if config.observe_external_force:
        plant = walking.plant
        force_observer = builder.AddNamedSystem("external_force_observer", ExternalForceObserver(
            plant.CalcTotalMass(plant.CreateDefaultContext()), plant.time_step(),
            gravity=tuple(plant.gravity_field().gravity_vector())))
        builder.Connect(ws.GetOutputPort("com"), force_observer.get_com_input_port())
        builder.Connect(ws.GetOutputPort("contact_force"), force_observer.get_contact_force_input_port())
        builder.Connect(force_observer.get_external_force_output_port(), obs.get_input("external_force"))

    # the LIP diagram may run at a coarser base period (lip.period_sec): the observer samples at that period there
    observer_period = config.control_period_sec if config.model == "g1" else config.lip.period_sec
    observer = builder.AddNamedSystem("energy_observer", EnergyObserver(EnergyObserverConfig(
        com_height_m=wc.mpc.h, gain=config.energy_gain, threshold=config.energy_threshold,
        hold_sec=config.energy_hold_sec, period_sec=observer_period)))
    com_demux = builder.AddNamedSystem("com_split", Demultiplexer([3, 3]))
    builder.Connect(ws.GetOutputPort("com"), com_demux.get_input_port())
    builder.Connect(com_demux.get_output_port(0), observer.get_com_position_input_port())
    builder.Connect(com_demux.get_output_port(1), observer.get_com_velocity_input_port())
    builder.Connect(ws.GetOutputPort("zmp"), observer.get_zmp_input_port())
    builder.Connect(ws.GetOutputPort("support_foot"), observer.get_support_foot_input_port())

    if config.expert:
        _add_expert(builder, ws, walking.mpc.config, com_demux, disp, dc, nominal)

    n = config.displacement_size
    # action chain: [exported action] -> (hybrid split + gate by b) -> (residual gate) -> displacement
    if config.policy_type == "hybrid":
        split = builder.AddNamedSystem("hybrid_split", Demultiplexer([n, 1]))
        builder.ExportInput(split.get_input_port(), "action")
        act_gate = builder.AddNamedSystem("act_gate", ResidualGate(n))
        builder.Connect(split.get_output_port(0), act_gate.get_action_input_port())
        builder.Connect(split.get_output_port(1), act_gate.get_gate_input_port())
        src = act_gate.get_gated_action_output_port()
    else:
        src = None
    if config.residual_gate:
        gate = builder.AddNamedSystem("residual_gate", ResidualGate(n))
        if src is None:
            builder.ExportInput(gate.get_action_input_port(), "action")
        else:
            builder.Connect(src, gate.get_action_input_port())
        builder.Connect(observer.get_disturbance_detected_output_port(), gate.get_gate_input_port())
        src = gate.get_gated_action_output_port()
    if src is None:
        builder.ExportInput(disp.get_action_input_port(), "action")
    else:
        builder.Connect(src, disp.get_action_input_port())

    builder.ExportOutput(obs.get_observation_output_port(), "observation")
    builder.ExportOutput(observer.get_residual_output_port(), "residual")
    builder.ExportOutput(observer.get_disturbance_detected_output_port(), "disturbance_detected")
    builder.ExportOutput(disp.get_xi_output_port(), "xi")
    builder.ExportOutput(disp.get_next_offset_output_port(), "next_offset")
    builder.ExportOutput(disp.get_next_delta_output_port(), "next_delta")
    diagram = builder.Build()
    diagram.set_name(f"humanoid_footstep_{plan}")
    return FootstepHandles(diagram=diagram, walking=walking, walking_system=ws, observation=obs, displacement=disp,
                           observer=observer, plan_name=plan, nominal_plan=nominal, obs_size=obs.size)
