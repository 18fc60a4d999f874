"""leglab/Go2Velocity-v0: blind velocity-command locomotion of the Unitree Go2 (the QRC 2024 Go2 paper), and its
CLI task ``leglab train|eval go2``.

Episode: ``episode_time_sec`` of 20 ms agent steps (50 Hz) on the diagram of ``leglab.diagrams.go2``.
Observation: [actor (4 x 45, or 4 x 48 with the trotting prior: s_t and three EMAs), privileged (10: base velocity
in B, friction, added mass, payload mass and position, latency)]; the actor of the asymmetric policy
(``leglab.training.asymmetric_policy``) sees only the first part. Action: 12 residual joint targets (+ the gait
frequency offset with the prior) in [-1, 1].

Reward: sum_i w_i term_i dt over ``leglab.systems.quadruped.reward_terms.TERMS`` (+ w_termination on a
terminal step), the weights of the paper's Table 4 per policy and training stage (``REWARD_WEIGHTS``), changed
by ``reward_weights`` overrides; negative totals are clipped to 0 as in legged_gym (``only_positive_rewards``).
Every weighted term is in ``info["reward_terms"]`` and logged as ``reward/<term>``.

Domain randomization per episode (the paper's Table 5): added base mass [-1, 5] kg, friction [0.05, 1.5] (every
robot and ground geometry, combined friction = the draw), payload [0, 1] kg within +-0.1 m of the base origin,
torque multiplier [0.95, 1.05] (second stage only; not implemented yet), latency [15, 35] ms; soft joint-position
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

import csv
import dataclasses
import os
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import RoleAssign
from pydrake.multibody.plant import CoulombFriction
from pydrake.multibody.tree import SpatialInertia, UnitInertia

import gymnasium as gym

from leglab.config import Check, add_config_flag, load_config, resolve_config, validate_config
from leglab.diagrams.go2 import Go2LocomotionConfig, Go2LocomotionHandles, make_go2_locomotion
from leglab.errors import UsageError
from leglab.models.go2 import TerrainBox, standing_positions
from leglab.models.terrain import set_ground_pose
from leglab.systems.disturbances.scheduled_push import Push
from leglab.systems.quadruped.observation import rotation_wb
from leglab.systems.quadruped.reward_terms import TERM_INDEX, TERMS
from leglab.training import checkpoints, rllib_runner, sb3_runner
from leglab.training.asymmetric_policy import AsymmetricActorCriticPolicy
from leglab.training.drake_env import DrakeEnv
from leglab.training.policies import shipped_policy_dir
from leglab.training.sb3_runner import TrainConfig

ENV_ID = "leglab/Go2Velocity-v0"
POLICIES = ("low_speed", "high_speed", "stationary")
POLICY_DIR = shipped_policy_dir("go2")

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


def reward_weights(policy: str, stage: int, overrides: dict[str, float] | None = None) -> dict[str, float]:
    """Table 4 of the QRC 2024 Go2 paper for ``policy`` and ``stage`` (1 or 2), with ``overrides`` applied; terms
    the table does not list (tracking_lin_vel, feet_air_time, base_contact) weigh 0."""
    column = _COLUMN[(policy, stage)]
    weights = {name: 0.0 for name in WEIGHT_NAMES}
    weights.update({name: values[column] for name, values in _TABLE4.items()})
    weights.update(overrides or {})
    return weights


@dataclass
class Go2RandomizationConfig:
    """Domain randomization per episode (the QRC 2024 Go2 paper's Table 5); ranges are [low, high]."""

    enabled: bool = True
    """Draw the values below (off: nominal model, friction 1, latency latency_sec[0])."""
    added_mass_kg: list[float] = field(default_factory=lambda: [-1.0, 5.0])
    """Mass added to the base at its centre of mass, kg."""
    friction: list[float] = field(default_factory=lambda: [0.05, 1.5])
    """Coulomb friction of every contact, dimensionless."""
    payload_kg: list[float] = field(default_factory=lambda: [0.0, 1.0])
    """Point-mass payload on the base, kg."""
    payload_position_m: float = 0.1
    """The payload is placed uniformly within +-this of the base origin on each axis, m."""
    torque_multiplier: list[float] = field(default_factory=lambda: [0.95, 1.05])
    """Scale of the PD torque, second training stage only (the paper: 1 in the first). Not implemented yet: stage 2
    needs [1, 1] (pydrake binds no per-context PdControllerGains)."""
    latency_sec: list[float] = field(default_factory=lambda: [0.015, 0.035])
    """Actuation latency, s."""

    def validate(self, check: Check) -> None:
        for name, low, high in (("added_mass_kg", -5.0, 20.0), ("friction", 0.0, 5.0), ("payload_kg", 0.0, 10.0),
                                ("torque_multiplier", 0.1, 10.0), ("latency_sec", 0.0, 0.2)):
            check.range(name, low, high)
            value = getattr(self, name)
            if len(value) != 2 or value[0] > value[1]:
                check.fail(name, "needs [low, high] with low <= high")
        check.range("payload_position_m", 0.0, 0.5)


TERRAINS = ("flat", "slope", "steps", "obstacles")


@dataclass
class Go2TerrainConfig:
    """Terrain built from boxes and a tilted ground plane (one layout per built env; slopes drawn per episode)."""

    kind: str = "flat"
    """flat, slope (the ground plane tilted per episode), steps (stairs of boxes ahead of and behind the start,
    up then down), obstacles (a grid of boxes of random height around the start)."""
    slope_deg: list[float] = field(default_factory=lambda: [0.0, 10.0])
    """Range of the slope magnitude, deg (slope: uphill direction random per episode)."""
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
        check.range("slope_deg", 0.0, 30.0)
        check.range("step_height_m", 0.0, 0.3)
        check.range("step_depth_m", 0.05, 2.0)
        check.range("steps", 1, 50)
        check.range("extent_m", 0.5, 50.0)
        check.range("layout_seed", 0, 2**32 - 1)


def terrain_boxes(config: Go2TerrainConfig) -> list:
    """The TerrainBox list of a steps or obstacles terrain (empty for flat and slope)."""
    boxes = []
    h, d = config.step_height_m, config.step_depth_m
    if config.kind == "steps" and h > 0:
        for sign in (1.0, -1.0):  # stairs ahead (+x) and behind (-x): up `steps`, then down
            for k in range(config.steps):
                height = h * (k + 1)
                x_up = sign * (0.5 + d * (k + 0.5))
                boxes.append(TerrainBox(center_m=[x_up, 0.0, height / 2], size_m=[d, 3.0, height]))
                x_down = sign * (0.5 + d * (2 * config.steps - k - 0.5))
                boxes.append(TerrainBox(center_m=[x_down, 0.0, height / 2], size_m=[d, 3.0, height]))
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
    terminate_on_fall: bool = True
    """End the episode when the fall detector fires (the paper's locomotion policies do not; never for the
    stationary policy, which starts fallen)."""
    terminate_on_base_contact: bool = True
    """End the episode when the base touches the ground (legged_gym's Go2 config; never for the stationary
    policy)."""
    initial_joint_noise_rad: float = 0.05
    """Uniform noise on the nominal joint angles at reset, rad (walking policies)."""
    idle_probability: float = 0.0
    """The paper's idle-period trick: with this probability a reset first runs an idle period (the paper: 0.05
    for the low-speed policy, under its trained stationary policy). No stationary policy is trained here yet, so
    the idle controller is the zero action: the trotting prior alone with --prior tg, the nominal pose without."""
    idle_max_sec: float = 2.0
    """Longest idle period, s (uniform in [0, idle_max_sec])."""
    stand_up_hold_sec: float = 1.5
    """Stationary policy: standing level on four feet this long ends the episode (the paper: 1.5 s)."""
    fallen_start_height_m: float = 0.35
    """Stationary policy: base height of the random fallen start, m (the paper: 0.35)."""
    fallen_start_blend: float = 0.5
    """Stationary policy: Nlerp coefficient between a random and the level orientation (the paper: 0.5)."""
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
        for key in self.reward_weights:
            if key not in WEIGHT_NAMES:
                check.fail("reward_weights", f"unknown term {key!r}; allowed: {', '.join(WEIGHT_NAMES)}")
        for name, bound in (("command_vx", 3.0), ("command_vy", 3.0), ("command_wz", 5.0)):
            check.range(name, -bound, bound)
            value = getattr(self, name)
            if len(value) != 2 or value[0] > value[1]:
                check.fail(name, "needs [low, high] with low <= high")
        check.range("zero_command_probability", 0.0, 1.0)
        check.range("initial_joint_noise_rad", 0.0, 1.0)
        check.range("idle_probability", 0.0, 1.0)
        check.range("idle_max_sec", 0.0, 10.0)
        check.range("stand_up_hold_sec", 0.0, 10.0)
        check.range("fallen_start_height_m", 0.1, 2.0)
        check.range("fallen_start_blend", 0.0, 1.0)
        check.range("pushes_per_episode", 0, 1000)
        check.range("push_force_N", 0.0, 1000.0)
        check.range("push_duration_sec", 0.0, 1.0)
        r = self.randomization
        if self.stage == 2 and r.enabled and list(r.torque_multiplier) != [1.0, 1.0]:
            check.fail("randomization", "the torque multiplier of stage 2 is not implemented (pydrake binds no "
                                        "per-context PD gains); set env.randomization.torque_multiplier=[1.0, 1.0]")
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
        self.weights = reward_weights(config.policy, config.stage, config.reward_weights)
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

    # --- reset ------------------------------------------------------------------------------
    def reset(self, simulator, context, rng: np.random.Generator) -> None:
        c, h = self.config, self.handles
        go2, plant = h.go2, h.plant
        pc = h.plant_context(context)
        r = c.randomization
        stage2 = c.stage == 2
        if r.enabled:
            draw = dict(friction=rng.uniform(*r.friction), added_mass_kg=rng.uniform(*r.added_mass_kg),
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
        h.set_privileged(context, [draw["friction"], draw["added_mass_kg"], draw["payload_kg"], draw["payload_x_m"],
                                   draw["payload_y_m"], draw["payload_z_m"], draw["latency_sec"]])
        # terrain: the ground plane tilted per episode (a Context parameter of the plant)
        t = c.terrain
        if t.kind == "slope":
            slope = np.deg2rad(rng.uniform(*t.slope_deg))
            direction = rng.uniform(0, 2 * np.pi)
            set_ground_pose(plant, pc, slope_x_rad=-slope * np.sin(direction), slope_y_rad=slope * np.cos(direction))
            draw["slope_rad"], draw["slope_direction_rad"] = slope, direction
        # commands
        h.set_command(context, self.draw_commands(rng))
        # initial state
        q = self._initial_positions(rng)
        if "slope_rad" in draw:  # clear the tilted plane under every foot (feet within 0.3 m of the base origin)
            q[6] += 0.3 * np.tan(draw["slope_rad"]) + 0.01
        plant.SetPositions(pc, q)
        plant.SetVelocities(pc, np.zeros(plant.num_velocities()))
        if h.tg is not None:
            h.tg.set_phase(h.tg.GetMyMutableContextFromRoot(context), rng.uniform(0, 2 * np.pi))
        if h.pushes is not None:
            h.pushes.set_pushes(h.pushes.GetMyMutableContextFromRoot(context), self.draw_pushes(rng))
        h.observation.reset(h.observation.GetMyMutableContextFromRoot(context))
        h.rewards.reset(h.rewards.GetMyMutableContextFromRoot(context))
        self.last_reason = ""
        self.last_weighted = np.zeros(len(TERMS))
        self.stand_time = 0.0
        if c.idle_probability > 0 and rng.uniform() < c.idle_probability:
            idle = rng.uniform(0.0, c.idle_max_sec)
            steps = int(round(idle / self.dt))
            if steps > 0:
                simulator.Initialize()
                simulator.AdvanceTo(context.get_time() + steps * self.dt)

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
            level = np.array([1.0, 0.0, 0.0, 0.0])
            rand = _random_quaternion(rng)
            if rand @ level < 0:
                rand = -rand
            quat = (1 - c.fallen_start_blend) * rand + c.fallen_start_blend * level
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
        if c.policy == "stationary":  # it starts fallen: only stood_up (Go2Env.step) or the time limit end it
            pass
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
        if self.config.policy == "stationary":
            level = terms[TERM_INDEX["body_pose"]] > np.cos(np.deg2rad(15))
            standing = terms[TERM_INDEX["feet_contact"]] > 0.13 and level
            self.stand_time = self.stand_time + self.dt if standing else 0.0
        if self.last_reason and self.w_termination:
            total += self.w_termination
        self.last_weighted = weighted
        return total

    def stood_up(self) -> bool:
        return self.config.policy == "stationary" and self.stand_time >= self.config.stand_up_hold_sec - 1e-9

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


class Go2Env(DrakeEnv):
    """DrakeEnv of the Go2 task; adds the stationary policy's ``stood_up`` ending."""

    def __init__(self, config: Go2EnvConfig, handles: Go2LocomotionHandles, task: Go2Task, render_mode=None):
        self.config = config
        n_act = config.locomotion.action_size
        super().__init__(
            handles.diagram, action_port="action", observation_port="observation", reward=task.reward,
            control_period_sec=config.locomotion.agent_period_sec, episode_time_sec=config.episode_time_sec,
            termination=task.termination, reset_handler=task.reset, info_handler=task.info,
            action_space=gym.spaces.Box(-1.0, 1.0, (n_act,), np.float32), render_mode=render_mode,
            visualizer=handles.visualizer, meshcat=handles.meshcat, handles=handles, task=task)

    @property
    def actor_size(self) -> int:
        return self.handles.actor_size

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        if not (terminated or truncated) and self.task.stood_up():
            terminated = True
            info["reason"] = "stood_up"
            reward += self.task.w_termination
            self._needs_reset = True
        return obs, reward, terminated, truncated, info


def make_env(config: Go2EnvConfig | None = None, *, meshcat=None, render_mode: str | None = None) -> Go2Env:
    """Builds the Go2 env from a config (validated)."""
    config = config or Go2EnvConfig()
    validate_config(config, "env.")
    loco = config.locomotion
    if config.pushes_per_episode > 0 and loco.push_slots < config.pushes_per_episode:
        loco = dataclasses.replace(loco, push_slots=config.pushes_per_episode)
        config = dataclasses.replace(config, locomotion=loco)
    boxes = terrain_boxes(config.terrain)
    if boxes:
        plant = dataclasses.replace(loco.plant, terrain_boxes=list(loco.plant.terrain_boxes) + boxes)
        config = dataclasses.replace(config, locomotion=dataclasses.replace(loco, plant=plant))
    handles = make_go2_locomotion(config.locomotion, meshcat=meshcat)
    task = Go2Task(config, handles)
    return Go2Env(config, handles, task, render_mode=render_mode)


# --- CLI task: leglab train|eval go2 ----------------------------------------------------------
def _default_train() -> TrainConfig:
    return TrainConfig(algo="ppo", total_steps=1_000_000, envs=2, out="runs/go2", eval_every=0,
                       checkpoint_every=20_000, net_arch=[128, 256, 128], learning_rate=1e-4, gamma=0.99,
                       batch_size=512, n_steps=1024, n_epochs=5, ent_coef=0.0, normalize_observations=True)


@dataclass
class Go2PolicyConfig:
    """The asymmetric actor-critic of the Go2 policies."""

    critic_arch: list[int] = field(default_factory=lambda: [256, 256])
    """Hidden layers of the critic (the actor's are train.net_arch; the paper: 128, 256, 128)."""
    log_std_init: float = -1.0
    """Initial log standard deviation of the Gaussian actions (std 0.37 in normalized action units)."""
    activation: str = "elu"
    """Hidden activation: elu (legged_gym) or tanh."""
    target_kl: float = 0.02
    """PPO stops an update's epochs once the approximate KL exceeds 1.5 x this (legged_gym adapts the learning
    rate to a KL of 0.01 instead); 0 = no limit."""

    def validate(self, check: Check) -> None:
        check.range("target_kl", 0.0, 1.0)
        check.range("critic_arch", 1, 65_536)
        check.range("log_std_init", -5.0, 2.0)
        check.choice("activation", ("elu", "tanh"))


def _default_env() -> Go2EnvConfig:
    env = Go2EnvConfig()
    env.locomotion.plant.time_step = 0.01  # passes the 5 ms tests too (tests/test_go2_model.py, test_go2_prior.py)
    # Falls end episodes here (the paper's locomotion policies run on): a fall costs 1 (Table 4: 0), else lying
    # down and falling early both earn the clipped 0 and the few samples of this budget teach nothing about it.
    env.reward_weights = {"termination": -1.0}
    return env


@dataclass
class Go2TaskConfig:
    """What ``--config`` / ``--set`` address for ``leglab train|eval go2``."""

    train: TrainConfig = field(default_factory=_default_train)
    """Training run (leglab.training.sb3_runner.TrainConfig; PPO)."""
    env: Go2EnvConfig = field(default_factory=_default_env)
    """Environment, rewards and randomization (training default: 10 ms plant step)."""
    policy: Go2PolicyConfig = field(default_factory=Go2PolicyConfig)
    """The asymmetric actor-critic."""


def _env_flags(parser) -> None:
    add_config_flag(parser, "--policy", choices=POLICIES, example="low_speed",
                    to_sets=lambda v: [f"env.policy={v}"] + (["env.command_vx=[0.0, 0.0]", "env.command_vy=[0.0, 0.0]",
                                                              "env.command_wz=[0.0, 0.0]", "env.episode_time_sec=10.0"]
                                                             if v == "stationary" else []),
                    help="which of the paper's policies (env.policy; stationary also zeroes the commands, 10 s)")
    add_config_flag(parser, "--prior", choices=("tg", "none"), example="tg",
                    to_sets=lambda v: [f"env.locomotion.prior={v}"] + (["env.locomotion.action_scale=0.5"]
                                                                      if v == "none" else []),
                    help="trotting-generator prior under the residual, or none (env.locomotion.prior; none "
                         "also sets env.locomotion.action_scale=0.5 rad)")
    add_config_flag(parser, "--stage", type=int, choices=(1, 2), example="1",
                    to_sets=lambda v: [f"env.stage={v}"], help="training stage: Table 4/5 column (env.stage)")


def add_train_arguments(parser) -> None:
    sb3_runner.add_train_arguments(parser, default_out="runs/go2")
    _env_flags(parser)


def make_ppo(config: Go2TaskConfig, venv, tensorboard_log: str | None):
    """PPO with the asymmetric actor-critic (actor: actor_size entries; critic: all)."""
    import torch
    from stable_baselines3 import PPO

    t, p = config.train, config.policy
    actor_size = actor_observation_size(config.env)
    arch = dict(pi=[int(n) for n in t.net_arch], vf=[int(n) for n in p.critic_arch])
    kwargs = dict(actor_size=actor_size, net_arch=arch,
                  activation_fn=torch.nn.ELU if p.activation == "elu" else torch.nn.Tanh, log_std_init=p.log_std_init)
    return PPO(AsymmetricActorCriticPolicy, venv, n_steps=t.n_steps, batch_size=t.batch_size, n_epochs=t.n_epochs,
               ent_coef=0.0 if t.ent_coef is None else float(t.ent_coef), learning_rate=t.learning_rate,
               gamma=t.gamma, gae_lambda=0.95, clip_range=0.2, max_grad_norm=1.0, seed=t.seed,
               target_kl=p.target_kl if p.target_kl > 0 else None,
               tensorboard_log=tensorboard_log, verbose=0, device="cpu", policy_kwargs=kwargs)


def actor_observation_size(config: Go2EnvConfig) -> int:
    """Entries of the observation the actor sees: 4 x (45 + 3 with the prior)."""
    single = 12 + 12 + 3 + 3 + 3 + config.locomotion.action_size + (2 if config.locomotion.prior == "tg" else 0)
    return 4 * single


def _logger_callback(out: str):
    from stable_baselines3.common.callbacks import BaseCallback

    class Go2Logger(BaseCallback):
        """reward/<term> and ends/<reason> means in TensorBoard, and learning_curve.csv (one row per rollout:
        timesteps, wall s, mean return and length of the episodes finished in it, fall fraction,
        mean velocity-tracking error)."""

        def __init__(self):
            super().__init__()
            self.returns, self.lengths, self.ends = [], [], []
            self.err = []
            self.t0 = time.time()
            self.path = os.path.join(out, "learning_curve.csv")

        def _on_step(self) -> bool:
            for info, done in zip(self.locals.get("infos", []), self.locals.get("dones", [])):
                for k, v in info.get("reward_terms", {}).items():
                    self.logger.record_mean(f"reward/{k}", float(v))
                if "command" in info:
                    e = np.asarray(info["command"][:2]) - np.asarray(info["base_velocity_B"][:2])
                    self.err.append(float(e @ e))
                if done:
                    ep = info.get("episode")
                    if ep is not None:
                        self.returns.append(float(ep["r"]))
                        self.lengths.append(int(ep["l"]))
                    self.ends.append(str(info.get("reason", "")))
            return True

        def _on_rollout_end(self) -> None:
            falls = float(np.mean([e in ("fall", "base_contact") for e in self.ends])) if self.ends else float("nan")
            for r in ("fall", "base_contact", "time_limit", "stood_up"):
                if self.ends:
                    self.logger.record(f"ends/{r}", float(np.mean([e == r for e in self.ends])))
            rmse = float(np.sqrt(np.mean(self.err))) if self.err else float("nan")
            self.logger.record("rollout/tracking_rmse_xy", rmse)
            new = not os.path.isfile(self.path)
            with open(self.path, "a", newline="") as f:
                w = csv.writer(f)
                if new:
                    w.writerow(["timesteps", "wall_s", "episodes", "mean_return", "mean_length", "fall_fraction",
                                "tracking_rmse_xy"])
                w.writerow([self.model.num_timesteps, round(time.time() - self.t0, 1), len(self.returns),
                            round(float(np.mean(self.returns)), 4) if self.returns else "",
                            round(float(np.mean(self.lengths)), 1) if self.lengths else "", round(falls, 3),
                            round(rmse, 4)])
            self.returns, self.lengths, self.ends, self.err = [], [], [], []

    return Go2Logger()


def train(args) -> int:
    config = sb3_runner.load_task_config(Go2TaskConfig, args)
    if config.train.algo != "ppo":
        raise UsageError(f"train.algo={config.train.algo!r}: go2 trains PPO only (the asymmetric actor-critic)")
    out = config.train.out
    os.makedirs(out, exist_ok=True)
    final = sb3_runner.train(config.train, ENV_ID, env_kwargs={"config": config.env}, resume=bool(args.resume),
                             task_config=config, model_factory=lambda t, venv, tb: make_ppo(config, venv, tb),
                             callbacks=[_logger_callback(out)],
                             extra_meta={"env": {"policy": config.env.policy, "prior": config.env.locomotion.prior,
                                                 "stage": config.env.stage}})
    print(f"saved {final}")
    return 0


# --- evaluation -------------------------------------------------------------------------------
SPEED_BINS = (0.0, 0.35, 0.7, 1.2)
"""Bins of the commanded planar speed |(vx, vy)|, m/s, for the per-bin tracking RMSE."""


def add_eval_arguments(parser) -> None:
    parser.add_argument("--policy-file", metavar="PATH|prior", default=os.path.join(POLICY_DIR, "low_speed_tg.zip"),
                        help="SB3 zip of a trained Go2 policy, or 'prior' for the trotting prior alone (zero action)")
    parser.add_argument("--episodes", type=int, default=20, help="episodes (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="episode i is reset with seed + i")
    parser.add_argument("--episode-sec", type=float, default=10.0, help="episode length, s (default 10)")
    parser.add_argument("--pushes", type=int, default=0, help="random 0.1 s pushes of 50 N per episode (default 0)")
    parser.add_argument("--plots", metavar="DIR", help="write commanded vs measured velocity plots of episode 0")
    parser.add_argument("--command", metavar="VX,VY,WZ", help="one fixed command for every episode (default: drawn "
                                                              "per episode over the goal's ranges)")
    _env_flags(parser)


def parse_command(text: str) -> list[float]:
    """"vx,vy,wz" (m/s, m/s, rad/s) -> three floats; UsageError otherwise."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"--command {text!r}: needs vx,vy,wz (m/s, m/s, rad/s), e.g. 0.5,0,0") from None
    if len(values) != 3 or not all(np.isfinite(values)):
        raise UsageError(f"--command {text!r}: needs three finite numbers vx,vy,wz")
    return values


def evaluation_env_config(config: Go2EnvConfig, episode_sec: float, pushes: int,
                          command: list[float] | None = None) -> Go2EnvConfig:
    """The goal's evaluation: vx in [-1, 1], vy in [-0.5, 0.5], wz in [-1, 1] (or one fixed ``command``), one
    command per episode, randomization as trained; a fall or base contact ends an episode and counts as a fall."""
    loco = dataclasses.replace(config.locomotion, command_count=1, push_slots=max(pushes, 0))
    ranges = dict(command_vy=[-0.5, 0.5])
    if command is not None:
        ranges = dict(command_vx=[command[0]] * 2, command_vy=[command[1]] * 2, command_wz=[command[2]] * 2)
    return dataclasses.replace(config, locomotion=loco, episode_time_sec=episode_sec, zero_command_probability=0.0,
                               idle_probability=0.0, pushes_per_episode=pushes, **ranges)


def evaluate(args) -> int:
    import torch

    torch.set_num_threads(1)
    task_config = resolve_config(Go2TaskConfig, args)
    prior_only = args.policy_file == "prior"
    env_config = task_config.env
    if not prior_only:
        saved = os.path.join(os.path.dirname(os.path.abspath(args.policy_file)), "config.yaml")
        if os.path.isfile(saved):
            env_config = load_config(Go2TaskConfig, saved).env
    if args.episodes < 1 or args.episode_sec <= 0 or args.pushes < 0:
        raise UsageError("--episodes >= 1, --episode-sec > 0 and --pushes >= 0 are required")
    command = parse_command(args.command) if args.command else None
    env_config = evaluation_env_config(env_config, args.episode_sec, args.pushes, command)
    env = make_env(env_config)
    if prior_only:
        if env_config.locomotion.prior != "tg":
            raise UsageError("--policy-file prior needs the trotting prior (--prior tg)")
        act = lambda obs: np.zeros(env.action_space.shape, np.float32)  # noqa: E731
    elif rllib_runner.is_rllib_checkpoint(args.policy_file):  # a `leglab train go2 --backend rllib` run
        act = rllib_runner.load_policy_fn(args.policy_file, observation_space=env.observation_space,
                                          action_space=env.action_space)
    else:
        model = sb3_runner.load_model(args.policy_file, env)
        act = sb3_runner.policy_fn(model, _vecnormalize_path(args.policy_file), deterministic=True)
    stats = run_evaluation(env, act, args.episodes, args.seed)
    print(f"{ENV_ID} {args.policy_file}  policy {env_config.policy}  prior {env_config.locomotion.prior}  "
          f"{args.episodes} episodes of {args.episode_sec:g} s, seed {args.seed}, pushes/episode {args.pushes}")
    print(format_evaluation(stats))
    if args.plots:
        for path in write_plots(stats["trace"], args.plots):
            print(f"wrote {path}")
    return 0


def _vecnormalize_path(policy_path: str) -> str | None:
    folder = os.path.dirname(os.path.abspath(policy_path))
    direct = os.path.join(folder, "vecnormalize.pkl")
    if os.path.isfile(direct):
        return direct
    ckpt = checkpoints.latest(folder)
    return ckpt.file("vecnormalize.pkl") if ckpt is not None else None


def run_evaluation(env: Go2Env, act, episodes: int, seed: int) -> dict:
    """Per episode: command, velocity errors after the first second, fall, pushes; plus episode 0's trace."""
    rows, trace = [], None
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        cmd = info["command"].copy()
        errs, falls, t_list, meas = [], False, [], []
        while True:
            obs, reward, terminated, truncated, info = env.step(act(obs))
            v = np.r_[info["base_velocity_B"][:2], info["yaw_rate"]]
            if info["time"] >= 1.0:
                errs.append(v - cmd)
            if i == 0:
                t_list.append(info["time"])
                meas.append(v)
            if terminated or truncated:
                falls = info["reason"] in ("fall", "base_contact")
                break
        e = np.array(errs) if errs else np.full((1, 3), np.nan)
        rows.append(dict(command=cmd, rmse_xy=float(np.sqrt(np.mean(np.sum(e[:, :2] ** 2, axis=1)))),
                         rmse_wz=float(np.sqrt(np.mean(e[:, 2] ** 2))), fall=falls, reason=info["reason"],
                         pushes=int(env.config.pushes_per_episode)))
        if i == 0:
            trace = dict(t=np.array(t_list), measured=np.array(meas), command=cmd)
    return dict(rows=rows, trace=trace)


def format_evaluation(stats: dict) -> str:
    rows = stats["rows"]
    lines = ["speed bin |c_xy| m/s   episodes   RMSE v_xy (m/s)   RMSE w_z (rad/s)   falls"]
    speeds = np.array([np.linalg.norm(r["command"][:2]) for r in rows])
    for lo, hi in zip(SPEED_BINS[:-1], SPEED_BINS[1:]):
        sel = [r for r, s in zip(rows, speeds) if lo <= s < hi]
        if not sel:
            continue
        lines.append(f"[{lo:.2f}, {hi:.2f})            {len(sel):8d}   {_rms([r['rmse_xy'] for r in sel]):15.3f}   "
                     f"{_rms([r['rmse_wz'] for r in sel]):16.3f}   {sum(r['fall'] for r in sel):5d}")
    lines.append(f"overall                {len(rows):8d}   {_rms([r['rmse_xy'] for r in rows]):15.3f}   "
                 f"{_rms([r['rmse_wz'] for r in rows]):16.3f}   {sum(r['fall'] for r in rows):5d}")
    pushes = sum(r["pushes"] for r in rows)
    if pushes:
        lines.append(f"pushes {pushes}, episodes that fell {sum(r['fall'] for r in rows)}/{len(rows)}")
    return "\n".join(lines)


def _rms(values) -> float:
    v = np.array(values, float)
    v = v[np.isfinite(v)]
    return float(np.sqrt(np.mean(v ** 2))) if len(v) else float("nan")


def write_plots(trace: dict, folder: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(folder, exist_ok=True)
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for k, (ax, name) in enumerate(zip(axes, ("v_x (m/s)", "v_y (m/s)", "w_z (rad/s)"))):
        ax.plot(trace["t"], trace["measured"][:, k], label="measured")
        ax.axhline(trace["command"][k], color="k", ls="--", label="commanded")
        ax.set_ylabel(name)
    axes[0].legend(loc="best")
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    path = os.path.join(folder, "go2_velocity_tracking.png")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return [path]
