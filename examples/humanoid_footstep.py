r"""``leglab train|eval humanoid-footstep``: PPO on leglab/HumanoidFootstep-v0 and its evaluation tables.

Training goes through the shared SB3 runner (vector envs, checkpoints, resume) with this task's policy
(Gaussian or the hybrid Gaussian-Bernoulli one) and a curriculum logger. Evaluation runs IS-MPC alone and the
agent on the same seeds per condition (``forces``, ``slope``, ``both``) and prints success with 95 % Wilson
intervals, failure causes, plan distance and velocity error; ``--plots`` writes the IS-MPC report's figures.

CLI::

    leglab train humanoid-footstep --approach 3 --envs 2 --steps 20000 --out runs/footstep_a3
    leglab eval humanoid-footstep --policy runs/footstep_a3/final.zip --episodes 50 --seed 1000
"""

from __future__ import annotations

import dataclasses
import math
import os
import pickle
import sys
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO

from leglab.config import Check, add_config_flag, config_yaml, load_config, resolve_config
from leglab.diagrams.humanoid_footstep import PLANS
from leglab.errors import ConfigError, UsageError, check_choice, check_output_dir, check_range
from leglab.examples.footstep_learning_curve import compare_curves, evaluate_curve, parse_compare
from leglab.examples import footstep_battery, push_battery
from leglab.examples.stats import wilson_interval
from leglab.systems.disturbances import external_force_source as efs
from leglab.systems.disturbances._common import step_rng
from leglab.systems.policies.footstep_observation import E_L
from leglab.training import checkpoints, imitation, rllib_runner, sb3_runner
from leglab.training.policies.hybrid_policy import HybridActorCriticPolicy
from leglab.training.sb3_runner import MAX_SEED, TrainConfig, positive_int
from leglab.training.tasks.humanoid_footstep import (ENV_ID, FAILURE_REASONS, POLICY_DIR, HumanoidFootstepEnv,
                                                     HumanoidFootstepEnvConfig, make_env)


# --- training ---------------------------------------------------------------------------------------
def _default_train() -> TrainConfig:
    return TrainConfig(algo="ppo", total_steps=20_000, envs=max(1, min(16, os.cpu_count() or 1)),
                       out="runs/humanoid_footstep", eval_every=0, checkpoint_every=2_000, learning_rate=3e-4,
                       gamma=0.99, net_arch=[64, 64], n_steps=256, batch_size=64, n_epochs=10, ent_coef=0.0,
                       normalize_observations=True, normalize_rewards=True)


