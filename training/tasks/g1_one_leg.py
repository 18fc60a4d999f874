"""leglab/G1OneLeg-v0: the RoboCup one-leg thesis's balance task on the Unitree G1, and its training command.

Episode: the G1 (full 29-dof model) starts standing on both feet (action joints perturbed by a seeded
uniform +-0.01 rad) and must lift the right foot and stand on the left one. The agent commands joint
velocities of the thesis's action joints (support leg 6, lifted leg without its ankle 4, optionally the
shoulders' pitch and roll 4), normalized to [-1, 1], remapped with 0 at the middle of +-10 % of each joint's
maximum velocity (``systems/controllers/joint_velocity_command.py``).

Rates: the plant steps at 250 Hz (4 ms) and the agent every 5 plant steps, 50 agent steps per second (the
thesis: 240 Hz and 48 per second; 1/240 s is not a whole number of microseconds, 4 ms is).

Observation (all in [-1, 1]): torso gyro (3), torso accelerometer (3), action-joint angles and velocities,
sole force sensors (4 per foot). Reward: the thesis's five terms, each with a multiplier from config
(``diagrams/g1_one_leg.py``); failure (-10, ``terminated``): ``"fall"`` (torso tilt > 30 deg) or
``"support_lift"`` (support sole > 2 cm up). ``truncated`` with ``"time_limit"`` after ``episode_time_sec``.
``info["reward_terms"]`` holds the weighted terms of the step, ``info["features"]`` the measurements;
training logs both to TensorBoard (``reward/<term>``, ``one_leg/<feature>``, ``ends/<reason>``).

Curriculum (``env.curriculum``, off by default): a share of the training episodes starts from a state of the
model-based QP's one-leg trajectory (recorded once per env: ``record_qp_reference``), with the joint PD targets
set so that the PD's torque equals the QP's at that state; the share anneals towards standing starts, on the
run's step count. Evaluation episodes always start standing.

Residual (``env.residual.enabled``): the env is the QP diagram with the agent's action added to the QP's torques
of the same action joints (``make_g1_one_leg_residual_env``); the QP plant steps at 2 ms, the agent every 20 ms
(``plant_steps_per_agent_step`` times ``model.g1.time_step``), and the observation carries the QP's phase.

    leglab train g1-one-leg --out runs/g1_one_leg            # SAC with the thesis's defaults (table 4.1)
    leglab train g1-one-leg --out runs/g1_one_leg --resume
    leglab train g1-one-leg --config training/policies/g1_one_leg/sac_curriculum.yaml   # + curriculum, gSDE
    leglab train g1-one-leg --config training/policies/g1_one_leg/residual/sac_residual.yaml
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from pydrake.systems.analysis import Simulator

from leglab.config import Check, replace_fields, validate_config
from leglab.diagrams.g1_one_leg import (G1OneLegEnvConfig, G1OneLegHandles, G1OneLegQpConfig, OneLegTermination,
                                        make_g1_one_leg_env, make_g1_one_leg_qp, make_g1_one_leg_residual_env)
from leglab.systems.estimators.one_leg_balance_features import FEATURE_NAMES
from leglab.systems.rewards.one_leg_reward import TERM_NAMES, failure_reason
from leglab.training import sb3_runner
from leglab.training.drake_env import DrakeEnv
from leglab.training.policies import shipped_policy_dir
from leglab.training.sb3_runner import TrainConfig

ENV_ID = "leglab/G1OneLeg-v0"
POLICY_DIR = shipped_policy_dir("g1_one_leg")
END_REASONS = ("fall", "support_lift", "time_limit", "sim_failure")
"""How an episode ends (``info["reason"]``)."""
CURRICULUM_CLOCK_STEPS = 1000
"""Agent steps between the training callback's updates of the envs' curriculum clock."""


@dataclass
class QpReference:
    """States of the model-based controller's one-leg schedule (``make_g1_one_leg_qp``), sampled in time: the
    curriculum's start states. Arrays in the full G1's plant order (the env's plant has the same layout)."""

    times: np.ndarray
    """(n,) sample times on the QP schedule [s] (shift 0.5-2.0 s, lift 2.3-3.3 s, hold after)."""
    q: np.ndarray
    """(n, nq) positions [rad, m]."""
    v: np.ndarray
    """(n, nv) velocities [rad/s, m/s]."""
    tau: np.ndarray
    """(n, nu) the QP's actuator torques at those times, actuator order [N m]."""


def record_qp_reference(config: G1OneLegQpConfig, max_sec: float, period_sec: float, seed: int = 0) -> QpReference:
    """Runs the QP diagram from the seeded standing pose and samples (q, v, tau) every ``period_sec`` up to
    ``max_sec`` (RuntimeError if it fails on the way: the reference must be a balanced trajectory)."""
    handles = make_g1_one_leg_qp(config)
    simulator = Simulator(handles.diagram)
    context = simulator.get_mutable_context()
    handles.set_initial_state(context, np.random.default_rng(seed))
    simulator.Initialize()
    state_port = handles.diagram.GetOutputPort("plant_state")
    tau_port = handles.diagram.GetOutputPort("tau_command")
    features_port = handles.diagram.GetOutputPort("features")
    nq = handles.plant.num_positions()
    times, qs, vs, taus = [], [], [], []
    for k in range(int(math.floor(max_sec / period_sec + 1e-9)) + 1):
        simulator.AdvanceTo(k * period_sec)
        why = failure_reason(np.array(features_port.Eval(context)), config.reward)
        if why:
            raise RuntimeError(f"the QP reference failed ({why}) at {context.get_time():.2f} s")
        x = np.array(state_port.Eval(context))
        times.append(context.get_time())
        qs.append(x[:nq])
        vs.append(x[nq:])
        taus.append(np.array(tau_port.Eval(context)))
    return QpReference(np.array(times), np.array(qs), np.array(vs), np.array(taus))


@dataclass
class OneLegCurriculumConfig:
    """Start states of training episodes: a share of them starts from a state of the model-based controller's
    one-leg trajectory (reference state initialization) instead of the standing pose, so that the agent meets
    the weight-shifted and one-leg states and their rewards from the first episodes. The share moves linearly
    from ``reference_share_start`` to ``reference_share_end`` over ``anneal_steps`` agent steps (the run's
    step count, set by the training callback; so a resumed run continues the schedule). Evaluation episodes
    always start standing. All shares 0 (the default): the thesis's task, every episode starts standing."""

    reference_share_start: float = 0.0
    """Share of episodes that start from a QP state at step 0 [-], in [0, 1]."""
    reference_share_end: float = 0.0
    """Share after ``anneal_steps`` agent steps [-], in [0, 1]."""
    anneal_steps: int = 0
    """Agent steps (all envs) of the linear schedule of the share; 0: ``reference_share_start`` throughout."""
    reference_max_sec: float = 6.0
    """Start times are drawn uniformly from the QP schedule's samples in [0, this] [s] (standing 0-0.5 s,
    CoM shift 0.5-2.0 s, dwell, lift 2.3-3.3 s, foot held at 5 cm after)."""
    reference_period_sec: float = 0.1
    """Sampling period of the QP trajectory [s]."""
    reference_velocities: bool = True
    """Start with the recorded joint and base velocities (else at rest)."""

    def validate(self, check: Check) -> None:
        check.range("reference_share_start", 0.0, 1.0)
        check.range("reference_share_end", 0.0, 1.0)
        check.range("anneal_steps", 0, 10_000_000_000)
        check.range("reference_max_sec", 0.0, 60.0)
        check.range("reference_period_sec", 0.01, 10.0)

    @property
    def enabled(self) -> bool:
        return self.reference_share_start > 0 or self.reference_share_end > 0

    def share_at(self, steps: int) -> float:
        """The reference-start share after ``steps`` agent steps."""
        if self.anneal_steps <= 0:
            return self.reference_share_start
        s = min(max(steps / self.anneal_steps, 0.0), 1.0)
        return self.reference_share_start + s * (self.reference_share_end - self.reference_share_start)


@dataclass
class OneLegResidualConfig:
    """The residual env (``make_g1_one_leg_residual_env``): the QP balances, the agent adds to its torques."""

    enabled: bool = False
    """Build the residual env instead of the thesis's velocity-command env."""
    torque_fraction: float = 0.1
    """Residual torque of |action| = 1, as a fraction of each action joint's effort limit [-]."""

    def validate(self, check: Check) -> None:
        check.range("torque_fraction", 0.0, 1.0)


@dataclass
class G1OneLegTaskEnvConfig:
    """Env timing around the one-leg diagram."""

    plant_steps_per_agent_step: int = 5
    """Plant steps per agent step (the thesis: 5); the agent step is this times ``model.g1.time_step`` [s]."""
    episode_time_sec: float = 60.0
    """Episode length [s] -> truncated with reason "time_limit"."""
    model: G1OneLegEnvConfig = field(default_factory=G1OneLegEnvConfig)
    """The one-leg diagram: plant, action joints, observation, reward, pushes."""
    curriculum: OneLegCurriculumConfig = field(default_factory=OneLegCurriculumConfig)
    """Start states of training episodes (default: all standing, the thesis's task)."""
    qp: G1OneLegQpConfig = field(default_factory=G1OneLegQpConfig)
    """The model-based diagram: the trajectory the curriculum starts from, and the residual env's base."""
    residual: OneLegResidualConfig = field(default_factory=OneLegResidualConfig)
    """``--controller residual``: the agent adds torques to the QP's instead of commanding joint velocities."""

    def validate(self, check: Check) -> None:
        check.range("plant_steps_per_agent_step", 1, 1000)
        check.range("episode_time_sec", 0.01, 1e5)
        if self.residual.enabled and self.curriculum.enabled:
            check.fail("curriculum", "the residual env follows the QP's schedule from t = 0: set the curriculum's "
                       "shares to 0 with residual.enabled")
        if self.residual.enabled and self.qp.balance.support_foot == self.model.lift_foot:
            check.fail("model.lift_foot", "must be the foot the QP lifts (qp.balance.support_foot is the other)")

    @property
    def agent_step_sec(self) -> float:
        """Simulated seconds per agent step."""
        return self.plant_steps_per_agent_step * self.model.g1.time_step


class G1OneLegTask:
    """Reset and info hooks of one env.

    :param reference: the QP trajectory the curriculum starts from (None: every episode starts standing).
    :param curriculum: when to start from it.
    :param pd_gains: (kp, kd) of the plant's joint PD: a reference start sets the PD targets to
        q + (tau + kd v) / kp, so the PD torque equals the QP's torque at the start.
    """

    def __init__(self, handles: G1OneLegHandles, reference: QpReference | None = None,
                 curriculum: OneLegCurriculumConfig | None = None, pd_gains: tuple[float, float] = (1.0, 0.0)):
        self.handles = handles
        self.reference = reference
        self.curriculum = curriculum or OneLegCurriculumConfig()
        self.training_steps = 0
        """Agent steps of the training run so far (the curriculum's clock; ``set_training_steps``)."""
        self.last_start = "standing"
        """"standing" or "reference@<t>" (the last episode's start)."""
        self._kp, self._kd = pd_gains
        self._terms = handles.diagram.GetOutputPort("reward_terms")
        self._features = handles.diagram.GetOutputPort("features")
        plant = handles.plant
        joints = [plant.get_joint_actuator(i).joint() for i in plant.GetJointActuatorIndices()]
        self._iq = np.array([j.position_start() for j in joints])
        self._iv = np.array([j.velocity_start() for j in joints])

    def set_training_steps(self, steps: int) -> None:
        self.training_steps = int(steps)

    def reset(self, simulator, context, rng: np.random.Generator) -> None:
        self.handles.set_initial_state(context, rng)  # standing (draws the joint noise and push seeds)
        self.last_start = "standing"
        if self.reference is None or rng.uniform() >= self.curriculum.share_at(self.training_steps):
            return
        k = int(rng.integers(len(self.reference.times)))
        q, tau = self.reference.q[k], self.reference.tau[k]
        v = self.reference.v[k] if self.curriculum.reference_velocities else np.zeros_like(self.reference.v[k])
        plant = self.handles.plant
        pc = plant.GetMyMutableContextFromRoot(context)
        plant.SetPositions(pc, q)
        plant.SetVelocities(pc, v)
        q_d = q[self._iq] + (tau + self._kd * v[self._iv]) / self._kp
        command = self.handles.command
        command.set_targets(command.GetMyMutableContextFromRoot(context), q_d)
        self.last_start = f"reference@{self.reference.times[k]:.2f}"

    def info(self, diagram, context) -> dict:
        terms = self._terms.Eval(context)
        features = self._features.Eval(context)
        return {"reward_terms": {n: float(v) for n, v in zip(TERM_NAMES, terms)},
                "features": {n: float(v) for n, v in zip(FEATURE_NAMES, features)}, "start": self.last_start}


def make_env(config: G1OneLegTaskEnvConfig | None = None, *, meshcat=None, render_mode: str | None = None,
             **overrides) -> DrakeEnv:
    """Builds a G1 one-leg DrakeEnv. ``overrides`` replace G1OneLegTaskEnvConfig or G1OneLegEnvConfig fields by
    name (e.g. ``make_env(shoulders=True, episode_time_sec=5)``)."""
    config = config or G1OneLegTaskEnvConfig()
    config = replace_fields(config, overrides, nested="model")
    validate_config(config)
    if config.residual.enabled:
        handles = make_g1_one_leg_residual_env(config.qp, lift_foot=config.model.lift_foot,
                                               torque_fraction=config.residual.torque_fraction,
                                               observation=config.model.observation, meshcat=meshcat)
    else:
        handles = make_g1_one_leg_env(config.model, meshcat=meshcat)
    reference = None
    if config.curriculum.enabled:
        c = config.curriculum
        reference = record_qp_reference(config.qp, c.reference_max_sec, c.reference_period_sec)
    task = G1OneLegTask(handles, reference, config.curriculum, (config.model.g1.pd_kp, config.model.g1.pd_kd))
    n_obs = handles.observation.size
    env = DrakeEnv(
        handles.diagram,
        action_port="action",
        observation_port="observation",
        reward="reward",
        control_period_sec=config.agent_step_sec,
        episode_time_sec=config.episode_time_sec,
        termination=OneLegTermination(handles),
        reset_handler=task.reset,
        info_handler=task.info,
        observation_space=gym.spaces.Box(-1.0, 1.0, (n_obs,), np.float32),
        render_mode=render_mode,
        meshcat=handles.meshcat,
        visualizer=handles.visualizer,
        handles=handles,
        task=task,
    )
    env.set_training_steps = task.set_training_steps  # the curriculum's clock, for VecEnv.env_method
    return env


# --- CLI task: leglab train g1-one-leg ---------------------------------------------------------
def _default_train() -> TrainConfig:
    """SAC with the thesis's defaults (its table 4.1: learning rate 3e-4, gamma 0.99, batch 256, [256, 256];
    the rest SB3's SAC defaults: 1 M replay buffer, one gradient step per env step)."""
    return TrainConfig(algo="sac", total_steps=1_000_000, out="runs/g1_one_leg", eval_every=25_000, eval_episodes=3,
                       checkpoint_every=10_000, learning_rate=3e-4, gamma=0.99, batch_size=256, net_arch=[256, 256],
                       buffer_size=1_000_000, learning_starts=100)


@dataclass
class OneLegSacConfig:
    """SAC settings beyond ``train`` (defaults: SB3's, as the thesis used them)."""

    ent_coef_init: float = 1.0
    """Initial value of the automatically tuned entropy coefficient (``train.ent_coef`` unset) [-]."""
    use_sde: bool = False
    """Generalized state-dependent exploration (SB3 ``use_sde``): noise from a state-dependent linear map,
    resampled every rollout, instead of independent noise every step."""
    log_std_init: float = -3.0
    """Initial log std: of the gSDE noise weights (``use_sde``; SB3's default -3), or of the actions with
    ``zero_initial_action`` and no gSDE."""
    target_entropy: float | None = None
    """Target entropy of the entropy tuning [nats]; None: SB3's -(action dimensions)."""
    zero_initial_action: bool = False
    """Start from the zero action (the residual env's QP alone): the actor's mean layer is zeroed and, without gSDE,
    its log-std layer outputs ``log_std_init`` everywhere; SB3's own initialisation gives a std of about 1, which
    tips the QP over within 2 s. For the residual env (``env.residual.enabled``)."""
    critic_warmup_steps: int = 0
    """Agent steps during which the actor and the entropy coefficient stay as initialised while the critic learns:
    with Adam every actor weight moves by about the learning rate per update whatever the gradient's size, so an
    actor that follows an untrained critic walks away from the zero action within a few dozen updates; and an
    entropy coefficient tuned against a frozen actor only grows (4.5x in 5000 steps, measured)."""
    actor_lr_scale: float = 1.0
    """The actor's learning rate as a multiple of ``train.learning_rate`` (SB3 gives every optimizer the same
    rate): below 1, the actor follows the critic more slowly than the critic learns."""

    def validate(self, check: Check) -> None:
        check.range("critic_warmup_steps", 0, 10**9)
        check.range("actor_lr_scale", 1e-6, 1.0)
        check.range("ent_coef_init", 1e-8, 100.0)
        check.range("log_std_init", -20.0, 2.0)
        check.range("target_entropy", -1000.0, 1000.0)


@dataclass
class G1OneLegTaskConfig:
    """What ``--config`` / ``--set`` address for ``leglab train|eval g1-one-leg``."""

    train: TrainConfig = field(default_factory=_default_train)
    """Training run (see leglab.training.sb3_runner.TrainConfig)."""
    env: G1OneLegTaskEnvConfig = field(default_factory=G1OneLegTaskEnvConfig)
    """Environment and reward (``env.curriculum``: the training episodes' start states)."""
    sac: OneLegSacConfig = field(default_factory=OneLegSacConfig)
    """SAC exploration settings."""


def sac_model_factory(sac: OneLegSacConfig):
    """``sb3_runner.ModelFactory`` for SAC with ``sac``'s exploration settings (other algorithms: the default)."""

    def make(config: TrainConfig, venv, tensorboard_log):
        if config.algo != "sac":
            return sb3_runner.make_model(config, venv, tensorboard_log)
        from stable_baselines3 import SAC

        ent = float(config.ent_coef) if config.ent_coef is not None else f"auto_{sac.ent_coef_init!r}"
        policy_kwargs: dict = dict(net_arch=[int(n) for n in config.net_arch])
        if sac.use_sde:
            policy_kwargs["log_std_init"] = sac.log_std_init
        if sb3_runner.optimizer_kwargs(config) is not None:
            policy_kwargs["optimizer_kwargs"] = sb3_runner.optimizer_kwargs(config)
        model = SAC("MlpPolicy", venv, learning_rate=config.learning_rate, gamma=config.gamma, seed=config.seed,
                    tensorboard_log=tensorboard_log, verbose=0, device="cpu", buffer_size=config.buffer_size,
                    learning_starts=config.learning_starts, batch_size=config.batch_size,
                    train_freq=config.train_freq, gradient_steps=config.gradient_steps, ent_coef=ent,
                    use_sde=sac.use_sde, policy_kwargs=policy_kwargs,
                    target_entropy="auto" if sac.target_entropy is None else float(sac.target_entropy))
        if sac.zero_initial_action:
            zero_initial_action(model.actor, sac.log_std_init)
        return model

    return make


def zero_initial_action(actor, log_std_init: float) -> None:
    """Makes an SB3 SAC actor output the zero action (mean layer zeroed) with std exp(log_std_init) (the log-std
    layer's weights zeroed and its bias set; with gSDE the noise keeps its own parameters)."""
    import torch

    # with gSDE SB3's mean is Sequential(Linear, Hardtanh): zero its last linear layer
    mean_layer = [m for m in actor.mu.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        mean_layer.weight.zero_()
        mean_layer.bias.zero_()
        if isinstance(actor.log_std, torch.nn.Linear):
            actor.log_std.weight.zero_()
            actor.log_std.bias.fill_(float(log_std_init))


def reward_term_logger():
    """An SB3 callback that logs each reward term (``reward/<term>``, mean per step), the features
    (``one_leg/<feature>``) and episode end reasons (``ends/<reason>``) to TensorBoard."""
    from stable_baselines3.common.callbacks import BaseCallback

    class RewardTermLogger(BaseCallback):
        def _on_training_start(self) -> None:
            self._next_clock = 0

        def _on_step(self) -> bool:
            if self.num_timesteps >= self._next_clock:  # the curriculum's clock (a resumed run continues it)
                self.training_env.env_method("set_training_steps", self.num_timesteps)
                self._next_clock = self.num_timesteps + CURRICULUM_CLOCK_STEPS
            for info in self.locals.get("infos", ()):
                for name, value in info.get("reward_terms", {}).items():
                    self.logger.record_mean(f"reward/{name}", value)
                for name, value in info.get("features", {}).items():
                    self.logger.record_mean(f"one_leg/{name}", value)
                reason = info.get("reason", "")
                if reason:  # the episode ended: the share of each end reason, and its length
                    for name in END_REASONS:
                        self.logger.record_mean(f"ends/{name}", float(reason == name))
                    self.logger.record_mean("one_leg/episode_time_sec", float(info.get("time", 0.0)))
                    standing = str(info.get("start", "standing")) == "standing"
                    self.logger.record_mean(f"one_leg/episode_time_sec_{'standing' if standing else 'reference'}",
                                            float(info.get("time", 0.0)))
            return True

    return RewardTermLogger()


def actor_schedule(warmup_steps: int, lr_scale: float = 1.0):
    """An SB3 callback for SAC: the actor's parameters frozen and a tuned entropy coefficient held at its value
    until ``warmup_steps`` agent steps (`OneLegSacConfig.critic_warmup_steps`; a resumed run past them trains both
    at once), and the actor's learning rate ``lr_scale`` times the schedule's (`OneLegSacConfig.actor_lr_scale`:
    its optimizer's step runs with the rate scaled, since SB3 resets every optimizer's rate before each update)."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    class ActorSchedule(BaseCallback):
        def _set_actor_trainable(self, trainable: bool) -> None:
            for parameter in self.model.actor.parameters():
                parameter.requires_grad_(trainable)

        def _on_training_start(self) -> None:
            self._frozen = self.num_timesteps < warmup_steps
            self._set_actor_trainable(not self._frozen)
            log_ent_coef = getattr(self.model, "log_ent_coef", None)
            self._log_ent_coef = None if log_ent_coef is None else float(log_ent_coef.detach())
            if lr_scale != 1.0:
                optimizer = self.model.actor.optimizer
                step = optimizer.step

                def scaled_step(*args, **kwargs):
                    for group in optimizer.param_groups:
                        group["lr"] *= lr_scale
                    try:
                        return step(*args, **kwargs)
                    finally:
                        for group in optimizer.param_groups:
                            group["lr"] /= lr_scale

                optimizer.step = scaled_step

        def _on_step(self) -> bool:
            if not self._frozen:
                return True
            if self._log_ent_coef is not None:  # undo the last update (SB3 steps it before the actor's)
                with torch.no_grad():
                    self.model.log_ent_coef.fill_(self._log_ent_coef)
            if self.num_timesteps >= warmup_steps:
                self._frozen = False
                self._set_actor_trainable(True)
            return True

    return ActorSchedule()


def add_train_arguments(parser) -> None:
    sb3_runner.add_train_arguments(parser, default_out="runs/g1_one_leg")


def train(args) -> int:
    config = sb3_runner.load_task_config(G1OneLegTaskConfig, args)
    # Periodic evaluations start standing, as ``leglab eval`` does: the task, not the curriculum.
    eval_env = dataclasses.replace(config.env, curriculum=OneLegCurriculumConfig())
    callbacks = [reward_term_logger()]
    if config.train.algo == "sac":  # the sac.* keys
        callbacks.append(actor_schedule(config.sac.critic_warmup_steps, config.sac.actor_lr_scale))
    final = sb3_runner.train(config.train, ENV_ID, env_kwargs={"config": config.env}, resume=args.resume,
                             task_config=config, eval_env_kwargs={"config": eval_env},
                             model_factory=sac_model_factory(config.sac), callbacks=callbacks)
    print(f"saved {final}")
    return 0
