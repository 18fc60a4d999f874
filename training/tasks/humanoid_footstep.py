r"""leglab/HumanoidFootstep-v0: a PPO agent displaces IS-MPC footsteps to reject forces and slope (IS-MPC report).

The env wraps the G1 walking diagram (``leglab.diagrams.humanoid_walking.make_humanoid_walking``) in an
outer diagram::

    action [-1, 1]^n -> (ResidualGate: hybrid b / energy residual) -> FootstepDisplacement
        -> walking.footstep_displacements                 (FootstepPlanner input: next K footsteps)
    walking outputs -> FootstepObservation -> observation  (IS-MPC report layout, support-sole frame)
    walking com/zmp/support_foot -> EnergyObserver -> residual, disturbance_detected

The agent acts every ``action_repeat`` control periods (default 10 x 0.01 s = 0.1 s). Episodes end with
the WalkingMonitor's reason (``info["reason"]``: ``plan_finished`` = success, or ``fall``,
``feet_collision``, ``mpc_failure``, ``id_infeasible``; ``time_limit``, ``sim_failure`` from the adapter).
Reward: ``leglab.training.footstep_reward`` (terms in ``info["reward_terms"]``).

Plans: one per episode, drawn from ``plans`` (names of ``PLANS``: on the spot, forward, backward,
sideways). A FootstepPlanner's plan is fixed when it is built, so the env keeps one Simulator per plan
(built on first use, then reused: a reset never rebuilds a diagram). The validation route
(``validation``, examples/validation_route.yaml) is for evaluation only.

Slope: the random-force protocol and the curriculum's random slope act together. The slope is the
ground itself, tilted per episode in the reset (``models/terrain.py`` ``set_ground_pose``: the ground's
frame pose is a Context parameter, so the one Simulator per plan is reused): gravity stays vertical and the
robot walks on an inclined plane, exactly as ``leglab run humanoid-walk`` on a sloped terrain. IS-MPC does
not know the slope; its only knowledge of the ground is the support sole it stands on.

Options: ``approach`` 1/2/3 and ``learn_xi`` (FootstepDisplacement); ``policy_type="hybrid"`` (action
[Delta, b], b in {0, 1} gates the displacement; ``leglab.training.policies.hybrid_policy``);
``residual_gate`` (the agent acts only while the EnergyObserver detects a disturbance);
``learned_angular_momentum`` (e_L = L_des - L in the observation, r_L in the reward; L_des recorded from a
nominal IS-MPC run and cached as ``training/policies/humanoid_footstep/L_des_<plan>.npz``);
``frame_stack`` (observations of the last n agent steps, concatenated).

CLI::

    leglab train humanoid-footstep --approach 3 --envs 2 --steps 20000 --out runs/footstep_a3
    leglab eval humanoid-footstep --policy runs/footstep_a3/final.zip --episodes 50
"""

from __future__ import annotations

import dataclasses
import math
import os
import pickle
import sys
from dataclasses import dataclass, field

import gymnasium as gym
from gymnasium.wrappers import FlattenObservation, FrameStackObservation
import numpy as np
import yaml
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer
from stable_baselines3 import PPO

from leglab.config import Check, add_config_flag, load_config, resolve_config, validate_config
from leglab.diagrams.humanoid_walking import HumanoidWalkingConfig, make_humanoid_walking
from leglab.errors import UsageError, check_choice, check_output_dir, check_range
from leglab.systems.disturbances import external_force_source as efs
from leglab.systems.disturbances._common import step_rng
from leglab.systems.estimators.energy_observer import EnergyObserver, EnergyObserverConfig
from leglab.systems.estimators.walking_monitor import NONE, PLAN_FINISHED, REASON_NAMES
from leglab.systems.policies.footstep_displacement import FootstepDisplacement, FootstepDisplacementConfig
from leglab.systems.policies.footstep_observation import E_L, FootstepObservation
from leglab.systems.policies.residual_gate import ResidualGate
from leglab.training import rllib_runner, sb3_runner
from leglab.training.drake_env import DrakeEnv
from leglab.training.footstep_reward import (CurriculumConfig, FootstepRewardConfig, RewardInputs, SlopeCurriculum,
                                             reward_terms, sample_slope)
from leglab.training.policies import shipped_policy_dir
from leglab.training.policies.hybrid_policy import HybridActorCriticPolicy
from leglab.training.sb3_runner import MAX_SEED, TrainConfig, positive_int

ENV_ID = "leglab/HumanoidFootstep-v0"
SCENARIO_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "examples")
"""Where the walking scenarios live (examples/*.yaml): the validation route is defined there once."""


def _scenario_segments(name: str) -> list[list[float]]:
    """planner.velocity_segments of a walking scenario YAML."""
    with open(os.path.join(SCENARIO_DIR, f"{name}.yaml")) as f:
        return [[float(v) for v in seg] for seg in yaml.safe_load(f)["planner"]["velocity_segments"]]


POLICY_DIR = shipped_policy_dir("humanoid_footstep")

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
FAILURE_REASONS = ("fall", "feet_collision", "mpc_failure", "id_infeasible", "sim_failure")


