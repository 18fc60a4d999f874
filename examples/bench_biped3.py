"""``leglab bench biped3``: speed of the hybrid three-link biped.

* simulated seconds per wall second of the walker + virtual-constraint PD (RK3, default accuracy
  1e-5 with 5 ms logging, and 1e-3 without logs);
* gym env steps per second of leglab/Biped3Link-v0 (PD torques as actions; 10 ms steps).
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from leglab.bench import BenchResult
from leglab.diagrams.biped3 import Biped3Config, make_biped3, simulate_walk
from leglab.systems.biped3.pd_controller import virtual_constraint_torques


def _sim_rate(accuracy: float, log: bool, steps: int, repeats: int) -> list[float]:
    config = Biped3Config()
    config.sim.accuracy = accuracy
    if not log:
        config.sim.log_period_sec = 0.0
    handles = make_biped3(config, log=log)
    rates = []
    for _ in range(repeats):
        r = simulate_walk(handles, steps)
        rates.append(r.sim_time_sec / r.wall_time_sec)
    return rates


def bench(quick: bool) -> list[BenchResult]:
    steps = 20 if quick else 100
    repeats = 2 if quick else 5
    out = []
    for accuracy, log in ((1e-5, True), (1e-3, False)):
        rates = np.array(_sim_rate(accuracy, log, steps, repeats))
        out.append(BenchResult(name=f"biped3 PD walk, accuracy {accuracy:g}{' + logs' if log else ''}",
                               value=float(np.median(rates)), unit="x", p95=float(np.percentile(rates, 5)),
                               note=f"simulated s per wall s, {steps} steps x {repeats} (p95 column: 5th percentile)"))


    env = gym.make("leglab/Biped3Link-v0").unwrapped
    pd = env.task.config.model.pd
    n_target = 500 if quick else 3000
    rates = []
    for rep in range(repeats):
        obs, _ = env.reset(seed=rep)
        n, t0 = 0, time.perf_counter()
        while n < n_target:
            obs, _, terminated, truncated, _ = env.step(np.array(virtual_constraint_torques(obs, pd)) / pd.torque_limit)
            n += 1
            if terminated or truncated:
                obs, _ = env.reset(seed=rep + 1000 + n)
        rates.append(n / (time.perf_counter() - t0))
    out.append(BenchResult(name="biped3 env steps/s (10 ms steps, PD actions)", value=float(np.median(rates)),
                           unit="/s", p95=float(np.percentile(rates, 5)), note=f"{n_target} steps x {repeats}, resets included"))
    return out
