"""`leglab bench sb3`: the cost of one SB3 gradient step on this machine, default Adam against torch's fused Adam
(``train.fused_optimizer``), for SAC and TD3 with the Ant study's Table 3 settings ([256, 256], batch 256 and 100)
and PPO's [64, 64] update.

Off-policy: process CPU time of ``model.train(gradient_steps=K)`` on a filled replay buffer; PPO: of one
``model.train()`` (10 epochs over a 2048-step rollout, minibatch 64), divided by its minibatch steps. The spaces
are those of the Ant's v2 configuration (20 observations, 8 actions); no simulation runs, so only the learner is
timed. One torch thread, as every training process here. The variants run interleaved and repeated (median).
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from leglab.bench import BenchResult
from leglab.training.sb3_runner import TrainConfig, fused_adam_available, make_model

OBSERVATIONS, ACTIONS = 20, 8
"""The Ant's v2 observation (quaternion, 8 joint angles, 8 joint rates) and its 8 targets."""

SETTINGS = {
    "sac": dict(net_arch=[256, 256], learning_rate=3e-4, batch_size=256, buffer_size=20_000, learning_starts=0),
    "td3": dict(net_arch=[256, 256], learning_rate=1e-3, batch_size=100, buffer_size=20_000, learning_starts=0),
    "ppo": dict(net_arch=[64, 64], learning_rate=3e-4, n_steps=2048, batch_size=64, n_epochs=10),
}
"""Table 3 of the Ant study (examples/ant.py ALGO_SETTINGS), with a small buffer."""


class _RandomEnv(gym.Env):
    """Random observations and zero rewards in the Ant's v2 spaces: fills buffers and rollouts at no cost."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (OBSERVATIONS,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (ACTIONS,), np.float32)

    def __init__(self):
        self._rng = np.random.default_rng(0)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._rng.uniform(-1, 1, OBSERVATIONS).astype(np.float32), {}

    def step(self, action):
        return self._rng.uniform(-1, 1, OBSERVATIONS).astype(np.float32), 0.0, False, False, {}


def gradient_step_cpu(algo: str, fused: bool, steps: int) -> float:
    """Process CPU seconds per gradient step (PPO: per minibatch step of one update)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    config = TrainConfig(algo=algo, fused_optimizer=fused, seed=0, **SETTINGS[algo])
    model = make_model(config, DummyVecEnv([_RandomEnv]), None)
    if algo == "ppo":
        model.learn(config.n_steps)  # one rollout and one update (warm-up)
        c0 = time.process_time()
        model.train()
        return (time.process_time() - c0) / (config.n_epochs * config.n_steps // config.batch_size)
    model.learn(max(config.batch_size, 300))
    model.train(gradient_steps=20, batch_size=config.batch_size)  # warm-up
    c0 = time.process_time()
    model.train(gradient_steps=steps, batch_size=config.batch_size)
    return (time.process_time() - c0) / steps


def bench(quick: bool = False) -> list[BenchResult]:
    """Default vs fused Adam per algorithm: ms of CPU per gradient step and the ratio."""
    import torch

    torch.set_num_threads(1)
    steps, repeats = (30, 1) if quick else (300, 3)
    variants = [False, True] if fused_adam_available() else [False]
    times: dict[tuple[str, bool], list[float]] = {(a, f): [] for a in SETTINGS for f in variants}
    for _ in range(repeats):  # interleaved: a shared machine's load changes over minutes
        for algo in SETTINGS:
            for fused in variants:
                times[(algo, fused)].append(gradient_step_cpu(algo, fused, steps))
    out = []
    for algo, settings in SETTINGS.items():
        base = float(np.median(times[(algo, False)]))
        note = (f"net {settings['net_arch']}, batch {settings['batch_size']}, process CPU time, median of {repeats}"
                + ("" if algo != "ppo" else "; per minibatch step of one 10-epoch update"))
        out.append(BenchResult(f"{algo} gradient step, default Adam", 1e3 * base, "ms", note=note))
        if True in variants:
            fused = float(np.median(times[(algo, True)]))
            out.append(BenchResult(f"{algo} gradient step, fused Adam", 1e3 * fused, "ms", ratio=base / fused,
                                   baseline=f"{algo} gradient step, default Adam",
                                   note="train.fused_optimizer=true"))
        else:
            out.append(BenchResult(f"{algo} gradient step, fused Adam", float("nan"), "ms",
                                   note=f"not measured: torch {torch.__version__} has no fused CPU Adam (>= 2.4)"))
    return out
