"""`leglab bench go2`: agent steps/s of leglab/Go2Velocity-v0 (50 Hz agent), one env at the 5 ms and the 10 ms plant
step, two SubprocVecEnv workers, and SB3 PPO (asymmetric actor-critic) with its updates.

Actions are zero (the trotting prior walks alone), randomization and random commands are on, so falls and
resets are part of the figure as in training. "per core" divides by the process's CPU time (what one core does
without the other jobs of a shared machine); "wall" is elapsed time.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from pydrake.math import RigidTransform

from leglab.bench import BenchResult, vec_env_steps_per_sec
from leglab.training.sb3_runner import make_vec_env, normalized_vec_env
from leglab.examples.go2 import Go2TaskConfig, make_ppo
from leglab.models.terrain import TerrainSurface
from leglab.systems.quadruped.height_scan import HeightScanConfig
from leglab.training.tasks.go2 import ENV_ID, Go2EnvConfig, Go2TerrainConfig, make_env, terrain_boxes


def _config(time_step: float, prior: str = "tg"):
    config = Go2EnvConfig()
    config.locomotion.plant.time_step = time_step
    config.locomotion.prior = prior
    return config


def _single(steps: int, time_step: float, prior: str = "tg") -> tuple[float, float]:
    env = make_env(_config(time_step, prior))
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    for _ in range(10):
        env.step(zero)
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    while n < steps:
        _, _, term, trunc, _ = env.step(zero)
        n += 1
        if term or trunc:
            env.reset(seed=n)
    return n / (time.perf_counter() - t0), n / (time.process_time() - c0)


def _vector(steps: int, time_step: float, n_envs: int = 2) -> float:
    return vec_env_steps_per_sec(make_vec_env(ENV_ID, n_envs, 0, {"config": _config(time_step)}), steps)


def _ppo(steps: int, time_step: float, n_envs: int = 2) -> float:
    import torch

    torch.set_num_threads(1)
    config = Go2TaskConfig()
    config.env = _config(time_step)
    n_steps = max(steps // n_envs, 64)
    config.train = dataclasses.replace(config.train, envs=n_envs, n_steps=n_steps,
                                       batch_size=min(512, n_steps * n_envs))
    venv = normalized_vec_env(config.train, make_vec_env(ENV_ID, n_envs, 0, {"config": config.env}))
    try:
        model = make_ppo(config, venv, None)
        t0 = time.perf_counter()
        model.learn(2 * n_steps * n_envs)  # two rollouts, two updates
        return model.num_timesteps / (time.perf_counter() - t0)
    finally:
        venv.close()


def _terrain_heights(calls: int) -> float:
    """Median time of one TerrainSurface.heights call [s] for the critic's default grid among the obstacle field's
    boxes (the largest terrain), over 5 runs of ``calls`` calls."""
    surface = TerrainSurface(terrain_boxes(Go2TerrainConfig(kind="obstacles")))
    xy = HeightScanConfig().points_H() + [1.0, 0.0]  # the grid 1 m into the field
    surface.heights(xy, RigidTransform())
    runs = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(calls):
            surface.heights(xy, RigidTransform())
        runs.append((time.perf_counter() - t0) / calls)
    return float(np.median(runs))


def bench(quick: bool) -> list[BenchResult]:
    steps = 100 if quick else 500
    out = []
    wall5, core5 = _single(steps, 0.005)
    out.append(BenchResult("go2 env, 5 ms plant, prior: agent steps/s", wall5, "/s",
                           note=f"per core {core5:.0f}/s (CPU time); {steps} steps, "
                                f"real-time factor {wall5 * 0.02:.1f}"))
    wall10, core10 = _single(steps, 0.01)
    out.append(BenchResult("go2 env, 10 ms plant, prior: agent steps/s", wall10, "/s", ratio=wall10 / wall5,
                           baseline="5 ms", note=f"per core {core10:.0f}/s (CPU time)"))
    wall_n, core_n = _single(steps, 0.005, prior="none")
    out.append(BenchResult("go2 env, 5 ms plant, no prior: agent steps/s", wall_n, "/s", ratio=wall_n / wall5,
                           baseline="5 ms with prior", note=f"per core {core_n:.0f}/s (CPU time)"))
    vec = _vector(steps // 2, 0.01)
    out.append(BenchResult("go2 env, 10 ms, SubprocVecEnv x2: agent steps/s", vec, "/s", ratio=vec / wall10,
                           baseline="1 env 10 ms", note="2 shared cores"))
    ppo = _ppo(256 if quick else 2048, 0.01)
    out.append(BenchResult("go2 PPO x2 envs, 10 ms, with updates: steps/s", ppo, "/s",
                           note="asymmetric actor-critic, 5 epochs, 2 rollouts"))
    per_call = _terrain_heights(50 if quick else 500)
    out.append(BenchResult("critic terrain heights (env.critic_heights), obstacles: one call", per_call * 1e3, "ms",
                           note=f"{len(terrain_boxes(Go2TerrainConfig(kind='obstacles')))} boxes, the default grid; "
                                "once per 20 ms agent step"))
    return out