@dataclass
class ImitationConfig:
    """Warm start of the PPO policy by imitation of the footstep expert before training (``episodes`` > 0): DART
    rollouts of the expert (``env.expert``, the shadow adaptive IS-MPC's next footstep as the action) with noise on
    the executed action, at curriculum level ``curriculum_level``, then the policy's mean fit to the expert's actions
    (`leglab.training.imitation`). Not repeated on ``--resume``."""

    episodes: int = 0
    """Expert rollouts (0: no imitation), one plan of ``env.plans`` per episode as in training."""
    noise_std: float = 0.3
    """Std of the Gaussian noise on the executed action, normalized action units."""
    curriculum_level: int = 100
    """Curriculum level of the rollouts (``env.curriculum.max_level``, 100 by default: the full push and slope
    ranges)."""
    epochs: int = 30
    """Passes over the data of the mean-squared-error fit."""
    batch_size: int = 256
    learning_rate: float = 1e-3
    """Adam's step size of the fit."""
    seed: int = 0
    """Episode i of the rollouts resets with seed + i (and draws its noise from it); DAgger round r with
    seed + 10000 r + i."""
    dagger_rounds: int = 0
    """DAgger rounds after the expert's rollouts: the learner's rollouts (the expert acting instead with probability
    ``dagger_beta`` ** r per step in round r), labelled by the expert, added to the data, the fit repeated."""
    dagger_episodes: int = 40
    """Rollouts per DAgger round."""
    dagger_beta: float = 0.5
    """DAgger's mixture base (round r: the expert acts with probability dagger_beta ** r)."""
    resume_from: str = ""
    """A previous run's imitation/ folder to continue (model.zip, vecnormalize.pkl, imitation.csv; dataset.npz
    where it has one): its policy is the learner of the next DAgger round and keeps its observation statistics,
    its labelled steps (none from a folder without dataset.npz) are the data the new ones join, and the rounds
    are numbered on from its last one (their seeds too). ``episodes`` more expert rollouts come first when > 0."""
    act_window_sec: float = 1.0
    """Hybrid policy (``env.policy_type=hybrid``), s: the expert's act decision b is 1 from the start of each push or
    random force until this long after it, else 0 (in nominal walking and on slopes it walks IS-MPC's own plan);
    the act logit is fit to it (binary cross-entropy) beside the displacement."""
    act_loss_weight: float = 0.01
    """Hybrid policy: weight of the act decision's cross-entropy against the displacement's mean squared error."""
    refit: bool = False
    """With ``resume_from``: a fresh policy (this run's ``train.net_arch``) fit on the folder's data (its
    dataset.npz, required) and observation statistics in place of the folder's policy, before the DAgger rounds;
    imitation.csv then starts with that fit (numbered as the folder's last round)."""

    @property
    def enabled(self) -> bool:
        """Whether the run starts with the imitation warm start."""
        return self.episodes > 0 or bool(self.resume_from)

    def validate(self, check: Check) -> None:
        check.range("episodes", 0, 1_000_000)
        check.range("dagger_rounds", 0, 1000)
        check.range("dagger_episodes", 1, 1_000_000)
        check.range("dagger_beta", 0.0, 1.0)
        check.range("noise_std", 0.0, 10.0)
        check.range("curriculum_level", 0, 10_000)  # and at most env.curriculum.max_level (the task checks it)
        check.range("epochs", 1, 100_000)
        check.range("batch_size", 1, 1_000_000)
        check.range("learning_rate", 1e-8, 1.0)
        check.range("seed", 0, MAX_SEED)
        check.range("act_window_sec", 0.01, 100.0)
        check.range("act_loss_weight", 0.0, 1000.0)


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
    imitation: ImitationConfig = field(default_factory=ImitationConfig)
    """Warm start by imitation of the footstep expert (off by default)."""

    def validate(self, check: Check) -> None:
        check.range("log_std_init", -20.0, 5.0)
        check.range("act_logit_init", -50.0, 50.0)
        im = self.imitation

        def bad(field_name: str, value, why: str):  # a field of imitation, named with its dotted key and value
            key = check.key(f"imitation.{field_name}")
            raise ConfigError(key, f"{key}={value!r}: {why}")

        if im.curriculum_level > self.env.curriculum.max_level:
            bad("curriculum_level", im.curriculum_level,
                f"above env.curriculum.max_level={self.env.curriculum.max_level}")
        name, value = ("resume_from", im.resume_from) if im.resume_from else ("episodes", im.episodes)
        if im.enabled and self.env.learn_xi:
            bad(name, value, "imitation needs env.learn_xi=false (the expert's action is a displacement only)")
        if im.refit and not im.resume_from:
            bad("refit", im.refit, "needs imitation.resume_from (the folder whose data the fresh policy is fit on)")
        if im.enabled and self.train.init_from:
            bad(name, value, "imitation and train.init_from both set the initial policy: give one")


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
    add_config_flag(parser, "--model", choices=("g1", "lip"), example="lip", to_sets=lambda v: [f"env.model={v}"],
                    help="the walking model under IS-MPC: the full G1 or the reduced-order LIP "
                         "(leglab/HumanoidFootstepLip-v0; env.model)")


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
    if sb3_runner.optimizer_kwargs(t) is not None:
        kwargs["optimizer_kwargs"] = sb3_runner.optimizer_kwargs(t)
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
    folder = config.imitation.resume_from
    if folder and not resume:  # checked here, not in validate: a saved config.yaml names a folder of its machine
        missing = [f for f in IMITATION_RESUME_FILES if not os.path.isfile(os.path.join(folder, f))]
        if missing:
            raise ConfigError("imitation.resume_from", f"imitation.resume_from={folder!r}: not an imitation folder "
                                                       f"(no {', '.join(missing)} in it)")

    def model_factory(_t, venv, tb):
        model = make_ppo(config, venv, tb)
        if config.imitation.enabled:
            imitation_warm_start(config, model, venv)
        return model

    return sb3_runner.train(config.train, ENV_ID, env_kwargs={"config": config.env}, resume=resume,
                            task_config=config, success_reasons=("plan_finished",),
                            model_factory=model_factory,
                            callbacks=[_curriculum_callback()], extra_meta=extra,
                            custom_objects={"policy_class": HybridActorCriticPolicy}
                            if config.env.policy_type == "hybrid" else None)


