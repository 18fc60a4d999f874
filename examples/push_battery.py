"""Push battery and strong-push protocol: IS-MPC with fixed footsteps, adaptive footsteps, and adaptive footsteps
with step timing adaptation, on the G1 walking stack (`leglab run humanoid-push-study --battery`).

    leglab run humanoid-push-study --battery                       # the full battery (hours on 2 cores)
    leglab run humanoid-push-study --battery --directions lateral --phases ds,mid --scenarios straight
    leglab run humanoid-push-study --strong-pushes 50              # success over 50 seeds, Wilson intervals
    python -m leglab.examples.push_battery --battery --out out/push_battery

Battery: one 0.1 s push on ``torso_link`` (world-frame force at the body origin, horizontal), in 8 directions
(angles in the support sole's frame at the push: 0 = forward, 90 = left) x 4 gait phases of step
``push_step`` (``ds``: the middle of the double support just before that step's single support; ``early``,
``mid``, ``late``: 15 %, 50 %, 85 % of its single support), on two walks: ``straight`` (0.2 m/s) and ``turning``
(the validation route's first two segments: 4 steps straight, then turning left at 0.15 m/s, 0.2 rad/s; pushed
inside the turn). Recovered = the whole plan is walked with no termination. The largest recovered magnitude is
found by bisection over [0, max_force] N (``iterations`` halvings). One table per controller, as markdown, plus
a polar plot per scenario (``push_battery_<scenario>.png``).

Strong pushes: the validation route with one 0.1 s torso push about every 2 s (start times 2.5 s + 2 k + U(0, 0.8)
s, so the phase is random), magnitude U(20, 80) N, direction U(0, 2 pi); success rate over seeds with 95 % Wilson
score intervals.

Writes ``push_battery.md`` / ``.json`` (and ``strong_pushes.md`` / ``.json``) into ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time

import numpy as np

from leglab.examples.bisection import largest_passing
from leglab.errors import UsageError, check_range
from leglab.files import write_json
from leglab.examples.humanoid_walk import load_scenario, run_episode, with_disturbances
from leglab.examples.stats import wilson_interval
from leglab.systems.disturbances.scheduled_push import Push, StrongPushConfig, strong_push_schedule
from leglab.systems.planners.footstep_planner import plan_footsteps

CONTROLLERS = ("fixed", "adaptive", "adaptive+timing")
"""IS-MPC variants compared: footsteps fixed; adaptive; adaptive with step timing adaptation."""
PHASES = {"ds": None, "early": 0.15, "mid": 0.5, "late": 0.85}
"""Gait phases: fraction of the single support of the pushed step (ds: middle of the double support before it)."""
DIRECTIONS_DEG = (0, 45, 90, 135, 180, 225, 270, 315)
"""Push directions in the support sole's frame, degrees (0 forward, 90 left)."""
DIRECTION_SETS = {"all": DIRECTIONS_DEG, "lateral": (90, 270), "sagittal": (0, 180), "axes": (0, 90, 180, 270)}
SCENARIOS = {
    # name: (velocity segments [duration s, vx, vy, omega], pushed step)
    "straight": ([[6 * 0.8 + 1e-6, 0.2, 0.0, 0.0]], 3),
    "turning": ([[3.2, 0.2, 0.0, 0.0], [4.0, 0.15, 0.0, 0.2]], 6),
}
"""Battery walks: straight, 6 steps of 0.16 m at 0.2 m/s and a closing step (push in step 3, a left support);
the validation route's straight and left-turn segments, 9 steps and a closing step (push in step 6, inside the
turn)."""
PUSH_DURATION = 0.1
"""Push duration, s."""
PUSH_BODY = "torso_link"


