"""The README's results tables beyond the first four, each made by leglab's own verbs (see ``report.py``).

Every maker has the signature ``(quick, scratch) -> (commands run, markdown table)``: ``quick`` makes a small
version for the test suite, ``scratch`` is a folder for the runs' own files. A table is built from what the
verbs print or write (their markdown files and JSON), never from stored figures.
"""

from __future__ import annotations

import contextlib
import glob
import io
import json
import multiprocessing
import os
import re
import shutil
from concurrent.futures import ProcessPoolExecutor
from typing import Sequence

import numpy as np

from leglab import cli
from leglab.errors import UsageError
from leglab.examples.ant_study import DEFAULT_RUNS as ANT_STUDY_RUNS
from leglab.examples.push_battery import (battery_markdown, merge_results, polar_plots, strong_markdown,
                                          summary_markdown)
from leglab.training.policies import shipped_policy_dir

DOCS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs")


def leglab(argv: Sequence[str]) -> str:
    """Runs ``leglab ARGV`` in this process; its stdout. A non-zero exit is an error naming the command."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = cli.main(list(argv))
    if rc not in (0, None):
        raise UsageError(f"report: `leglab {' '.join(argv)}` exited {rc}")
    return out.getvalue()


def markdown_tables(text: str) -> dict[str, list[dict[str, str]]]:
    """The pipe tables of a markdown text, keyed by the nearest heading above each (rows as header -> cell)."""
    tables: dict[str, list[dict[str, str]]] = {}
    heading, header, rows = "", None, []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if header is None:
                header = cells
            elif not set("".join(cells)) <= set("-: "):
                rows.append(dict(zip(header, cells)))
            continue
        if header is not None:
            tables[heading] = rows
            header, rows = None, []
        if line.startswith("#"):
            heading = line.lstrip("#").strip()
    return tables


# ----- three-link biped -------------------------------------------------------------------------------------
def biped3(quick: bool, scratch: str) -> tuple[list[list[str]], str]:
    """PD, TD3 and DDPG side by side from two ``eval biped3 --report`` runs."""
    policies = shipped_policy_dir("biped3")
    runs = {"TD3 agent": ("both", os.path.join(policies, "policy.zip")),
            "DDPG agent": ("agent", os.path.join(policies, "ddpg.zip"))}
    commands, reports = [], {}
    for label, (controller, policy) in runs.items():
        out = os.path.join(scratch, "biped3_" + label.split()[0].lower())
        argv = ["eval", "biped3", "--report", out, "--controller", controller, "--policy", policy, "--seed", "0"]
        argv += ["--quick"] if quick else []
        leglab(argv)
        commands.append(argv)
        with open(os.path.join(out, "report.md")) as f:
            reports[label] = markdown_tables(f.read())
    return commands, biped3_table(reports)


def biped3_table(reports: dict[str, dict[str, list[dict[str, str]]]]) -> str:
    """The side-by-side table from the parsed ``eval biped3 --report`` files ("TD3 agent": the PD + TD3 report,
    "DDPG agent": the DDPG one)."""
    columns = {"PD (virtual constraints)": (reports["TD3 agent"], "pd"), "TD3 agent": (reports["TD3 agent"], "agent"),
               "DDPG agent": (reports["DDPG agent"], "agent")}

    def pick(heading_start: str, controller: str, tables) -> list[dict[str, str]]:
        for heading, rows in tables.items():
            if heading.startswith(heading_start):
                return [r for r in rows if r.get("controller", "").strip("*").split()[0] == controller]
        return []

    def cell(name: str, tables, controller: str) -> str:
        if name == "gait":
            r = pick("Gait quality", controller, tables)
            if not r or r[0]["mean velocity [m/s]"] == "-":
                return r[0]["outcome"] if r else "-"
            r = r[0]
            return (f"{r['mean velocity [m/s]']} m/s / {r['step length [m]']} m / {r['step frequency [steps/s]']} Hz; "
                    f"CoT {r['CoT (mech.)']}")
        if name == "long":
            r = pick("Stability", controller, tables)
            return (f"{r[0]['steps reached']} steps ({r[0]['outcome']}), limit-cycle spread "
                    f"{r[0]['limit-cycle spread of the last 20 post-impact states (q1, q2, q3)']}") if r else "-"
        if name == "targets":
            rows = [r for r in pick("Steady-state velocity", controller, tables) if r.get("target [m/s]")]
            ok = [r for r in rows if r["outcome"] == "ok"]
            if not ok:
                return "-"
            v = [float(r["velocity [m/s]"]) for r in ok]
            return f"{min(v):.3f}–{max(v):.3f} m/s ({len(ok)} of {len(rows)} targets)"
        if name == "push":
            r = pick("External push", controller, tables)
            return (f"{r[0]['largest push survived [N]']} N / −{r[0]['largest pull survived [N]'].lstrip('-')} N"
                    if r else "-")
        if name in ("noise_q", "noise_dq"):
            r = pick("Measurement noise", controller, tables)
            if not r:
                return "-"
            keys = [k for k in r[0] if k != "controller"]
            keys = keys[:3] if name == "noise_q" else keys[3:]
            return ", ".join(r[0][k] for k in keys)
        raise KeyError(name)

    rows = [("velocity / step length / frequency (30 steps); cost of transport", "gait"),
            ("long run (1000 steps; --quick: 100)", "long"),
            ("steady-state velocity over the target sweep", "targets"),
            ("largest hip push / pull (step 10, 0.2 s, 20 more steps)", "push"),
            ("largest noise σ on q1, q2, q3 [rad]", "noise_q"),
            ("largest noise σ on q1', q2', q3' [rad/s]", "noise_dq")]
    lines = ["| | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    for label, name in rows:
        lines.append(f"| {label} | " + " | ".join(cell(name, t, c) for t, c in columns.values()) + " |")
    return "\n".join(lines)


# ----- footstep agent ----------------------------------------------------------------------------------------
_SUMMARY = re.compile(r"^\s+(IS-MPC|agent)\s+success (\d+)/(\d+) = .*?\[95 % CI ([\d.]+)-([\d.]+)\]\s+failures: (.*?) "
                      r"\((\d+) before the first touchdown\)")


def _rate(cell: tuple) -> str:
    """ "k/n = p % [lo–hi]" of (k, n, lo %, hi %, ...)."""
    return f"{cell[0]}/{cell[1]} = {100 * cell[0] / cell[1]:.0f} % [{cell[2]:.0f}–{cell[3]:.0f}]"


def footstep_agent(quick: bool, scratch: str) -> tuple[list[list[str]], str]:
    """IS-MPC alone and the shipped hybrid agent on the held-out validation route, per condition."""
    policy = os.path.join(shipped_policy_dir("humanoid_footstep"), "hybrid", "policy.zip")
    argv = ["eval", "humanoid-footstep", "--policy", policy, "--episodes", "1" if quick else "50", "--seed", "1000",
            "--conditions", "forces" if quick else "forces,slope,both"]
    if quick:
        argv += ["--plan", "spot"]
    text = leglab(argv)
    labels = {"forces": "random forces, flat", "slope": "slope", "both": "forces + slope"}
    lines = ["| condition | IS-MPC alone | hybrid agent | IS-MPC failures before the first touchdown |",
             "|---|---|---|---|"]
    condition = None
    cells: dict[str, tuple] = {}
    for line in text.splitlines() + ["end:"]:
        if re.match(r"^\w+:$", line):
            if condition and cells:
                k, n, early = cells["IS-MPC"][0], cells["IS-MPC"][1], cells["IS-MPC"][5]
                lines.append(f"| {labels[condition]} | {_rate(cells['IS-MPC'])} | {_rate(cells['agent'])} | "
                             f"{early} of {n - k} |")
            condition, cells = line[:-1], {}
            continue
        m = _SUMMARY.match(line)
        if m:
            cells[m.group(1)] = (int(m.group(2)), int(m.group(3)), float(m.group(4)), float(m.group(5)), m.group(6),
                                 int(m.group(7)))
    return [argv], "\n".join(lines)


# ----- IS-MPC push battery and strong pushes ---------------------------------------------------------------
def push_battery(quick: bool, scratch: str) -> tuple[list[list[str]], str]:
    """The three IS-MPC controllers side by side: the full battery (8 directions x 4 phases, straight and turning
    walks, one process per walk; ``--resume`` takes the cells of an interrupted report), and the polar plots in
    docs/."""
    commands, paths = [], []
    for scenario in ("straight", "turning"):
        out = os.path.join(scratch, f"battery_{scenario}")
        argv = ["run", "humanoid-push-study", "--battery", "--scenarios", scenario, "--out", out]
        if quick:
            argv += ["--phases", "mid", "--directions", "lateral", "--battery-iterations", "1",
                     "--battery-max-force", "10", "--controllers", "fixed"]
        else:
            argv += ["--resume"]
        commands.append(argv)
        paths.append(os.path.join(out, "push_battery.json"))
    if quick:
        for argv in commands:
            leglab(argv)
    else:
        with ProcessPoolExecutor(len(commands), mp_context=multiprocessing.get_context("spawn")) as pool:
            list(pool.map(leglab, commands))
    results = merge_results(paths)
    if not quick:
        for path in polar_plots(results, scratch):
            shutil.copy(path, os.path.join(DOCS, os.path.basename(path)))
    lines = summary_markdown(results) + battery_markdown(results, high=10.0 if quick else 200.0,
                                                         iterations=1 if quick else 6)
    text = re.sub(r"^### (.*)$", r"**\1**", "\n".join(lines), flags=re.M)  # the README gives the headings
    return commands, text.strip()


def strong_pushes(quick: bool, scratch: str) -> tuple[list[list[str]], str]:
    """Success under a 20-80 N push about every 2 s on the validation route, per IS-MPC controller."""
    out = os.path.join(scratch, "strong_pushes")
    argv = ["run", "humanoid-push-study", "--strong-pushes", "1" if quick else "50", "--out", out]
    if quick:
        argv += ["--controllers", "fixed"]
    leglab(argv)
    with open(os.path.join(out, "strong_pushes.json")) as f:
        results = json.load(f)
    return [argv], "\n".join(strong_markdown(results)).strip()


# ----- Go2 ---------------------------------------------------------------------------------------------------
_BIN = re.compile(r"^(\[[\d.]+, [\d.]+\)|overall)\s+(\d+)\s+([\d.nan]+)\s+([\d.nan]+)\s+(\d+)")


def _go2_eval(argv: list[str]) -> dict[str, tuple[int, str, str, int]]:
    rows = {}
    for line in leglab(argv).splitlines():
        m = _BIN.match(line)
        if m:
            rows[m.group(1)] = (int(m.group(2)), m.group(3), m.group(4), int(m.group(5)))
    return rows


GO2_SCRATCH_POLICY = os.path.join(shipped_policy_dir("go2"), "scratch", "low_speed_scratch.zip")
"""PPO from scratch (no prior), the same run settings and agent steps as the shipped prior + residual policy."""
GO2_CONTINUED_POLICY = os.path.join(shipped_policy_dir("go2"), "low_speed_tg_continued", "model.zip")
"""The shipped low-speed policy trained on from its 401 k checkpoint (``--init-from``): its run counts steps from 0."""
GO2_CONTINUED_FROM_STEPS = 401408
"""Agent steps of that checkpoint (the x offset of the continued run's learning curve)."""
GO2_ROBUST_POLICY = os.path.join(shipped_policy_dir("go2"), "low_speed_robust", "model.zip")
"""The continued policy trained on on the box stairs with pushes (``--init-from`` the continued policy)."""
GO2_MIXED_POLICY = os.path.join(shipped_policy_dir("go2"), "low_speed_mixed", "model.zip")
"""The stairs + pushes policy trained on on the mixed terrain, then with idle periods and the paper's friction."""
GO2_HIGH_SPEED_POLICY = os.path.join(shipped_policy_dir("go2"), "high_speed", "model.zip")
"""The high-speed policy: the continued low-speed policy trained on with commands up to 2 m/s (the paper's way)."""
GO2_FLAT = ["--set", "env.terrain.kind=flat"]
"""Flat ground for a row (a shipped policy is evaluated in its own config's terrain otherwise)."""
GO2_PAPER_FRICTION = ["--set", "env.randomization.friction_combine=average"]
"""Every policy evaluated in the paper's contact friction, 0.175-0.9 (the earlier runs' configs say direct)."""
GO2_HIGH_SPEED_COMMANDS = ["--set", "env.command_vx=[-2.0, 2.0]"]
"""The high-speed evaluation's commands: v_x in [-2, 2] m/s (v_y in [-0.5, 0.5], w_z in [-1, 1] as the goal's)."""


def _go2_runs(who: dict[str, str], commands: list[list[str]]):
    """``run(extra)`` -> {name: `_go2_eval` rows} of ``leglab eval go2`` for each policy of ``who`` (name -> policy
    file) with ``extra`` arguments and seed 0 (each command appended to ``commands``); ``cells(results, bin)`` ->
    the table cells "RMSE v_xy / w_z, falls" of one bin."""

    def run(extra: list[str]) -> dict:
        results = {}
        for name, file in who.items():
            argv = ["eval", "go2", "--policy-file", file, *extra, *GO2_PAPER_FRICTION, "--seed", "0"]
            results[name] = _go2_eval(argv)
            commands.append(argv)
        return results

    def cells(results: dict, b: str) -> str:
        out = []
        for name in who:
            r = results[name].get(b)
            out.append(f"{r[1]} / {r[2]}, {r[3]}" if r else "-")
        return " | ".join(out)

    return run, cells


def _go2_header(who: dict[str, str]) -> list[str]:
    return ["| what | episodes | " + " | ".join(f"{n}: RMSE v_xy (m/s) / w_z (rad/s), falls" for n in who) + " |",
            "|---|---|" + "---|" * len(who)]


def _go2_tracking_rows(tracking: dict, first: str, cells) -> list[str]:
    """One row per speed bin of ``tracking[first]`` (the bins the first policy's evaluation printed), then all."""
    rows = []
    for b in tracking[first]:
        label = "all commands" if b == "overall" else "commanded \\|v_xy\\| in " + b + " m/s"
        rows.append(f"| {label} | {tracking[first][b][0]} | {cells(tracking, b)} |")
    return rows


def go2(quick: bool, scratch: str) -> tuple[list[list[str]], str]:
    """The trotting prior alone, the shipped low-speed policies (prior + residual: 401 k steps, trained on to 1.6 M,
    then on stairs with pushes, then on the mixed terrain with idle periods) and PPO from scratch at 401 k steps, on
    the same seeded episodes in the paper's friction: tracking per speed bin, 100 pushes, and the rough terrains; the
    runs' learning curves in docs/ (not quick)."""
    who = {"prior alone": "prior", "prior + residual": os.path.join(shipped_policy_dir("go2"), "low_speed_tg.zip"),
           "PPO from scratch": GO2_SCRATCH_POLICY, "prior + residual, trained on": GO2_CONTINUED_POLICY,
           "the same, then stairs + pushes": GO2_ROBUST_POLICY,
           "the same, then mixed terrain and idle periods": GO2_MIXED_POLICY}
    episodes, seconds = ("2", "2") if quick else ("20", "10")
    commands: list[list[str]] = []
    run, cells = _go2_runs(who, commands)
    lines = _go2_header(who)
    lines += _go2_tracking_rows(run(["--episodes", episodes, "--episode-sec", seconds, *GO2_FLAT]), "prior alone",
                                cells)
    n_push = "2" if quick else "10"
    pushes = run(["--episodes", "1" if quick else "10", "--pushes", n_push, "--command", "0.3,0,0", *GO2_FLAT])
    lines.append(f"| 0.3 m/s forward, {n_push} pushes of 50 N for 0.1 s per episode | "
                 f"{pushes['prior alone']['overall'][0]} | {cells(pushes, 'overall')} |")
    for kind in ("slope", "steps", "obstacles"):
        terrain = run(["--episodes", "1" if quick else "10", "--episode-sec", "2" if quick else "8", "--command",
                       "0.3,0,0", "--set", f"env.terrain.kind={kind}"])
        lines.append(f"| terrain `{kind}` (env.terrain defaults), 0.3 m/s forward | "
                     f"{terrain['prior alone']['overall'][0]} | {cells(terrain, 'overall')} |")
    if not quick:
        curves = {"prior + residual": (os.path.join(shipped_policy_dir("go2"), "learning_curve.csv"), 0),
                  "PPO from scratch": (os.path.join(os.path.dirname(GO2_SCRATCH_POLICY), "learning_curve.csv"), 0),
                  "prior + residual, trained on": (os.path.join(os.path.dirname(GO2_CONTINUED_POLICY),
                                                                "learning_curve.csv"), GO2_CONTINUED_FROM_STEPS)}
        go2_learning_curves(curves, os.path.join(DOCS, "go2_prior_vs_scratch.png"))
    return commands, "\n".join(lines)


def go2_high_speed(quick: bool, scratch: str) -> tuple[list[list[str]], str]:
    """The high-speed policy against the low-speed one it was trained from, on the same seeded episodes with
    commands up to 2 m/s forward and backward: tracking per speed bin, falls."""
    who = {"low-speed policy (1.6 M steps)": GO2_CONTINUED_POLICY, "high-speed policy": GO2_HIGH_SPEED_POLICY}
    commands: list[list[str]] = []
    run, cells = _go2_runs(who, commands)
    episodes, seconds = ("2", "2") if quick else ("40", "10")
    tracking = run(["--episodes", episodes, "--episode-sec", seconds, *GO2_HIGH_SPEED_COMMANDS, *GO2_FLAT])
    first = next(iter(who))
    return commands, "\n".join(_go2_header(who) + _go2_tracking_rows(tracking, first, cells))


def go2_learning_curves(csv_by_name: dict[str, tuple[str, int]], path: str, window: int = 20) -> str:
    """Episode length, fall share and tracking RMSE of training rollouts against agent steps, one line per run
    (name -> (learning_curve.csv, agent steps before the run's first step)), running means over ``window``
    rollouts, as a PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for name, (csv, offset) in csv_by_name.items():
        data = np.genfromtxt(csv, delimiter=",", names=True)
        steps = data["timesteps"] + offset
        for ax, key, label in zip(axes, ("mean_length", "fall_fraction", "tracking_rmse_xy"),
                                  ("episode length [agent steps]", "episodes ending in a fall [-]",
                                   "tracking RMSE v_xy [m/s]")):
            y = np.convolve(data[key], np.ones(window) / window, mode="valid")
            ax.plot(steps[window - 1:], y, label=name)
            ax.set_xlabel("agent steps")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle("Go2 low-speed policy: trotting prior + residual vs PPO from scratch (training rollouts)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ----- Go2 course (autonomy) --------------------------------------------------------------------------------
def _go2_course_report(argv: list[str], out: str) -> str:
    """Runs ``leglab eval go2-course`` with ``--out out``; its report.md without the title and the wall time."""
    leglab(argv)
    with open(os.path.join(out, "report.md")) as f:
        text = f.read()
    text = re.sub(r"^# .*\n\n", "", text)
    text = re.sub(r"^## (.*)$", r"**\1**", text, flags=re.M)  # the README gives the headings
    return re.sub(r"\n\n\(\d+ s wall\)\s*$", "", text).strip()


def go2_course(quick: bool, scratch: str) -> tuple[list[list[str]], str]:
    """Course runs per escape strategy (completion, course time, falls, escapes) and leg-odometry stuck detection
    against the simulator's ground truth."""
    out = os.path.join(scratch, "go2_course")
    argv = ["eval", "go2-course", "--runs", "1" if quick else "20", "--seed", "0", "--time-limit",
            "10" if quick else "150", "--set", "max_resets=4", "--set", "experiments=[course]", "--out", out]
    return [argv], _go2_course_report(argv, out)


def go2_falls(quick: bool, scratch: str) -> tuple[list[list[str]], str]:
    """Fall recovery over seeded falls, half on flat ground, half on a 10 deg slope."""
    out = os.path.join(scratch, "go2_falls")
    argv = ["eval", "go2-course", "--falls", "2" if quick else "100", "--seed", "0", "--set", "experiments=[falls]",
            "--set", "fall_time_sec=" + ("2" if quick else "12"), "--out", out]
    return [argv], _go2_course_report(argv, out)


# ----- Ant study ------------------------------------------------------------------------------------------
def ant_study(quick: bool, scratch: str) -> tuple[list[list[str]], str]:
    """The Ant study's tables, rows that have runs (``ANT_STUDY_RUNS``, where ``leglab train ant-study``
    keeps them), ours / the paper's."""
    out = os.path.join(scratch, "ant_study")
    runs = ANT_STUDY_RUNS
    argv = ["eval", "ant-study", "--report", out, "--runs", runs, "--episodes", "1" if quick else "3", "--seed", "0"]
    if not os.path.isdir(runs):  # a fresh checkout: no run trained yet, nothing to evaluate
        return [argv], f"No Ant study runs found in {runs} (`leglab train ant-study` makes them)."
    leglab(argv)
    with open(os.path.join(out, "report.md")) as f:
        text = f.read()
    tables = markdown_tables(text)
    if not quick:  # the README's learning-curve figures, one per algorithm (and with DR)
        for curves in sorted(glob.glob(os.path.join(out, "curves_*_dr*.png"))):
            algo, dr = os.path.basename(curves)[len("curves_"):-len(".png")].split("_")
            shutil.copy(curves, os.path.join(DOCS, f"ant_study_{algo}_curves{'_dr' if dr == 'dr1' else ''}.png"))
    lines = []
    for heading, rows in tables.items():
        if not heading.startswith("Table"):
            continue
        ran = [r for r in rows if r.get("runs (n, steps)", "—") not in ("—", "")]
        if not ran:
            continue
        keys = list(ran[0])
        lines += [f"**{heading}** (ours / paper's)", "", "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
        lines += ["| " + " | ".join(r[k] for k in keys) + " |" for r in ran] + [""]
    claims = text.split("## The paper's claims, checked on these runs", 1)
    if lines and len(claims) == 2:
        lines += ["**The paper's claims, checked on these runs**", "", claims[1].strip()]
    return [argv], "\n".join(lines).strip() or f"No Ant study runs found in {runs}."


# ----- one-leg balance ---------------------------------------------------------------------------------------
def one_leg(quick: bool, scratch: str) -> tuple[list[list[str]], str]:
    """The inverse-dynamics QP on one leg: time balanced over seeds and the largest torso push per direction."""
    out = os.path.join(scratch, "one_leg")
    argv = ["eval", "g1-one-leg", "--controller", "qp", "--seed", "0", "--report", out]
    argv += ["--seeds", "1", "--part", "seeds", "--set", "eval.duration_sec=2.0"] if quick else ["--seeds", "20"]
    leglab(argv)
    part = "seeds" if quick else "all"
    with open(os.path.join(out, f"report_qp_{part}_seed0.md")) as f:
        text = f.read()
    blocks = [b for b in text.split("\n\n") if b.startswith("|")]
    keep = [blocks[0]] + [b for b in blocks if b.startswith("| direction")]
    pushed = os.path.join(scratch, "one_leg_random_pushes")
    argv_pushed = ["eval", "g1-one-leg", "--controller", "qp", "--seed", "100", "--part", "seeds", "--report", pushed,
                   "--set", "qp.random_pushes=true"]
    argv_pushed += ["--seeds", "1", "--set", "eval.duration_sec=2.0"] if quick else ["--seeds", "20",
                                                                                   "--set", "eval.duration_sec=30.0"]
    leglab(argv_pushed)
    with open(os.path.join(pushed, "report_qp_seeds_seed100.md")) as f:
        table = next(b for b in f.read().split("\n\n") if b.startswith("|"))
    keep.insert(1, table.replace("| qp |", "| qp, random torso pushes |"))
    return [argv, argv_pushed], "\n\n".join(keep)
