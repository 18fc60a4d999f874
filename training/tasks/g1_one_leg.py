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

    leglab train g1-one-leg --out runs/g1_one_leg            # SAC with the thesis's defaults (table 4.1)
    leglab train g1-one-leg --out runs/g1_one_leg --resume
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from leglab.config import Check, validate_config
from leglab.diagrams.g1_one_leg import (TERM_NAMES, G1OneLegEnvConfig, G1OneLegHandles, OneLegTermination,
                                        make_g1_one_leg_env)
from leglab.systems.estimators.one_leg_balance_features import FEATURE_NAMES
from leglab.training import sb3_runner
from leglab.training.drake_env import DrakeEnv
from leglab.training.policies import shipped_policy_dir
from leglab.training.sb3_runner import TrainConfig

ENV_ID = "leglab/G1OneLeg-v0"
POLICY_DIR = shipped_policy_dir("g1_one_leg")
END_REASONS = ("fall", "support_lift", "time_limit", "sim_failure")
"""How an episode ends (``info["reason"]``)."""


@dataclass
class G1OneLegTaskEnvConfig:
    """Env timing around the one-leg diagram."""

    plant_steps_per_agent_step: int = 5
    """Plant steps per agent step (the thesis: 5); the agent step is this times ``model.g1.time_step`` [s]."""
    episode_time_sec: float = 60.0
    """Episode length [s] -> truncated with reason "time_limit"."""
    model: G1OneLegEnvConfig = field(default_factory=G1OneLegEnvConfig)
    """The one-leg diagram: plant, action joints, observation, reward, pushes."""

    def validate(self, check: Check) -> None:
        check.range("plant_steps_per_agent_step", 1, 1000)
        check.range("episode_time_sec", 0.01, 1e5)

    @property
    def agent_step_sec(self) -> float:
        """Simulated seconds per agent step."""
        return self.plant_steps_per_agent_step * self.model.g1.time_step


class G1OneLegTask:
    """Reset and info hooks of one env."""

    def __init__(self, handles: G1OneLegHandles):
        self.handles = handles
        self._terms = handles.diagram.GetOutputPort("reward_terms")
        self._features = handles.diagram.GetOutputPort("features")

    def reset(self, simulator, context, rng: np.random.Generator) -> None:
        self.handles.set_initial_state(context, rng)

    def info(self, diagram, context) -> dict:
        terms = self._terms.Eval(context)
        features = self._features.Eval(context)
        return {"reward_terms": {n: float(v) for n, v in zip(TERM_NAMES, terms)},
                "features": {n: float(v) for n, v in zip(FEATURE_NAMES, features)}}


def make_env(config: G1OneLegTaskEnvConfig | None = None, *, meshcat=None, render_mode: str | None = None,
             **overrides) -> DrakeEnv:
    """Builds a G1 one-leg DrakeEnv. ``overrides`` replace G1OneLegTaskEnvConfig or G1OneLegEnvConfig fields by
    name (e.g. ``make_env(shoulders=True, episode_time_sec=5)``)."""
    config = config or G1OneLegTaskEnvConfig()
    env_fields = {f.name for f in dataclasses.fields(G1OneLegTaskEnvConfig)}
    model_fields = {f.name for f in dataclasses.fields(G1OneLegEnvConfig)}
    unknown = set(overrides) - env_fields - model_fields
    if unknown:
        raise TypeError(f"make_env: unknown keyword(s) {sorted(unknown)}; allowed: {sorted(env_fields | model_fields)}")
    model = dataclasses.replace(config.model, **{k: v for k, v in overrides.items() if k in model_fields})
    config = dataclasses.replace(config, model=model, **{k: v for k, v in overrides.items() if k in env_fields})
    validate_config(config)
    handles = make_g1_one_leg_env(config.model, meshcat=meshcat)
    task = G1OneLegTask(handles)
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
    )
    env.handles = handles  # for runs and plots (features, plant state)
    return env


# --- CLI task: leglab train g1-one-leg ---------------------------------------------------------
def _default_train() -> TrainConfig:
    """SAC with the thesis's defaults (its table 4.1: learning rate 3e-4, gamma 0.99, batch 256, [256, 256];
    the rest SB3's SAC defaults: 1 M replay buffer, one gradient step per env step)."""
    return TrainConfig(algo="sac", total_steps=1_000_000, out="runs/g1_one_leg", eval_every=25_000, eval_episodes=3,
                       checkpoint_every=10_000, learning_rate=3e-4, gamma=0.99, batch_size=256, net_arch=[256, 256],
                       buffer_size=1_000_000, learning_starts=100)


@dataclass
class G1OneLegTaskConfig:
    """What ``--config`` / ``--set`` address for ``leglab train|eval g1-one-leg``."""

    train: TrainConfig = field(default_factory=_default_train)
    """Training run (see leglab.training.sb3_runner.TrainConfig)."""
    env: G1OneLegTaskEnvConfig = field(default_factory=G1OneLegTaskEnvConfig)
    """Environment and reward."""


def reward_term_logger():
    """An SB3 callback that logs each reward term (``reward/<term>``, mean per step), the features
    (``one_leg/<feature>``) and episode end reasons (``ends/<reason>``) to TensorBoard."""
    from stable_baselines3.common.callbacks import BaseCallback

    class RewardTermLogger(BaseCallback):
        def _on_step(self) -> bool:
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
            return True

    return RewardTermLogger()


def add_train_arguments(parser) -> None:
    sb3_runner.add_train_arguments(parser, default_out="runs/g1_one_leg")


def train(args) -> int:
    config = sb3_runner.load_task_config(G1OneLegTaskConfig, args)
    final = sb3_runner.train(config.train, ENV_ID, env_kwargs={"config": config.env}, resume=args.resume,
                             task_config=config, callbacks=[reward_term_logger()])
    print(f"saved {final}")
    return 0
