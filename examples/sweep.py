"""`leglab sweep TASK --grid FILE.yaml`: a grid or random search on Ray Tune over algorithms, config overrides
and seeds, each trial a training run of the task with a budget in agent steps: an RLlib run (``backend: rllib``,
the default) or a ``leglab train TASK`` run with SB3 (``backend: sb3``).

    leglab sweep cartpole --grid examples/sweep_cartpole.yaml --out runs/sweep_cartpole
    leglab sweep cartpole --grid examples/sweep_cartpole.yaml --out runs/sweep_cartpole --resume   # after Ctrl-C
    leglab sweep humanoid-footstep --grid my_grid.yaml --address auto          # unchanged on a Ray cluster

A *cell* is one algorithm with one set of overrides (dotted keys, spelled as ``--set``); each cell runs once per
seed. Grid search takes every combination of the ``grid`` values; random search draws ``num_samples`` cells
from ``random`` (drawn up front from ``sample_seed``, so a resumed sweep has the same cells). Every trial builds
the task's config as ``leglab train TASK --backend rllib`` does (the same dataclass, env id and reward) and
trains until ``budget_steps`` agent steps, reporting each RLlib iteration to Tune and checkpointing every
``checkpoint_every_iterations`` (a resumed trial continues from its checkpoint). With ``backend: sb3`` a trial
runs ``leglab train TASK`` in a subprocess (the train verb's own config, callbacks and checkpoints, in
``sb3_runs/<trial>`` of ``--out``; a resumed trial passes it ``--resume``) and reports the metric from the run's TensorBoard scalars
every ``report_every_sec``.

Output (``--out``): ``tune/`` (Tune's experiment, what --resume restores), ``results.md`` and ``results.csv``
(one row per cell: final metric mean and std over seeds), ``learning_curves.png`` (metric against agent steps,
mean over seeds, band +-1 std).
"""

from __future__ import annotations

import argparse
import csv
import ctypes
import dataclasses
import importlib
import itertools
import json
import os
import signal
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import yaml

from leglab.config import Check, load_config
from leglab.errors import UsageError
from leglab.registry import TASKS
from leglab.training import checkpoints, rllib_runner

SEARCHES = ("grid", "random")
BACKENDS = ("rllib", "sb3")
SB3_RUNS = "sb3_runs"
"""Folder of a sweep's ``backend: sb3`` runs, one per trial, named by the Tune trial."""
SB3_ALGOS = ("ppo", "sac", "td3", "ddpg")
RANDOM_KINDS = ("uniform", "loguniform", "randint", "choice")
REPORTED_TRAIN_METRICS = ("train/policy_loss", "train/vf_loss", "train/entropy", "train/qf_loss", "train/alpha_loss")
"""Learner metrics a trial reports to Tune besides rollout/* (the rest stay in RLlib)."""
STEPS_KEY = "time/total_timesteps"
"""The metric Tune receives that counts agent steps (the x axis of the learning curves)."""


@dataclass
class RandomAxis:
    """One dimension of a random search."""

    kind: str = "uniform"
    """uniform, loguniform (between low and high), randint (integers low..high inclusive) or choice."""
    low: float = 0.0
    """Lower bound (uniform, loguniform, randint), in the key's units."""
    high: float = 1.0
    """Upper bound (uniform, loguniform, randint), in the key's units."""
    values: list[str] = field(default_factory=list)
    """choice: the values, spelled as after ``--set KEY=``."""

    def validate(self, check: Check) -> None:
        check.choice("kind", RANDOM_KINDS)
        if self.kind == "choice" and not self.values:
            check.fail("values", "choice needs one or more values")
        if self.kind != "choice" and not self.low <= self.high:
            check.fail("high", f"high={self.high} is below low={self.low}; allowed: >= low")
        if self.kind == "loguniform" and self.low <= 0:
            check.fail("low", f"low={self.low} is out of range for loguniform; allowed: > 0")