@dataclass
class HumanoidFootstepEnvConfig:
    """The footstep-displacement env (SI units)."""

    plans: list[str] = field(default_factory=lambda: list(TRAINING_PLANS))
    """Plans drawn uniformly per episode (names of PLANS)."""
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
    learned_angular_momentum: bool = False
    """Add e_L = L_des - L to the observation and r_L to the reward."""
    frame_stack: int = 1
    """Observations of the last n agent steps, concatenated (1 = none)."""
    action_repeat: int = 10
    """Control periods per agent step (agent period = action_repeat * control_period_sec)."""
    control_period_sec: float = 0.01
    """Control period, s (= the IS-MPC period)."""
    num_displaced: int = 6
    """K: footsteps the planner lets the agent displace."""
    random_forces: bool = True
    """The IS-MPC report random forces (30-87 N, 3 % per period, torso/pelvis/feet)."""
    force_probability: float = 0.03
    """Probability per control period that a force starts, -."""
    slope: str = "curriculum"
    """"curriculum" (IS-MPC report), "range" (per episode: magnitudes uniform in slope_range_deg about x and y,
    random signs), "fixed" (fixed_slope_deg) or "none"."""
    slope_range_deg: list[float] = field(default_factory=lambda: [3.4, 6.8])
    """[low, high] slope magnitude in deg for slope = "range" (evaluation; default: the curriculum's top level,
    the IS-MPC report's [3.4, 6.8] deg)."""
    fixed_slope_deg: list[float] = field(default_factory=lambda: [1.0, 3.0])
    """[about x, about y] slope in deg for slope = "fixed" (IS-MPC report Sim 3: 1 and 3 deg)."""
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    """Slope curriculum."""
    reward: FootstepRewardConfig = field(default_factory=FootstepRewardConfig)
    """Reward weights."""
    energy_gain: float = 20.0
    """Energy observer gain G, 1/s."""
    energy_threshold: float = 0.004
    """Energy observer detection threshold on |r|, m^2/s."""
    energy_hold_sec: float = 0.5
    """Detection held on this long after |r| falls below the threshold, s."""
    initial_ds_duration: float = 2.0
    """Initial double support of the plans, s."""
    extra_time_sec: float = 1.0
    """Time limit = end of the plan + this, s."""

    def validate(self, check: Check) -> None:
        check.range("control_period_sec", 1e-3, 1.0)
        check.range("energy_gain", 0.0, 1e6)
        check.range("energy_threshold", 0.0, 1e6)
        check.range("energy_hold_sec", 0.0, 100.0)
        check.range("initial_ds_duration", 0.0, 100.0)
        check.range("extra_time_sec", 0.0, 1000.0)
        check.choice("plans", tuple(PLANS))
        if not self.plans:
            check.fail("plans", "is empty; allowed: names of " + ", ".join(PLANS))
        check.choice("approach", (1, 2, 3))
        check.range("xi", 0.0, 1.0)
        if self.learn_xi and self.approach != 3:
            check.fail("learn_xi", f"needs approach 3 (got {self.approach})")
        check.choice("policy_type", ("gaussian", "hybrid"))
        check.choice("slope", ("curriculum", "range", "fixed", "none"))
        check.range("slope_range_deg", 0.0, 17.0)
        if len(self.slope_range_deg) != 2 or self.slope_range_deg[0] > self.slope_range_deg[1]:
            check.fail("slope_range_deg", "expected [low, high] in deg, 0 <= low <= high <= 17")
        check.range("frame_stack", 1, 16)
        check.range("action_repeat", 1, 1000)
        check.range("num_displaced", 1, 20)
        check.range("force_probability", 0.0, 1.0)
        check.range("fixed_slope_deg", -17.0, 17.0)
        if len(self.fixed_slope_deg) != 2:
            check.fail("fixed_slope_deg", "expected [about x, about y] in deg")

    @property
    def displacement_size(self) -> int:
        return 4 if self.learn_xi else 3

    @property
    def action_size(self) -> int:
        return self.displacement_size + (1 if self.policy_type == "hybrid" else 0)


# --- the diagram -----------------------------------------------------------------------------------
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


def walking_config(config: HumanoidFootstepEnvConfig, plan: str):
    """HumanoidWalkingConfig of a plan (random forces per the env config)."""
    base = HumanoidWalkingConfig()
    planner = dataclasses.replace(base.planner, velocity_segments=[list(s) for s in PLANS[plan]],
                                  initial_ds_duration=config.initial_ds_duration,
                                  num_displaced=config.num_displaced, commit="touchdown")
    forces = dataclasses.replace(base.random_forces, probability_per_period=config.force_probability)
    return dataclasses.replace(base, planner=planner, random_forces_enabled=bool(config.random_forces),
                               random_forces=forces)


