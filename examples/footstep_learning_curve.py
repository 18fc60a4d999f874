r"""``leglab eval humanoid-footstep --curve RUN``: held-out success of every kept checkpoint of a training run.

The training logs' ``curriculum/success`` is measured at the curriculum level of the moment, so it cannot show
learning. This evaluates each checkpoint of ``RUN/checkpoints`` (a run trained with ``train.keep_checkpoints=0``
keeps them all) and of ``RUN/kept`` (copies of checkpoints that the rotation removed) on fixed held-out conditions
and seeds, beside IS-MPC alone on the same seeds::

    leglab eval humanoid-footstep --curve out/footstep_lip_pretrain --conditions strong_pushes,forces \
        --episodes 20 --seed 5000 --report out/curve          # the env of the run's config.yaml
    leglab eval humanoid-footstep --curve out/footstep_lip_pretrain --model g1 ...   # zero-shot on the G1

Writes ``learning_curve.csv`` (one row per checkpoint and condition: agent steps, training wall time, successes,
episodes, Wilson interval, mean footsteps landed: the finer measure while success is rare) and ``learning_curve.png`` (success against agent steps and against wall time) into
``--report``. ``--compare`` draws several runs' CSVs on one figure (a run's wall axis shifted by its offset, e.g. the
pretraining before a fine-tune)::

    leglab eval humanoid-footstep --compare A/learning_curve.csv:"G1 alone" \
        --compare B/learning_curve.csv:"LIP pretrain + G1 fine-tune":14067 --conditions strong_pushes --report DIR
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from typing import Callable

import numpy as np

from leglab.errors import UsageError, check_output_dir
from leglab.examples.stats import wilson_interval
from leglab.training import checkpoints, sb3_runner
from leglab.training.tasks.humanoid_footstep import make_env


def curve_checkpoints(run_dir: str, every: int = 1) -> list[tuple[int, float, str]]:
    """(agent steps, training wall time [s], checkpoint folder) of the complete checkpoints of a run, in
    ``run_dir/checkpoints`` and ``run_dir/kept``, oldest first; every ``every``-th one, always with the newest."""
    found: dict[int, tuple[float, str]] = {}
    for base in (checkpoints.folder(run_dir), os.path.join(run_dir, "kept")):
        if not os.path.isdir(base):
            continue
        for name in sorted(os.listdir(base)):
            manifest = os.path.join(base, name, checkpoints.MANIFEST)
            if not name.startswith("step_") or not os.path.isfile(manifest):
                continue
            with open(manifest) as f:
                meta = json.load(f)
            found.setdefault(int(meta["timesteps"]), (float(meta.get("wall_s", 0.0)), os.path.join(base, name)))
    if not found:
        raise UsageError(f"--curve {run_dir!r}: no checkpoints in {checkpoints.folder(run_dir)} or "
                         f"{os.path.join(run_dir, 'kept')}")
    steps = sorted(found)
    picked = steps[::max(1, every)]
    if picked[-1] != steps[-1]:
        picked.append(steps[-1])
    return [(k, *found[k]) for k in picked]


def start_policy(init_from: str) -> tuple[str, str] | None:
    """(model.zip, vecnormalize.pkl) of a run's ``train.init_from`` (a checkpoint folder or a model zip with its
    statistics beside it): the policy a run started from, its curve's point at 0 agent steps; None when it has none
    or the files are not there."""
    if not init_from:
        return None
    folder, model = ((init_from, os.path.join(init_from, "model.zip")) if os.path.isdir(init_from)
                     else (os.path.dirname(os.path.abspath(init_from)), init_from))
    stats = os.path.join(folder, "vecnormalize.pkl")
    return (model, stats) if os.path.isfile(model) and os.path.isfile(stats) else None


def evaluate_curve(args, base, conditions: list[str], *, condition_overrides: dict, run_episode: Callable,
                   load_policy: Callable, init_from: str = "") -> int:
    """Evaluates every picked checkpoint of ``args.curve`` under ``conditions`` (the eval verb's env ``base``; the
    verb's ``CONDITIONS`` table, episode runner and policy loader, so both evaluate alike), after the policy the run
    started from (``init_from``, the run's ``train.init_from``, at 0 agent steps and 0 s) where it has one."""
    from tqdm import tqdm

    if not args.report:
        raise UsageError("--curve needs --report DIR (where learning_curve.csv and .png go)")
    check_output_dir("--report", args.report)
    picked = [(steps, wall, os.path.join(folder, "model.zip"), os.path.join(folder, "vecnormalize.pkl"))
              for steps, wall, folder in curve_checkpoints(args.curve, args.every)]
    start = start_policy(init_from)
    if start is not None:
        picked.insert(0, (0, 0.0, *start))
        print(f"learning curve of {args.curve}: from its train.init_from {init_from} (at 0 agent steps)")
    print(f"learning curve of {args.curve}: {len(picked)} checkpoints, model {base.model}, plan {args.plan}, "
          f"{args.episodes} episodes per condition from seed {args.seed}")
    rows = []
    for cond in conditions:
        overrides = dict(condition_overrides[cond])
        overrides["strong_pushes"] = dataclasses.replace(base.strong_pushes,
                                                         enabled=bool(overrides.pop("strong_pushes", False)))
        env = make_env(dataclasses.replace(base, plans=[args.plan], **overrides))
        seeds = range(args.seed, args.seed + args.episodes)
        stats = [run_episode(env, None, s, args.plan) for s in seeds]
        k, landed = sum(s.success for s in stats), float(np.mean([s.footsteps_landed for s in stats]))
        lo, hi = wilson_interval(k, args.episodes)
        print(f"{cond}: IS-MPC alone {k}/{args.episodes} [{100 * lo:.0f}-{100 * hi:.0f}] %, "
              f"footsteps landed {landed:.1f}")
        print("| agent steps | wall [h] | agent success | 95 % Wilson | footsteps landed (mean) |\n|---|---|---|---|---|")
        rows.append((cond, "IS-MPC", 0, 0.0, k, args.episodes, lo, hi, landed))
        for steps, wall, model_zip, stats in tqdm(picked, desc=cond, unit="checkpoint", file=sys.stderr):
            act = sb3_runner.policy_fn(load_policy(model_zip, env), stats)
            stats = [run_episode(env, act, s, args.plan) for s in seeds]
            k, landed = sum(s.success for s in stats), float(np.mean([s.footsteps_landed for s in stats]))
            lo, hi = wilson_interval(k, args.episodes)
            rows.append((cond, "agent", steps, wall, k, args.episodes, lo, hi, landed))
            tqdm.write(f"| {steps} | {wall / 3600:.2f} | {k}/{args.episodes} | [{100 * lo:.0f}, {100 * hi:.0f}] % | "
                       f"{landed:.1f} |", file=sys.stdout)
        env.close()
    for path in write_curve(rows, args.report, f"{base.model}, plan {args.plan}"):
        print(f"curve: {path}")
    return 0


def parse_compare(text: str) -> tuple[str, str, float]:
    """(learning_curve.csv, label, wall offset [s]) of one ``--compare CSV:LABEL[:WALL_OFFSET_S]``."""
    parts = text.split(":")
    if len(parts) not in (2, 3) or not parts[0] or not parts[1]:
        raise UsageError(f"--compare {text!r}; allowed: CSV:LABEL or CSV:LABEL:WALL_OFFSET_S")
    if not os.path.isfile(parts[0]):
        raise UsageError(f"--compare {text!r}: no such file {parts[0]!r}")
    try:
        offset = float(parts[2]) if len(parts) == 3 else 0.0
    except ValueError:
        raise UsageError(f"--compare {text!r}: wall offset {parts[2]!r} is not a number of seconds") from None
    return parts[0], parts[1], offset


def compare_curves(curves: list[tuple[str, str, float]], folder: str, condition: str) -> str:
    """learning_curves_compared.png in ``folder``: held-out success and footsteps landed of several runs'
    ``learning_curve.csv`` under ``condition`` against agent steps and against training wall time, each run's wall
    axis shifted by its offset (e.g. the LIP pretraining's wall time before a G1 fine-tune); IS-MPC alone dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(folder, exist_ok=True)
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex="col")
    baseline = None
    for csv, label, offset in curves:
        rows = [r for r in np.genfromtxt(csv, delimiter=",", names=True, dtype=None, encoding="utf-8", ndmin=1)
                if r["condition"] == condition]
        if not rows:
            raise UsageError(f"--compare {csv!r}: no rows of condition {condition!r}")
        agent = [r for r in rows if r["controller"] == "agent"]
        baseline = baseline or next((r for r in rows if r["controller"] == "IS-MPC"), None)
        for col, x in enumerate((lambda r: r["agent_steps"], lambda r: (r["wall_s"] + offset) / 3600)):
            xs = [x(r) for r in agent]
            line, = axes[0, col].plot(xs, [r["successes"] / r["episodes"] for r in agent], "o-", ms=3, label=label)
            axes[0, col].fill_between(xs, [r["wilson_lo"] for r in agent], [r["wilson_hi"] for r in agent],
                                      color=line.get_color(), alpha=0.15)
            axes[1, col].plot(xs, [r["footsteps_landed"] for r in agent], "o-", ms=3, color=line.get_color())
    if baseline is not None:
        for col in range(2):
            axes[0, col].axhline(baseline["successes"] / baseline["episodes"], color="k", ls="--", lw=1,
                                 label="IS-MPC alone")
            axes[1, col].axhline(baseline["footsteps_landed"], color="k", ls="--", lw=1)
    return _save_curve_figure(fig, axes, ("agent steps (on the evaluated model)",
                                          "training wall time [h] (with each run's offset)"),
                              f"held-out success, {condition}", os.path.join(folder, "learning_curves_compared.png"))


def _save_curve_figure(fig, axes, xlabels: tuple[str, str], success_label: str, png: str, title: str = "") -> str:
    """Labels, grid, the success axes' [0, 1] range and the legend of a 2x2 curve figure (success over footsteps
    landed; agent steps, wall time); saves it to ``png``."""
    import matplotlib.pyplot as plt

    axes[1, 0].set_xlabel(xlabels[0])
    axes[1, 1].set_xlabel(xlabels[1])
    axes[0, 0].set_ylabel(success_label)
    axes[1, 0].set_ylabel("footsteps landed (mean)")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    for ax in axes[0]:
        ax.set_ylim(-0.02, 1.02)
    axes[0, 0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)
    return png


def write_curve(rows: list[tuple], folder: str, title: str) -> list[str]:
    """learning_curve.csv and learning_curve.png of ``evaluate_curve``'s rows into ``folder``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(folder, exist_ok=True)
    csv = os.path.join(folder, "learning_curve.csv")
    with open(csv, "w") as f:
        f.write("condition,controller,agent_steps,wall_s,successes,episodes,wilson_lo,wilson_hi,footsteps_landed\n")
        for cond, who, steps, wall, k, n, lo, hi, landed in rows:
            f.write(f"{cond},{who},{steps},{wall:.1f},{k},{n},{lo:.4f},{hi:.4f},{landed:.2f}\n")
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex="col")
    xs = (lambda r: r[2], lambda r: r[3] / 3600)
    for cond in dict.fromkeys(r[0] for r in rows):
        agent = [r for r in rows if r[0] == cond and r[1] == "agent"]
        base = [r for r in rows if r[0] == cond and r[1] == "IS-MPC"]
        for col, x in enumerate(xs):
            line, = axes[0, col].plot([x(r) for r in agent], [r[4] / r[5] for r in agent], "o-", ms=3,
                                      label=f"agent, {cond}")
            axes[0, col].fill_between([x(r) for r in agent], [r[6] for r in agent], [r[7] for r in agent],
                                      color=line.get_color(), alpha=0.15)
            axes[1, col].plot([x(r) for r in agent], [r[8] for r in agent], "o-", ms=3, color=line.get_color())
            if base:
                axes[0, col].axhline(base[0][4] / base[0][5], color=line.get_color(), ls="--", lw=1,
                                     label=f"IS-MPC alone, {cond}")
                axes[1, col].axhline(base[0][8], color=line.get_color(), ls="--", lw=1)
    png = _save_curve_figure(fig, axes, ("agent steps", "training wall time [h]"),
                             "held-out success (95 % Wilson band)", os.path.join(folder, "learning_curve.png"), title)
    return [csv, png]