@dataclass
class SweepConfig:
    """What a ``--grid FILE.yaml`` holds."""

    search: str = "grid"
    """grid (every combination of ``grid``) or random (``num_samples`` draws from ``random``)."""
    backend: str = "rllib"
    """What trains a trial: rllib (an RLlib run inside the Tune trial: ppo, sac) or sb3 (the Tune trial runs
    ``leglab train TASK`` with SB3, as the train verb does, task-specific SB3 keys included: ppo, sac, td3, ddpg)."""
    algorithms: list[str] = field(default_factory=lambda: ["ppo"])
    """train.algo of the cells (see ``backend``); crossed with the grid / the random draws."""
    seeds: list[int] = field(default_factory=lambda: [0])
    """train.seed values: every cell runs once per seed; the table gives mean and std over them."""
    budget_steps: int = 10_000
    """Agent steps per trial (all its env runners together)."""
    metric: str = "rollout/ep_rew_mean"
    """Reported metric the table and the plots show (rollout/ep_rew_mean, rollout/ep_len_mean, train/...)."""
    sets: list[str] = field(default_factory=list)
    """Overrides of every trial, spelled as ``--set`` (e.g. "train.n_steps=512")."""
    grid: dict[str, list[str]] = field(default_factory=dict)
    """Grid search: dotted key -> values (each spelled as after ``--set KEY=``); keys combine in alphabetical
    order (Drake's YAML loader sorts them), values in the file's order."""
    random: dict[str, RandomAxis] = field(default_factory=dict)
    """Random search: dotted key -> how to draw it."""
    num_samples: int = 4
    """Random search: cells drawn."""
    sample_seed: int = 0
    """Random search: seed of the draws of the cells."""
    workers: int = 0
    """Env runners per trial (0: a trial samples in its own process, one CPU)."""
    envs_per_worker: int = 1
    """gymnasium sub-envs per env runner (or in the trial process when workers is 0)."""
    max_concurrent_trials: int = 0
    """Trials at once (0: as many as the cluster's CPUs allow)."""
    checkpoint_every_iterations: int = 5
    """rllib: a trial checkpoints every this many RLlib iterations, and at its end (sb3: the run's own
    ``train.checkpoint_every`` and ``train.keep_checkpoints``)."""
    keep_checkpoints: int = 2
    """rllib: newest checkpoints kept per trial (Tune keeps every one otherwise: an off-policy trial's replay
    buffer makes each tens of MB)."""
    report_every_sec: float = 30.0
    """sb3: how often a trial reads its run's TensorBoard metric and reports it to Tune, s."""

    def validate(self, check: Check) -> None:
        check.choice("search", SEARCHES)
        check.range("budget_steps", 1, None)
        check.range("workers", 0, 100_000)
        check.range("envs_per_worker", 1, 1024)
        check.range("num_samples", 1, 100_000)
        check.range("max_concurrent_trials", 0, None)
        check.range("checkpoint_every_iterations", 1, None)
        check.range("keep_checkpoints", 1, None)
        check.range("report_every_sec", 0.1, None)
        check.choice("backend", BACKENDS)
        allowed = SB3_ALGOS if self.backend == "sb3" else rllib_runner.RLLIB_ALGOS
        if not self.algorithms:
            check.fail("algorithms", f"needs one or more of {', '.join(allowed)}")
        for algo in self.algorithms:
            if algo not in allowed:
                check.fail("algorithms", f"{algo!r} is not trained by the {self.backend} backend here; allowed: "
                                         f"{', '.join(allowed)}")
        if not self.seeds:
            check.fail("seeds", "needs one or more seeds")
        if self.search == "grid" and self.random:
            check.fail("random", "search is grid: put the axes under grid, or set search: random")
        if self.search == "random" and not self.random:
            check.fail("random", "search is random but no random axes are given")
        for key, values in self.grid.items():
            if not values:
                check.fail("grid", f"{key} has no values")


@dataclass(frozen=True)
class Cell:
    """One algorithm with one set of overrides."""

    algo: str
    sets: tuple[str, ...]

    @property
    def name(self) -> str:
        return " ".join((self.algo,) + self.sets)


def cells_of(sweep: SweepConfig) -> list[Cell]:
    """The cells of a sweep: algorithms x (grid combinations | random draws), in a fixed order."""
    if sweep.search == "grid":
        keys = list(sweep.grid)
        combos = [tuple(f"{k}={v}" for k, v in zip(keys, values))
                  for values in itertools.product(*(sweep.grid[k] for k in keys))]
    else:
        rng = np.random.default_rng(sweep.sample_seed)
        combos = [tuple(f"{k}={_draw(axis, rng)}" for k, axis in sweep.random.items())
                  for _ in range(sweep.num_samples)]
    return [Cell(algo, combo) for algo in sweep.algorithms for combo in combos]