def make_footstep_diagram(config: HumanoidFootstepEnvConfig, plan: str, *, meshcat=None,
                          angular_momentum_reference=None) -> FootstepHandles:
    """Builds the outer diagram of one plan (see the module docstring)."""
    wc = walking_config(config, plan)
    walking = make_humanoid_walking(wc, meshcat=meshcat)
    nominal = walking.planner.nominal_plan
    builder = DiagramBuilder()
    ws = builder.AddNamedSystem("walking", walking.diagram)
    K = config.num_displaced
    obs = builder.AddNamedSystem("observation", FootstepObservation(nominal, K, angular_momentum_reference))
    for name in ("support_foot", "remaining_swing_time", "com", "support_sole_pose", "zmp", "desired_com_velocity",
                 "desired_zmp_position", "angular_momentum_support", "upcoming_footsteps"):
        builder.Connect(ws.GetOutputPort(name), obs.get_input(name))
    dc = FootstepDisplacementConfig(approach=config.approach, xi=config.xi, learn_xi=config.learn_xi,
                                    update_period=wc.planner.update_period)
    disp = builder.AddNamedSystem("displacement", FootstepDisplacement(dc, nominal, K))
    builder.Connect(ws.GetOutputPort("feet_poses"), disp.get_feet_poses_input_port())
    builder.Connect(disp.get_footstep_displacements_output_port(), ws.GetInputPort(walking.displacement_input))

    observer = builder.AddNamedSystem("energy_observer", EnergyObserver(EnergyObserverConfig(
        com_height_m=wc.mpc.h, gain=config.energy_gain, threshold=config.energy_threshold,
        hold_sec=config.energy_hold_sec, period_sec=config.control_period_sec)))
    com_demux = builder.AddNamedSystem("com_split", Demultiplexer([3, 3]))
    builder.Connect(ws.GetOutputPort("com"), com_demux.get_input_port())
    builder.Connect(com_demux.get_output_port(0), observer.get_com_position_input_port())
    builder.Connect(com_demux.get_output_port(1), observer.get_com_velocity_input_port())
    builder.Connect(ws.GetOutputPort("zmp"), observer.get_zmp_input_port())
    builder.Connect(ws.GetOutputPort("support_foot"), observer.get_support_foot_input_port())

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


# --- the per-plan Drake env and its episode bookkeeping ----------------------------------------------
class _PlanEnv:
    """A DrakeEnv over one plan's diagram plus what the reward and info read from it."""

    def __init__(self, config: HumanoidFootstepEnvConfig, plan: str, owner: "HumanoidFootstepEnv", meshcat=None):
        self.config = config
        self.owner = owner
        L_ref = load_angular_momentum_reference(config, plan) if config.learned_angular_momentum else None
        self.h = h = make_footstep_diagram(config, plan, meshcat=meshcat, angular_momentum_reference=L_ref)
        self.reason_names = REASON_NAMES
        n = config.action_size
        if config.policy_type == "hybrid":
            low = np.array([-1.0] * (n - 1) + [0.0], np.float32)
            space = gym.spaces.Box(low, np.ones(n, np.float32), dtype=np.float32)
        else:
            space = gym.spaces.Box(-1.0, 1.0, (n,), np.float32)
        self.t_end = float(h.nominal_plan.t_end)
        self.env = DrakeEnv(h.diagram, action_port="action", observation_port="observation", reward=self._reward,
                            control_period_sec=config.control_period_sec, action_repeat=config.action_repeat,
                            episode_time_sec=self.t_end + config.extra_time_sec, termination=self._termination,
                            reset_handler=self._reset_handler, info_handler=self._info, action_space=space,
                            meshcat=h.walking.meshcat, visualizer=h.walking.visualizer)
        d = h.diagram
        self._wctx = lambda ctx: h.walking_system.GetMyContextFromRoot(ctx)
        self._ports = {name: h.walking_system.GetOutputPort(name) for name in (
            "termination_reason", "mpc_status", "phase", "remaining_swing_time", "com_in_support",
            "desired_com_velocity", "support_sole_pose", "step_index", "plan_finished", "com")}
        self._out = {name: d.GetOutputPort(name) for name in ("residual", "disturbance_detected", "xi", "next_offset",
                                                              "next_delta")}
        self._action_port = d.GetInputPort("action")
        self._slope = (0.0, 0.0)
        self._landed = 0
        self._finished = False
        self.last_terms: dict[str, float] = {}

    # values
    def wval(self, name, context) -> np.ndarray:
        return np.asarray(self._ports[name].Eval(self._wctx(context)))

    def out(self, name, context) -> np.ndarray:
        return np.asarray(self._out[name].Eval(context))

    def landed_count(self, context) -> int:
        """Footsteps of the plan landed so far (touchdowns after the start)."""
        return max(0, self.h.nominal_plan.first_unlanded(context.get_time()) - 2)

    # DrakeEnv hooks
    def _reset_handler(self, simulator, context, rng: np.random.Generator) -> None:
        h = self.h
        if h.walking.random_forces is not None:
            h.walking.random_forces.reset(h.walking.random_forces.GetMyMutableContextFromRoot(context), rng)
        c = self.config
        if c.slope == "curriculum":
            self._slope = self.owner.curriculum.sample_slope(rng)
        elif c.slope == "range":
            self._slope = sample_slope(rng, *np.deg2rad(c.slope_range_deg))
        elif c.slope == "fixed":
            self._slope = (math.radians(c.fixed_slope_deg[0]), math.radians(c.fixed_slope_deg[1]))
        else:
            self._slope = (0.0, 0.0)
        h.walking.set_ground_slope(context, *self._slope)
        h.walking.set_initial_state(context)
        self._landed = 0
        self._finished = False

    def _termination(self, diagram, context):
        code = int(self.wval("termination_reason", context)[0])
        return None if code == NONE else self.reason_names[code]

    def _reward(self, diagram, context) -> float:
        c = self.config
        code = int(self.wval("termination_reason", context)[0])
        landed = self.landed_count(context)
        finished = bool(self.wval("plan_finished", context)[0] > 0.5) or code == PLAN_FINISHED
        R = _R_SW(float(self.wval("support_sole_pose", context)[3]))
        v_ref = R @ self.wval("desired_com_velocity", context)
        com_S = self.wval("com_in_support", context)
        a = np.asarray(self._action_port.Eval(context), float)
        e_L = None
        if c.learned_angular_momentum:
            e_L = np.asarray(self.env.observation_port.Eval(context))[E_L]
        x = RewardInputs(reason=code, mpc_status=float(self.wval("mpc_status", context)[0]),
                         single_support=bool(self.wval("phase", context)[0] < 0.5), com_z_in_support=float(com_S[2]),
                         remaining_swing_time=float(self.wval("remaining_swing_time", context)[0]), action=a,
                         landed_before=self._landed, landed_now=landed, finished_before=self._finished,
                         finished_now=finished, v_com_S=com_S[3:5], v_ref_S=v_ref[:2],
                         delta_f=self.out("next_delta", context)[:2], delta_f_ref=self.out("next_offset", context)[:2],
                         e_L=e_L)
        self._landed, self._finished = landed, finished
        self.last_terms = reward_terms(x, c.reward)
        return self.last_terms["total"]

    def _info(self, diagram, context) -> dict:
        return {"plan": self.h.plan_name, "slope_x_deg": math.degrees(self._slope[0]),
                "slope_y_deg": math.degrees(self._slope[1]), "curriculum_level": self.owner.curriculum.level,
                "residual": float(self.out("residual", context)[0]),
                "disturbance_detected": float(self.out("disturbance_detected", context)[0]),
                "xi": float(self.out("xi", context)[0]), "footsteps_landed": self.landed_count(context),
                "reward_terms": dict(self.last_terms)}


