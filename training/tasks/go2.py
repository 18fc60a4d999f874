"""leglab/Go2Velocity-v0: blind velocity-command locomotion of the Unitree Go2 (the QRC 2024 Go2 paper), and its
CLI task ``leglab train|eval go2``.

Episode: ``episode_time_sec`` of 20 ms agent steps (50 Hz) on the diagram of ``leglab.diagrams.go2``.
Observation: [actor (4 x 45, or 4 x 48 with the trotting prior: s_t and three EMAs), privileged (10: base velocity
in B, friction, added mass, payload mass and position, latency; with ``critic_heights.enabled`` + the terrain
heights on a grid around the base, 77 by default: ``leglab.systems.quadruped.height_scan``)]; the actor of the
asymmetric policy (``leglab.training.asymmetric_policy``) sees only the first part, whose size
(``actor_observation_size``) the heights leave unchanged. Action: 12 residual joint targets (+ the gait
frequency offset with the prior) in [-1, 1].

Reward: sum_i w_i term_i dt over ``leglab.systems.quadruped.reward_terms.TERMS`` (+ w_termination on a
terminal step), the weights of the paper's Table 4 per policy and training stage (``REWARD_WEIGHTS``), changed
by ``reward_weights`` overrides; negative totals are clipped to 0 as in legged_gym (``only_positive_rewards``).
Every weighted term is in ``info["reward_terms"]`` and logged as ``reward/<term>``.

Domain randomization per episode (the paper's Table 5): added base mass [-1, 5] kg, friction [0.05, 1.5] (every
robot and ground geometry, combined friction = the draw), payload [0, 1] kg within +-0.1 m of the base origin,
torque multiplier [0.95, 1.05] (second stage only: ``PdTorqueScale``), latency [15, 35] ms; soft joint-position
limit 0.9 (reward).

Ends: ``fall`` (tilt > 60 deg for 1 s, the paper's detector) and ``base_contact`` (legged_gym's Go2 config)
terminate, where the paper's locomotion policies run to the time limit: with three orders of magnitude fewer
samples, resets are worth more than time spent lying down. The stationary policy ends with ``stood_up`` after
standing level on four feet for 1.5 s (its termination reward is then a bonus).

    leglab train go2 --policy low_speed --prior tg --steps 1000000 --envs 2
    leglab eval go2 --policy-file runs/go2_low_speed_tg/final.zip --seed 0
    leglab eval go2 --policy-file prior          # the trotting prior alone (zero action)
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.geometry import RoleAssign
from pydrake.multibody.plant import CoulombFriction
from pydrake.multibody.tree import SpatialInertia, UnitInertia

import gymnasium as gym

from leglab.config import Check, resolve_annotations, validate_config
from leglab.diagrams.go2 import Go2LocomotionConfig, Go2LocomotionHandles, StationaryPolicy, make_go2_locomotion
from leglab.errors import UsageError
from leglab.models.go2 import TerrainBox, standing_positions, tilted_with_ground
from leglab.models.terrain import ground_pose_in_context, set_ground_pose
from leglab.systems.autonomy.recovery_sequence import FOLDED_POSE
from leglab.systems.disturbances.scheduled_push import Push
from leglab.systems.quadruped.height_scan import HeightScanConfig
from leglab.systems.quadruped.observation import rotation_wb
from leglab.systems.quadruped.reward_terms import TERM_INDEX, TERMS
from leglab.training import sb3_runner
from leglab.training.drake_env import DrakeEnv
from leglab.training.policies import shipped_policy_dir

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
"""The folder of leglab's top-level package: relative policy paths are found from it too."""

ENV_ID = "leglab/Go2Velocity-v0"
POLICIES = ("low_speed", "high_speed", "stationary")
POLICY_DIR = shipped_policy_dir("go2")
STOOD_UP_REWARDS = ("remaining", "bonus")

_TABLE4_TERMS = ("action_rate", "ang_vel_xy", "collision", "dof_acc", "dof_pos_limits", "lin_vel_z", "orientation",
                 "tracking_ang_vel", "torque_limits", "torques", "termination", "body_pose", "joint_pose",
                 "feet_contact", "feet_contact_count_gt", "slip", "support_phase_ratio_std", "tracking_lin_vel_var")