def _draw(axis: RandomAxis, rng: np.random.Generator) -> str:
    if axis.kind == "uniform":
        return f"{rng.uniform(axis.low, axis.high):.6g}"
    if axis.kind == "loguniform":
        return f"{np.exp(rng.uniform(np.log(axis.low), np.log(axis.high))):.6g}"
    if axis.kind == "randint":
        return str(int(rng.integers(int(axis.low), int(axis.high) + 1)))
    return str(axis.values[int(rng.integers(len(axis.values)))])


def task_module(task: str):
    if task not in TASKS:
        raise UsageError(f"unknown task {task!r}; allowed: {', '.join(TASKS)}")
    return importlib.import_module(TASKS[task].module)


def trial_config(task: str, cell: Cell, seed: int, sweep: SweepConfig, base_file: str | None = None):
    """The task config of one trial: the task's defaults < --config < the sweep's sets < the cell < seed, budget."""
    module = task_module(task)
    resolve = getattr(module, "_resolve_hints", None)
    if resolve is not None:
        resolve()
    return load_config(rllib_runner.task_config_class(module), base_file,
                       trial_sets(cell, seed, sweep) + ["train.progress=false"])


def trial_sets(cell: Cell, seed: int, sweep: SweepConfig) -> list[str]:
    """The ``--set`` overrides of one trial: the sweep's, the cell's, its algorithm, seed and budget."""
    return list(sweep.sets) + list(cell.sets) + [f"train.algo={cell.algo}", f"train.seed={seed}",
                                                 f"train.total_steps={sweep.budget_steps}"]


# --- the Tune trainable (runs in a Tune trial actor) ---------------------------------------------------
def run_trial(params: dict) -> None:
    """Tune function trainable: one RLlib run of ``params["cell"]`` with ``params["seed"]`` up to the budget."""
    import torch
    from ray import tune

    torch.set_num_threads(1)
    rllib_runner.quiet_rllib_logs()
    sweep = SweepConfig(**params["sweep"]) if isinstance(params["sweep"], dict) else params["sweep"]
    cell = Cell(params["cell"]["algo"], tuple(params["cell"]["sets"]))
    if sweep.backend == "sb3":
        _run_sb3_trial(params["task"], cell, int(params["seed"]), sweep, params.get("base_config"), params["out"])
        return
    config = trial_config(params["task"], cell, int(params["seed"]), sweep, params.get("base_config"))
    module = task_module(params["task"])
    cluster = rllib_runner.ClusterConfig(workers=sweep.workers, envs_per_worker=sweep.envs_per_worker)
    algo = rllib_runner.algorithm_config(config.train, module.ENV_ID, {"config": config.env}, cluster).build_algo()
    steps = 0
    restored = tune.get_checkpoint()
    if restored is not None:
        with restored.as_directory() as folder:
            algo.restore_from_path(os.path.join(folder, "algo"))
            with open(os.path.join(folder, "trial.json")) as f:
                steps = int(json.load(f)["steps"])
    base = None
    iteration = 0
    try:
        while steps < sweep.budget_steps:
            result = algo.train()
            iteration += 1
            lifetime = rllib_runner._lifetime_steps(result)
            if base is None:  # a restored algorithm may or may not carry its lifetime counter
                base = steps - (lifetime - rllib_runner._iteration_steps(result))
            steps = base + lifetime
            metrics = {k: v for k, v in rllib_runner.iteration_metrics(result).items()
                       if not k.startswith("train/") or k in REPORTED_TRAIN_METRICS}
            metrics[STEPS_KEY] = float(steps)
            if iteration % sweep.checkpoint_every_iterations == 0 or steps >= sweep.budget_steps:
                with tempfile.TemporaryDirectory() as folder:
                    algo.save_to_path(os.path.join(folder, "algo"))
                    with open(os.path.join(folder, "trial.json"), "w") as f:
                        json.dump({"steps": steps}, f)
                    tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(folder))
            else:
                tune.report(metrics)
    finally:
        algo.stop()


_CLI = "import sys; from leglab.cli import main; sys.exit(main(sys.argv[1:]))"


