"""leglab/AntSensors-v0: the Ant walking task of Mock and Muknahallipatna 2023, over their sensor configurations.

Env (``make_env``): the diagram of ``leglab.diagrams.ant`` (gymnasium's ant.xml with the three MJCF fixes,
SAP position servos, noisy sensors). Observation: configuration ``sensors`` = v0 ... v6 of the paper's Table 1
(sizes 4, 12, 20, 28, 32, 59, 86; float32, SI units). Action: 8 target positions in [-1, 1] (mapped onto each
joint's range). Agent step 50 ms (5 plant steps of 10 ms, ant.xml's own timestep), episodes of 1000 steps (50 s).

Reward (the paper's eq. 14 with its Table 2 weights), from the ground-truth state after the step::

    R = r_H + w_A sum a^2 + w_V sum Omega^2 + w_TV |v_x_target - v_x| + w_D |v_y| + w_TQ sum |q_target - q|
    r_H = 1 (0 on the step that flips), w_A = -0.05, w_V = -0.05, w_TV = -1, w_D = -0.5, w_TQ = -0.5,
    v_x_target = 0.5 m/s, q_target = [1, 0, 0, 0]

a the action, Omega the 8 joint rates [rad/s], v_x, v_y the torso velocity in W [m/s], q the torso quaternion
(sign with qw >= 0). A flip (torso z axis below the horizontal: R_WB[2, 2] < cos(flip_tilt_deg)) ends the
episode (terminated, ``info["reason"] = "flip"``); 1000 steps -> truncated ("time_limit").

Domain randomization (``randomize=True``; the paper lists the quantities but no ranges, ours follow Tan et al.
2018, "Sim-to-Real: Learning Agile Locomotion for Quadruped Robots", Table I, where one exists), drawn per
episode from the env's seeded generator, see ``RandomizationConfig``.

    gymnasium.make("leglab/AntSensors-v0", sensors="v4", randomize=True)
Trained and evaluated by ``leglab train|eval ant`` (``leglab.examples.ant``), over the grid by
``leglab train|eval ant-study`` (``leglab.examples.ant_study``).
"""

from __future__ import annotations

import csv
import dataclasses
import os
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import ProximityProperties, RoleAssign
from pydrake.multibody.plant import CoulombFriction
from pydrake.multibody.tree import SpatialInertia

from leglab.config import replace_fields, validate_config
from leglab.diagrams.ant import CONFIGURATIONS, AntConfig, AntDiagram, make_ant
from leglab.models.ant import ACTUATED_JOINTS, TORSO_BODY, AntModelConfig
from leglab.systems.sensors.floating_base import canonical_quaternion
from leglab.systems.sensors.noise_config import SensorNoiseConfig
from leglab.training.drake_env import DrakeEnv

ENV_ID = "leglab/AntSensors-v0"
UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])


@dataclass
class AntRewardConfig:
    """Eq. 14 of Mock and Muknahallipatna 2023; defaults are their Table 2."""

    target_vx: float = 0.5
    """v_x target [m/s]."""
    alive: float = 1.0
    """r_H: reward per step without a catastrophic failure (flip)."""
    w_action: float = -0.05
    """w_A: weight of sum a^2 (normalized actions)."""
    w_velocity: float = -0.05
    """w_V: weight of sum Omega^2, the actuator rates [1/(rad/s)^2]."""
    w_target_velocity: float = -1.0
    """w_TV: weight of |v_x_target - v_x| [1/(m/s)]."""
    w_drift: float = -0.5
    """w_D: weight of |v_y| [1/(m/s)]."""
    w_quaternion: float = -0.5
    """w_TQ: weight of sum |q_target - q| (q_target = [1, 0, 0, 0])."""

    def validate(self, check) -> None:
        check.range("target_vx", -10.0, 10.0)
        check.bounded("alive", "w_action", "w_velocity", "w_target_velocity", "w_drift", "w_quaternion")