_TABLE4 = {  # columns: low speed 1st half, 2nd half, high speed 1st half, 2nd half, stationary
    "action_rate": (-0.01, -0.01, -0.01, -0.01, -0.06),
    "ang_vel_xy": (-0.05, -0.05, -0.05, -0.05, -0.5),
    "collision": (-1.0, -1.0, -1.0, -1.0, -5.0),
    "dof_acc": (-2.5e-7, -2.5e-7, -2.5e-7, -2.5e-7, -2.5e-6),
    "dof_pos_limits": (-10.0, -10.0, -10.0, -10.0, -10.0),
    "lin_vel_z": (-2.0, -2.0, -2.0, -2.0, 0.0),
    "orientation": (-1.0, 0.0, -1.0, -1.0, 0.0),
    "tracking_ang_vel": (0.5, 0.5, 0.5, 0.5, 0.0),
    "torque_limits": (0.0, -0.01, 0.0, 0.0, -0.1),
    "torques": (-1e-4, 0.0, -1e-4, -1e-4, -0.002),
    "termination": (0.0, 0.0, 0.0, 0.0, 1.0),
    "body_pose": (0.0, 1.5, 0.0, 0.0, 0.3),
    "joint_pose": (0.0, 0.0, 0.0, 0.0, 0.6),
    "feet_contact": (0.0, 0.0, 0.0, 0.0, 10.0),
    "feet_contact_count_gt": (0.0, -5.0, 0.0, 0.0, 0.0),
    "slip": (-0.1, -1.0, -0.1, -0.1, 0.0),
    "support_phase_ratio_std": (-0.1, -1.0, 0.0, 0.0, 0.0),
    "tracking_lin_vel_var": (1.0, 2.0, 1.0, 1.0, 0.0),
}
_COLUMN = {("low_speed", 1): 0, ("low_speed", 2): 1, ("high_speed", 1): 2, ("high_speed", 2): 3,
           ("stationary", 1): 4, ("stationary", 2): 4}
WEIGHT_NAMES = TERMS + ("termination",)
"""Every weight a config may set: the reward-term entries and the termination term."""


def reward_weights(policy: str, stage: int, overrides: dict[str, float] | None = None,
                   fall_cost: float = 0.0) -> dict[str, float]:
    """Table 4 of the QRC 2024 Go2 paper for ``policy`` and ``stage`` (1 or 2), with ``overrides`` applied; terms
    the table does not list (tracking_lin_vel, feet_air_time, base_contact) weigh 0. ``fall_cost`` sets the
    termination weight of the locomotion policies to -fall_cost (Table 4: 0; their episodes end only by falling);
    the stationary policy keeps Table 4's +1 (its episodes end by standing up). An override of ``termination``
    wins over both."""
    column = _COLUMN[(policy, stage)]
    weights = {name: 0.0 for name in WEIGHT_NAMES}
    weights.update({name: values[column] for name, values in _TABLE4.items()})
    if policy != "stationary":
        weights["termination"] = -float(fall_cost)
    weights.update(overrides or {})
    return weights


FRICTION_COMBINES = ("average", "direct")
"""How a drawn friction becomes the contacts' (Go2RandomizationConfig.friction_combine)."""


@dataclass
class Go2RandomizationConfig:
    """Domain randomization per episode (the QRC 2024 Go2 paper's Table 5); ranges are [low, high]."""

    enabled: bool = True
    """Draw the values below (off: nominal model, friction 1, latency latency_sec[0])."""
    added_mass_kg: list[float] = field(default_factory=lambda: [-1.0, 5.0])
    """Mass added to the base at its centre of mass, kg."""
    friction: list[float] = field(default_factory=lambda: [0.05, 1.5])
    """Coulomb friction drawn per episode (Table 5; in Legged Gym, which the paper used, the robot's), dimensionless.
    Every contact gets one value made from it by ``friction_combine``."""
    friction_combine: str = "average"
    """``average``: the contacts get (drawn + terrain_friction) / 2, as PhysX's default combine mode makes it in
    Legged Gym: the paper's own text says "we varied the coefficient of friction between 0.175 and 0.9", which is
    (0.05 + 0.3) / 2 to (1.5 + 0.3) / 2. ``direct``: the drawn value itself (leglab's Go2 runs before this key:
    contact friction down to 0.05, where a 10 deg slope, tan = 0.18, cannot be stood on)."""
    terrain_friction: float = 0.3
    """The terrain's friction that ``average`` combines with (the paper's, from its 0.175-0.9)."""
    payload_kg: list[float] = field(default_factory=lambda: [0.0, 1.0])
    """Point-mass payload on the base, kg."""
    payload_position_m: float = 0.1
    """The payload is placed uniformly within +-this of the base origin on each axis, m."""
    torque_multiplier: list[float] = field(default_factory=lambda: [0.95, 1.05])
    """Scale of the joint PD torque, second training stage only (the paper: 1 in the first); drawn per episode into
    a PdTorqueScale (the desired state moved so the PD torque scales: pydrake binds no per-context PD gains)."""
    latency_sec: list[float] = field(default_factory=lambda: [0.015, 0.035])
    """Actuation latency, s."""

    def validate(self, check: Check) -> None:
        for name, low, high in (("added_mass_kg", -5.0, 20.0), ("friction", 0.0, 5.0), ("payload_kg", 0.0, 10.0),
                                ("torque_multiplier", 0.1, 10.0), ("latency_sec", 0.0, 0.2)):
            check.interval(name, low, high)
        check.range("payload_position_m", 0.0, 0.5)
        check.choice("friction_combine", FRICTION_COMBINES)
        check.range("terrain_friction", 0.0, 5.0)

    def contact_friction(self, drawn: float) -> float:
        """The friction every contact gets for a drawn ``friction`` (see ``friction_combine``)."""
        return 0.5 * (drawn + self.terrain_friction) if self.friction_combine == "average" else drawn