IMITATION_DIR = "imitation"
"""Where a run keeps its imitation warm start (model.zip, vecnormalize.pkl, config.yaml, imitation.csv,
dataset.npz)."""
IMITATION_RESUME_FILES = ("model.zip", "vecnormalize.pkl", "imitation.csv")
"""What ``imitation.resume_from`` needs of a folder (dataset.npz is optional)."""


def imitation_warm_start(config: HumanoidFootstepTaskConfig, model, venv, log=print) -> str:
    """``config.imitation``: the expert's DART rollouts in one in-process env (``env.expert``, at the configured
    curriculum level), ``venv``'s observation statistics from them, the policy mean fit to the expert's actions, then
    the DAgger rounds (the learner's rollouts labelled by the expert, the fit repeated on all the data); with
    ``imitation.resume_from`` the data, policy and observation statistics of that folder first (see
    `ImitationConfig.resume_from`). The warm-started policy is saved in ``train.out``/imitation/ (an ordinary
    policy folder: ``leglab eval humanoid-footstep --policy .../imitation/model.zip``) with all its labelled steps
    (dataset.npz: observations, labels, round of each) before PPO starts. Returns that folder."""
    ic = config.imitation
    env = make_env(dataclasses.replace(config.env, expert=True))
    env.unwrapped.set_training_state({"curriculum": {"level": int(ic.curriculum_level), "points": 0}})
    expert = expert_policy(env, ic.act_window_sec)
    n_obs, n_act = env.observation_space.shape[0], env.action_space.shape[0]
    observations, labels = np.zeros((0, n_obs), np.float32), np.zeros((0, n_act), np.float32)
    rounds = np.zeros(0, np.int32)
    rows, first_round = [], 1
    if ic.resume_from:
        observations, labels, rounds, rows = _load_imitation(ic.resume_from, model, venv, n_obs, n_act, log,
                                                             weights=not ic.refit)
        first_round = int(max([r for r, *_ in rows], default=0)) + 1
        if ic.refit:  # this run's imitation.csv describes this network's fits only
            rows = []
    if ic.episodes > 0:
        o, a = imitation.collect_dart(env, expert, episodes=ic.episodes, noise_std=ic.noise_std, seed=ic.seed, log=log)
        if not ic.resume_from:
            imitation.set_observation_statistics(venv, o)
        observations, labels = np.concatenate([observations, o]), np.concatenate([labels, a])
        rounds = np.concatenate([rounds, np.zeros(o.shape[0], np.int32)])

    def fit(round_: int) -> list[float]:
        losses = imitation.fit_policy_mean(model.policy, venv.normalize_obs(observations), labels, epochs=ic.epochs,
                                           batch_size=ic.batch_size, learning_rate=ic.learning_rate,
                                           seed=ic.seed + round_, act_loss_weight=ic.act_loss_weight, log=log)
        rows.extend((round_, i + 1, v, observations.shape[0]) for i, v in enumerate(losses))
        return losses

    losses = fit(0) if ic.episodes > 0 else []
    if ic.refit:
        losses = fit(first_round - 1)

    def learner(obs):
        action, _ = model.predict(venv.normalize_obs(np.asarray(obs)[None]), deterministic=True)
        return action[0]

    for r in range(first_round, first_round + ic.dagger_rounds):
        o, a = imitation.collect_dart(env, expert, episodes=ic.dagger_episodes, noise_std=ic.noise_std,
                                      seed=ic.seed + 10000 * r, learner=learner, beta=ic.dagger_beta ** r, log=log)
        observations, labels = np.concatenate([observations, o]), np.concatenate([labels, a])
        rounds = np.concatenate([rounds, np.full(o.shape[0], r, np.int32)])
        log(f"imitation: DAgger round {r}/{first_round + ic.dagger_rounds - 1}: beta {ic.dagger_beta ** r:.3g}, "
            f"{o.shape[0]} new labelled steps, {observations.shape[0]} in all")
        losses = fit(r)
    env.close()
    folder = os.path.join(config.train.out, IMITATION_DIR)
    os.makedirs(folder, exist_ok=True)
    model.save(os.path.join(folder, "model.zip"))
    venv.save(os.path.join(folder, "vecnormalize.pkl"))
    with open(os.path.join(folder, "config.yaml"), "w") as f:
        f.write(config_yaml(config))
    with open(os.path.join(folder, "imitation.csv"), "w") as f:
        f.write("round,epoch,loss,samples\n" + "".join(f"{r},{e},{v:.6g},{n}\n" for r, e, v, n in rows))
    np.savez_compressed(os.path.join(folder, "dataset.npz"), observations=observations, labels=labels, rounds=rounds)
    fitted = f"last fit loss {losses[0]:.4g} -> {losses[-1]:.4g}" if losses else "no fit (no new data)"
    log(f"imitation: {observations.shape[0]} labelled agent steps, {fitted}, saved {folder}")
    return folder