def _R_SW(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


class HumanoidFootstepEnv(gym.Env):
    """Gymnasium env: one plan per episode, one reused DrakeEnv (Simulator) per plan; slope curriculum
    kept across episodes (``curriculum``). ``make_env`` adds frame stacking (gymnasium's wrappers). See the
    module docstring."""

    metadata = {"render_modes": []}

    def __init__(self, config: HumanoidFootstepEnvConfig | None = None, *, meshcat=None):
        super().__init__()
        self.config = config = config or HumanoidFootstepEnvConfig()
        validate_config(config)
        self.curriculum = SlopeCurriculum(config.curriculum)
        self._meshcat = meshcat
        self._envs: dict[str, _PlanEnv] = {}
        first = self.plan_env(config.plans[0])
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (first.h.obs_size,), np.float32)
        self.action_space = first.env.action_space
        self.current: _PlanEnv = first
        self.episodes = 0

    def plan_env(self, plan: str) -> _PlanEnv:
        if plan not in self._envs:
            self._envs[plan] = _PlanEnv(self.config, plan, self, meshcat=self._meshcat)
        return self._envs[plan]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        plan = options.get("plan") or self.config.plans[int(self.np_random.integers(len(self.config.plans)))]
        if plan not in PLANS:
            raise UsageError(f"plan {plan!r}; allowed: {', '.join(PLANS)}")
        self.current = self.plan_env(plan)
        return self.current.env.reset(seed=int(self.np_random.integers(2**31 - 1)))

    def step(self, action):
        obs, reward, terminated, truncated, info = self.current.env.step(action)
        if terminated or truncated:
            reason = info.get("reason", "")
            outcome = "success" if reason == "plan_finished" else ("failure" if reason in FAILURE_REASONS else "")
            self.curriculum.update(outcome)
            self.episodes += 1
            info["curriculum_level"] = self.curriculum.level
            info["curriculum_points"] = self.curriculum.points
            info["success"] = reason == "plan_finished"
        return obs, reward, terminated, truncated, info

    @property
    def drake_env(self):
        """The DrakeEnv of the current episode's plan."""
        return self.current.env


def make_env(config: HumanoidFootstepEnvConfig | None = None, *, meshcat=None, **overrides) -> gym.Env:
    """Builds the env. ``overrides`` replace HumanoidFootstepEnvConfig fields by name. With ``frame_stack`` > 1
    the observation is the last ``frame_stack`` ones, oldest first, concatenated (gymnasium's
    FrameStackObservation, padded with the reset observation, then FlattenObservation); the footstep env
    itself is ``env.unwrapped``."""
    config = config or HumanoidFootstepEnvConfig()
    names = {f.name for f in dataclasses.fields(HumanoidFootstepEnvConfig)}
    unknown = set(overrides) - names
    if unknown:
        raise TypeError(f"make_env: unknown keyword(s) {sorted(unknown)}; allowed: {sorted(names)}")
    config = dataclasses.replace(config, **overrides)
    env = HumanoidFootstepEnv(config, meshcat=meshcat)
    if config.frame_stack > 1:
        env = FlattenObservation(FrameStackObservation(env, config.frame_stack, padding_type="reset"))
    return env


# --- learned angular momentum: the nominal L_des --------------------------------------------------
def angular_momentum_path(plan: str) -> str:
    return os.path.join(POLICY_DIR, f"L_des_{plan}.npz")


def record_angular_momentum(config: HumanoidFootstepEnvConfig, plan: str) -> tuple[np.ndarray, np.ndarray]:
    """Runs the plan with IS-MPC only (zero action, no forces, no slope) and returns (times, L_S[x, y]) of the
    angular momentum about the support sole, expressed in the support frame, every control period."""
    c = dataclasses.replace(config, learned_angular_momentum=False, random_forces=False, slope="none",
                            action_repeat=1, frame_stack=1, policy_type="gaussian", residual_gate=False,
                            learn_xi=False, plans=[plan])
    env = _PlanEnv(c, plan, HumanoidFootstepEnv.__new__(HumanoidFootstepEnv))
    env.owner.curriculum = SlopeCurriculum(dataclasses.replace(c.curriculum, enabled=False, initial_level=0))
    obs, info = env.env.reset(seed=0)
    times, L = [info["time"]], [obs[14:16]]
    while True:
        obs, _, term, trunc, info = env.env.step(np.zeros(c.action_size))
        times.append(info["time"])
        L.append(obs[14:16])
        if term or trunc:
            break
    return np.array(times), np.array(L, dtype=float)