TERRAINS = ("flat", "slope", "steps", "obstacles", "mixed")
SLOPE_STARTS = ("drop", "standing")
"""``Go2TerrainConfig.slope_start``'s choices."""
MIXED_TERRAINS = ("flat", "slope", "steps")
"""What a ``mixed`` terrain draws from per episode."""


@dataclass
class Go2TerrainConfig:
    """Terrain built from boxes and a tilted ground plane (one layout per built env; slopes drawn per episode)."""

    kind: str = "flat"
    """flat, slope (the ground plane tilted per episode), steps (stairs of boxes ahead of and behind the start,
    up then down), obstacles (a grid of boxes of random height around the start), mixed (one of ``mixed_kinds``
    drawn per episode, uniformly: the stairs are built at ``mixed_steps_at_m``, where a steps episode starts)."""
    mixed_kinds: list[str] = field(default_factory=lambda: list(MIXED_TERRAINS))
    """The terrains of ``mixed`` (of flat, slope, steps)."""
    mixed_steps_at_m: list[float] = field(default_factory=lambda: [60.0, 0.0])
    """Where a ``mixed`` terrain builds its stairs (x, y in W, m): far enough from the origin that the flat and
    slope episodes, which start there, never reach them (20 s at 2 m/s is 40 m). The robot, not the terrain,
    moves between episodes: the boxes stay welded to the world."""
    slope_deg: list[float] = field(default_factory=lambda: [0.0, 10.0])
    """Range of the slope magnitude, deg (slope: uphill direction random per episode)."""
    slope_start: str = "drop"
    """How a slope episode starts: ``drop``, the standing pose with the base level, lifted until every foot clears
    the tilted plane and dropped onto it (up to about 9 cm for the downhill feet at 10 deg; every run and table
    before this option), or ``standing``, the standing pose tilted with the plane, every foot on it, as a robot
    that has walked onto the slope (legged_gym starts its robots on the flat top of its slope pyramids)."""
    step_height_m: float = 0.05
    """Riser of each stair step, or the largest obstacle height, m."""
    step_depth_m: float = 0.3
    """Tread of each stair step, or the side of each obstacle cell, m."""
    steps: int = 4
    """Stair steps up (then as many down) on each side of the start."""
    extent_m: float = 4.0
    """Obstacles cover +-extent_m around the start (a clear 0.6 m square stays at the start), m."""
    layout_seed: int = 0
    """Seed of the obstacle heights (the layout is fixed per built env)."""

    def validate(self, check: Check) -> None:
        check.choice("kind", TERRAINS)
        if not self.mixed_kinds or any(k not in MIXED_TERRAINS for k in self.mixed_kinds):
            check.fail("mixed_kinds", f"{self.mixed_kinds!r}: a non-empty list of {', '.join(MIXED_TERRAINS)}")
        if len(self.mixed_steps_at_m) != 2 or not 45.0 <= float(np.hypot(*self.mixed_steps_at_m)) <= 1000.0:
            check.fail("mixed_steps_at_m", f"{self.mixed_steps_at_m!r}: x, y at 45-1000 m from the origin")
        check.range("slope_deg", 0.0, 30.0)
        check.choice("slope_start", SLOPE_STARTS)
        check.range("step_height_m", 0.0, 0.3)
        check.range("step_depth_m", 0.05, 2.0)
        check.range("steps", 1, 50)
        check.range("extent_m", 0.5, 50.0)
        check.range("layout_seed", 0, 2**32 - 1)


def terrain_boxes(config: Go2TerrainConfig) -> list:
    """The TerrainBox list of a steps or obstacles terrain (empty for flat and slope)."""
    boxes = []
    h, d = config.step_height_m, config.step_depth_m
    if config.kind in ("steps", "mixed") and h > 0:
        ox, oy = (float(v) for v in config.mixed_steps_at_m) if config.kind == "mixed" else (0.0, 0.0)
        for sign in (1.0, -1.0):  # stairs ahead (+x) and behind (-x): up `steps`, then down
            for k in range(config.steps):
                height = h * (k + 1)
                x_up = sign * (0.5 + d * (k + 0.5))
                boxes.append(TerrainBox(center_m=[ox + x_up, oy, height / 2], size_m=[d, 3.0, height]))
                x_down = sign * (0.5 + d * (2 * config.steps - k - 0.5))
                boxes.append(TerrainBox(center_m=[ox + x_down, oy, height / 2], size_m=[d, 3.0, height]))
    elif config.kind == "obstacles" and h > 0:
        rng = np.random.default_rng(config.layout_seed)
        n = int(np.ceil(config.extent_m / d))
        for i in range(-n, n):
            for j in range(-n, n):
                cx, cy = (i + 0.5) * d, (j + 0.5) * d
                if abs(cx) < 0.3 + d / 2 and abs(cy) < 0.3 + d / 2:
                    continue
                height = rng.uniform(0.0, h)
                if height > 0.005:
                    boxes.append(TerrainBox(center_m=[cx, cy, height / 2], size_m=[d, d, height]))
    return boxes


