"""``leglab train|eval ant``: PPO/TD3/SAC on leglab/AntSensors-v0 with the settings of the paper's Table 3.

    leglab train ant --algo ppo --set env.sensors=v4 --set env.randomize=true --steps 300000
    leglab eval ant --policy runs/ant/final.zip --episodes 5 --seed 0
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import numpy as np

from leglab.config import resolve_config
from leglab.errors import UsageError
from leglab.training import rllib_runner, sb3_runner
from leglab.training.drake_env import DrakeEnv
from leglab.training.sb3_runner import TrainConfig, positive_int
from leglab.training.tasks.ant_sensors import ENV_ID, AntEnvConfig, make_env


ALGO_SETTINGS = {
    "ppo": dict(net_arch=[64, 64], learning_rate=3e-4, n_steps=2048, batch_size=64, n_epochs=10, gamma=0.99),
    "td3": dict(net_arch=[256, 256], learning_rate=1e-3, batch_size=100, action_noise=0.1, gamma=0.99,
                buffer_size=1_000_000, learning_starts=100, train_freq=1000, gradient_steps=1000),
    "sac": dict(net_arch=[256, 256], learning_rate=3e-4, batch_size=256, gamma=0.99, buffer_size=1_000_000,
                learning_starts=100, train_freq=1000, gradient_steps=1000),
}
"""The paper's Table 3 (SB3 defaults otherwise). TD3 and SAC update "at the end of each episode": every 1000 env
steps (one full episode), 1000 gradient steps; policy delay 2, tau 0.005, PPO clip 0.2 and GAE 0.95 are SB3's
defaults."""


def train_config(algo: str, **changes) -> TrainConfig:
    """TrainConfig for ``algo`` with the paper's Table 3 settings (then ``changes``)."""
    if algo not in ALGO_SETTINGS:
        raise UsageError(f"algo={algo!r} is not known; allowed: {', '.join(ALGO_SETTINGS)}")
    settings = dict(ALGO_SETTINGS[algo])
    steps = changes.get("total_steps", 300_000)
    if "buffer_size" in settings:
        settings["buffer_size"] = min(settings["buffer_size"], max(int(steps), 1000))  # no larger than the run
    settings.update(algo=algo, total_steps=steps, eval_every=25_000, eval_episodes=2, checkpoint_every=25_000,
                    out="runs/ant")
    settings.update(changes)
    return TrainConfig(**settings)


@dataclass
class AntTaskConfig:
    """What ``--config`` / ``--set`` address for ``leglab train|eval ant``."""

    train: TrainConfig = field(default_factory=lambda: train_config("ppo"))
    """Training run (see leglab.training.sb3_runner.TrainConfig); ``--algo`` picks Table 3's settings."""
    env: AntEnvConfig = field(default_factory=AntEnvConfig)
    """The environment."""


def add_train_arguments(parser) -> None:
    sb3_runner.add_train_arguments(parser, default_out="runs/ant")


def train(args) -> int:
    if getattr(args, "resume", False):
        config = sb3_runner.load_task_config(AntTaskConfig, args)  # the run's saved config is the base
    else:
        # Table 3's settings of the algorithm the command line picks are the base; flags and --set go on top.
        probe = resolve_config(AntTaskConfig, argparse.Namespace(**{**vars(args), "print_config": False}))
        base = train_config(probe.train.algo, total_steps=probe.train.total_steps)  # replay buffer <= the run
        config = resolve_config(AntTaskConfig, args, base=AntTaskConfig(train=base))
    final = sb3_runner.train(config.train, ENV_ID, env_kwargs={"config": config.env}, resume=args.resume,
                             task_config=config)
    print(f"saved {final}")
    return 0


def add_eval_arguments(parser) -> None:
    parser.add_argument("--policy", metavar="PATH", help="SB3 zip of a leglab/AntSensors-v0 run (required)")
    parser.add_argument("--episodes", type=positive_int, default=5, help="episodes of 1000 steps (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="episode i is reset with seed + i")


def evaluate(args) -> int:
    import torch

    torch.set_num_threads(1)
    env_config = resolve_config(AntTaskConfig, args).env
    if not args.policy:
        raise UsageError("leglab eval ant needs --policy PATH (an SB3 zip of a leglab/AntSensors-v0 run); "
                         "none ships: train one with `leglab train ant`")
    env = make_env(env_config)
    if rllib_runner.is_rllib_checkpoint(args.policy):  # a `leglab train ant --backend rllib` run
        model = rllib_runner.load_policy_fn(args.policy, observation_space=env.observation_space,
                                            action_space=env.action_space)
    else:
        model = sb3_runner.load_model(args.policy, observation_space=env.observation_space,
                                      action_space=env.action_space)
    metrics = gait_metrics(model, env, args.episodes, seed=args.seed)
    print(f"{ENV_ID} sensors={env_config.sensors} randomize={env_config.randomize} {args.policy}")
    print("  ".join(f"{k} {v:.5f}" for k, v in metrics.items() if isinstance(v, float)))
    return 0


def gait_metrics(policy, env: DrakeEnv, episodes: int, seed: int = 0) -> dict:
    """The paper's Section 4.7 metrics of a deterministic policy, averaged over ``episodes`` (seed + i):
    mean and variance of v_x and of v_y over each episode's steps [m/s, (m/s)^2], quaternion RMSD
    (sqrt of the mean over steps and the 4 components of (q - q_target)^2), return, length, flips."""
    per = {k: [] for k in ("vx", "vx_var", "vy", "vy_var", "quaternion_rmsd", "return", "length")}
    flips = 0
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        vx, vy, dev, total = [], [], [], 0.0
        while True:
            action = policy.predict(obs, deterministic=True)[0] if hasattr(policy, "predict") else policy(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            vx.append(info["vx"])
            vy.append(info["vy"])
            dev.append(info["quaternion_sq_dev"])
            total += reward
            if terminated or truncated:
                flips += info["reason"] == "flip"
                break
        per["vx"].append(np.mean(vx))
        per["vx_var"].append(np.var(vx))
        per["vy"].append(np.mean(vy))
        per["vy_var"].append(np.var(vy))
        per["quaternion_rmsd"].append(float(np.sqrt(np.mean(dev))))
        per["return"].append(total)
        per["length"].append(len(vx))
    out = {k: float(np.mean(v)) for k, v in per.items()}
    out["episodes"] = episodes
    out["flips"] = flips
    return out