def load_angular_momentum_reference(config: HumanoidFootstepEnvConfig, plan: str):
    """(times, L_des) of a plan from its .npz (recorded and saved on first use)."""
    path = angular_momentum_path(plan)
    if os.path.isfile(path):
        data = np.load(path)
        return data["times"], data["L_des"]
    times, L = record_angular_momentum(config, plan)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + f".tmp{os.getpid()}.npz"
    np.savez(tmp, times=times, L_des=L, plan=np.array(plan))
    os.replace(tmp, path)
    return times, L


# --- CLI task: leglab train|eval humanoid-footstep --------------------------------------------------
def _default_train() -> TrainConfig:
    return TrainConfig(algo="ppo", total_steps=20_000, envs=max(1, min(16, os.cpu_count() or 1)),
                       out="runs/humanoid_footstep", eval_every=0, checkpoint_every=2_000, learning_rate=3e-4,
                       gamma=0.99, net_arch=[64, 64], n_steps=256, batch_size=64, n_epochs=10, ent_coef=0.0,
                       normalize_observations=True, normalize_rewards=True)


@dataclass
class HumanoidFootstepTaskConfig:
    """What ``--config`` / ``--set`` address for ``leglab train|eval humanoid-footstep``."""

    train: TrainConfig = field(default_factory=_default_train)
    """Training run (leglab.training.sb3_runner.TrainConfig; PPO, MLP 2x64 tanh)."""
    env: HumanoidFootstepEnvConfig = field(default_factory=HumanoidFootstepEnvConfig)
    """Environment, reward, curriculum."""
    log_std_init: float = -2.0
    """Initial log std of the Gaussian policy, normalized action units (-2: std 0.135, i.e. 2.7 cm of footstep
    noise; -1 (std 0.37) was measured to fail most training episodes once the slope curriculum started), -."""
    act_logit_init: float = -1.0
    """Hybrid policy: initial logit of the act probability, -."""

    def validate(self, check: Check) -> None:
        check.range("log_std_init", -20.0, 5.0)
        check.range("act_logit_init", -50.0, 50.0)


def _add_env_flags(parser) -> None:
    """Env flags, each an alias of ``env.*`` config keys (applied only when given)."""
    add_config_flag(parser, "--approach", type=int, choices=(1, 2, 3), example="2",
                    to_sets=lambda v: [f"env.approach={v}"], help="displacement approach (env.approach)")
    add_config_flag(parser, "--learn-xi", takes_value=False, example=None,
                    to_sets=lambda _: ["env.learn_xi=true", "env.approach=3"],
                    help="approach 3 with xi learned (env.learn_xi=true, env.approach=3)")
    add_config_flag(parser, "--policy-type", choices=("gaussian", "hybrid"), example="hybrid",
                    to_sets=lambda v: [f"env.policy_type={v}"], help="env.policy_type")
    add_config_flag(parser, "--residual-gate", takes_value=False, example=None,
                    to_sets=lambda _: ["env.residual_gate=true"],
                    help="act only while the energy observer fires (env.residual_gate=true)")
    add_config_flag(parser, "--learned-L", takes_value=False, example=None,
                    to_sets=lambda _: ["env.learned_angular_momentum=true"],
                    help="learned angular momentum: e_L in the observation, r_L in the reward "
                         "(env.learned_angular_momentum=true)")
    add_config_flag(parser, "--frame-stack", type=int, example="2", to_sets=lambda v: [f"env.frame_stack={v}"],
                    help="env.frame_stack")


def add_train_arguments(parser) -> None:
    sb3_runner.add_train_arguments(parser, default_out="runs/humanoid_footstep")
    _add_env_flags(parser)


def train(args) -> int:
    config = sb3_runner.load_task_config(HumanoidFootstepTaskConfig, args)
    if config.train.algo != "ppo":
        raise UsageError(f"train.algo={config.train.algo!r}: humanoid-footstep trains PPO only")
    final = train_ppo(config, resume=bool(getattr(args, "resume", False)))
    print(f"saved {final}")
    return 0


def make_ppo(config: HumanoidFootstepTaskConfig, venv, tensorboard_log: str | None):
    """PPO with an MLP 2x64 tanh actor-critic (Gaussian) or the hybrid Gaussian-Bernoulli policy."""
    import torch
    from stable_baselines3 import PPO

    t = config.train
    arch = [int(n) for n in t.net_arch]
    kwargs = dict(net_arch=dict(pi=arch, vf=arch), activation_fn=torch.nn.Tanh, log_std_init=config.log_std_init)
    policy = "MlpPolicy"
    if config.env.policy_type == "hybrid":
        policy = HybridActorCriticPolicy
        kwargs["act_logit_init"] = config.act_logit_init
    return PPO(policy, venv, n_steps=t.n_steps, batch_size=t.batch_size, n_epochs=t.n_epochs,
               ent_coef=0.0 if t.ent_coef in (None, "auto") else float(t.ent_coef), learning_rate=t.learning_rate,
               gamma=t.gamma, seed=t.seed, tensorboard_log=tensorboard_log, verbose=0, device="cpu",
               policy_kwargs=kwargs)