@dataclass
class Go2EnvConfig:
    """The Go2 velocity-command env."""

    policy: str = "low_speed"
    """Which of the paper's three policies: low_speed, high_speed, stationary (rewards, commands, start)."""
    stage: int = 1
    """Training stage (the paper's first or second half: Table 4 and 5 columns)."""
    locomotion: Go2LocomotionConfig = field(default_factory=Go2LocomotionConfig)
    """The diagram (plant, prior, latency capacity, fall detector)."""
    episode_time_sec: float = 20.0
    """Episode length, s (the paper: 40 low speed, 20 high speed, 10 stationary; shorter here for the budget)."""
    reward_weights: dict[str, float] = field(default_factory=dict)
    """Overrides of the Table 4 weights by term name (see WEIGHT_NAMES)."""
    fall_cost: float = 0.0
    """Low- and high-speed policies: the reward of a fall (or base contact) that ends the episode is -fall_cost
    (their termination weight; Table 4: 0). The stationary policy ignores it: it starts fallen and its termination
    weight (Table 4: +1) pays standing up. ``reward_weights.termination`` overrides it."""
    only_positive_rewards: bool = True
    """Clip negative step rewards to 0 (legged_gym's default)."""
    command_vx: list[float] = field(default_factory=lambda: [-1.0, 1.0])
    """Range of the commanded forward velocity, m/s (0 for the stationary policy)."""
    command_vy: list[float] = field(default_factory=lambda: [-1.0, 1.0])
    """Range of the commanded lateral velocity, m/s."""
    command_wz: list[float] = field(default_factory=lambda: [-1.0, 1.0])
    """Range of the commanded yaw rate, rad/s."""
    zero_command_probability: float = 0.1
    """Probability that a drawn command is zero (standing or trotting in place)."""
    randomization: Go2RandomizationConfig = field(default_factory=Go2RandomizationConfig)
    """Domain randomization."""
    terrain: Go2TerrainConfig = field(default_factory=Go2TerrainConfig)
    """Flat ground, slopes, box steps or obstacles."""
    critic_heights: HeightScanConfig = field(default_factory=HeightScanConfig)
    """Terrain heights around the base in the critic's privileged inputs (off by default)."""
    terminate_on_fall: bool = True
    """End the episode when the fall detector fires (the paper's locomotion policies do not; never for the
    stationary policy, which starts fallen)."""
    terminate_on_base_contact: bool = True
    """End the episode when the base touches the ground (legged_gym's Go2 config; never for the stationary
    policy)."""
    initial_joint_noise_rad: float = 0.05
    """Uniform noise on the nominal joint angles at reset, rad (walking policies)."""
    idle_probability: float = 0.0
    """The paper's idle-period trick (Sec. 5.1.4): with this probability a reset first runs an idle period (the
    paper: 0.05 for the low-speed policy), in which ``idle_policy`` moves the robot; what the policy in training
    would have observed then is discarded (its observation EMAs and reward memory restart after it), the episode's
    pushes are shifted by it, and its first command period is shortened by it."""
    idle_max_sec: float = 2.0
    """Longest idle period, s (uniform in [0, idle_max_sec])."""
    idle_policy: str = ""
    """The idle periods' controller: a stationary policy's zip of ``leglab train go2 --policy stationary --prior
    none`` (its vecnormalize.pkl and config.yaml beside it; e.g. training/policies/go2/stationary/model.zip) as the
    paper does; "" holds the zero action instead (the trotting prior alone with --prior tg, the nominal pose
    without)."""
    stand_up_hold_sec: float = 1.5
    """Stationary policy: standing level on four feet this long ends the episode (the paper: 1.5 s)."""
    fallen_start_height_m: float = 0.35
    """Stationary policy: base height of the random fallen start, m (the paper: 0.35)."""
    fallen_start_blend: float = 0.5
    """Stationary policy: Nlerp coefficient between a random and the level orientation (the paper: 0.5)."""
    fallen_start_uniform_probability: float = 0.0
    """Stationary policy: share of fallen starts with a uniformly random orientation (blend 0) instead; the Go2
    course's falls leave the robot at 70-180 deg tilt, outside the blend-0.5 starts (at most 90 deg)."""
    fallen_start_folded_probability: float = 0.0
    """Stationary policy: share of fallen starts whose joints are the recovery sequence's folded pose (RELAX hands
    the robot over in it) plus +-0.2 rad noise, instead of uniform in 90 % of each joint's range."""
    stood_up_reward: str = "remaining"
    """Stationary policy, reward of the ``stood_up`` step: ``remaining`` adds the step's reward times the agent
    steps left to the time limit (the return the episode would have scored standing there to the end), ``bonus``
    only the termination weight. With ``bonus`` ending the episode forfeits the rest of it, and lying still with
    the joints near nominal (joint_pose) pays more than standing up: the first 1 M-step policy learned that."""
    pushes_per_episode: int = 0
    """Random pushes on the base per episode (evaluation: 0.1 s of push_force_N in a random horizontal direction
    at uniformly random times after the first second)."""
    push_force_N: float = 50.0
    """Push magnitude, N."""
    push_duration_sec: float = 0.1
    """Push duration, s."""

    def validate(self, check: Check) -> None:
        check.choice("policy", POLICIES)
        check.range("stage", 1, 2)
        check.range("episode_time_sec", 0.02, 3600.0)
        check.range("fall_cost", 0.0, 1e6)
        if self.locomotion.prior == "recovery" and self.policy != "stationary":
            check.fail("locomotion.prior", f"'recovery' is the stationary policy's prior (policy={self.policy!r}); "
                                           "allowed for the walking policies: tg, none")
        for key in self.reward_weights:
            if key not in WEIGHT_NAMES:
                check.fail("reward_weights", f"unknown term {key!r}; allowed: {', '.join(WEIGHT_NAMES)}")
        for name, bound in (("command_vx", 3.0), ("command_vy", 3.0), ("command_wz", 5.0)):
            check.interval(name, -bound, bound)
        check.range("zero_command_probability", 0.0, 1.0)
        check.range("initial_joint_noise_rad", 0.0, 1.0)
        check.range("idle_probability", 0.0, 1.0)
        check.range("idle_max_sec", 0.0, 10.0)
        check.range("stand_up_hold_sec", 0.0, 10.0)
        check.range("fallen_start_height_m", 0.1, 2.0)
        check.range("fallen_start_blend", 0.0, 1.0)
        check.range("fallen_start_uniform_probability", 0.0, 1.0)
        check.range("fallen_start_folded_probability", 0.0, 1.0)
        check.choice("stood_up_reward", STOOD_UP_REWARDS)
        check.range("pushes_per_episode", 0, 1000)
        check.range("push_force_N", 0.0, 1000.0)
        check.range("push_duration_sec", 0.0, 1.0)
        r = self.randomization
        if r.latency_sec[1] > self.locomotion.max_latency_sec + 1e-12:
            check.fail("randomization", f"latency_sec high {r.latency_sec[1]:g} s exceeds locomotion.max_latency_sec "
                                        f"{self.locomotion.max_latency_sec:g} s")


