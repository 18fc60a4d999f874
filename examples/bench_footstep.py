"""`leglab bench footstep`: agent steps/s of the humanoid footstep env, one env and vectorized.

One agent step = 10 control periods of 0.01 s (IS-MPC + inverse-dynamics QP + SAP plant at 2 ms), with
random forces and zero actions. The vectorized figure uses SB3 SubprocVecEnv with 2 workers (the
machine's 2 cores, shared), stepping all envs together.

Per core: agent steps per CPU second (``time.process_time``, so other processes on the shared cores do not count)
of the G1 env and of the reduced-order LIP env (leglab/HumanoidFootstepLip-v0) at its G1 rates (``lip.period_sec``
0.01) and with IS-MPC, planner and LIP at 0.05 s; forward plan, random forces, zero actions.
"""

from __future__ import annotations

import time

import numpy as np

from leglab.bench import BenchResult
from leglab.training.sb3_runner import make_vec_env
from leglab.diagrams.humanoid_lip_walking import LipWalkingConfig
from leglab.training.tasks.humanoid_footstep import ENV_ID, HumanoidFootstepEnvConfig, make_env
from leglab.training.tasks.humanoid_footstep_lip import make_env as make_lip_env


def _rate(env, steps: int, clock) -> float:
    """Agent steps per second of ``clock`` (wall or process CPU) of one env: zero actions, resets on episode ends
    (their time included)."""
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    n, t0 = 0, clock()
    while n < steps:
        _, _, term, trunc, _ = env.step(zero)
        n += 1
        if term or trunc:
            env.reset(seed=n)
    return n / (clock() - t0)


def _single(steps: int) -> float:
    return _rate(make_env(plans=["forward"]), steps, time.perf_counter)


def _cpu_rate(env, steps: int) -> float:
    """Agent steps per CPU second of one env."""
    return _rate(env, steps, time.process_time)


def per_core(steps: int) -> list[BenchResult]:
    """Agent steps per CPU second: the G1 env, the LIP env at 0.01 s and at 0.05 s (ratios against the G1)."""
    g1 = _cpu_rate(make_env(plans=["forward"]), steps)
    rows = [BenchResult("footstep env G1: agent steps per CPU s", g1, "steps/s", note=f"{steps} steps, forward")]
    for period in (0.01, 0.05):
        lip = _cpu_rate(make_lip_env(plans=["forward"], lip=LipWalkingConfig(period_sec=period)), steps)
        rows.append(BenchResult(f"footstep env LIP (period {period} s): agent steps per CPU s", lip, "steps/s",
                                ratio=lip / g1, baseline="G1 env", note=f"{steps} steps, forward"))
    return rows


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
                        baseline="1 env", note="2 shared cores")] + per_core(steps if quick else 200)