def _load_imitation(folder: str, model, venv, n_obs: int, n_act: int, log, *, weights: bool = True
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple]]:
    """An imitation folder's policy into ``model`` (unless not ``weights``: then its dataset.npz is required), its
    observation statistics into ``venv``; returns its (observations, labels, rounds, imitation.csv rows), the data
    empty where it has no dataset.npz."""
    key = "imitation.resume_from"
    if weights:
        sb3_runner.load_weights(model, os.path.join(folder, "model.zip"), None, key=key)
    with open(os.path.join(folder, "vecnormalize.pkl"), "rb") as f:
        saved = pickle.load(f)
    venv.obs_rms = saved.obs_rms
    table = np.loadtxt(os.path.join(folder, "imitation.csv"), delimiter=",", skiprows=1, ndmin=2)
    rows = [(int(r), int(e), float(v), int(n)) for r, e, v, n in table]
    path = os.path.join(folder, "dataset.npz")
    if os.path.isfile(path):
        with np.load(path) as d:
            obs, labels, rounds = d["observations"], d["labels"], d["rounds"]
        if obs.shape[1:] != (n_obs,) or labels.shape[1:] != (n_act,):
            raise ConfigError(key, f"{key}={folder!r}: its dataset has {obs.shape[1]} observations and "
                                   f"{labels.shape[1]} actions, this env {n_obs} and {n_act}")
    elif not weights:
        raise ConfigError("imitation.refit", f"imitation.refit=True: {folder!r} has no dataset.npz to fit on")
    else:
        obs, labels, rounds = np.zeros((0, n_obs), np.float32), np.zeros((0, n_act), np.float32), np.zeros(0, np.int32)
    last = max((r for r, *_ in rows), default=0)
    log(f"imitation: resumed from {folder}: {obs.shape[0]} labelled steps, rounds up to {last}")
    return obs, labels, rounds, rows