@dataclass
class RandomizationConfig:
    """Ranges of the per-episode domain randomization (uniform; scale factors multiply the nominal value)."""

    mass_scale: list[float] = field(default_factory=lambda: [0.8, 1.2])
    """Mass of each body, x [low, high] (Tan et al. 2018: 80-120 %)."""
    inertia_scale: list[float] = field(default_factory=lambda: [0.5, 1.5])
    """Rotational inertia of each body about its CoM, x [low, high] (Tan et al.: 50-150 %)."""
    friction: list[float] = field(default_factory=lambda: [0.5, 1.25])
    """Coulomb friction coefficient of every Ant and floor geometry (Tan et al.: 0.5-1.25; nominal 1)."""
    stiffness_scale: list[float] = field(default_factory=lambda: [0.8, 1.2])
    """Servo stiffness kp, x [low, high], per joint (Tan et al.'s motor strength 80-120 %); the change is an
    explicit spring (``StiffnessOffset``): pydrake cannot set the implicit PD gains in a Context."""
    friction_loss_Nm: list[float] = field(default_factory=lambda: [0.0, 0.3])
    """Coulomb joint friction ("friction loss") [N m] (ours: up to 1 % of the 30 N m torque limit x 10)."""
    damping_scale: list[float] = field(default_factory=lambda: [0.5, 1.5])
    """Joint viscous damping (nominal 1 N m s/rad), x [low, high] (ours)."""
    reflected_inertia_scale: list[float] = field(default_factory=lambda: [0.8, 1.2])
    """Reflected rotor inertia ("armature", nominal 1 kg m^2), x [low, high] (ours)."""

    def validate(self, check) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if len(value) != 2 or value[0] > value[1]:
                check.fail(f.name, "needs [low, high] with low <= high")
            check.range(f.name, 0.0, None)


@dataclass
class AntEnvConfig:
    """leglab/AntSensors-v0: what ``--set env.*`` addresses."""

    sensors: str = "v2"
    """Observation configuration of the paper's Table 1: v0 ... v6."""
    randomize: bool = False
    """Domain randomization of the dynamics per episode (ranges in ``randomization``)."""
    agent_step_sec: float = 0.05
    """Agent step [s] (the paper: 50 ms); a multiple of model.time_step_sec."""
    episode_steps: int = 1000
    """Agent steps per episode (the paper: 1000)."""
    flip_tilt_deg: float = 90.0
    """The episode ends when the torso's z axis tilts more than this from W's z [deg]."""
    reset_noise_rad: float = 0.05
    """Initial joint angles: ant.xml's init_qpos plus uniform noise of +- this [rad] (clipped to the range)."""
    initial_height_m: float = 0.56
    """Initial torso height [m] (ant.xml's init_qpos has 0.55; the standing Ant settles at 0.556)."""
    model: AntModelConfig = field(default_factory=AntModelConfig)
    """The plant and its servos."""
    noise: SensorNoiseConfig = field(default_factory=SensorNoiseConfig)
    """Sensor noise."""
    reward: AntRewardConfig = field(default_factory=AntRewardConfig)
    """Eq. 14 weights."""
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    """Domain randomization ranges."""
    episode_log: str = ""
    """If set, a CSV file that gets one row per finished episode (env steps so far, return, length, reason,
    mean v_x): the learning curve of a training run (the study sets it for the training env only)."""
    episode_log_start_steps: int = 0
    """Env steps taken before this env was built (a resumed run): where the episode log's step count starts."""

    def validate(self, check) -> None:
        check.choice("sensors", tuple(CONFIGURATIONS))
        check.range("agent_step_sec", 1e-3, 1.0)
        ratio = self.agent_step_sec / self.model.time_step_sec
        if abs(ratio - round(ratio)) > 1e-6:
            check.fail("agent_step_sec", f"must be a multiple of model.time_step_sec={self.model.time_step_sec:g}")
        check.range("episode_steps", 1, 10_000_000)
        check.range("flip_tilt_deg", 1.0, 180.0)
        check.range("reset_noise_rad", 0.0, 1.0)
        check.range("initial_height_m", 0.1, 2.0)
        check.range("episode_log_start_steps", 0, None)


def reward_terms(action: np.ndarray, joint_rates: np.ndarray, v_WB_W: np.ndarray, quaternion: np.ndarray,
                 weights: AntRewardConfig, flipped: bool = False) -> dict[str, float]:
    """The terms of eq. 14 (each already weighted); their sum is the reward.

    :param action: the normalized action of the step (8).
    :param joint_rates: actuator rates Omega [rad/s] (8).
    :param v_WB_W: torso translational velocity in W [m/s] (3).
    :param quaternion: torso quaternion [qw, qx, qy, qz] (any sign: made canonical, qw >= 0).
    """
    q = canonical_quaternion(quaternion)
    return {
        "alive": 0.0 if flipped else weights.alive,
        "action": weights.w_action * float(np.sum(np.square(action))),
        "velocity": weights.w_velocity * float(np.sum(np.square(joint_rates))),
        "target_velocity": weights.w_target_velocity * abs(weights.target_vx - float(v_WB_W[0])),
        "drift": weights.w_drift * abs(float(v_WB_W[1])),
        "quaternion": weights.w_quaternion * float(np.sum(np.abs(UPRIGHT - q))),
    }


