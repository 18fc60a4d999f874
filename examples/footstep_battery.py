"""Push battery of the footstep agent (`leglab eval humanoid-footstep --battery`): the largest single 0.1 s torso
push that IS-MPC alone (zero action) and the agent each recover from, in the footstep env itself.

The cells are the IS-MPC battery's (`push_battery`): a gait phase of one step of the plan (``ds``: the middle of
the double support before it; ``early``/``mid``/``late``: 15/50/85 % of its single support) and a horizontal
direction in the support sole's frame (0 forward, 90 left); the magnitude is bisected over [0, max] N. Recovered =
the episode walks the whole plan (``plan_finished``). The env is the policy's own (its ``config.yaml``: the same
IS-MPC failure rule for both controllers) with the random forces, the slope and the strong pushes off; the one push
replaces the episode's push schedule after the reset. Step 6 of the validation route is inside its left turn (the
battery's ``turning`` walk pushes the same step). Impulse = F x 0.1 s, and the base velocity change it makes is
impulse / the robot's mass.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from leglab.examples.bisection import largest_passing
from leglab.examples.push_battery import PUSH_BODY, PUSH_DURATION, push_force, push_time
from leglab.systems.disturbances.scheduled_push import Push

BATTERY_STEP = 6
"""Pushed step of the validation route (inside its left turn, as the IS-MPC battery's ``turning`` walk)."""


def battery_env_config(config):
    """The footstep env config for battery trials: no random forces, flat, the push source built (its schedule
    is replaced per trial)."""
    return dataclasses.replace(config, random_forces=False, slope="none",
                               strong_pushes=dataclasses.replace(config.strong_pushes, enabled=True))


def recovers(env, act, plan: str, seed: int, step: int, phase: str, angle_deg: float,
             magnitude: float) -> tuple[bool, str]:
    """One episode of ``plan`` with a single push (``act(obs) -> action``; None: zero action, IS-MPC alone)."""
    obs, _ = env.reset(seed=seed, options={"plan": plan})
    pe = env.unwrapped.current
    nominal = pe.h.nominal_plan
    t_push = push_time(nominal, step, phase)
    source = pe.h.walking.pushes
    source.set_pushes(source.GetMyMutableContextFromRoot(pe.env.context),
                      [Push(start_sec=t_push, body_name=PUSH_BODY, duration_sec=PUSH_DURATION,
                            force_W=push_force(nominal, t_push, angle_deg, magnitude))])
    zero = np.zeros(env.action_space.shape, np.float32)
    while True:
        obs, _, term, trunc, info = env.step(zero if act is None else act(obs))
        if term or trunc:
            reason = info.get("reason", "time_limit")
            return reason == "plan_finished", reason


def run_battery(env, controllers: dict, *, plan: str, seed: int, step: int, phases, directions, high: float,
                iterations: int, log=print) -> dict:
    """{controller: {phase: {angle: {"recovered_N", "failed_N", "failure"}}}} for ``controllers`` (name ->
    act, None for IS-MPC alone)."""
    results = {name: {p: {} for p in phases} for name in controllers}
    for phase in phases:
        for angle in directions:
            for name, act in controllers.items():
                r = largest_passing(lambda m: recovers(env, act, plan, seed, step, phase, angle, m), high, iterations,
                                    probe_high=False)
                results[name][phase][angle] = {"recovered_N": r.passed, "failed_N": r.failed, "failure": r.failure}
                log(f"  {name} {phase} {angle:3d} deg: recovered {r.passed:.1f} N, fails at {r.failed} ({r.failure})")
    return results


def battery_markdown(results: dict, mass_kg: float) -> list[str]:
    """One row per cell: each controller's recovered force, impulse and base velocity change; the agent's ratio to
    IS-MPC alone (the first controller)."""
    names = list(results)
    head = "| phase | direction [deg] | " + " | ".join(f"{n} [N] (N s, m/s)" for n in names)
    lines = [head + (" | ratio |" if len(names) > 1 else " |"),
             "|---|---|" + "---|" * (len(names) + (1 if len(names) > 1 else 0))]
    first = results[names[0]]
    for phase in first:
        for angle in first[phase]:
            cells = [results[n][phase][angle]["recovered_N"] for n in names]
            row = f"| {phase} | {angle} | " + " | ".join(
                f"{f:.1f} ({f * PUSH_DURATION:.2f}, {f * PUSH_DURATION / mass_kg:.3f})" for f in cells)
            if len(names) > 1:
                row += f" | {cells[-1] / cells[0]:.2f}x" if cells[0] > 0 else " | -"
            lines.append(row + " |")
    lows = {n: min(c["recovered_N"] for p in results[n].values() for c in p.values()) for n in names}
    lines.append("")
    lines.append("Weakest cell: " + ", ".join(f"{n} {f:.1f} N ({f * PUSH_DURATION:.2f} N s)" for n, f in lows.items()))
    return lines