def controller_config(base, controller: str):
    """The walking config with IS-MPC set to one of `CONTROLLERS`."""
    if controller not in CONTROLLERS:
        raise UsageError(f"controller {controller!r} is not known; allowed: {', '.join(CONTROLLERS)}")
    timing = dataclasses.replace(base.mpc.step_timing, enabled=controller == "adaptive+timing")
    mpc = dataclasses.replace(base.mpc, footsteps="fixed" if controller == "fixed" else "adaptive", step_timing=timing)
    return dataclasses.replace(base, mpc=mpc)


def scenario_config(base, scenario: str):
    segments, _ = SCENARIOS[scenario]
    return dataclasses.replace(base, planner=dataclasses.replace(base.planner, velocity_segments=segments))


def push_time(plan, step: int, phase: str) -> float:
    """Start of the push (s) at a phase of step ``step`` of a plan."""
    frac = PHASES[phase]
    if frac is None:
        return plan.step_start_time(step) - 0.5 * plan.ds_duration
    return plan.step_start_time(step) + frac * plan.ss_duration


def push_force(plan, t: float, angle_deg: float, magnitude: float) -> list[float]:
    """World-frame horizontal force (N) at angle_deg in the frame of the support sole at time t."""
    info = plan.phase_at(t)
    yaw = float(plan.footsteps[max(info.step_index, 1), 3])
    a = yaw + math.radians(angle_deg)
    return [magnitude * math.cos(a), magnitude * math.sin(a), 0.0]


def recovers(config, plan, t_push: float, angle_deg: float, magnitude: float) -> tuple[bool, str]:
    push = Push(start_sec=t_push, body_name=PUSH_BODY, force_W=push_force(plan, t_push, angle_deg, magnitude),
                duration_sec=PUSH_DURATION)
    outcome = run_episode(with_disturbances(config, pushes=[push]))
    return outcome.success, outcome.reason


def bisect(config, plan, t_push: float, angle_deg: float, high: float, iterations: int) -> dict:
    """Largest recovered magnitude in [0, high] N by bisection (assumes monotonic), with the failure at the bound.
    When every probe recovers, ``failed_N`` is None (the bound itself is not probed)."""
    r = largest_passing(lambda m: recovers(config, plan, t_push, angle_deg, m), high, iterations, probe_high=False)
    return {"recovered_N": r.passed, "failed_N": r.failed, "failure": r.failure,
            "probes": [[m, why] for m, why in r.probes]}


def _same_cell(cell: dict | None, t_push: float, high: float, iterations: int) -> bool:
    """Whether a recorded bisection ``cell`` was run with these settings (push time, bound, halvings)."""
    if not cell or "t_push" not in cell or len(cell.get("probes", ())) != iterations:
        return False
    return abs(cell["t_push"] - t_push) < 1e-9 and abs(cell["probes"][0][0] - 0.5 * high) < 1e-9


def run_battery(base, *, controllers, scenarios, phases, directions, high: float, iterations: int, log=print,
                partial: str | None = None, previous: dict | None = None) -> dict:
    """{controller: {scenario: {phase: {angle: bisect result}}}} (see the module docstring). The controllers are
    the inner loop (an interrupted run has comparable cells); ``partial``: JSON file rewritten after each cell;
    ``previous``: results of an interrupted run (the same layout), whose cells run with the same push time, bound
    and halvings are taken as they are instead of run again."""
    results: dict = {c: {s: {p: {} for p in phases} for s in scenarios} for c in controllers}
    previous = previous or {}
    t0 = time.perf_counter()
    total = len(controllers) * len(scenarios) * len(phases) * len(directions)
    done = 0
    for scenario in scenarios:
        step = SCENARIOS[scenario][1]
        for phase in phases:
            for angle in directions:
                for controller in controllers:
                    config = controller_config(scenario_config(base, scenario), controller)
                    plan = plan_footsteps(config.planner)
                    t_push = push_time(plan, step, phase)
                    old = previous.get(controller, {}).get(scenario, {}).get(phase, {}).get(str(angle))
                    if _same_cell(old, t_push, high, iterations):
                        r = old
                    else:
                        r = bisect(config, plan, t_push, angle, high, iterations)
                        r["t_push"] = t_push
                    results[controller][scenario][phase][str(angle)] = r
                    done += 1
                    log(f"[{done}/{total} {time.perf_counter() - t0:6.0f} s] {controller} {scenario} {phase} "
                        f"{angle:3d} deg (t = {t_push:.2f} s): recovered {r['recovered_N']:.1f} N, "
                        f"fails at {r['failed_N']} ({r['failure']})")
                    if partial is not None:
                        write_json(partial, results)
    return results