def _friction_geometries(handles: Go2LocomotionHandles) -> list:
    plant = handles.plant
    ids = []
    for body_index in plant.GetBodyIndices(handles.go2.model):
        ids += plant.GetCollisionGeometriesForBody(plant.get_body(body_index))
    ids += plant.GetCollisionGeometriesForBody(plant.GetBodyByName("ground"))
    ids += plant.GetCollisionGeometriesForBody(plant.world_body())  # terrain boxes
    return ids


def _random_quaternion(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


class Go2Task:
    """Reset (randomization), termination, reward and info of the Go2 env around one built diagram."""

    def __init__(self, config: Go2EnvConfig, handles: Go2LocomotionHandles):
        self.config = config
        self.handles = handles
        self.weights = reward_weights(config.policy, config.stage, config.reward_weights, config.fall_cost)
        self.w = np.array([self.weights[name] for name in TERMS])
        self.w_termination = self.weights["termination"]
        self.dt = config.locomotion.agent_period_sec
        go2 = handles.go2
        self.base_inertia = go2.base.default_spatial_inertia()
        self.friction_ids = _friction_geometries(handles)
        inspector = go2.scene_graph.model_inspector()
        self.proximity = {g: inspector.GetProximityProperties(g) for g in self.friction_ids}
        self._terms_port = handles.diagram.GetOutputPort("reward_terms")
        self._fallen_port = handles.diagram.GetOutputPort("fallen")
        self.last_reason = ""
        self.last_weighted = np.zeros(len(TERMS))
        self.stand_time = 0.0
        self.draw: dict[str, float] = {}
        self.terrain_kind = config.terrain.kind
        """This episode's terrain (a ``mixed`` terrain's draw)."""

    # --- reset ------------------------------------------------------------------------------
    def reset(self, simulator, context, rng: np.random.Generator) -> None:
        c, h = self.config, self.handles
        go2, plant = h.go2, h.plant
        pc = h.plant_context(context)
        r = c.randomization
        stage2 = c.stage == 2
        if r.enabled:
            draw = dict(friction=r.contact_friction(rng.uniform(*r.friction)), added_mass_kg=rng.uniform(*r.added_mass_kg),
                        payload_kg=rng.uniform(*r.payload_kg),
                        payload_x_m=rng.uniform(-r.payload_position_m, r.payload_position_m),
                        payload_y_m=rng.uniform(-r.payload_position_m, r.payload_position_m),
                        payload_z_m=rng.uniform(-r.payload_position_m, r.payload_position_m),
                        latency_sec=rng.uniform(*r.latency_sec),
                        torque_multiplier=rng.uniform(*r.torque_multiplier) if stage2 else 1.0)
        else:
            draw = dict(friction=1.0, added_mass_kg=0.0, payload_kg=0.0, payload_x_m=0.0, payload_y_m=0.0,
                        payload_z_m=0.0, latency_sec=r.latency_sec[0], torque_multiplier=1.0)
        self.draw = draw
        # base mass: scaled base inertia (same centre of mass) plus the payload point mass
        m0 = self.base_inertia.get_mass()
        M = SpatialInertia(m0 + draw["added_mass_kg"], self.base_inertia.get_com(),
                           self.base_inertia.get_unit_inertia())
        if draw["payload_kg"] > 0:
            p = np.array([draw["payload_x_m"], draw["payload_y_m"], draw["payload_z_m"]])
            M += SpatialInertia(draw["payload_kg"], p, UnitInertia.PointMass(p))
        go2.base.SetSpatialInertiaInBodyFrame(pc, M)
        # friction of every contact
        sg_context = go2.scene_graph.GetMyMutableContextFromRoot(context)
        mu = draw["friction"]
        for g, props in self.proximity.items():
            p = type(props)(props)
            p.UpdateProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
            go2.scene_graph.AssignRole(sg_context, plant.get_source_id(), g, p, RoleAssign.kReplace)
        h.latency.set_delay(h.latency.GetMyMutableContextFromRoot(context), draw["latency_sec"])
        if h.torque_scale is not None:
            h.set_torque_scale(context, draw["torque_multiplier"])
        h.set_privileged(context, [draw["friction"], draw["added_mass_kg"], draw["payload_kg"], draw["payload_x_m"],
                                   draw["payload_y_m"], draw["payload_z_m"], draw["latency_sec"]])
        # terrain: the ground plane tilted per episode (a Context parameter of the plant)
        t = c.terrain
        kind = t.kind
        if kind == "mixed":
            kind = t.mixed_kinds[int(rng.integers(len(t.mixed_kinds)))]
            set_ground_pose(plant, pc)  # level unless the draw below tilts it
        self.terrain_kind = kind
        if kind == "slope":
            slope = np.deg2rad(rng.uniform(*t.slope_deg))
            direction = rng.uniform(0, 2 * np.pi)
            set_ground_pose(plant, pc, slope_x_rad=-slope * np.sin(direction), slope_y_rad=slope * np.cos(direction))
            draw["slope_rad"], draw["slope_direction_rad"] = slope, direction
        # commands (a rate-limited command starts from rest)
        h.set_command(context, self.draw_commands(rng))
        h.reset_followed_command(context)
        # initial state
        q = self._initial_positions(rng)
        if "slope_rad" in draw and t.slope_start == "standing":  # the pose on flat ground, tilted with the plane
            q = tilted_with_ground(go2, q, ground_pose_in_context(plant, pc))
        elif "slope_rad" in draw:  # clear the tilted plane under every foot (feet within 0.3 m of the base origin)
            q[6] += 0.3 * np.tan(draw["slope_rad"]) + 0.01
        if t.kind == "mixed" and kind == "steps":  # the stairs of a mixed terrain are away from the origin
            q[4:6] += np.asarray(t.mixed_steps_at_m, float)
        plant.SetPositions(pc, q)
        plant.SetVelocities(pc, np.zeros(plant.num_velocities()))
        if h.tg is not None:
            h.tg.set_phase(h.tg.GetMyMutableContextFromRoot(context), rng.uniform(0, 2 * np.pi))
        if h.recovery is not None:  # the episode starts fallen: the recovery prior starts at once
            h.recovery.start(h.recovery.GetMyMutableContextFromRoot(context))
        pushes = self.draw_pushes(rng) if h.pushes is not None else []
        h.observation.reset(h.observation.GetMyMutableContextFromRoot(context))
        h.rewards.reset(h.rewards.GetMyMutableContextFromRoot(context))
        self.last_reason = ""
        self.last_weighted = np.zeros(len(TERMS))
        self.stand_time = 0.0
        idle_steps = 0
        if c.idle_probability > 0 and rng.uniform() < c.idle_probability:
            idle_steps = int(round(rng.uniform(0.0, c.idle_max_sec) / self.dt))
        if h.pushes is not None:
            shift = idle_steps * self.dt
            h.pushes.set_pushes(h.pushes.GetMyMutableContextFromRoot(context),
                                [dataclasses.replace(p, start_sec=p.start_sec + shift) for p in pushes])
        if idle_steps > 0:
            self.idle(simulator, context, idle_steps)

    def idle(self, simulator, context, steps: int) -> None:
        """An idle period of ``steps`` agent steps under the idle policy (or the zero action); then the policy in
        training starts from that state with fresh observation EMAs and reward memory."""
        h = self.handles
        if h.idle_switch is not None:
            h.set_idle(context, True)
        simulator.Initialize()
        simulator.AdvanceTo(context.get_time() + steps * self.dt)
        if h.idle_switch is not None:
            h.set_idle(context, False)
        h.reset_followed_command(context)  # the robot stood still: a rate-limited command starts again from rest
        h.observation.reset(h.observation.GetMyMutableContextFromRoot(context))
        h.rewards.reset(h.rewards.GetMyMutableContextFromRoot(context))

    def draw_commands(self, rng: np.random.Generator) -> np.ndarray:
        c = self.config
        n = c.locomotion.command_count
        if c.policy == "stationary":
            return np.zeros((n, 3))
        out = np.column_stack([rng.uniform(*c.command_vx, n), rng.uniform(*c.command_vy, n),
                               rng.uniform(*c.command_wz, n)])
        out[rng.uniform(size=n) < c.zero_command_probability] = 0.0
        return out

    def draw_pushes(self, rng: np.random.Generator) -> list[Push]:
        """Horizontal pushes at the base origin, uniform in time after 1 s and in direction."""
        c = self.config
        n = min(c.pushes_per_episode, self.handles.pushes.slots)
        t = np.sort(rng.uniform(1.0, max(c.episode_time_sec - c.push_duration_sec, 1.0), n))
        angle = rng.uniform(0, 2 * np.pi, n)
        base = self.handles.go2.base.name()
        return [Push(start_sec=float(ti), body_name=base, duration_sec=c.push_duration_sec,
                     force_W=[c.push_force_N * np.cos(a), c.push_force_N * np.sin(a), 0.0]) for ti, a in zip(t, angle)]

    def _initial_positions(self, rng: np.random.Generator) -> np.ndarray:
        c, go2 = self.config, self.handles.go2
        if c.policy == "stationary":  # the paper: 0.35 m up, Nlerp(random, level, 0.5), joints in 90 % of range
            mid = 0.5 * (go2.position_lower + go2.position_upper)
            half = 0.45 * (go2.position_upper - go2.position_lower)
            joints = rng.uniform(mid - half, mid + half)
            if c.fallen_start_folded_probability > 0 and rng.uniform() < c.fallen_start_folded_probability:
                joints = np.clip(np.asarray(FOLDED_POSE) + rng.uniform(-0.2, 0.2, 12), go2.position_lower,
                                 go2.position_upper)
            level = np.array([1.0, 0.0, 0.0, 0.0])
            rand = _random_quaternion(rng)
            if rand @ level < 0:
                rand = -rand
            uniform = c.fallen_start_uniform_probability > 0 and rng.uniform() < c.fallen_start_uniform_probability
            blend = 0.0 if uniform else c.fallen_start_blend
            quat = (1 - blend) * rand + blend * level
            quat /= np.linalg.norm(quat)
            q = go2.q0.copy()
            q[go2.q_indices] = joints
            q[0:4] = quat
            q[4:7] = [0.0, 0.0, c.fallen_start_height_m]
            return q
        joints = go2.q_nominal_joints + rng.uniform(-c.initial_joint_noise_rad, c.initial_joint_noise_rad, 12)
        q = standing_positions(go2, joints)
        yaw = rng.uniform(-np.pi, np.pi)
        q[0:4] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        return q

    # --- step -------------------------------------------------------------------------------
    def termination(self, diagram, context) -> str | None:
        c = self.config
        reason = None
        if c.policy == "stationary":  # it starts fallen: only standing up (or the time limit) ends it
            terms = self._terms_port.Eval(context)
            level = terms[TERM_INDEX["body_pose"]] > np.cos(np.deg2rad(15))
            standing = terms[TERM_INDEX["feet_contact"]] > 0.13 and level
            self.stand_time = self.stand_time + self.dt if standing else 0.0
            if self.stand_time >= c.stand_up_hold_sec - 1e-9:
                reason = "stood_up"
        elif c.terminate_on_fall and self._fallen_port.Eval(context)[0] > 0.5:
            reason = "fall"
        elif c.terminate_on_base_contact and self._terms_port.Eval(context)[TERM_INDEX["base_contact"]] > 0.5:
            reason = "base_contact"
        self.last_reason = reason or ""
        return reason

    def reward(self, diagram, context) -> float:
        terms = self._terms_port.Eval(context)
        weighted = self.w * terms * self.dt
        total = float(weighted.sum())
        if self.config.only_positive_rewards:
            total = max(total, 0.0)
        if self.last_reason and self.w_termination:
            total += self.w_termination
        if self.last_reason == "stood_up" and self.config.stood_up_reward == "remaining":
            steps_left = int(round((self.config.episode_time_sec - context.get_time()) / self.dt))
            total += max(steps_left, 0) * max(float(weighted.sum()), 0.0)
        self.last_weighted = weighted
        return total

    def info(self, diagram, context) -> dict:
        h = self.handles
        x = h.plant.GetPositionsAndVelocities(h.plant_context(context))
        R = rotation_wb(x[0:4])
        nq = h.plant.num_positions()
        terms = dict(zip(TERMS, self.last_weighted.tolist()))
        terms["termination"] = self.w_termination if self.last_reason else 0.0
        return {"reward_terms": terms,
                "command": h.get_command(context).copy(),
                "base_velocity_B": R.T @ x[nq + 3:nq + 6], "yaw_rate": float((R.T @ x[nq:nq + 3])[2]),
                "base_position": x[4:7].copy()}


def uses_torque_multiplier(config: Go2EnvConfig) -> bool:
    """Whether episodes draw a PD torque multiplier (stage 2 with randomization and a range other than [1, 1])."""
    r = config.randomization
    return config.stage == 2 and r.enabled and list(r.torque_multiplier) != [1.0, 1.0]


def make_env(config: Go2EnvConfig | None = None, *, meshcat=None, render_mode: str | None = None) -> DrakeEnv:
    """Builds the Go2 env from a config (validated)."""
    config = config or Go2EnvConfig()
    validate_config(config, "env.")
    loco = config.locomotion  # what the env needs of its diagram: push slots, the torque scale, the terrain
    tilted = config.terrain.kind == "slope" or (config.terrain.kind == "mixed" and "slope" in config.terrain.mixed_kinds)
    plant = dataclasses.replace(loco.plant, terrain_boxes=list(loco.plant.terrain_boxes) + terrain_boxes(config.terrain),
                                ground_collision="box" if tilted else loco.plant.ground_collision)
    config = dataclasses.replace(config, locomotion=dataclasses.replace(
        loco, push_slots=max(loco.push_slots, config.pushes_per_episode), plant=plant,
        torque_scaling=loco.torque_scaling or uses_torque_multiplier(config)))
    idle_policy = load_stationary_policy(config.idle_policy) if config.idle_policy else None
    handles = make_go2_locomotion(config.locomotion, meshcat=meshcat, heights=config.critic_heights,
                                  idle_policy=idle_policy)
    task = Go2Task(config, handles)
    return DrakeEnv(
        handles.diagram, action_port="action", observation_port="observation", reward=task.reward,
        control_period_sec=config.locomotion.agent_period_sec, episode_time_sec=config.episode_time_sec,
        termination=task.termination, reset_handler=task.reset, info_handler=task.info,
        action_space=gym.spaces.Box(-1.0, 1.0, (config.locomotion.action_size,), np.float32), render_mode=render_mode,
        visualizer=handles.visualizer, meshcat=handles.meshcat, handles=handles, task=task)


def load_stationary_policy(path: str, key: str = "env.idle_policy") -> StationaryPolicy:
    """A stationary policy (``leglab train go2 --policy stationary --prior none``) from its SB3 zip and the
    vecnormalize.pkl (applied to every observation) and config.yaml (action scale, EMAs) beside it; ``path`` as
    given or from the repository root. UsageError naming ``key`` for a missing file, or a policy that is not a
    stationary one without the prior."""
    import torch
    torch.set_num_threads(1)
    full = path if os.path.isabs(path) or os.path.exists(path) else os.path.join(REPO_ROOT, path)
    if not os.path.isfile(full):
        raise UsageError(f"{key}={path!r}: no such file")
    folder = os.path.dirname(full)
    norm, saved = os.path.join(folder, "vecnormalize.pkl"), os.path.join(folder, "config.yaml")
    for needed in (norm, saved):
        if not os.path.isfile(needed):
            raise UsageError(f"{key}={path!r}: {needed} is missing (it belongs beside the zip)")
    resolve_annotations(Go2EnvConfig)
    env = yaml_load_typed(schema=Go2EnvConfig, filename=saved, child_name="env", defaults=Go2EnvConfig())
    if env.policy != "stationary" or env.locomotion.prior != "none":
        raise UsageError(f"{key}={path!r}: {saved} trains env.policy={env.policy}, prior {env.locomotion.prior}; "
                         "needs a stationary policy with prior none")
    model = sb3_runner.load_model(full)
    if model.action_space.shape != (12,) or getattr(model.policy, "actor_size", None) != actor_observation_size(env):
        raise UsageError(f"{key}={path!r}: action {model.action_space.shape}, actor size "
                         f"{getattr(model.policy, 'actor_size', None)}; needs 12 and {actor_observation_size(env)}")
    return StationaryPolicy(act=sb3_runner.policy_fn(model, norm), action_scale=env.locomotion.action_scale,
                            ema_alphas=list(env.locomotion.ema_alphas),
                            observation_size=int(model.observation_space.shape[0]))


def actor_observation_size(config: Go2EnvConfig) -> int:
    """Entries of the observation the actor sees: 4 x (45 + 3 with the prior)."""
    single = 12 + 12 + 3 + 3 + 3 + config.locomotion.action_size + (2 if config.locomotion.prior == "tg" else 0)
    return 4 * single
