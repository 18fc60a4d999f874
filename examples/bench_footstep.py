"""`leglab bench footstep`: agent steps/s of the humanoid footstep env, one env and vectorized.

One agent step = 10 control periods of 0.01 s (IS-MPC + inverse-dynamics QP + SAP plant at 2 ms), with
random forces and zero actions. The vectorized figure uses SB3 SubprocVecEnv with 2 workers (the
machine's 2 cores, shared), stepping all envs together.
"""

from __future__ import annotations

import time

import numpy as np

from leglab.bench import BenchResult
from leglab.training.sb3_runner import make_vec_env
from leglab.training.tasks.humanoid_footstep import ENV_ID, HumanoidFootstepEnvConfig, make_env


def _single(steps: int) -> float:
    env = make_env(plans=["forward"])
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    n, t0 = 0, time.perf_counter()
    while n < steps:
        _, _, term, trunc, _ = env.step(zero)
        n += 1
        if term or trunc:
            env.reset(seed=n)
    return n / (time.perf_counter() - t0)


def _vector(steps: int, n_envs: int = 2) -> float:
    venv = make_vec_env(ENV_ID, n_envs, 0, {"config": HumanoidFootstepEnvConfig(plans=["forward"])})
    try:
        venv.reset()
        zero = np.zeros((n_envs,) + venv.action_space.shape, np.float32)
        venv.step(zero)  # warm up the workers
        t0 = time.perf_counter()
        for _ in range(steps):
            venv.step(zero)
        return steps * n_envs / (time.perf_counter() - t0)
    finally:
        venv.close()


def bench(quick: bool) -> list[BenchResult]:
    steps = 30 if quick else 150
    single = _single(steps)
    vec = _vector(steps // 2 if quick else steps)
    return [BenchResult("footstep env: agent steps/s, 1 env (0.1 s each)", single, "steps/s",
                        note=f"{steps} steps, real-time factor {single * 0.1:.2f}"),
            BenchResult("footstep env: agent steps/s, SubprocVecEnv x2", vec, "steps/s", ratio=vec / single,
                        baseline="1 env", note="2 shared cores")]