class AntTask:
    """Reward, termination, reset (with domain randomization) and info of leglab/AntSensors-v0 on one diagram."""

    def __init__(self, handles: AntDiagram, config: AntEnvConfig):
        self.h = handles
        self.config = config
        plant, model = handles.plant, handles.ant.model_instance
        self.plant = plant
        self.torso = plant.GetBodyByName(TORSO_BODY, model)
        self.joints = [plant.GetJointByName(name, model) for name in ACTUATED_JOINTS]
        self.actuators = [plant.get_joint_actuator(i) for i in handles.ant.actuator_indices]
        self.bodies = [plant.get_body(i) for i in plant.GetBodyIndices(model)]
        self.nominal_inertia = {int(b.index()): b.default_spatial_inertia() for b in self.bodies}
        self.nominal_damping = {int(j.index()): j.default_damping_vector().copy() for j in self.joints}
        self.nominal_rotor = {int(a.index()): a.default_rotor_inertia() for a in self.actuators}
        self.geometries = [g for b in list(self.bodies) + [plant.world_body()]
                           for g in plant.GetCollisionGeometriesForBody(b)]
        self.action_port = handles.diagram.GetInputPort(handles.action_port)
        self.cos_flip = float(np.cos(np.radians(config.flip_tilt_deg)))
        self.last_terms: dict[str, float] = {}
        self.episode_return = 0.0
        self.episode_length = 0
        self.episode_vx_sum = 0.0
        self.total_steps = int(config.episode_log_start_steps)

    # --- state access -----------------------------------------------------------------------------------
    def _plant_context(self, context):
        return self.plant.GetMyContextFromRoot(context)

    def measure(self, context) -> dict:
        """Ground truth after a step: torso velocity in W, quaternion, joint rates, tilt cosine."""
        pc = self._plant_context(context)
        X_WB = self.plant.EvalBodyPoseInWorld(pc, self.torso)
        V_WB = self.plant.EvalBodySpatialVelocityInWorld(pc, self.torso)
        rates = np.array([j.get_angular_rate(pc) for j in self.joints])
        return {"v_WB_W": V_WB.translational(), "quaternion": X_WB.rotation().ToQuaternion().wxyz(),
                "rates": rates, "up_z": float(X_WB.rotation().matrix()[2, 2])}

    def flipped(self, context) -> bool:
        X_WB = self.plant.EvalBodyPoseInWorld(self._plant_context(context), self.torso)
        return float(X_WB.rotation().matrix()[2, 2]) < self.cos_flip

    # --- DrakeEnv hooks ---------------------------------------------------------------------------------
    def reward(self, diagram, context) -> float:
        m = self.measure(context)
        action = self.action_port.Eval(context)
        self.last_terms = reward_terms(action, m["rates"], m["v_WB_W"], m["quaternion"], self.config.reward,
                                       flipped=m["up_z"] < self.cos_flip)
        total = float(sum(self.last_terms.values()))
        self._log_step(total, float(m["v_WB_W"][0]))
        return total

    def termination(self, diagram, context) -> str | None:
        return "flip" if self.flipped(context) else None

    def info(self, diagram, context) -> dict:
        m = self.measure(context)
        q = canonical_quaternion(m["quaternion"])
        return {"vx": float(m["v_WB_W"][0]), "vy": float(m["v_WB_W"][1]),
                "quaternion_sq_dev": float(np.mean(np.square(q - UPRIGHT))), "reward_terms": dict(self.last_terms)}

    def reset(self, simulator, context, rng: np.random.Generator) -> None:
        config = self.config
        pc = self.plant.GetMyMutableContextFromRoot(context)
        q = self.plant.GetPositions(pc).copy()
        start = self.torso.floating_positions_start()
        q[start:start + 7] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, config.initial_height_m]
        for joint in self.joints:
            low, high = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
            nominal = 0.0 if joint.name().startswith("hip") else float(np.sign(high)) * 1.0
            value = nominal + rng.uniform(-config.reset_noise_rad, config.reset_noise_rad)
            q[joint.position_start()] = np.clip(value, low, high)
        self.plant.SetPositions(pc, q)
        self.plant.SetVelocities(pc, np.zeros(self.plant.num_velocities()))
        self.h.noise.reset(self.h.noise.GetMyMutableContextFromRoot(context), rng)
        if config.randomize:
            self.randomize(context, rng)
        self._end_episode_log()

    # --- domain randomization ---------------------------------------------------------------------------
    def randomize(self, context, rng: np.random.Generator) -> None:
        """Draws every randomized quantity into ``context`` (the defaults were restored by the env's reset)."""
        r = self.config.randomization
        u = lambda bounds: float(rng.uniform(bounds[0], bounds[1]))  # noqa: E731
        pc = self.plant.GetMyMutableContextFromRoot(context)
        for body in self.bodies:
            M = self.nominal_inertia[int(body.index())]
            mass, p_BoBcm = M.get_mass(), M.get_com()
            I_Bcm = M.CalcRotationalInertia().ShiftToCenterOfMass(mass, p_BoBcm)  # about the CoM, per unit mass x m
            new_mass = mass * u(r.mass_scale)
            I_new = I_Bcm * (u(r.inertia_scale) * new_mass / mass)
            body.SetSpatialInertiaInBodyFrame(pc, SpatialInertia.MakeFromCentralInertia(new_mass, p_BoBcm, I_new))
        mu = u(r.friction)
        sg = self.h.ant.scene_graph
        sg_context = sg.GetMyMutableContextFromRoot(context)
        inspector = sg.model_inspector()
        for g in self.geometries:
            props = ProximityProperties(inspector.GetProximityProperties(g))
            props.UpdateProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
            sg.AssignRole(sg_context, self.plant.get_source_id(), g, props, RoleAssign.kReplace)
        offset = self.h.stiffness_offset
        if offset is not None:  # kp x scale: the implicit PD keeps kp, an explicit spring adds (scale - 1) kp
            kp = self.config.model.kp_Nm_per_rad
            offset.set_offset(offset.GetMyMutableContextFromRoot(context),
                              np.array([(u(r.stiffness_scale) - 1.0) * kp for _ in self.actuators]))
        for actuator in self.actuators:
            actuator.SetRotorInertia(pc, self.nominal_rotor[int(actuator.index())] * u(r.reflected_inertia_scale))
        for joint in self.joints:
            joint.SetDampingVector(pc, self.nominal_damping[int(joint.index())] * u(r.damping_scale))
        friction = self.h.joint_friction
        friction.set_friction(friction.GetMyMutableContextFromRoot(context),
                              np.array([u(r.friction_loss_Nm) for _ in self.joints]))

    # --- learning-curve log -----------------------------------------------------------------------------
    def _log_step(self, reward: float, vx: float) -> None:
        self.episode_return += reward
        self.episode_length += 1
        self.episode_vx_sum += vx
        self.total_steps += 1

    def end_episode(self, reason: str) -> None:
        if self.config.episode_log and self.episode_length:
            path = self.config.episode_log
            new = not os.path.isfile(path)
            with open(path, "a", newline="") as f:
                w = csv.writer(f)
                if new:
                    w.writerow(["env_steps", "return", "length", "reason", "mean_vx"])
                w.writerow([self.total_steps, f"{self.episode_return:.4f}", self.episode_length, reason,
                            f"{self.episode_vx_sum / self.episode_length:.4f}"])
        self._end_episode_log()

    def _end_episode_log(self) -> None:
        self.episode_return, self.episode_length, self.episode_vx_sum = 0.0, 0, 0.0


def make_env(config: AntEnvConfig | None = None, *, render_mode: str | None = None, **overrides) -> DrakeEnv:
    """Builds leglab/AntSensors-v0. ``overrides`` replace AntEnvConfig fields by name (``sensors="v4"``,
    ``randomize=True``)."""
    config = replace_fields(config or AntEnvConfig(), overrides)
    validate_config(config, "env.")
    diagram_config = AntConfig(model=config.model, sensors=config.sensors, noise=config.noise,
                               noise_period_sec=config.agent_step_sec, randomizable=config.randomize)
    handles = make_ant(diagram_config)
    task = AntTask(handles, config)
    repeat = int(round(config.agent_step_sec / config.model.time_step_sec))
    env = DrakeEnv(
        handles.diagram,
        action_port=handles.action_port,
        observation_port=handles.observation_port,
        reward=task.reward,
        control_period_sec=config.model.time_step_sec,
        action_repeat=repeat,
        episode_time_sec=config.episode_steps * config.agent_step_sec,
        termination=task.termination,
        reset_handler=task.reset,
        info_handler=task.info,
        episode_end_handler=task.end_episode,
        render_mode=render_mode,
        handles=handles,
        task=task,
    )
    return env