def _run_sb3_trial(task: str, cell: Cell, seed: int, sweep: SweepConfig, base_config: str | None, out: str) -> None:
    """``backend: sb3``: one ``leglab train TASK`` run in a subprocess, in ``out/sb3_runs/<trial name>`` (resumed
    from its newest checkpoint when the trial restarts), its TensorBoard ``sweep.metric`` reported to Tune as it
    grows. The run's folder is the sweep's, not Tune's trial folder: Tune stages that one in a Ray session's temporary
    directory and copies it to the sweep, so a run there would not outlive its Ray session."""
    from ray import tune

    folder = os.path.join(out, SB3_RUNS, tune.get_context().get_trial_name())
    sets = trial_sets(cell, seed, sweep)
    argv = [sys.executable, "-c", _CLI, "train", task] + (["--config", base_config] if base_config else [])
    argv += [a for s in sets for a in ("--set", s)] + ["--out", folder, "--no-progress"]
    if checkpoints.latest(folder) is not None:
        argv.append("--resume")
    os.makedirs(folder, exist_ok=True)
    log_path = os.path.join(folder, "train.log")
    reported = -1.0
    with open(log_path, "a") as log:
        proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, preexec_fn=_die_with_parent)
        try:
            done = False
            while not done:
                try:
                    proc.wait(timeout=sweep.report_every_sec)
                    done = True
                except subprocess.TimeoutExpired:
                    pass
                for steps, value in tensorboard_scalars(os.path.join(folder, "tb"), sweep.metric):
                    if steps > reported:
                        tune.report({sweep.metric: value, STEPS_KEY: float(steps)})
                        reported = steps
        finally:
            if proc.poll() is None:
                proc.terminate()
                proc.wait()
    if proc.returncode != 0:
        raise RuntimeError(f"leglab train {task} exited with {proc.returncode}; its output: {log_path}")
    final = checkpoints.latest(folder)
    points = tensorboard_scalars(os.path.join(folder, "tb"), sweep.metric)
    if final is not None and points and final.timesteps > reported:  # the budget reached, with the last value
        tune.report({sweep.metric: points[-1][1], STEPS_KEY: float(final.timesteps)})


def _die_with_parent() -> None:
    """In the child, before exec: on Linux it gets SIGTERM when the thread that started it dies (a Tune trial
    stopped by killing its actor leaves no run behind to write into the folder its restart resumes from)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def tensorboard_scalars(tb_dir: str, tag: str) -> list[tuple[float, float]]:
    """(step, value) of scalar ``tag`` in every TensorBoard run below ``tb_dir`` (SB3 writes ``run_1``, ``run_2``
    ... as a run resumes), sorted by step; a step written twice keeps the later run's value."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    points: dict[float, float] = {}
    if not os.path.isdir(tb_dir):
        return []
    runs = sorted((root for root, _, files in os.walk(tb_dir) if any(f.startswith("events.out") for f in files)),
                  key=lambda r: (len(r), r))
    for root in runs:
        acc = EventAccumulator(root, size_guidance={"scalars": 0})
        acc.Reload()
        if tag in acc.Tags().get("scalars", []):
            for event in acc.Scalars(tag):
                points[float(event.step)] = float(event.value)
    return sorted(points.items())


# --- results --------------------------------------------------------------------------------------------
@dataclass
class CellResult:
    """Final metric of each seed of one cell, and its learning curves."""

    cell: str
    finals: dict[int, float]
    """seed -> last reported metric (NaN when the trial reported none)."""
    curves: dict[int, tuple[np.ndarray, np.ndarray]]
    """seed -> (agent steps, metric)."""

    @property
    def mean(self) -> float:
        values = [v for v in self.finals.values() if np.isfinite(v)]
        return float(np.mean(values)) if values else float("nan")

    @property
    def std(self) -> float:
        values = [v for v in self.finals.values() if np.isfinite(v)]
        return float(np.std(values)) if values else float("nan")


def collect(result_grid, metric: str) -> list[CellResult]:
    """One CellResult per cell from a Tune ResultGrid, cells in the order of the grid."""
    by_cell: dict[str, CellResult] = {}
    for result in result_grid:
        if result.config is None:  # a trial that never started (the sweep was interrupted)
            continue
        cell = Cell(result.config["cell"]["algo"], tuple(result.config["cell"]["sets"])).name
        seed = int(result.config["seed"])
        entry = by_cell.setdefault(cell, CellResult(cell, {}, {}))
        frame = result.metrics_dataframe
        if frame is not None and metric in frame and STEPS_KEY in frame:
            # a restarted sb3 trial reports its run's earlier points again: one row per step, the last
            rows = frame[[STEPS_KEY, metric]].dropna().drop_duplicates(STEPS_KEY, keep="last").sort_values(STEPS_KEY)
            entry.curves[seed] = (rows[STEPS_KEY].to_numpy(float), rows[metric].to_numpy(float))
            entry.finals[seed] = float(rows[metric].iloc[-1]) if len(rows) else float("nan")
        else:
            entry.finals[seed] = float("nan")
    return list(by_cell.values())