# --- evaluation ---------------------------------------------------------------------------------
def add_eval_arguments(parser) -> None:
    parser.add_argument("--policy", metavar="PATH", default=os.path.join(POLICY_DIR, "approach3_xi09", "policy.zip"),
                        help="SB3 PPO zip (vecnormalize.pkl and env.yaml next to it are used when present)")
    parser.add_argument("--episodes", type=positive_int, default=50, help="episodes per condition (default 50)")
    parser.add_argument("--seed", type=int, default=1000, help="episode i of every condition uses seed + i")
    parser.add_argument("--plan", default="validation", help=f"plan: {', '.join(PLANS)} (default validation)")
    parser.add_argument("--conditions", default="forces,slope,both",
                        help="comma list of nominal, forces, slope, both, strong_pushes")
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
    parser.add_argument("--expert", action="store_true",
                        help="evaluate the footstep-imitation expert in place of --policy: the next footstep of a shadow "
                             "adaptive IS-MPC, through the agent's displacement channel (env.expert=true; the env "
                             "config then comes from --config/--set and the flags)")
    parser.add_argument("--curve", metavar="RUN",
                        help="evaluate every checkpoint of training run RUN (its checkpoints/ and kept/) in place of "
                             "--policy, on the env of RUN/config.yaml (then --config/--set, flags): learning_curve.csv "
                             "and .png into --report")
    parser.add_argument("--every", type=positive_int, default=1, help="with --curve: every N-th checkpoint (default 1)")
    parser.add_argument("--compare", metavar="CSV:LABEL[:WALL_OFFSET_S]", action="append",
                        help="draw these --curve learning_curve.csv files on one figure (the first of --conditions; "
                             "a run's wall axis shifted by its offset, s) into --report; repeatable")
    parser.add_argument("--report", metavar="DIR", help="with --curve or --compare: where the learning curve goes")
    parser.add_argument("--battery", action="store_true",
                        help="push battery in place of --conditions: the largest single 0.1 s torso push IS-MPC alone "
                             "and the agent recover from, per phase and direction (bisection), in N, N s and m/s")
    parser.add_argument("--battery-phases", default="ds,mid", help="battery phases: ds, early, mid, late (default "
                                                                  "ds,mid)")
    parser.add_argument("--battery-directions", default="lateral",
                        help="battery directions: all, lateral, sagittal, axes or comma-separated degrees (default "
                             "lateral)")
    parser.add_argument("--battery-step", type=positive_int, default=footstep_battery.BATTERY_STEP,
                        help=f"pushed step of the plan (default {footstep_battery.BATTERY_STEP})")
    parser.add_argument("--battery-max-force", type=float, default=200.0, help="bisection bound, N (default 200)")
    parser.add_argument("--battery-iterations", type=positive_int, default=6, help="bisection steps (default 6)")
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
    act_share: float = 0.0
    """Share of the agent steps in which the agent acts: p(act) >= 0.5 for a hybrid policy, else with the residual
    gate the energy observer's disturbance flag (what the gate passes on), else every step."""
    act_share_after_push: float = float("nan")
    """The same share over the agent decisions taken within `AFTER_PUSH_SEC` after the start of a push or random
    force (``decision_times``; NaN: none in the episode)."""
    trace: dict = field(default_factory=dict)
    step_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """End time of each agent step, s."""
    decision_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """When each agent step's acting was decided, s: its start (the observation the policy read) for a policy's
    own choice (p(act), or a Gaussian policy's every step), its end for the residual gate (the energy observer's
    flag, read there). What ``act_share_after_push`` and the p(act) plot count by: a step that starts before a
    push cannot answer it, however the push falls inside it."""
    acting: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    """Whether the agent acts in each agent step (the rule of ``act_share``)."""
    p_act: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """p(act) of each agent step for a hybrid policy (empty otherwise)."""
    onsets: tuple = ()
    """Start times of the episode's pushes and random forces, s."""


AFTER_PUSH_SEC = 0.3
"""The window after a disturbance's start in which the issue asks the agent to act (s)."""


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
    step_times, decision_times, acting, p_acts = [], [], [], []
    gated = env.unwrapped.config.residual_gate
    while True:
        t_obs = float(de.context.get_time())
        a = zero if act is None else act(obs)
        p = float(act_probability(obs)) if act_probability is not None and act is not None else None
        if p is not None:
            p_acts.append(p)
        if trace and p is not None:
            tr["p_act"].append(p)
        obs, r, term, trunc, info = env.step(a)
        step_times.append(float(info["time"]))
        by_flag = p is None and gated
        decision_times.append(step_times[-1] if by_flag else t_obs)
        acting.append(p >= 0.5 if p is not None else (info["disturbance_detected"] > 0.5 if gated else True))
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
    onsets = disturbance_onsets(pe.h.walking, de.context, float(info["time"]))
    if trace and forces is not None:
        tr["force_times"] = force_instants(forces, forces.GetMyContextFromRoot(de.context), float(info["time"]))
    t_k, t_d, acting = np.asarray(step_times), np.asarray(decision_times), np.asarray(acting, bool)
    after = np.zeros(t_d.size, bool)
    for s in onsets:
        after |= (t_d > s) & (t_d <= s + AFTER_PUSH_SEC)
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
                        float(acting.mean()) if acting.size else 0.0,
                        float(acting[after].mean()) if after.any() else float("nan"), tr if trace else {},
                        t_k, t_d, acting, np.asarray(p_acts), tuple(onsets))


