r"""leglab/HumanoidFootstep-v0: a PPO agent displaces IS-MPC footsteps to reject forces and slope (IS-MPC report).

The env runs the outer diagram of ``leglab.diagrams.humanoid_footstep`` (the G1 walking diagram with
FootstepDisplacement, FootstepObservation and the EnergyObserver). The agent acts every ``action_repeat``
control periods (default 10 x 0.01 s = 0.1 s). Episodes end with the WalkingMonitor's reason
(``info["reason"]``: ``plan_finished`` = success, or ``fall``, ``feet_collision``, ``mpc_failure``,
``id_infeasible``; ``time_limit``, ``sim_failure`` from the adapter).
Reward: ``leglab.training.footstep_reward`` (terms in ``info["reward_terms"]``).

Plans: one per episode, drawn from ``plans`` (names of ``PLANS``). A FootstepPlanner's plan is fixed when
it is built, so the env keeps one Simulator per plan (built on first use, then reused: a reset never
rebuilds a diagram). The validation route (``validation``) is for evaluation only.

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
``frame_stack`` (observations of the last n agent steps, concatenated, by gymnasium's wrappers);
``model`` "g1" (default) or "lip" (the reduced-order LIP walking diagram, same spaces: leglab/HumanoidFootstepLip-v0,
``leglab.training.tasks.humanoid_footstep_lip``; ``leglab train humanoid-footstep --set env.model=lip`` trains on it,
``--set env.lip.period_sec=0.05`` runs it at a coarser base period).
Train and evaluate with ``leglab train|eval humanoid-footstep`` (``leglab.examples.humanoid_footstep``).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field

import gymnasium as gym
from gymnasium.wrappers import FlattenObservation, FrameStackObservation
import numpy as np

from leglab.config import Check, replace_fields, validate_config
from leglab.diagrams.humanoid_footstep import PLANS, TRAINING_PLANS, FootstepDiagramConfig, make_footstep_diagram
from leglab.errors import UsageError
from leglab.systems.disturbances.scheduled_push import strong_push_schedule
from leglab.systems.estimators.walking_monitor import NONE, PLAN_FINISHED, REASON_NAMES
from leglab.systems.policies.footstep_observation import E_L, L_XY
from leglab.training.drake_env import DrakeEnv
from leglab.training.footstep_reward import (CurriculumConfig, FootstepRewardConfig, RewardInputs, SlopeCurriculum,
                                             reward_terms, sample_slope)
from leglab.training.policies import shipped_policy_dir

ENV_ID = "leglab/HumanoidFootstep-v0"
POLICY_DIR = shipped_policy_dir("humanoid_footstep")
FAILURE_REASONS = ("fall", "feet_collision", "mpc_failure", "id_infeasible", "sim_failure")


@dataclass
class HumanoidFootstepEnvConfig(FootstepDiagramConfig):
    """The footstep-displacement env: its diagram's config plus plans, slope, curriculum, reward (SI units)."""

    plans: list[str] = field(default_factory=lambda: list(TRAINING_PLANS))
    """Plans drawn uniformly per episode (names of PLANS)."""
    learned_angular_momentum: bool = False
    """Add e_L = L_des - L to the observation and r_L to the reward."""
    frame_stack: int = 1
    """Observations of the last n agent steps, concatenated (1 = none)."""
    action_repeat: int = 10
    """Control periods per agent step (agent period = action_repeat * control_period_sec)."""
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
    extra_time_sec: float = 1.0
    """Time limit = end of the plan + this, s."""

    def validate(self, check: Check) -> None:
        super().validate(check)
        check.range("extra_time_sec", 0.0, 1000.0)
        check.choice("plans", tuple(PLANS))
        if not self.plans:
            check.fail("plans", "is empty; allowed: names of " + ", ".join(PLANS))
        check.choice("slope", ("curriculum", "range", "fixed", "none"))
        check.range("slope_range_deg", 0.0, 17.0)
        if len(self.slope_range_deg) != 2 or self.slope_range_deg[0] > self.slope_range_deg[1]:
            check.fail("slope_range_deg", "expected [low, high] in deg, 0 <= low <= high <= 17")
        check.range("frame_stack", 1, 16)
        check.range("action_repeat", 1, 1000)
        check.range("fixed_slope_deg", -17.0, 17.0)
        if len(self.fixed_slope_deg) != 2:
            check.fail("fixed_slope_deg", "expected [about x, about y] in deg")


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
                                                              "next_delta") + (("expert_action",) if config.expert else ())}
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
        if c.strong_pushes.enabled:
            sp = c.strong_pushes
            if c.slope == "curriculum":  # the curriculum's level also opens the push magnitude range
                sp = self.owner.curriculum.strong_pushes_at_level(sp)
            source = h.walking.pushes
            source.set_pushes(source.GetMyMutableContextFromRoot(context),
                              strong_push_schedule(h.nominal_plan.t_end, rng, sp))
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

    def training_state(self) -> dict:
        """State that outlives a training process (saved in checkpoints, restored on resume): the curriculum."""
        return {"curriculum": self.curriculum.state()}

    def set_training_state(self, state: dict) -> None:
        self.curriculum.set_state(state["curriculum"])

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
    config = replace_fields(config, overrides)
    env = HumanoidFootstepEnv(config, meshcat=meshcat)
    if config.frame_stack > 1:
        env = FlattenObservation(FrameStackObservation(env, config.frame_stack, padding_type="reset"))
    return env


# --- learned angular momentum: the nominal L_des --------------------------------------------------
def angular_momentum_path(plan: str, model: str = "g1") -> str:
    """Cache file of a plan's nominal L_des; each walking model records its own (``L_des_lip_<plan>.npz`` for the
    LIP, whose angular momentum about the sole has no centroidal part)."""
    return os.path.join(POLICY_DIR, f"L_des_{plan}.npz" if model == "g1" else f"L_des_{model}_{plan}.npz")


def record_angular_momentum(config: HumanoidFootstepEnvConfig, plan: str) -> tuple[np.ndarray, np.ndarray]:
    """Runs the plan with IS-MPC only (zero action, no forces, no slope) and returns (times, L_S[x, y]) of the
    angular momentum about the support sole, expressed in the support frame, every control period."""
    c = dataclasses.replace(config, learned_angular_momentum=False, random_forces=False, slope="none",
                            action_repeat=1, frame_stack=1, policy_type="gaussian", residual_gate=False,
                            learn_xi=False, plans=[plan])
    env = _PlanEnv(c, plan, HumanoidFootstepEnv.__new__(HumanoidFootstepEnv))
    env.owner.curriculum = SlopeCurriculum(dataclasses.replace(c.curriculum, enabled=False, initial_level=0))
    obs, info = env.env.reset(seed=0)
    times, L = [info["time"]], [obs[L_XY]]
    while True:
        obs, _, term, trunc, info = env.env.step(np.zeros(c.action_size))
        times.append(info["time"])
        L.append(obs[L_XY])
        if term or trunc:
            break
    return np.array(times), np.array(L, dtype=float)


def load_angular_momentum_reference(config: HumanoidFootstepEnvConfig, plan: str):
    """(times, L_des) of a plan from its .npz (recorded and saved on first use)."""
    path = angular_momentum_path(plan, config.model)
    if os.path.isfile(path):
        data = np.load(path)
        return data["times"], data["L_des"]
    times, L = record_angular_momentum(config, plan)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + f".tmp{os.getpid()}.npz"
    np.savez(tmp, times=times, L_des=L, plan=np.array(plan))
    os.replace(tmp, path)
    return times, L