def results_table(cells: list[CellResult], metric: str, budget_steps: int) -> str:
    """Markdown table: cell, seeds, final metric mean +- std over seeds, each seed's value."""
    lines = [f"| cell | seeds | final {metric} (mean ± std over seeds) | per seed |", "|---|---|---|---|"]
    for c in cells:
        per = ", ".join(f"{s}: {v:.2f}" for s, v in sorted(c.finals.items()))
        lines.append(f"| `{c.cell}` | {len(c.finals)} | {c.mean:.2f} ± {c.std:.2f} | {per} |")
    return f"Budget {budget_steps} agent steps per trial.\n\n" + "\n".join(lines) + "\n"


def write_results(cells: list[CellResult], out: str, metric: str, budget_steps: int) -> list[str]:
    """results.md, results.csv and learning_curves.png in ``out``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    md = os.path.join(out, "results.md")
    with open(md, "w") as f:
        f.write(results_table(cells, metric, budget_steps))
    path_csv = os.path.join(out, "results.csv")
    with open(path_csv, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["cell", "seeds", f"{metric} mean", f"{metric} std"])
        for c in cells:
            writer.writerow([c.cell, len(c.finals), f"{c.mean:.6g}", f"{c.std:.6g}"])
    fig, ax = plt.subplots(figsize=(8, 5))
    for c in cells:
        if not c.curves:
            continue
        top = min(float(x[-1]) for x, _ in c.curves.values() if len(x))
        grid = np.linspace(0.0, top, 50)
        ys = np.array([np.interp(grid, x, y) for x, y in c.curves.values() if len(x)])
        mean, std = ys.mean(axis=0), ys.std(axis=0)
        ax.plot(grid, mean, label=c.cell)
        ax.fill_between(grid, mean - std, mean + std, alpha=0.2)
    ax.set_xlabel("agent steps")
    ax.set_ylabel(metric)
    ax.set_title(f"mean over seeds, band ±1 std ({budget_steps} steps per trial)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    png = os.path.join(out, "learning_curves.png")
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return [md, path_csv, png]


# --- the verb -------------------------------------------------------------------------------------------
def load_sweep_config(path: str) -> SweepConfig:
    """A SweepConfig from YAML. Grid and choice values may be written as plain YAML numbers or booleans: they
    are turned into the text ``--set`` would take before Drake's typed loader (which wants strings) reads them."""
    if not os.path.isfile(path):
        raise UsageError(f"--grid {path!r}: no such file")
    with open(path) as f:
        try:
            tree = yaml.safe_load(f) or {}
        except yaml.YAMLError as e:
            raise UsageError(f"--grid {path}: not valid YAML ({e})") from None
    if not isinstance(tree, dict):
        raise UsageError(f"--grid {path}: expected a mapping of SweepConfig keys")
    if isinstance(tree.get("grid"), dict):
        tree["grid"] = {k: [_set_text(v) for v in (vs if isinstance(vs, list) else [vs])]
                        for k, vs in tree["grid"].items()}
    for axis in (tree.get("random") or {}).values() if isinstance(tree.get("random"), dict) else ():
        if isinstance(axis, dict) and isinstance(axis.get("values"), list):
            axis["values"] = [_set_text(v) for v in axis["values"]]
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        yaml.safe_dump(tree, f)
        text_path = f.name
    try:
        return load_config(SweepConfig, text_path, file_label=f"--grid {path}")
    except UsageError as e:
        raise UsageError(str(e).replace(text_path, path)) from None
    finally:
        os.unlink(text_path)


def _set_text(value: Any) -> str:
    """A YAML scalar as ``--set`` text (true/false for booleans, YAML flow style for lists)."""
    if isinstance(value, str):
        return value
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        self.exit(2, f"leglab: error: {message}\n")


def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("task", help=f"task: {', '.join(TASKS)}")
    parser.add_argument("--grid", metavar="FILE.yaml", required=True, help="the sweep (SweepConfig YAML)")
    parser.add_argument("--config", metavar="FILE.yaml", help="task config every trial starts from")
    parser.add_argument("--out", metavar="DIR", help="sweep directory (default runs/sweep_TASK)")
    parser.add_argument("--address", metavar="ADDR", help="Ray cluster to run on (default: a local Ray)")
    parser.add_argument("--resume", action="store_true", help="continue the interrupted sweep in --out")
    parser.add_argument("--verbose", type=int, choices=(0, 1, 2), default=1,
                        help="Tune's progress output: 0 none, 1 trial table (default), 2 every result")