def act_around_onsets(stats: list[EpisodeStats], before_sec: float = 0.5, after_sec: float = 1.5,
                      bin_sec: float = 0.05) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The agent's acting around the start of each disturbance, over episodes: (bin centres [s, time since the
    onset], share of the agent steps in the bin that act, mean p(act) in the bin (NaN without a hybrid policy),
    agent steps in the bin). An agent step decided at t (``EpisodeStats.decision_times``) counts for every onset s
    with t - s in the window."""
    edges = np.arange(-before_sec, after_sec + 1e-9, bin_sec)
    acts, ps, counts = np.zeros(edges.size - 1), np.zeros(edges.size - 1), np.zeros(edges.size - 1)
    for st in stats:
        has_p = st.p_act.size == st.decision_times.size and st.p_act.size > 0
        for s in st.onsets:
            rel = st.decision_times - s
            k = np.searchsorted(edges, rel, side="right") - 1
            ok = (k >= 0) & (k < edges.size - 1)
            np.add.at(counts, k[ok], 1.0)
            np.add.at(acts, k[ok], st.acting[ok].astype(float))
            np.add.at(ps, k[ok], st.p_act[ok] if has_p else np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        return 0.5 * (edges[:-1] + edges[1:]), acts / counts, ps / counts, counts


def write_act_plot(agent_stats: dict[str, list[EpisodeStats]], folder: str, label: str) -> str | None:
    """``footstep_act_around_pushes.png``: the agent's share of acting steps (and p(act) for a hybrid policy)
    against the time since a disturbance's start, one line per condition with disturbances; the nominal
    condition's share as a level when it was evaluated. None when no condition had a disturbance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = {c: act_around_onsets(st) for c, st in agent_stats.items() if any(s.onsets for s in st)}
    if not curves:
        return None
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for cond, (t, share, p, n) in curves.items():
        line, = ax.plot(t, share, label=f"{cond}: acting share ({int(sum(len(s.onsets) for s in agent_stats[cond]))} "
                                         f"onsets)")
        if np.any(np.isfinite(p)):
            ax.plot(t, p, "--", color=line.get_color(), label=f"{cond}: mean p(act)")
    if "nominal" in agent_stats:
        nominal = float(np.mean([s.act_share for s in agent_stats["nominal"]]))
        ax.axhline(nominal, color="k", ls=":", label=f"nominal walking: {100 * nominal:.1f} %")
    ax.axvspan(0.0, AFTER_PUSH_SEC, color="r", alpha=0.1, label=f"{AFTER_PUSH_SEC:g} s after the start")
    ax.axhline(0.2, color="gray", lw=0.6), ax.axhline(0.8, color="gray", lw=0.6)
    ax.set_xlabel("agent decision time since the start of a push or random force [s]"), ax.set_ylabel("share of agent steps")
    ax.set_ylim(-0.02, 1.02), ax.set_title(label, fontsize=9), ax.legend(fontsize=8)
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, "footstep_act_around_pushes.png")
    fig.tight_layout(), fig.savefig(path, dpi=100), plt.close(fig)
    return path