def load_policy(path: str, env: gym.Env | None = None):
    """A PPO zip (Gaussian or hybrid policy), checked against ``env``'s spaces when given. A missing or
    unreadable file, another algorithm or another task's policy -> UsageError."""
    model = sb3_runner.load_model(path, observation_space=env.observation_space if env else None,
                                  action_space=env.action_space if env else None)
    if not isinstance(model, PPO):
        raise UsageError(f"policy {path!r}: a {type(model).__name__} model; humanoid-footstep policies are PPO")
    return model


def _curriculum_callback():
    from stable_baselines3.common.callbacks import BaseCallback

    class CurriculumLogger(BaseCallback):
        """curriculum/level, curriculum/success and reward-term means in TensorBoard."""

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "curriculum_level" in info and "success" in info:
                    self.logger.record_mean("curriculum/level", float(info["curriculum_level"]))
                    self.logger.record_mean("curriculum/success", float(info["success"]))
                    for r in FAILURE_REASONS + ("plan_finished", "time_limit"):
                        self.logger.record_mean(f"ends/{r}", float(info.get("reason", "") == r))
                for k, v in info.get("reward_terms", {}).items():
                    self.logger.record_mean(f"reward/{k}", float(v))
                if "residual" in info:
                    self.logger.record_mean("observer/abs_residual", abs(float(info["residual"])))
            return True

    return CurriculumLogger()


def train_ppo(config: HumanoidFootstepTaskConfig, *, resume: bool = False) -> str:
    """PPO through the shared runner (vector envs, checkpoints, resume) with this task's policy (Gaussian or
    hybrid Gaussian-Bernoulli) and its curriculum logger. Returns final.zip."""
    extra = {"env": {"approach": config.env.approach, "learn_xi": config.env.learn_xi,
                     "policy_type": config.env.policy_type}}
    return sb3_runner.train(config.train, ENV_ID, env_kwargs={"config": config.env}, resume=resume,
                            task_config=config, success_reasons=("plan_finished",),
                            model_factory=lambda _t, venv, tb: make_ppo(config, venv, tb),
                            callbacks=[_curriculum_callback()], extra_meta=extra,
                            custom_objects={"policy_class": HybridActorCriticPolicy}
                            if config.env.policy_type == "hybrid" else None)


# --- evaluation ---------------------------------------------------------------------------------
def add_eval_arguments(parser) -> None:
    parser.add_argument("--policy", metavar="PATH", default=os.path.join(POLICY_DIR, "approach3_xi09", "policy.zip"),
                        help="SB3 PPO zip (vecnormalize.pkl and env.yaml next to it are used when present)")
    parser.add_argument("--episodes", type=positive_int, default=50, help="episodes per condition (default 50)")
    parser.add_argument("--seed", type=int, default=1000, help="episode i of every condition uses seed + i")
    parser.add_argument("--plan", default="validation", help=f"plan: {', '.join(PLANS)} (default validation)")
    parser.add_argument("--conditions", default="forces,slope,both", help="comma list of forces, slope, both")
    parser.add_argument("--plots", metavar="DIR", help="write the IS-MPC report plots here")
    parser.add_argument("--stochastic", action="store_true", help="sample actions instead of the mean")
    add_config_flag(parser, "--slope-range", metavar="LO,HI", type=_slope_range, example="1,2",
                    to_sets=lambda v: [f"env.slope_range_deg=[{v[0]!r}, {v[1]!r}]"],
                    help="slope magnitude range in deg (env.slope_range_deg)")
    parser.add_argument("--per-episode", action="store_true",
                        help="also print each episode: seed, slope, end reason, end time, footsteps landed")
    parser.add_argument("--constant-action", metavar="A0,A1,...",
                        help="evaluate this constant normalized action in place of --policy (a probe: does any fixed "
                             "displacement help?); the env config then comes from --config/--set and the flags")
    _add_env_flags(parser)


@dataclass
class EpisodeStats:
    reason: str
    success: bool
    plan_distance: float
    """Mean xy distance of the landed footsteps from their nominal, m."""
    velocity_error: float
    """Mean |v_com_xy - v_ref_xy| over agent steps, m/s."""
    footsteps_landed: int
    end_time: float = 0.0
    """Simulated time at the end of the episode, s."""
    slope_deg: tuple = (0.0, 0.0)
    """Slope of the episode about x and y, deg."""
    trace: dict = field(default_factory=dict)


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k / n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, centre - half), min(1.0, centre + half)