def battery_markdown(results: dict, *, high: float, iterations: int) -> list[str]:
    lines = []
    for controller, by_scenario in results.items():
        lines += [f"### IS-MPC {controller}", ""]
        for scenario, by_phase in by_scenario.items():
            angles = list(next(iter(by_phase.values())).keys())
            lines += [f"{scenario} (step {SCENARIOS[scenario][1]}): largest recovered 0.1 s torso push, N "
                      f"(bisection over [0, {high:g}] N, {iterations} steps: resolution {high / 2 ** iterations:.1f} N)"
                      f"; direction in the support sole's frame (0 forward, 90 left)", "",
                      "| phase | " + " | ".join(f"{a} deg" for a in angles) + " |",
                      "|---|" + "---|" * len(angles)]
            weakest = (np.inf, None, None)
            for phase, row in by_phase.items():
                cells = []
                for a in angles:
                    r = row[a]
                    cells.append(f"{r['recovered_N']:.1f}" + ("" if r["failure"] is None else f" ({_short(r['failure'])})"))
                    if r["recovered_N"] < weakest[0]:
                        weakest = (r["recovered_N"], phase, a)
                lines.append(f"| {phase} | " + " | ".join(cells) + " |")
            lines += ["", f"Weakest cell: {weakest[0]:.1f} N ({weakest[1]}, {weakest[2]} deg).", ""]
    lines += ["Failure at the first failing magnitude: mpc = mpc_failure, id = id_infeasible, fall, feet = "
              "feet_collision.", ""]
    return lines


def comparison_markdown(results: dict) -> list[str]:
    """One table with the controllers side by side: a row per (walk, phase, direction) cell measured for all of
    them, then the weakest cell of each controller."""
    controllers = list(results)
    lines = ["| walk | phase | direction | " + " | ".join(controllers) + " |", "|---|---|---|" + "---|" * len(controllers)]
    weakest = {c: (np.inf, "") for c in controllers}
    first = results[controllers[0]]
    for scenario, by_phase in first.items():
        for phase, row in by_phase.items():
            for angle in row:
                try:
                    cells = [results[c][scenario][phase][angle] for c in controllers]
                except KeyError:
                    continue
                text = []
                for c, r in zip(controllers, cells):
                    text.append(f"{r['recovered_N']:.1f}" + ("" if r["failure"] is None else f" ({_short(r['failure'])})"))
                    if r["recovered_N"] < weakest[c][0]:
                        weakest[c] = (r["recovered_N"], f"{scenario} {phase} {angle} deg")
                lines.append(f"| {scenario} | {phase} | {angle} deg | " + " | ".join(text) + " |")
    lines.append("| **weakest cell** | | | " + " | ".join(f"**{weakest[c][0]:.1f}** ({weakest[c][1]})"
                                                        for c in controllers) + " |")
    return lines + [""]


def summary_markdown(results: dict) -> list[str]:
    """One row per controller: the issue's goal cells (lateral pushes at mid single support, both walks), the
    weakest cell and the median over every cell measured for all the controllers."""
    controllers = list(results)
    keys = [(sc, ph, a) for sc, by_p in results[controllers[0]].items() for ph, row in by_p.items() for a in row
            if all(a in results[c].get(sc, {}).get(ph, {}) for c in controllers)]
    lines = ["| IS-MPC | lateral, mid single support: min over walks and sides [N] | weakest cell [N] | "
             "median over cells [N] | cells |", "|---|---|---|---|---|"]
    for c in controllers:
        value = {k: results[c][k[0]][k[1]][k[2]]["recovered_N"] for k in keys}
        mid = [v for (sc, ph, a), v in value.items() if ph == "mid" and a in ("90", "270")]
        low = min(value, key=value.get)
        goal = f"{min(mid):.1f}" if mid else "-"
        lines.append(f"| {c} | {goal} | {value[low]:.1f} ({low[0]} {low[1]} {low[2]} deg) | "
                     f"{float(np.median(list(value.values()))):.1f} | {len(value)} |")
    return lines + [""]