def disturbance_onsets(walking, context, t_end: float) -> list[float]:
    """Start times (s) of the scheduled pushes and random forces of a walking diagram up to t_end."""
    onsets = []
    if walking.pushes is not None:
        onsets += [p.start_sec for p in walking.pushes.pushes(walking.pushes.GetMyContextFromRoot(context))
                   if p.start_sec <= t_end and np.any(p.force_W)]
    if walking.random_forces is not None:
        onsets += force_instants(walking.random_forces, walking.random_forces.GetMyContextFromRoot(context), t_end)
    return sorted(onsets)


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


CONDITIONS = {"nominal": dict(random_forces=False, slope="none"),
              "forces": dict(random_forces=True, slope="none"), "slope": dict(random_forces=False, slope="range"),
              "both": dict(random_forces=True, slope="range"),
              "strong_pushes": dict(random_forces=False, slope="none", strong_pushes=True)}
"""Held-out conditions of ``eval humanoid-footstep --conditions``: nominal walking (no disturbance), the random-force
protocol, the slope range, both, and the random strong-push protocol (``env.strong_pushes``) on flat ground."""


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
    after = [s.act_share_after_push for s in stats if np.isfinite(s.act_share_after_push)]
    acts = (f"  acts in {100 * np.mean([s.act_share for s in stats]):.1f} % of agent steps"
            + (f", {100 * np.mean(after):.1f} % of its decisions within {AFTER_PUSH_SEC:g} s after a push" if after
               else ""))
    return (f"  {name:8s} success {k}/{n} = {100 * k / n:5.1f} % [95 % CI {100 * lo:.1f}-{100 * hi:.1f}]  "
            f"failures: {fails} ({early} before the first touchdown)  "
            f"plan distance {np.mean([s.plan_distance for s in stats]):.3f} m  "
            f"velocity error {np.mean([s.velocity_error for s in stats]):.3f} m/s" + (acts if name == "agent" else ""))


def _slope_range(text: str) -> list[float]:
    lo, hi = (float(v) for v in text.split(","))
    return [lo, hi]


def load_policy_task_config(policy_path: str) -> HumanoidFootstepTaskConfig | None:
    """The task config a policy was trained with (the config.yaml next to it, or its run's for a checkpoint), if
    any."""
    path = checkpoints.run_config_path(policy_path)
    return load_config(HumanoidFootstepTaskConfig, path) if path is not None else None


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
    expert = getattr(args, "expert", False)
    if constant and expert:
        raise UsageError("--constant-action and --expert: give one of them")
    compare = getattr(args, "compare", None)
    if compare:
        if not args.report:
            raise UsageError("--compare needs --report DIR (where the figure goes)")
        check_output_dir("--report", args.report)
        print(f"curve: {compare_curves([parse_compare(c) for c in compare], args.report, conditions[0])}")
        return 0
    curve = getattr(args, "curve", None)
    if curve:
        saved = load_policy_task_config(os.path.join(curve, "config.yaml"))
    else:
        saved = None if constant or expert else load_policy_task_config(args.policy)
    task = resolve_config(HumanoidFootstepTaskConfig, args, base=saved)
    base = task.env
    if curve:
        return evaluate_curve(args, base, conditions, condition_overrides=CONDITIONS, run_episode=run_episode,
                              load_policy=load_policy, init_from=saved.train.init_from if saved else "")
    act_for = None  # env -> act, for a policy that reads the env (the expert)
    if expert:
        if base.learn_xi:
            raise UsageError(f"--expert: env.learn_xi={base.learn_xi!r}; allowed: false (the expert's action is a "
                             f"displacement only)")
        base = dataclasses.replace(base, expert=True)
        window = task.imitation.act_window_sec
        model, act, act_for = None, None, lambda env: expert_policy(env, window)
        label = "expert (shadow adaptive IS-MPC through the displacement channel)"
        if base.policy_type == "hybrid":
            label += f", acting {window:g} s after each push or force"
    elif constant:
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
    if getattr(args, "battery", False):
        return _evaluate_battery(args, base, act, label, act_for)
    print(f"{ENV_ID} (model {base.model}) {label}: approach {base.approach}{' learned xi' if base.learn_xi else ''}, "
          f"policy {base.policy_type}, plan {args.plan}, {args.episodes} episodes per condition, "
          f"slope magnitudes uniform in {base.slope_range_deg} deg about x and y (random signs) where on")
    traces, agent_stats = {}, {}
    for cond in conditions:
        overrides = dict(CONDITIONS[cond])
        overrides["strong_pushes"] = dataclasses.replace(base.strong_pushes,
                                                         enabled=bool(overrides.pop("strong_pushes", False)))
        cfg = dataclasses.replace(base, plans=[args.plan], **overrides)
        env = make_env(cfg)
        if model is not None:
            sb3_runner.check_policy_spaces(args.policy, env.observation_space, env.action_space)
        res = {}
        for who, policy in (("IS-MPC", None), ("agent", act if act_for is None else act_for(env))):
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
        agent_stats[cond] = res["agent"]
    if args.plots:
        paths = write_plots(traces, args.plots)
        act_plot = write_act_plot(agent_stats, args.plots,
                                  f"{label}, seeds {args.seed}-{args.seed + args.episodes - 1}")
        for path in paths + ([act_plot] if act_plot else []):
            print(f"plot: {path}")
    return 0