def run_episode(env: HumanoidFootstepEnv, act, seed: int, plan: str, *, trace: bool = False,
                act_probability=None) -> EpisodeStats:
    """One episode; ``act(obs) -> action`` (None: pure IS-MPC, zero action)."""
    obs, info = env.reset(seed=seed, options={"plan": plan})
    pe = env.unwrapped.current
    de = pe.env
    zero = np.zeros(env.action_space.shape, np.float32)
    verr = []
    tr = {k: [] for k in ("t", "residual", "xi", "e_L", "force", "p_act")}
    forces = pe.h.walking.random_forces
    while True:
        a = zero if act is None else act(obs)
        if trace and act_probability is not None and act is not None:
            tr["p_act"].append(float(act_probability(obs)))
        obs, r, term, trunc, info = env.step(a)
        ctx = de.context
        v = pe.wval("com", ctx)[3:5]
        v_ref = pe.wval("desired_com_velocity", ctx)[:2]
        verr.append(float(np.linalg.norm(v - v_ref)))
        if trace:
            tr["t"].append(info["time"])
            tr["residual"].append(info["residual"])
            tr["xi"].append(info["xi"])
            o = np.asarray(obs)[-pe.h.obs_size:]  # the newest frame
            tr["e_L"].append(o[E_L].tolist() if pe.h.obs_size > E_L.start else [])
            f = 0.0
            if forces is not None:
                f = float(np.linalg.norm(forces.get_force_output_port().Eval(forces.GetMyContextFromRoot(ctx))))
            tr["force"].append(f)
        if term or trunc:
            break
    if trace and forces is not None:
        tr["force_times"] = force_instants(forces, forces.GetMyContextFromRoot(de.context), float(info["time"]))
    planner = pe.h.walking.planner
    F = planner.displaced_footsteps(planner.GetMyContextFromRoot(de.context))
    F0 = pe.h.nominal_plan.footsteps
    landed = int(info.get("footsteps_landed", 0))
    idx = np.arange(2, min(2 + landed, F.shape[0]))
    dist = float(np.mean(np.linalg.norm(F[idx, :2] - F0[idx, :2], axis=1))) if idx.size else 0.0
    reason = info.get("reason", "")
    if trace:
        tr["footsteps"], tr["nominal"] = F.copy(), F0.copy()
    return EpisodeStats(reason, reason == "plan_finished", dist, float(np.mean(verr)) if verr else 0.0, landed,
                        float(info["time"]), (float(info["slope_x_deg"]), float(info["slope_y_deg"])),
                        tr if trace else {})


def force_instants(source, context, t_end: float) -> list[float]:
    """Start times (s) of the random forces of an ExternalForceSource up to t_end, replayed from its seed
    (its documented per-period draw; exact for one-period forces, the IS-MPC report default)."""
    c = source.config() if callable(source.config) else source.config
    seed = source.get_seed(context)
    times = []
    for k in range(int(t_end / c.period_sec) + 1):
        t = k * c.period_sec
        if t >= c.start_time_sec - 1e-9 and step_rng(seed, efs._SALT, k).random() < c.probability_per_period:
            times.append(t)
    return times


CONDITIONS = {"forces": dict(random_forces=True, slope="none"), "slope": dict(random_forces=False, slope="range"),
              "both": dict(random_forces=True, slope="range")}


def _summary(name: str, stats: list[EpisodeStats]) -> str:
    n = len(stats)
    k = sum(s.success for s in stats)
    lo, hi = wilson_interval(k, n)
    causes: dict[str, int] = {}
    for s in stats:
        if not s.success:
            causes[s.reason] = causes.get(s.reason, 0) + 1
    fails = ", ".join(f"{c}: {v}" for c, v in sorted(causes.items())) or "-"
    early = sum(1 for s in stats if not s.success and s.footsteps_landed == 0)
    return (f"  {name:8s} success {k}/{n} = {100 * k / n:5.1f} % [95 % CI {100 * lo:.1f}-{100 * hi:.1f}]  "
            f"failures: {fails} ({early} before the first touchdown)  "
            f"plan distance {np.mean([s.plan_distance for s in stats]):.3f} m  "
            f"velocity error {np.mean([s.velocity_error for s in stats]):.3f} m/s")


def _slope_range(text: str) -> list[float]:
    lo, hi = (float(v) for v in text.split(","))
    return [lo, hi]


def load_policy_task_config(policy_path: str) -> HumanoidFootstepTaskConfig | None:
    """The task config saved next to a policy (a run's config.yaml), if any."""
    path = os.path.join(os.path.dirname(os.path.abspath(policy_path)), "config.yaml")
    return load_config(HumanoidFootstepTaskConfig, path) if os.path.isfile(path) else None


def evaluate(args) -> int:
    import torch
    from tqdm import tqdm

    torch.set_num_threads(1)
    check_range("--seed", args.seed, 0, MAX_SEED)
    if args.plots:
        check_output_dir("--plots", args.plots)
    if args.plan not in PLANS:
        raise UsageError(f"--plan {args.plan!r}; allowed: {', '.join(PLANS)}")
    conditions = [c.strip() for c in args.conditions.split(",") if c.strip()]
    for c in conditions:
        check_choice("--conditions entry", c, tuple(CONDITIONS))
    constant = getattr(args, "constant_action", None)
    saved = None if constant else load_policy_task_config(args.policy)
    base = resolve_config(HumanoidFootstepTaskConfig, args, base=saved).env
    if constant:
        model, act = None, _constant_policy(constant, base)
        label = f"constant action [{constant}]"
    elif rllib_runner.is_rllib_checkpoint(args.policy):  # a `leglab train humanoid-footstep --backend rllib` run
        model, act = None, rllib_runner.load_policy_fn(args.policy, deterministic=not args.stochastic)
        label = args.policy
    else:
        model = load_policy(args.policy)
        act = sb3_runner.policy_fn(model, os.path.join(os.path.dirname(os.path.abspath(args.policy)),
                                                       "vecnormalize.pkl"), deterministic=not args.stochastic)
        label = args.policy
    print(f"{ENV_ID} {label}: approach {base.approach}{' learned xi' if base.learn_xi else ''}, "
          f"policy {base.policy_type}, plan {args.plan}, {args.episodes} episodes per condition, "
          f"slope magnitudes uniform in {base.slope_range_deg} deg about x and y (random signs) where on")
    traces = {}
    for cond in conditions:
        cfg = dataclasses.replace(base, plans=[args.plan], **CONDITIONS[cond])
        env = make_env(cfg)
        if model is not None:
            sb3_runner.check_policy_spaces(args.policy, env.observation_space, env.action_space)
        res = {}
        for who, policy in (("IS-MPC", None), ("agent", act)):
            p_act = _act_probability(model, args.policy) if who == "agent" else None
            episodes = tqdm(range(args.episodes), desc=f"{cond} {who}", unit="episode", file=sys.stderr)
            res[who] = [run_episode(env, policy, args.seed + i, args.plan, trace=(i == 0 and bool(args.plots)),
                                    act_probability=p_act) for i in episodes]
        print(f"{cond}:")
        for who, stats in res.items():
            print(_summary(who, stats))
        if args.per_episode:
            for i, pair in enumerate(zip(*res.values())):
                sx, sy = pair[0].slope_deg
                ends = "  ".join(f"{who} {s.reason} t {s.end_time:.2f} s landed {s.footsteps_landed}"
                                 for who, s in zip(res, pair))
                print(f"    seed {args.seed + i} slope ({sx:+.2f}, {sy:+.2f}) deg  {ends}")
        traces[cond] = {who: stats[0].trace for who, stats in res.items()}
    if args.plots:
        for path in write_plots(traces, args.plots):
            print(f"plot: {path}")
    return 0