def merge_results(paths: list[str]) -> dict:
    """Battery results of several runs (JSON files, partial ones too) merged into one nested dict."""
    merged: dict = {}
    for path in paths:
        with open(path) as f:
            data = json.load(f)
        for c, by_s in data.items():
            for sc, by_p in by_s.items():
                for ph, row in by_p.items():
                    if row:
                        merged.setdefault(c, {}).setdefault(sc, {}).setdefault(ph, {}).update(row)
    return merged


def _short(reason: str) -> str:
    return {"mpc_failure": "mpc", "id_infeasible": "id", "feet_collision": "feet"}.get(reason, reason)


def polar_plots(results: dict, folder: str) -> list[str]:
    """One polar plot per scenario: recovered magnitude vs direction, a panel per phase, a line per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    scenarios = list(dict.fromkeys(s for by_s in results.values() for s in by_s))
    for scenario in scenarios:
        phases = list(dict.fromkeys(p for by_s in results.values() for p, row in by_s.get(scenario, {}).items()
                                    if row))
        fig, axes = plt.subplots(1, len(phases), subplot_kw={"projection": "polar"}, figsize=(4 * len(phases), 4.2))
        axes = np.atleast_1d(axes)
        top = 1.1 * max([r["recovered_N"] for by_s in results.values() for row in by_s.get(scenario, {}).values()
                         for r in row.values()] + [1.0])
        for ax, phase in zip(axes, phases):
            for controller, by_scenario in results.items():
                row = by_scenario.get(scenario, {}).get(phase)
                if not row:
                    continue
                angles = np.radians([float(a) for a in row])
                values = np.array([row[a]["recovered_N"] for a in row])
                order = np.argsort(angles)
                a, v = angles[order], values[order]
                if len(a) > 2:
                    a, v = np.append(a, a[0]), np.append(v, v[0])
                k = list(results).index(controller)  # distinct markers, larger first, so equal values stay visible
                ax.plot(a, v, marker="os^D"[k % 4], markersize=10 - 2.5 * k, linestyle="-" if len(a) > 2 else "none",
                        label=controller)
            ax.set_rlim(0.0, top)
            ax.set_title(f"{scenario}, {phase}", fontsize=10, pad=14)
            ax.set_theta_zero_location("N")  # forward up, left to the left
        axes[0].legend(loc="lower left", fontsize=7, bbox_to_anchor=(-0.1, -0.15))
        fig.suptitle("largest recovered 0.1 s torso push [N] vs direction (support sole frame, 90 = left)", fontsize=10,
                     y=1.06)
        path = os.path.join(folder, f"push_battery_{scenario}.png")
        fig.savefig(path, dpi=100, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths


# ----- strong-push protocol ------------------------------------------------------------------------------
def strong_pushes(plan, seed: int):
    """The strong-push schedule of one seed (``StrongPushConfig``'s defaults: a 0.1 s torso push every 2 s from
    2.5 s (+ U(0, 0.8)), magnitude U(20, 80) N, direction U(0, 2 pi), until the plan ends)."""
    return strong_push_schedule(plan.t_end, np.random.default_rng(seed), StrongPushConfig(body_name=PUSH_BODY))


def run_strong_pushes(base, *, controllers, seeds: int, log=print, partial: str | None = None) -> dict:
    """{controller: success, runs, Wilson interval, episodes} over ``seeds`` seeds (the same pushes for every
    controller; seeds are the outer loop, so an interrupted run has the same seeds for all; ``partial``: JSON
    rewritten after each seed)."""
    route = load_scenario("validation_route")
    configs = {c: controller_config(dataclasses.replace(base, planner=route.planner), c) for c in controllers}
    plan = plan_footsteps(route.planner)
    episodes: dict = {c: [] for c in controllers}
    results: dict = {}
    t0 = time.perf_counter()
    for seed in range(seeds):
        pushes = strong_pushes(plan, seed)
        for controller, config in configs.items():
            outcome = run_episode(with_disturbances(config, pushes=pushes))
            episodes[controller].append({"seed": seed, "success": outcome.success, "reason": outcome.reason,
                                         "steps": outcome.steps_completed, "pushes": len(pushes)})
            log(f"[{time.perf_counter() - t0:6.0f} s] {controller} seed {seed}: "
                f"{'success' if outcome.success else outcome.reason} ({outcome.steps_completed}/"
                f"{outcome.steps_planned} steps, {len(pushes)} pushes)")
        for controller, eps in episodes.items():
            k = sum(o["success"] for o in eps)
            lo, hi = wilson_interval(k, len(eps))
            results[controller] = {"success": k, "runs": len(eps), "wilson95": [lo, hi], "episodes": eps}
        if partial is not None:
            write_json(partial, results)
    return results


def strong_markdown(results: dict) -> list[str]:
    lines = ["| IS-MPC | success | 95 % Wilson interval | failures by cause | steps walked (mean, of 25) |",
             "|---|---|---|---|---|"]
    for controller, r in results.items():
        causes: dict = {}
        for o in r["episodes"]:
            if not o["success"]:
                causes[o["reason"]] = causes.get(o["reason"], 0) + 1
        fails = ", ".join(f"{k}: {v}" for k, v in causes.items()) or "-"
        steps = float(np.mean([o["steps"] for o in r["episodes"]])) if r["episodes"] else float("nan")
        lines.append(f"| {controller} | {r['success']}/{r['runs']} = {100 * r['success'] / r['runs']:.0f} % | "
                     f"[{100 * r['wilson95'][0]:.0f}, {100 * r['wilson95'][1]:.0f}] % | {fails} | {steps:.1f} |")
    return lines + [""]


# ----- CLI -----------------------------------------------------------------------------------------------
def choice_list(text: str, allowed, name: str) -> list[str]:
    """The comma-separated entries of option ``name``, each one of ``allowed`` (UsageError naming the value)."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in items if t not in allowed]
    if bad or not items:
        raise UsageError(f"{name} {text!r}: allowed: {', '.join(allowed)} (comma-separated)")
    return items