def sweep(task: str, config: SweepConfig, out: str, *, base_config: str | None = None, address: str | None = None,
          resume: bool = False, verbose: int = 1) -> list[CellResult]:
    """Runs (or resumes) the sweep on Ray Tune and writes the table and plots; returns the cells' results."""
    rllib_runner.require_ray()
    from ray import tune

    cells = cells_of(config)
    seed = config.seeds[0]
    for cell in cells[:1]:  # bad keys or values fail here, before any trial starts
        trial_config(task, cell, seed, config, base_config)
    out = os.path.abspath(out)
    experiment = os.path.join(out, "tune")
    if resume and not tune.Tuner.can_restore(experiment):
        raise UsageError(f"--resume: no sweep to resume in {out!r} (expected {experiment})")
    if not resume and os.path.isdir(experiment):
        raise UsageError(f"--out {out!r} already holds a sweep; pass --resume to continue it, or another --out")
    os.makedirs(out, exist_ok=True)
    if config.backend == "sb3":  # the train verb's process and its SubprocVecEnv workers (train.envs > 1)
        envs = trial_config(task, cells[0], seed, config, base_config).train.envs
        bundles = [{"CPU": float(max(envs, 1))}]
    else:
        bundles = [{"CPU": 1.0}] + [{"CPU": 1.0}] * config.workers
    trainable = tune.with_resources(run_trial, tune.PlacementGroupFactory(bundles))
    started = rllib_runner.init_ray(rllib_runner.ClusterConfig(address=address, workers=0))
    try:
        if resume:
            tuner = tune.Tuner.restore(experiment, trainable=trainable, resume_unfinished=True, resume_errored=True)
        else:
            space = {"task": task, "sweep": dataclasses.asdict(config), "base_config": base_config, "out": out,
                     "cell": tune.grid_search([{"algo": c.algo, "sets": list(c.sets)} for c in cells]),
                     "seed": tune.grid_search(list(config.seeds))}
            tuner = tune.Tuner(trainable, param_space=space,
                               tune_config=tune.TuneConfig(max_concurrent_trials=config.max_concurrent_trials or None),
                               run_config=tune.RunConfig(name="tune", storage_path=out, verbose=verbose,
                                                         failure_config=tune.FailureConfig(max_failures=1),
                                                         checkpoint_config=tune.CheckpointConfig(
                                                             num_to_keep=config.keep_checkpoints)))
        grid = tuner.fit()
    finally:
        if started:
            import ray

            ray.shutdown()
    errors = [str(r.error).splitlines()[0] for r in grid if r.error is not None]
    order = {cell.name: i for i, cell in enumerate(cells)}
    results = sorted(collect(grid, config.metric), key=lambda c: order.get(c.cell, len(order)))
    for path in write_results(results, out, config.metric, config.budget_steps):
        print(f"wrote {path}")
    if errors:
        print(f"{len(errors)} trial(s) failed; first: {errors[0]}", file=sys.stderr)
    # A trial is done when it reached its budget (Tune marks trials stopped by Ctrl-C as terminated too).
    finished = sum(1 for r in grid if r.error is None and (r.metrics or {}).get(STEPS_KEY, 0) >= config.budget_steps)
    if finished + len(errors) < len(cells) * len(config.seeds):
        print(f"sweep interrupted: {finished} of {len(cells) * len(config.seeds)} trials finished; continue it with "
              f"the same command and --resume", file=sys.stderr)
        raise KeyboardInterrupt
    return results


def main(argv: Sequence[str]) -> int:
    parser = _Parser(prog="leglab sweep", description="Grid or random search on Ray Tune (RLlib or SB3 trials).")
    add_sweep_arguments(parser)
    args = parser.parse_args(argv)
    task_module(args.task)
    if not os.path.isfile(args.grid):
        raise UsageError(f"--grid {args.grid!r}: no such file")
    config = load_sweep_config(args.grid)
    out = args.out or os.path.join("runs", f"sweep_{args.task.replace('-', '_')}")
    results = sweep(args.task, config, out, base_config=args.config, address=args.address, resume=args.resume,
                    verbose=args.verbose)
    print(results_table(results, config.metric, config.budget_steps))
    return 0