def _constant_policy(text: str, config: HumanoidFootstepEnvConfig):
    """obs -> the constant normalized action parsed from "a0,a1,..." (checked against the env's action space)."""
    try:
        values = np.array([float(v) for v in text.split(",")], np.float32)
    except ValueError:
        raise UsageError(f"--constant-action {text!r}: expected comma-separated numbers") from None
    n = config.action_size
    if values.size != n:
        raise UsageError(f"--constant-action {text!r}: {values.size} values; this env's action has {n} "
                         f"(approach {config.approach}, learn_xi {config.learn_xi}, policy {config.policy_type})")
    for i, v in enumerate(values):
        low = 0.0 if config.policy_type == "hybrid" and i == n - 1 else -1.0  # the hybrid's last entry is b
        check_range(f"--constant-action[{i}]", float(v), low, 1.0)
    return lambda obs: values


def _act_probability(model, policy_path: str):
    """obs -> p_theta(s) for a hybrid policy, else None."""
    if model is None or not isinstance(model.policy, HybridActorCriticPolicy):
        return None

    import torch

    norm = None
    vn = os.path.join(os.path.dirname(os.path.abspath(policy_path)), "vecnormalize.pkl")
    if os.path.isfile(vn):
        with open(vn, "rb") as f:
            norm = pickle.load(f)

    def p(obs):
        o = norm.normalize_obs(obs) if norm is not None else obs
        with torch.no_grad():
            dist = model.policy.get_distribution(model.policy.obs_to_tensor(np.asarray(o))[0])
            return float(dist.bernoulli.probs.reshape(-1)[0])

    return p


def write_plots(traces: dict, folder: str) -> list[str]:
    """The IS-MPC report style plots of the first episode of each condition."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(folder, exist_ok=True)
    paths = []
    for cond, by in traces.items():
        fig, ax = plt.subplots(figsize=(7, 5))
        for who, style in (("IS-MPC", "o"), ("agent", "x")):
            tr = by.get(who) or {}
            if "footsteps" in tr:
                F = tr["footsteps"]
                ax.plot(F[:, 0], F[:, 1], style, label=f"footsteps, {who}")
        tr = by.get("agent") or {}
        if "nominal" in tr:
            ax.plot(tr["nominal"][:, 0], tr["nominal"][:, 1], "k.", ms=3, label="nominal plan")
        ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]"), ax.axis("equal"), ax.legend(), ax.set_title(f"footsteps ({cond})")
        paths.append(os.path.join(folder, f"footstep_{cond}_footsteps.png"))
        fig.savefig(paths[-1], dpi=100), plt.close(fig)

        tr = by.get("agent") or {}
        if tr.get("t"):
            t = np.array(tr["t"])
            fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
            axes[0].plot(t, tr["residual"], label="agent")
            if by.get("IS-MPC", {}).get("t"):
                axes[0].plot(by["IS-MPC"]["t"], by["IS-MPC"]["residual"], alpha=0.6, label="IS-MPC")
            for ti in tr.get("force_times", []):
                axes[0].axvline(ti, color="r", alpha=0.3, lw=0.8)
            axes[0].set_ylabel("energy residual [m^2/s]"), axes[0].legend()
            axes[1].plot(t, tr["xi"]), axes[1].set_ylabel("xi")
            eL = [e for e in tr["e_L"] if e]
            if eL:
                axes[2].plot(t[:len(eL)], np.array(eL), label=["e_L x", "e_L y"])
                axes[2].set_ylabel("e_L [kg m^2/s]"), axes[2].legend()
            else:
                axes[2].text(0.5, 0.5, "no angular-momentum reference", ha="center", transform=axes[2].transAxes)
            if tr.get("p_act"):
                axes[3].plot(t[:len(tr["p_act"])], tr["p_act"]), axes[3].set_ylabel("act probability")
            else:
                axes[3].text(0.5, 0.5, "not a hybrid policy", ha="center", transform=axes[3].transAxes)
            axes[3].set_xlabel("t [s]  (red: force instants)")
            paths.append(os.path.join(folder, f"footstep_{cond}_signals.png"))
            fig.tight_layout(), fig.savefig(paths[-1], dpi=100), plt.close(fig)
    return paths