def add_battery_arguments(parser) -> None:
    """Options of the battery and the strong-push protocol (also added to humanoid-push-study)."""
    parser.add_argument("--battery", action="store_true", help="push battery: directions x phases x walks, "
                        "bisection, one table per controller")
    parser.add_argument("--strong-pushes", type=int, default=0, metavar="SEEDS",
                        help="strong-push protocol on the validation route over SEEDS seeds (0: skip)")
    parser.add_argument("--controllers", default=",".join(CONTROLLERS),
                        help=f"comma-separated subset of {', '.join(CONTROLLERS)}")
    parser.add_argument("--scenarios", default="straight,turning", help="battery walks: straight, turning")
    parser.add_argument("--phases", default="ds,early,mid,late", help="battery phases: ds, early, mid, late")
    parser.add_argument("--directions", default="all",
                        help=f"battery directions: {', '.join(DIRECTION_SETS)} or comma-separated degrees")
    parser.add_argument("--battery-max-force", type=float, default=200.0, help="bisection bound, N (default 200)")
    parser.add_argument("--battery-iterations", type=int, default=6, help="bisection steps (default 6: 3.1 N)")
    parser.add_argument("--resume", action="store_true", help="battery: take the cells of an interrupted run "
                        "(push_battery.partial.json in --out) that used the same push time, bound and steps")