def _evaluate_battery(args, base: HumanoidFootstepEnvConfig, act, label: str, act_for=None) -> int:
    """`footstep_battery` for IS-MPC alone and ``act`` (or ``act_for(env)``); prints the markdown table."""
    phases = push_battery.choice_list(args.battery_phases, tuple(push_battery.PHASES), "--battery-phases")
    directions = push_battery.parse_directions(args.battery_directions, "--battery-directions")
    check_range("--battery-max-force", args.battery_max_force, 1.0, 1000.0)
    env = make_env(dataclasses.replace(footstep_battery.battery_env_config(base), plans=[args.plan]))
    print(f"{ENV_ID} (model {base.model}) {label}: push battery, plan {args.plan}, step {args.battery_step}, seed "
          f"{args.seed}, one {footstep_battery.PUSH_DURATION:g} s push at the torso, bisection over "
          f"[0, {args.battery_max_force:g}] N in {args.battery_iterations} steps")
    results = footstep_battery.run_battery(env, {"IS-MPC": None, "agent": act if act_for is None else act_for(env)},
                                           plan=args.plan, seed=args.seed,
                                           step=args.battery_step, phases=phases, directions=directions,
                                           high=args.battery_max_force, iterations=args.battery_iterations)
    if base.model == "lip":
        mass = base.lip.plant.mass_kg
    else:
        plant = env.unwrapped.current.h.walking.plant
        mass = plant.CalcTotalMass(plant.GetMyContextFromRoot(env.unwrapped.current.env.context))
    print("\n".join(footstep_battery.battery_markdown(results, mass)))
    return 0


def expert_policy(env, act_window_sec: float | None = None):
    """obs -> the env's ``expert_action`` at its current state (``env.expert``): the shadow adaptive IS-MPC's next
    footstep as the agent's action (`leglab.systems.policies.expert_footstep_action`). In a hybrid env ([Delta, b])
    b is 1 from the start of each of the episode's pushes and random forces (`disturbance_onsets`, known to the env
    from its schedule and seed) until ``act_window_sec`` later, else 0."""
    hybrid = env.unwrapped.config.policy_type == "hybrid"
    if hybrid and act_window_sec is None:
        raise UsageError("expert_policy: a hybrid env needs act_window_sec (imitation.act_window_sec)")
    episode = {"env": None, "t": math.inf, "onsets": np.zeros(0)}

    def act(obs):
        pe = env.unwrapped.current
        a = pe.out("expert_action", pe.env.context).astype(np.float32)
        if not hybrid:
            return a
        t = pe.env.context.get_time()
        if pe is not episode["env"] or t < episode["t"]:  # a new episode: its disturbances are scheduled at reset
            end = pe.t_end + pe.config.extra_time_sec
            episode.update(env=pe, onsets=np.asarray(disturbance_onsets(pe.h.walking, pe.env.context, end)))
        episode["t"] = t
        s = episode["onsets"]
        b = float(np.any((t >= s - 1e-9) & (t < s + act_window_sec)))
        return np.append(a, np.float32(b)).astype(np.float32)

    return act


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
