"""Push-recovery and disturbance study of the G1 walking stack (IS-MPC + inverse-dynamics QP, no agent).

    leglab run humanoid-push-study --pushes --seeds 20 --out out/push_study
    leglab run humanoid-push-study --pushes                      # push table only
    leglab run humanoid-push-study --seeds 20 --scenario straight --set mpc.tail=anticipative
    leglab run humanoid-push-study --battery --strong-pushes 50  # IS-MPC fixed / adaptive / + timing (push_battery.py)

The walking config is the scenario (``--scenario``; the push table always walks the straight one), then each
``--config``, then ``--set`` in order; the study then sets only what its protocol varies (the push walk's
velocity profile, the pushes, the random forces, slope and seed of each run).

Push table: the largest 0.1 s torso push (body ``torso_link``, world-frame force, applied at the torso origin)
that the robot recovers from, found by bisection per direction, applied at mid single support of step
``--push-step`` of a short straight walk (``--push-steps`` steps at 0.2 m/s); recovered = the whole plan is
walked without a termination. Directions: lateral (+y, towards the swing foot side depends on the step;
both signs are tried), forward (+x) and backward (-x).

Seed study: success rate over ``--seeds`` seeds of a scenario under (a) the random-force protocol of the
Sapienza RL-augmented IS-MPC report on flat ground, (b) the (3, 1) deg slope alone, (c) random forces on the slope; failures counted by
cause (termination reason).

Writes ``push_study.md`` and ``push_study.json`` into ``--out`` and prints the tables.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections import Counter

import numpy as np

from leglab.config import resolve_config
from leglab.diagrams.humanoid_walking import HumanoidWalkingConfig
from leglab.errors import UsageError, check_output_dir, check_range
from leglab.examples.bisection import largest_passing
from leglab.examples.humanoid_walk import load_scenario, mid_single_support_time, run_episode, with_disturbances
from leglab.examples.push_battery import add_battery_arguments, run_battery_args
from leglab.systems.disturbances.scheduled_push import Push

DIRECTIONS = {"lateral +y": (0.0, 1.0, 0.0), "lateral -y": (0.0, -1.0, 0.0), "forward +x": (1.0, 0.0, 0.0),
              "backward -x": (-1.0, 0.0, 0.0)}


def _push_config(base, steps: int):
    planner = dataclasses.replace(base.planner, velocity_segments=[[steps * base.planner.ss_duration
                                                                    + steps * base.planner.ds_duration + 1e-6,
                                                                    0.2, 0.0, 0.0]])
    return dataclasses.replace(base, planner=planner)


def recovers(config, direction, magnitude: float, t_push: float, duration: float = 0.1) -> tuple[bool, str]:
    push = Push(start_sec=t_push, body_name="torso_link", force_W=list(magnitude * np.asarray(direction)),
                duration_sec=duration)
    outcome = run_episode(with_disturbances(config, pushes=[push]))
    return outcome.success, outcome.reason


def bisect_push(config, direction, t_push: float, high: float = 200.0, iterations: int = 6, log=print) -> dict:
    """Largest recovered magnitude in [0, high] N (assumes monotonic), with the failure reason at the bound."""
    r = largest_passing(lambda m: recovers(config, direction, m, t_push), high, iterations, log=log)
    return {"recovered_N": r.passed, "failed_N": r.failed, "failure": r.failure}


def seed_study(config, seeds: int, *, forces: bool, slope_deg, log=print) -> dict:
    causes = Counter()
    steps = []
    n = seeds if forces else 1  # without random forces the run is deterministic
    for seed in range(n):
        c = with_disturbances(config, random_forces=forces, slope_deg=slope_deg, seed=seed)
        outcome = run_episode(c, seed=seed)
        causes["success" if outcome.success else outcome.reason] += 1
        steps.append(outcome.steps_completed)
        log(f"    seed {seed}: {'success' if outcome.success else outcome.reason} "
            f"({outcome.steps_completed}/{outcome.steps_planned} steps)")
    return {"runs": n, "success": causes.get("success", 0), "causes": dict(causes),
            "mean_steps": float(np.mean(steps)), "steps_planned": outcome.steps_planned}


def add_run_arguments(parser) -> None:
    parser.add_argument("--pushes", action="store_true", help="bisect the largest recovered 0.1 s torso push")
    parser.add_argument("--push-steps", type=int, default=8, help="steps of the push walk (default 8)")
    parser.add_argument("--push-step", type=int, default=3, help="step whose mid single support is pushed")
    parser.add_argument("--max-force", type=float, default=200.0, help="bisection upper bound, N")
    parser.add_argument("--iterations", type=int, default=6, help="bisection iterations (default 6)")
    parser.add_argument("--seeds", type=int, default=0, help="seed-study runs per condition (0: skip)")
    parser.add_argument("--scenario", default="straight", help="scenario of the seed study (default straight)")
    parser.add_argument("--out", default=os.path.join("out", "push_study"), help="output folder")
    add_battery_arguments(parser)  # --battery, --strong-pushes and their options (examples/push_battery.py)


def run(args) -> int:
    check_range("--seeds", args.seeds, 0, 100_000)
    check_range("--push-steps", args.push_steps, 3, 1000)
    check_range("--push-step", args.push_step, 1, args.push_steps - 2)
    check_range("--max-force", args.max_force, 0.0, 1e5)
    check_range("--iterations", args.iterations, 0, 50)
    push_base = resolve_config(HumanoidWalkingConfig, args, base=load_scenario("straight")) if args.pushes else None
    seed_base = resolve_config(HumanoidWalkingConfig, args, base=load_scenario(args.scenario)) \
        if args.seeds or not args.pushes else None
    if not args.pushes and args.seeds <= 0 and not args.battery and args.strong_pushes <= 0:
        raise UsageError("nothing to do: give --pushes, --seeds N, --battery and/or --strong-pushes N")
    check_output_dir("--out", args.out)
    results: dict = {}
    lines: list[str] = []
    t0 = time.perf_counter()
    if args.pushes:
        config = _push_config(push_base, args.push_steps)
        t_push = mid_single_support_time(config, args.push_step)
        print(f"push table: {args.push_steps}-step straight walk at 0.2 m/s, 0.1 s torso push at t = {t_push:.2f} s "
              f"(mid single support of step {args.push_step})", flush=True)
        table = {}
        for name, direction in DIRECTIONS.items():
            print(f"  {name}", flush=True)
            table[name] = bisect_push(config, direction, t_push, high=args.max_force, iterations=args.iterations)
            r = table[name]
            print(f"  {name}: recovered {r['recovered_N']:.1f} N, fails at {r['failed_N']} N ({r['failure']})",
                  flush=True)
        results["push_table"] = {"t_push": t_push, "rows": table}
        lines += ["## Largest recovered 0.1 s torso push (mid single support)", "",
                  f"Straight walk at 0.2 m/s, push at t = {t_push:.2f} s (step {args.push_step}, "
                  f"{args.iterations} bisection steps in [0, {args.max_force:g}] N).", "",
                  "| direction | recovered (N) | fails at (N) | failure |", "|---|---|---|---|"]
        for name, r in table.items():
            failed = "-" if r["failed_N"] is None else f"{r['failed_N']:.1f}"
            lines.append(f"| {name} | {r['recovered_N']:.1f} | {failed} | {r['failure'] or '-'} |")
        lines.append("")
    if args.seeds > 0:
        config = seed_base
        rows = {}
        for label, forces, slope in (("random forces, flat", True, (0.0, 0.0)), ("slope (3, 1) deg", False, (3.0, 1.0)),
                                     ("random forces + slope (3, 1) deg", True, (3.0, 1.0))):
            print(f"seed study: {args.scenario}, {label}", flush=True)
            rows[label] = seed_study(config, args.seeds, forces=forces, slope_deg=slope)
            r = rows[label]
            print(f"  {label}: {r['success']}/{r['runs']} succeeded; causes {r['causes']}", flush=True)
        results["seed_study"] = {"scenario": args.scenario, "rows": rows}
        lines += [f"## Success over seeds: {args.scenario}", "",
                  "| condition | runs | success | failures by cause | mean steps done |", "|---|---|---|---|---|"]
        for label, r in rows.items():
            fails = ", ".join(f"{k}: {v}" for k, v in r["causes"].items() if k != "success") or "-"
            lines.append(f"| {label} | {r['runs']} | {r['success']} | {fails} | "
                         f"{r['mean_steps']:.1f}/{r['steps_planned']} |")
        lines.append("")
    if args.battery or args.strong_pushes > 0:  # files of their own in --out (push_battery.md, strong_pushes.md)
        battery_base = resolve_config(HumanoidWalkingConfig, args, base=load_scenario("straight"))
        lines += run_battery_args(args, battery_base, args.out, log=lambda m: print(m, flush=True))
    results["wall_time_sec"] = time.perf_counter() - t0
    with open(os.path.join(args.out, "push_study.json"), "w") as f:
        json.dump(results, f, indent=2)
    with open(os.path.join(args.out, "push_study.md"), "w") as f:
        f.write("\n".join(lines))
    print("\n".join(lines))
    return 0