def parse_directions(text: str, name: str = "--directions") -> tuple[int, ...]:
    """A `DIRECTION_SETS` name or comma-separated degrees (option ``name``, for the error)."""
    if text in DIRECTION_SETS:
        return DIRECTION_SETS[text]
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"{name} {text!r}: allowed: {', '.join(DIRECTION_SETS)} or degrees like 90,270") from None


def run_battery_args(args, base, out: str, log=print) -> list[str]:
    """Runs what ``--battery`` / ``--strong-pushes`` ask for; writes the files; returns the markdown lines."""
    controllers = choice_list(args.controllers, CONTROLLERS, "--controllers")
    check_range("--strong-pushes", args.strong_pushes, 0, 100_000)
    os.makedirs(out, exist_ok=True)
    lines: list[str] = []
    if args.battery:
        if not 1 <= args.battery_iterations <= 12:
            raise UsageError(f"--battery-iterations {args.battery_iterations}: allowed 1..12")
        if not 0.0 < args.battery_max_force <= 2000.0:
            raise UsageError(f"--battery-max-force {args.battery_max_force}: allowed (0, 2000] N")
        scenarios = choice_list(args.scenarios, tuple(SCENARIOS), "--scenarios")
        phases = choice_list(args.phases, tuple(PHASES), "--phases")
        directions = parse_directions(args.directions)
        partial = os.path.join(out, "push_battery.partial.json")
        previous = None
        if args.resume and os.path.exists(partial):
            with open(partial) as f:
                previous = json.load(f)
        results = run_battery(base, controllers=controllers, scenarios=scenarios, phases=phases,
                              directions=directions, high=args.battery_max_force,
                              iterations=args.battery_iterations, log=log,
                              partial=partial, previous=previous)
        md = battery_markdown(results, high=args.battery_max_force, iterations=args.battery_iterations)
        with open(os.path.join(out, "push_battery.json"), "w") as f:
            json.dump(results, f, indent=2)
        with open(os.path.join(out, "push_battery.md"), "w") as f:
            f.write("\n".join(md))
        for path in polar_plots(results, out):
            log(f"plot: {path}")
        lines += md
    if args.strong_pushes > 0:
        results = run_strong_pushes(base, controllers=controllers, seeds=args.strong_pushes, log=log,
                                    partial=os.path.join(out, "strong_pushes.partial.json"))
        md = ["### Strong pushes (validation route, a 20-80 N push about every 2 s)", ""] + strong_markdown(results)
        with open(os.path.join(out, "strong_pushes.json"), "w") as f:
            json.dump(results, f, indent=2)
        with open(os.path.join(out, "strong_pushes.md"), "w") as f:
            f.write("\n".join(md))
        lines += md
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m leglab.examples.push_battery", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_battery_arguments(parser)
    parser.add_argument("--out", default=os.path.join("out", "push_battery"), help="output folder")
    parser.add_argument("--merge", nargs="+", metavar="JSON", help="merge battery JSON files (e.g. of reduced or "
                        "interrupted runs) into one comparison table and polar plots in --out; runs nothing")
    args = parser.parse_args(argv)
    if args.merge:
        results = merge_results(args.merge)
        os.makedirs(args.out, exist_ok=True)
        lines = comparison_markdown(results)
        with open(os.path.join(args.out, "push_battery_comparison.md"), "w") as f:
            f.write("\n".join(lines))
        for path in polar_plots(results, args.out):
            print(f"plot: {path}")
        print("\n".join(lines))
        return 0
    if not args.battery and args.strong_pushes <= 0:
        raise UsageError("nothing to do: give --battery and/or --strong-pushes SEEDS")
    lines = run_battery_args(args, load_scenario("straight"), args.out, log=lambda m: print(m, flush=True))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except UsageError as e:
        print(f"push_battery: error: {e}", file=sys.stderr)
        sys.exit(2)
