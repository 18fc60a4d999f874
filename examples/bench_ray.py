"""`leglab bench ray`: cart-pole env steps/s through RLlib env runners (1 and 2) against SB3 SubprocVecEnv
(1 and 2 workers), measured in one run on a local Ray.

RLlib: ``EnvRunner.sample(num_timesteps=T, random_actions=True)`` on every remote env runner at once (the
connector pipeline and episode bookkeeping included, no policy forward pass), timed around the parallel calls;
SB3: ``SubprocVecEnv.step`` with the same kind of uniform random actions (seeded). Both step ``leglab/CartPole-v0`` (10 ms agent step, 2 ms plant
step), each process built from the registered id. The cart-pole is the cheapest leglab env (about 3000 agent
steps/s in one process), so the figures bound the per-step overhead of each backend from above; for the G1
footstep env (about 25-55 agent steps/s per core) the same overhead is a small fraction of a step.
"""

from __future__ import annotations

import os
import time

import numpy as np

from leglab.bench import BenchResult
from leglab.training import rllib_runner
from leglab.training.sb3_runner import EnvFactory, TrainConfig

ENV_ID = "leglab/CartPole-v0"


def _cpu_sec(pid: int) -> float:
    """User + system CPU time of a process [s] (from /proc)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _sb3_rate(n_envs: int, steps: int, env_id: str = ENV_ID) -> tuple[float, float]:
    """(env steps/s, worker CPU microseconds per env step) of SubprocVecEnv stepping ``steps`` times."""
    from stable_baselines3.common.vec_env import SubprocVecEnv


    venv = SubprocVecEnv([EnvFactory(env_id, {}) for _ in range(n_envs)])
    try:
        venv.seed(0)
        venv.reset()
        rng = np.random.default_rng(0)  # uniform random actions, as RLlib's random_actions=True samples
        shape = (n_envs,) + venv.action_space.shape
        actions = [rng.uniform(-1.0, 1.0, shape).astype(np.float32) for _ in range(steps + 50)]
        for a in actions[:50]:
            venv.step(a)
        pids = [p.pid for p in venv.processes]
        cpu0 = sum(_cpu_sec(pid) for pid in pids)
        t0 = time.perf_counter()
        for a in actions[50:]:
            venv.step(a)
        wall = time.perf_counter() - t0
        cpu = sum(_cpu_sec(pid) for pid in pids) - cpu0
        return n_envs * steps / wall, 1e6 * cpu / (n_envs * steps)
    finally:
        venv.close()


def _rllib_rate(n_runners: int, steps: int, repeats: int, env_id: str = ENV_ID) -> tuple[float, float]:
    """(median env steps/s, median runner CPU microseconds per env step) over ``repeats`` rounds of
    ``n_runners`` env runners sampling ``steps`` each at once (the env's default config)."""
    train = TrainConfig(algo="ppo", n_steps=steps, batch_size=64, net_arch=[64, 64], seed=0)
    cluster = rllib_runner.ClusterConfig(workers=n_runners)
    algo = rllib_runner.algorithm_config(train, env_id, {}, cluster).build_algo()
    try:
        group = algo.env_runner_group

        def sample(runner):
            cpu0 = time.process_time()
            runner.sample(num_timesteps=steps, random_actions=True)
            return steps, time.process_time() - cpu0

        group.foreach_env_runner(sample, local_env_runner=False)  # warm-up: first reset, lazy imports
        rates, cpu_per_step = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            done = group.foreach_env_runner(sample, local_env_runner=False)
            wall = time.perf_counter() - t0
            n = sum(d[0] for d in done)
            rates.append(n / wall)
            cpu_per_step.append(1e6 * sum(d[1] for d in done) / n)
        return float(np.median(rates)), float(np.median(cpu_per_step))
    finally:
        algo.stop()


def bench(quick: bool) -> list[BenchResult]:
    import ray


    steps, repeats = (500, 3) if quick else (2000, 5)
    sb3_one, sb3_one_cpu = _sb3_rate(1, steps)
    sb3_two, sb3_two_cpu = _sb3_rate(2, steps)
    started = rllib_runner.init_ray(rllib_runner.ClusterConfig(workers=2))
    try:
        ray_one, ray_one_cpu = _rllib_rate(1, steps, repeats)
        ray_two, ray_two_cpu = _rllib_rate(2, steps, repeats)
    finally:
        if started:
            ray.shutdown()
    note = "2 CPU cores shared with other jobs"
    return [
        BenchResult("ray: SB3 SubprocVecEnv 1 worker, env steps/s", sb3_one, "/s", note="random actions"),
        BenchResult("ray: SB3 SubprocVecEnv 2 workers, env steps/s", sb3_two, "/s", ratio=sb3_two / sb3_one,
                    baseline="1 worker", note=note),
        BenchResult("ray: RLlib 1 env runner, env steps/s", ray_one, "/s", ratio=ray_one / sb3_one,
                    baseline="SubprocVecEnv 1 worker", note=f"random actions, {steps} steps per sample call"),
        BenchResult("ray: RLlib 2 env runners, env steps/s", ray_two, "/s", ratio=ray_two / ray_one,
                    baseline="1 env runner", note=f"{ray_two / sb3_two:.2f}x SubprocVecEnv 2 workers; {note}"),
        BenchResult("ray: SB3 worker CPU per env step (1 / 2 workers)", sb3_one_cpu, "us",
                    note=f"2 workers: {sb3_two_cpu:.0f} us; CPU time is what a dedicated core spends"),
        BenchResult("ray: RLlib runner CPU per env step (1 / 2 runners)", ray_one_cpu, "us",
                    ratio=ray_one_cpu / sb3_one_cpu, baseline="SB3 worker, 1 worker",
                    note=f"2 runners: {ray_two_cpu:.0f} us; env + connectors + episode bookkeeping"),
    ]
