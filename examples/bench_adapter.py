"""`leglab bench adapter`: DrakeEnv against pydrake.gym.DrakeGymEnv on the same cart-pole diagram.

Measured in one run:
  * agent steps/s (10 ms step = 5 plant steps of 2 ms), both adapters driven by the same linear
    balance controller so that no episode ends inside a timed block;
  * reset cost: DrakeEnv (context restore + reset hook + Initialize) against DrakeGymEnv with a
    Simulator (SetDefaultContext + hook) and with a simulator factory (diagram rebuilt per reset);
  * vector scaling: SB3 SubprocVecEnv with 1 and 2 workers (env steps/s over all workers).
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
from pydrake.gym import DrakeGymEnv
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from leglab.bench import BenchResult, time_calls, vec_env_steps_per_sec
from leglab.diagrams.cart_pole import CartPoleConfig, CartPoleReset, CartPoleTermination, make_cart_pole
from leglab.training.sb3_runner import EnvFactory
from leglab.training.tasks.cartpole import make_env

BALANCE_GAINS = np.array([1.0, -20.0, 1.0, -3.0]) / 5.0


def _drake_gym_env(factory: bool = False, monitor: bool = False):
    config = CartPoleConfig()
    rng = np.random.default_rng(0)

    def build():
        handles = make_cart_pole(config)
        sim = Simulator(handles.diagram)
        if monitor:  # DrakeGymEnv ends episodes only through a monitor (called every plant step)
            check = CartPoleTermination(handles, config)
            diagram = handles.diagram

            def on_step(context):
                reason = check(diagram, context)
                return EventStatus.ReachedTermination(diagram, reason) if reason else EventStatus.Succeeded()
            sim.set_monitor(on_step)
        return sim, CartPoleReset(handles, config)

    sim, hook = build()
    box = gym.spaces.Box(-1.0, 1.0, (1,), np.float64)
    obs_box = gym.spaces.Box(-np.inf, np.inf, (4,), np.float64)
    holder = {"hook": hook}

    def reset_handler(simulator, context, seed):  # DrakeGymEnv passes the seed, not a generator
        holder["hook"](simulator, context, rng)

    if factory:
        def make_simulator(generator):
            s, h = build()
            holder["hook"] = h
            return s
        simulator = make_simulator
    else:
        simulator = sim
    return DrakeGymEnv(simulator, time_step=0.01, action_space=box, observation_space=obs_box, reward="reward",
                       action_port_id="action", observation_port_id="observation", reset_handler=reset_handler)


def _steps_per_sec(envs: list, steps: int, repeats: int) -> list[tuple[float, float]]:
    """(median, 5th percentile) steps/s of each env over `repeats` blocks of `steps` balanced steps.

    Blocks of the envs are interleaved so that load from other processes hits all of them alike.
    """
    rates = [[] for _ in envs]
    for r in range(repeats + 1):
        for i, env in enumerate(envs):
            obs, _ = env.reset(seed=r)
            t0 = time.perf_counter()
            for _ in range(steps):
                a = np.clip(BALANCE_GAINS @ obs, -1.0, 1.0).reshape(1)
                obs, _, term, trunc, _ = env.step(a)
                if term or trunc:
                    obs, _ = env.reset()
            if r:  # first round is warm-up
                rates[i].append(steps / (time.perf_counter() - t0))
    return [(float(np.median(x)), float(np.percentile(x, 5))) for x in rates]


def _vec_rate(n_envs: int, steps: int) -> float:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv([EnvFactory("leglab/CartPole-v0", {}) for _ in range(n_envs)])
    venv.seed(0)
    return vec_env_steps_per_sec(venv, steps, warmup=50)


def bench(quick: bool) -> list[BenchResult]:
    steps, repeats = (300, 5) if quick else (1000, 15)
    ours = make_env()
    ours_free = make_env()
    ours_free._termination = None  # same adapter, no termination check: pure adapter overhead
    theirs = _drake_gym_env()
    theirs_mon = _drake_gym_env(monitor=True)
    (ours_rate, ours_p5), (free_rate, free_p5), (theirs_rate, theirs_p5), (mon_rate, mon_p5) = _steps_per_sec(
        [ours, ours_free, theirs, theirs_mon], steps, repeats)
    results = [
        BenchResult("adapter: DrakeGymEnv, no termination, steps/s", theirs_rate, "/s", p95=theirs_p5,
                    note="p95 column: 5th percentile; 10 ms agent step, 2 ms plant"),
        BenchResult("adapter: DrakeGymEnv + monitor, steps/s", mon_rate, "/s", p95=mon_p5,
                    note="the task's fall/cart-limit check as a monitor (its only way to end episodes)"),
        BenchResult("adapter: DrakeEnv (with termination), steps/s", ours_rate, "/s", p95=ours_p5,
                    ratio=ours_rate / mon_rate, baseline="DrakeGymEnv + monitor",
                    note="p95 column: 5th percentile"),
        BenchResult("adapter: DrakeEnv, no termination, steps/s", free_rate, "/s", p95=free_p5,
                    ratio=free_rate / theirs_rate, baseline="DrakeGymEnv, no termination"),
    ]

    n_reset = 200 if quick else 1000
    seeds = iter(range(10**9))
    t_ours = time_calls(lambda: ours.reset(seed=next(seeds)), n_reset)
    t_theirs = time_calls(lambda: theirs.reset(seed=next(seeds)), n_reset)
    rebuild = _drake_gym_env(factory=True)
    t_rebuild = time_calls(lambda: rebuild.reset(seed=next(seeds)), 20 if quick else 60)
    ms = 1e3
    results += [
        BenchResult("reset: DrakeGymEnv, simulator factory", float(np.median(t_rebuild)) * ms, "ms",
                    p95=float(np.percentile(t_rebuild, 95)) * ms, note="rebuilds the diagram"),
        BenchResult("reset: DrakeGymEnv, one simulator", float(np.median(t_theirs)) * ms, "ms",
                    p95=float(np.percentile(t_theirs, 95)) * ms),
        BenchResult("reset: DrakeEnv", float(np.median(t_ours)) * ms, "ms", p95=float(np.percentile(t_ours, 95)) * ms,
                    ratio=float(np.median(t_rebuild) / np.median(t_ours)), baseline="simulator factory",
                    note=f"goal < 0.1 ms; {np.median(t_theirs) / np.median(t_ours):.2f}x vs one-simulator DrakeGymEnv"),
    ]

    vec_steps = 300 if quick else 1500
    one = _vec_rate(1, vec_steps)
    two = _vec_rate(2, vec_steps)
    results += [
        BenchResult("vector: SubprocVecEnv 1 worker, env steps/s", one, "/s"),
        BenchResult("vector: SubprocVecEnv 2 workers, env steps/s", two, "/s", ratio=two / one,
                    baseline="1 worker", note="2 CPU cores shared with other jobs"),
    ]
    return results
