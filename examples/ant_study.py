"""``leglab train|eval ant-study``: PPO vs TD3 vs SAC on the Ant over sensor configurations (Mock and
Muknahallipatna 2023), with and without domain randomization.

    leglab train ant-study                                    # the local reduced grid, in order, resumable
    leglab train ant-study --grid examples/ant_study_full.yaml --runs runs/ant_study_full   # the full protocol
    leglab train ant-study --only ppo_v2_dr0_s0               # one run of the grid
    leglab train ant-study --grid examples/ant_study_full.yaml --runs /nfs/ant --address auto   # on a Ray cluster
    leglab eval ant-study --report out/ant_study [--runs training/policies/ant_study] [--episodes 3] [--seed 0]

A grid file (YAML) lists blocks of runs; each block is the product of its lists::

    steps: 300000                      # env steps per run (a block may override it)
    blocks:
      - {algos: [ppo], sensors: [v2, v6], randomize: [false], seeds: [0]}

Run ``{algo}_{sensors}_dr{0|1}_s{seed}`` is ``leglab train ant --algo A --set env.sensors=S
--set env.randomize=R --seed K --steps N --out RUNS/NAME`` (``run_sets`` gives its ``--set`` list, which is what
a sweep over a cluster runs). Each run's directory gets ``episodes.csv`` (every training episode: the learning
curve), the runner's checkpoints, ``final.zip``, and ``metrics.json`` (the Section 4.7 gait metrics of the final
policy, deterministic, ``--episodes`` episodes of 1000 steps). A run that is cut short resumes from its last
checkpoint; the report evaluates whatever policy a run has (final, else its newest checkpoint) and says so.

The report (``report.md`` + ``curves_*.png``): Tables 4-9 with the paper's values beside ours, the learning
curves per algorithm (mean over repeats, band = min-max over repeats) and the paper's claims checked one by one.
"""

from __future__ import annotations

import csv
import dataclasses
import glob
import itertools
import json
import os
import time
from dataclasses import dataclass, field

import numpy as np
import yaml

from leglab.bench import BenchResult
from leglab.config import add_config_flag, resolve_annotations, resolve_config
from leglab.errors import UsageError
from leglab.training import rllib_runner, sb3_runner
from leglab.examples import ant as verb
from leglab.training.tasks import ant_sensors as task

HERE = os.path.dirname(os.path.abspath(__file__))
REDUCED_GRID = os.path.join(HERE, "ant_study_reduced.yaml")
FULL_GRID = os.path.join(HERE, "ant_study_full.yaml")
DEFAULT_RUNS = "training/policies/ant_study"
"""The reduced grid's runs are shipped results: their final policies, curves and metrics are committed (the
checkpoints, with SAC's and TD3's replay buffers, stay out of git: a run cut short resumes within its session)."""
ALGOS = ("ppo", "td3", "sac")
SENSORS = ("v0", "v1", "v2", "v3", "v4", "v5", "v6")
METRICS = ("vx", "vx_var", "vy", "vy_var", "quaternion_rmsd")
METRIC_TITLES = ("Avg forward velocity (m/s)", "Forward velocity var", "Avg lateral velocity (m/s)",
                 "Lateral velocity var", "Quaternion RMSD")

# The paper's Tables 4-9: (algo, randomize) -> configuration -> (vx, vx var, vy, vy var, quaternion RMSD).
PAPER = {
    ('ppo', False): {
        "v0": (0.37207, 0.01229, 0.01903, 0.00649, 0.06534),
        "v1": (0.44240, 0.01486, 0.00388, 0.00136, 0.03266),
        "v2": (0.49090, 0.00246, -0.00108, 0.00055, 0.01823),
        "v3": (0.49341, 0.00273, -0.00175, 0.00051, 0.01984),
        "v4": (0.49204, 0.00267, 0.00023, 0.00053, 0.01843),
        "v5": (0.00222, 0.04943, 0.01359, 0.04511, 0.80789),
        "v6": (0.07267, 0.03297, -0.00192, 0.03139, 0.30946),
    },
    ('td3', False): {
        "v0": (-0.00078, 0.00404, 0.00027, 0.00148, 0.09021),
        "v1": (0.36572, 0.02110, 0.01244, 0.02461, 0.06642),
        "v2": (0.49277, 0.00189, -0.00063, 0.00075, 0.02226),
        "v3": (0.49724, 0.00208, -0.00197, 0.00074, 0.02036),
        "v4": (0.49554, 0.00183, 0.00666, 0.00084, 0.02175),
        "v5": (-0.00001, 0.00053, -0.00039, 0.00024, 0.06395),
        "v6": (0.00026, 0.00028, 0.00019, 0.00010, 0.06356),
    },
    ('sac', False): {
        "v0": (0.05932, 0.01301, -0.01809, 0.01040, 0.05622),
        "v1": (0.34406, 0.01992, 0.01017, 0.02643, 0.04924),
        "v2": (0.48994, 0.00182, 0.00018, 0.00046, 0.02003),
        "v3": (0.49091, 0.00166, -0.00111, 0.00056, 0.01956),
        "v4": (0.49191, 0.00182, -0.00114, 0.00062, 0.01939),
        "v5": (0.48757, 0.00184, -0.00896, 0.00074, 0.01924),
        "v6": (0.49165, 0.00185, 0.00066, 0.00054, 0.01824),
    },
    ('ppo', True): {
        "v0": (0.08164, 0.00315, -0.00813, 0.00479, 0.04419),
        "v1": (0.51125, 0.00537, -0.01126, 0.00272, 0.03613),
        "v2": (0.50433, 0.00290, 0.00051, 0.00088, 0.02525),
        "v3": (0.50494, 0.00320, 0.00125, 0.00082, 0.02259),
        "v4": (0.50726, 0.00281, 0.00185, 0.00122, 0.02613),
        "v5": (0.01854, 0.04464, -0.02413, 0.04370, 0.84128),
        "v6": (0.03879, 0.03025, -0.00069, 0.02937, 0.41497),
    },
    ('td3', True): {
        "v0": (-0.00034, 0.00129, -0.00062, 0.00075, 0.10078),
        "v1": (0.00113, 0.00293, 0.00111, 0.00092, 0.02000),
        "v2": (0.51670, 0.00318, 0.00751, 0.00170, 0.02845),
        "v3": (0.51140, 0.00414, 0.01952, 0.00348, 0.03058),
        "v4": (0.49742, 0.00388, 0.00312, 0.00205, 0.02617),
        "v5": (0.11113, 0.00282, 0.00086, 0.00145, 0.08520),
        "v6": (0.11087, 0.00166, -0.00901, 0.00125, 0.05135),
    },
    ('sac', True): {
        "v0": (0.00680, 0.01492, 0.00400, 0.01125, 0.05964),
        "v1": (0.31937, 0.02401, 0.00403, 0.04855, 0.05884),
        "v2": (0.47342, 0.00366, -0.02700, 0.00293, 0.02600),
        "v3": (0.48273, 0.00452, 0.01178, 0.00190, 0.02776),
        "v4": (0.48594, 0.00348, 0.00818, 0.00173, 0.02344),
        "v5": (0.49743, 0.00390, -0.02039, 0.00265, 0.03122),
        "v6": (0.49873, 0.00239, -0.00677, 0.00327, 0.03284),
    },
}
TABLE_NUMBER = {("ppo", False): 4, ("td3", False): 5, ("sac", False): 6, ("ppo", True): 7, ("td3", True): 8,
                ("sac", True): 9}
WALKING_VX = 0.3
"""A policy "walks" here when its average forward velocity exceeds this [m/s] (the paper's walkers: >= 0.34)."""


# --- the grid --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Run:
    """One training run of the study."""

    algo: str
    sensors: str
    randomize: bool
    seed: int
    steps: int

    @property
    def name(self) -> str:
        return f"{self.algo}_{self.sensors}_dr{int(self.randomize)}_s{self.seed}"


def run_sets(run: Run, out: str) -> list[str]:
    """The ``--set`` items of ``leglab train ant`` for ``run`` (its directory ``out``)."""
    return [f"train.algo={run.algo}", f"env.sensors={run.sensors}", f"env.randomize={str(run.randomize).lower()}",
            f"train.seed={run.seed}", f"train.total_steps={run.steps}", f"train.out={out}"]


def load_grid(path: str) -> list[Run]:
    """The runs of a grid file, in file order (duplicates dropped)."""
    if not os.path.isfile(path):
        raise UsageError(f"--grid {path!r}: no such file")
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, dict) or not isinstance(data.get("blocks"), list):
        raise UsageError(f"--grid {path!r}: expected a mapping with a 'blocks' list")
    default_steps = data.get("steps", 300_000)
    runs: list[Run] = []
    for i, block in enumerate(data["blocks"]):
        where = f"--grid {path}: blocks[{i}]"
        unknown = set(block) - {"algos", "sensors", "randomize", "seeds", "steps"}
        if unknown:
            raise UsageError(f"{where}: unknown key(s) {sorted(unknown)}; "
                             "allowed: algos, sensors, randomize, seeds, steps")
        algos, sensors = block.get("algos", list(ALGOS)), block.get("sensors", list(SENSORS))
        randomize, seeds = block.get("randomize", [False]), block.get("seeds", [0])
        steps = int(block.get("steps", default_steps))
        for a in algos:
            if a not in ALGOS:
                raise UsageError(f"{where}: algo {a!r} is not known; allowed: {', '.join(ALGOS)}")
        for s in sensors:
            if s not in SENSORS:
                raise UsageError(f"{where}: sensors {s!r} is not known; allowed: {', '.join(SENSORS)}")
        if steps < 1 or any(not isinstance(r, bool) for r in randomize) or any(int(k) < 0 for k in seeds):
            raise UsageError(f"{where}: steps >= 1, randomize true/false, seeds >= 0")
        for a, s, r, k in itertools.product(algos, sensors, randomize, seeds):
            run = Run(a, s, bool(r), int(k), steps)
            if run not in runs:
                runs.append(run)
    return runs


def train_run(run: Run, runs_dir: str, *, progress: bool = False, eval_episodes: int = 3, upto: int | None = None,
              env_changes: dict | None = None, train_changes: dict | None = None) -> str:
    """Trains (or resumes) one run into ``runs_dir/run.name``, up to ``upto`` env steps (default: the run's own
    steps); at the run's end writes its metrics.json (``eval_episodes`` deterministic episodes). Returns the folder.
    ``env_changes`` / ``train_changes`` replace AntEnvConfig / TrainConfig fields (short test runs)."""
    resolve_annotations(verb.AntTaskConfig)  # Drake's YAML dump of the run's config needs real types
    out = os.path.join(runs_dir, run.name)
    os.makedirs(out, exist_ok=True)
    if is_finished(out):
        return out
    done = checkpoint_steps(out)
    log = os.path.join(out, "episodes.csv")
    if done is None and os.path.isfile(log):
        os.remove(log)  # a fresh start: the old curve belongs to nothing
    target = run.steps if upto is None else min(run.steps, upto)
    if done is not None and done >= target and target < run.steps:
        return out  # this slice is done already
    env = task.AntEnvConfig(sensors=run.sensors, randomize=run.randomize, episode_log=os.path.abspath(log),
                            episode_log_start_steps=done or 0, **(env_changes or {}))
    config = verb.AntTaskConfig(train=verb.train_config(run.algo, total_steps=target, seed=run.seed, out=out,
                                                        progress=progress, **(train_changes or {})), env=env)
    # The replay buffer is sized for the whole run, not the slice.
    if "buffer_size" in verb.ALGO_SETTINGS[run.algo] and not (train_changes or {}).get("buffer_size"):
        config.train.buffer_size = min(verb.ALGO_SETTINGS[run.algo]["buffer_size"], max(run.steps, 1000))
    t0 = time.time()
    before = float((_read_json(os.path.join(out, "wall.json")) or {}).get("train_wall_s", 0.0))
    final = sb3_runner.train(config.train, task.ENV_ID, env_kwargs={"config": config.env}, resume=done is not None,
                             task_config=config,
                             eval_env_kwargs={"config": dataclasses.replace(config.env, episode_log="")})
    wall = before + time.time() - t0
    with open(os.path.join(out, "wall.json"), "w") as f:
        json.dump({"train_wall_s": round(wall, 1)}, f)
    if target >= run.steps:
        write_metrics(out, final, run, episodes=eval_episodes, seed=0, wall_s=wall, env_changes=env_changes,
                      finished=True)
    return out


def is_finished(out: str) -> bool:
    """A run is finished when its metrics.json (written at its last step) exists."""
    return os.path.isfile(os.path.join(out, "metrics.json")) and os.path.isfile(os.path.join(out, "final.zip"))


def checkpoint_steps(out: str) -> int | None:
    """Env steps of the newest checkpoint of a run folder (None: no checkpoint)."""
    steps = [int((_read_json(m) or {}).get("timesteps", 0))
             for m in glob.glob(os.path.join(out, "checkpoints", "step_*", "manifest.json"))]
    return max(steps) if steps else None


def _has_checkpoint(out: str) -> bool:
    return bool(glob.glob(os.path.join(out, "checkpoints", "step_*", "manifest.json"))) or \
        os.path.isfile(os.path.join(out, "checkpoint.json"))


def newest_policy(out: str) -> tuple[str | None, int | None, bool]:
    """(policy zip, its env steps, finished?) of a run folder: final.zip of a finished run, else the newest of
    final.zip (the end of the last slice) and the checkpoints' models."""
    final = os.path.join(out, "final.zip")
    if is_finished(out):
        return final, (_read_json(os.path.join(out, "metrics.json")) or {}).get("timesteps"), True
    candidates: list[tuple[int, str]] = []
    for manifest in glob.glob(os.path.join(out, "checkpoints", "step_*", "manifest.json")):
        model = os.path.join(os.path.dirname(manifest), "model.zip")
        if os.path.isfile(model):
            candidates.append((int((_read_json(manifest) or {}).get("timesteps", 0)), model))
    if not candidates and os.path.isfile(final):
        candidates.append((0, final))
    if not candidates:
        return None, None, False
    steps, path = max(candidates)
    return path, steps, False


def _read_json(path: str) -> dict | None:
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        return json.load(f)


def write_metrics(out: str, policy_path: str, run: Run, *, episodes: int, seed: int, wall_s: float | None = None,
                  timesteps: int | None = None, env_changes: dict | None = None, finished: bool = False) -> dict:
    """Evaluates ``policy_path`` (deterministic); a finished run's metrics go to ``out/metrics.json``, an
    unfinished run's to ``out/partial_metrics.json`` (with the steps they belong to)."""
    import torch

    torch.set_num_threads(1)
    model = sb3_runner.load_model(policy_path)
    env = task.make_env(sensors=run.sensors, randomize=run.randomize, **(env_changes or {}))
    metrics = verb.gait_metrics(model, env, episodes, seed=seed)
    metrics.update(run=run.name, algo=run.algo, sensors=run.sensors, randomize=run.randomize, seed=run.seed,
                   policy=os.path.relpath(policy_path, out), timesteps=int(timesteps or model.num_timesteps),
                   eval_seed=seed)
    if wall_s is not None:
        metrics["train_wall_s"] = round(wall_s, 1)
    with open(os.path.join(out, "metrics.json" if finished else "partial_metrics.json"), "w") as f:
        json.dump(metrics, f, indent=2)
    return metrics


def read_curve(out: str) -> tuple[np.ndarray, np.ndarray]:
    """(env steps, episode return) of every training episode of a run (episodes.csv)."""
    path = os.path.join(out, "episodes.csv")
    if not os.path.isfile(path):
        return np.zeros(0), np.zeros(0)
    steps, returns = [], []
    with open(path) as f:
        for row in csv.DictReader(f):
            steps.append(int(row["env_steps"]))
            returns.append(float(row["return"]))
    return np.array(steps), np.array(returns)


# --- CLI: leglab train|eval ant-study -------------------------------------------------------------------
@dataclass
class AntStudyConfig:
    """What ``--config`` / ``--set`` (and the flags) address for ``leglab train|eval ant-study``."""

    grid: str = REDUCED_GRID
    """Grid file (YAML): the reduced local grid by default; examples/ant_study_full.yaml is the full protocol."""
    runs: str = DEFAULT_RUNS
    """Folder of the run folders."""
    only: list[str] = field(default_factory=list)
    """Train only these runs of the grid (names like ppo_v2_dr0_s0); empty: all, in grid order."""
    report: str = "out/ant_study"
    """Report folder of ``eval`` (report.md and the curve PNGs)."""
    episodes: int = 3
    """Deterministic evaluation episodes of 1000 steps per policy."""
    slice_steps: int = 0
    """Round robin: train every selected run this many env steps at a time, in turn, until all are done
    (0: one run after the other). Gives comparable partial results when time runs out."""
    seed: int = 0
    """Evaluation episode i is reset with seed + i."""
    address: str = ""
    """Train the runs as Ray tasks, each run in its own worker process with the same SB3 code as locally (RLlib has
    no TD3): ``local`` starts a Ray on this machine, ``auto`` or ``HOST:PORT`` joins a running cluster, whose
    nodes must all see ``runs`` (NFS). Empty: one run after another in this process."""
    cpus_per_run: float = 1.0
    """Logical CPUs Ray reserves for each run (its torch runs one thread)."""

    def validate(self, check) -> None:
        check.range("episodes", 1, 1000)
        check.range("seed", 0, 2**31 - 1)
        check.range("slice_steps", 0, None)
        if not self.cpus_per_run > 0:
            check.fail("cpus_per_run", f"cpus_per_run={self.cpus_per_run} is out of range; allowed: > 0")
        if self.address and self.slice_steps:
            check.fail("slice_steps", "is the local round robin; with an address every run trains to its end in "
                                      "its own Ray worker (allowed with address: 0)")


def _study_flags(parser, *, train: bool) -> None:
    add_config_flag(parser, "--runs", to_sets=lambda v: [f"runs={v}"], example="runs/x", metavar="DIR",
                    help=f"runs folder (runs; default {DEFAULT_RUNS})")
    add_config_flag(parser, "--seed", to_sets=lambda v: [f"seed={v}"], example="3", type=int,
                    help="evaluation episode i is reset with seed + i (seed)")
    add_config_flag(parser, "--episodes", to_sets=lambda v: [f"episodes={v}"], example="2", type=int,
                    help="evaluation episodes per policy (episodes; default 3)")
    if train:
        add_config_flag(parser, "--grid", to_sets=lambda v: [f"grid={v}"], example=FULL_GRID, metavar="FILE.yaml",
                        help="grid file (grid; default examples/ant_study_reduced.yaml; the full protocol: "
                             "examples/ant_study_full.yaml)")
        add_config_flag(parser, "--slice", to_sets=lambda v: [f"slice_steps={v}"], example="50000", type=int,
                        metavar="STEPS", help="round robin over the runs, this many env steps at a time (slice_steps)")
        add_config_flag(parser, "--only", to_sets=lambda v, c: [f"only={json.dumps(list(c.only) + [v])}"],
                        example="ppo_v2_dr0_s0", metavar="NAME",
                        help="train only this run of the grid (only; repeatable), e.g. ppo_v2_dr0_s0")
        add_config_flag(parser, "--address", to_sets=lambda v: [f"address={v}"], example="auto", metavar="ADDR",
                        help="train the runs as Ray tasks: local (a Ray on this machine), auto or HOST:PORT (a "
                             "cluster; --runs on shared storage) (address)")
    else:
        add_config_flag(parser, "--report", to_sets=lambda v: [f"report={v}"], example="out/x", metavar="DIR",
                        help="report folder (report; default out/ant_study)")


def add_train_arguments(parser) -> None:
    _study_flags(parser, train=True)
    parser.add_argument("--list", action="store_true",
                        help="print the grid's runs and their --set lists; train nothing")
    parser.add_argument("--progress", action="store_true", help="show a progress bar per run")


def train(args) -> int:
    config = resolve_config(AntStudyConfig, args)
    runs = load_grid(config.grid)
    if config.only:
        names = {r.name for r in runs}
        for name in config.only:
            if name not in names:
                raise UsageError(f"only={name!r} is not a run of {config.grid}; e.g. {', '.join(sorted(names)[:4])}")
        runs = [r for r in runs if r.name in config.only]
    if getattr(args, "list", False):
        for r in runs:
            sets = " ".join(f"--set {s}" for s in run_sets(r, os.path.join(config.runs, r.name)))
            print(f"{r.name:22s} leglab train ant {sets}")
        print(f"{len(runs)} runs, {sum(r.steps for r in runs):,} env steps")
        return 0
    if config.address:
        return 1 if train_on_ray(runs, config) else 0
    slice_steps = config.slice_steps or max(r.steps for r in runs)
    upto = slice_steps
    while True:
        pending = [r for r in runs if not is_finished(os.path.join(config.runs, r.name))]
        if not pending:
            break
        for i, r in enumerate(pending):
            target = min(r.steps, upto)
            print(f"[{i + 1}/{len(pending)}] {r.name} to {target:,} of {r.steps:,} steps", flush=True)
            t0 = time.time()
            out = train_run(r, config.runs, progress=getattr(args, "progress", False), eval_episodes=config.episodes,
                            upto=target)
            m = _read_json(os.path.join(out, "metrics.json")) or {}
            done = f"  finished: vx {m['vx']:.3f}  return {m['return']:.1f}" if m else ""
            print(f"    {time.time() - t0:.0f} s{done}", flush=True)
        upto += slice_steps
    return 0


def _train_run_task(run: Run, runs_dir: str, eval_episodes: int, env_changes: dict | None,
                    train_changes: dict | None) -> dict:
    """Body of one Ray task: `train_run` in a worker process; the run's metrics and where it ran."""
    import ray

    out = train_run(run, runs_dir, eval_episodes=eval_episodes, env_changes=env_changes, train_changes=train_changes)
    return dict(name=run.name, metrics=_read_json(os.path.join(out, "metrics.json")) or {},
                node=ray.get_runtime_context().get_node_id(), pid=os.getpid())


def train_on_ray(runs: list[Run], config: AntStudyConfig, *, env_changes: dict | None = None,
                 train_changes: dict | None = None) -> list[str]:
    """Trains every unfinished run of ``runs`` as one Ray task (``config.cpus_per_run`` CPUs each, as many at a time
    as the cluster has CPUs), on a local Ray (``config.address == "local"``) or the cluster at ``config.address``.
    Each task is `train_run` into ``config.runs``/NAME, so a run resumes from its checkpoints as it does locally.
    Prints each run as it ends; returns the names of the runs that failed (each with its error printed)."""
    ray = rllib_runner.require_ray()
    cluster = rllib_runner.ClusterConfig(address=None if config.address == "local" else config.address,
                                         workers=len(runs), cpus_per_worker=config.cpus_per_run)
    started = rllib_runner.init_ray(cluster)
    runs_dir = os.path.abspath(config.runs)
    pending = [r for r in runs if not is_finished(os.path.join(runs_dir, r.name))]
    print(f"{len(pending)} of {len(runs)} runs to train on Ray ({ray.cluster_resources().get('CPU', 0):g} CPUs, "
          f"{config.cpus_per_run:g} per run) into {runs_dir}", flush=True)
    task = ray.remote(_train_run_task).options(
        num_cpus=config.cpus_per_run, max_retries=0,
        runtime_env={"env_vars": {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}})
    t0 = time.time()
    refs = {task.remote(r, runs_dir, config.episodes, env_changes, train_changes): r for r in pending}
    failed: list[str] = []
    try:
        while refs:
            [ref], _ = ray.wait(list(refs), num_returns=1)
            run = refs.pop(ref)
            try:
                result = ray.get(ref)
            except Exception as e:  # a failed run is reported, the others go on
                failed.append(run.name)
                first = (str(e).strip().splitlines() or [repr(e)])[-1]
                print(f"[{len(pending) - len(refs)}/{len(pending)}] {run.name} FAILED: {first}", flush=True)
                continue
            m = result["metrics"]
            done = f"vx {m['vx']:.3f}  return {m['return']:.1f}" if m else "no metrics"
            print(f"[{len(pending) - len(refs)}/{len(pending)}] {run.name} finished: {done}  "
                  f"({time.time() - t0:.0f} s; node {result['node'][:8]}, pid {result['pid']})", flush=True)
    finally:
        if started:
            ray.shutdown()
    return failed


# --- CLI: leglab eval ant-study --report DIR -------------------------------------------------------------
def add_eval_arguments(parser) -> None:
    _study_flags(parser, train=False)


def collect(runs_dir: str, episodes: int, seed: int) -> list[dict]:
    """Metrics of every run folder under ``runs_dir`` (evaluating the newest checkpoint of unfinished runs)."""
    rows = []
    for out in sorted(glob.glob(os.path.join(runs_dir, "*_v?_dr?_s*"))):
        name = os.path.basename(out)
        try:
            algo, sensors, dr, seed_text = name.split("_")
            run = Run(algo, sensors, dr == "dr1", int(seed_text[1:]), 0)
        except ValueError:
            continue
        policy, steps, final = newest_policy(out)
        metrics = _read_json(os.path.join(out, "metrics.json")) if final else None
        if metrics is None and policy is not None:
            cached = _read_json(os.path.join(out, "partial_metrics.json"))
            same = cached and cached.get("timesteps") == steps and cached.get("episodes") == episodes and \
                cached.get("eval_seed") == seed
            metrics = cached if same else write_metrics(out, policy, run, episodes=episodes, seed=seed,
                                                        timesteps=steps)
        if metrics is not None:
            metrics["train_wall_s"] = (_read_json(os.path.join(out, "wall.json")) or {}).get(
                "train_wall_s", metrics.get("train_wall_s", 0.0))
        if metrics is None:
            metrics = dict(run=name, algo=algo, sensors=sensors, randomize=run.randomize, seed=run.seed, timesteps=0)
        metrics["final"] = final
        metrics["folder"] = out
        rows.append(metrics)
    return rows


def evaluate(args) -> int:
    if not isinstance(args, AntStudyConfig):
        args = resolve_config(AntStudyConfig, args)
    if not os.path.isdir(args.runs):
        raise UsageError(f"--runs {args.runs!r}: no such folder (train with `leglab train ant-study` first)")
    os.makedirs(args.report, exist_ok=True)
    rows = collect(args.runs, args.episodes, args.seed)
    figures = plot_curves(rows, args.report)
    text = report_markdown(rows, figures, args)
    path = os.path.join(args.report, "report.md")
    with open(path, "w") as f:
        f.write(text)
    print(text)
    print(f"wrote {path}")
    return 0


def _fmt(x: float | None) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:.5f}"


def aggregate(rows: list[dict]) -> dict:
    """(algo, randomize, sensors) -> {"n", "steps", "final", metric: mean over repeats}."""
    groups: dict = {}
    for r in rows:
        if "vx" not in r:
            continue
        groups.setdefault((r["algo"], bool(r["randomize"]), r["sensors"]), []).append(r)
    out = {}
    for key, rs in groups.items():
        entry = {m: float(np.mean([r[m] for r in rs])) for m in METRICS + ("return",)}
        entry.update(n=len(rs), steps=sorted({int(r.get("timesteps", 0)) for r in rs}),
                     final=all(r.get("final") for r in rs), flips=sum(int(r.get("flips", 0)) for r in rs),
                     episodes=sum(int(r.get("episodes", 0)) for r in rs))
        out[key] = entry
    return out


def report_markdown(rows: list[dict], figures: list[str], args) -> str:
    agg = aggregate(rows)
    lines = ["# PPO vs TD3 vs SAC on the Ant over sensor configurations (Mock and Muknahallipatna 2023, in Drake)", ""]
    done = [r for r in rows if r.get("final")]
    wall = sum(float(r.get("train_wall_s", 0.0) or 0.0) for r in rows)
    lines += [f"Runs found in `{args.runs}`: {len(rows)} ({len(done)} finished); training wall time of all of them "
              f"{wall / 3600:.2f} h (one process each, 1 torch thread, niced, on a shared machine). "
              f"Command: `leglab eval ant-study --report {args.report} --runs {args.runs} "
              f"--episodes {args.episodes} --seed {args.seed}`.", "",
              "**Reduction.** The paper trains 3 M steps x 5 repeats for every cell. Here each cell is the number of "
              "repeats (n) and env steps shown beside it; unfinished runs are evaluated at their newest checkpoint "
              "(marked *partial*). Ours: mean over repeats of each policy's deterministic evaluation over "
              "episodes of 1000 steps (50 s); the paper's: mean of 5 trials x 1000 steps.", ""]
    for (algo, dr), number in TABLE_NUMBER.items():
        present = [s for s in SENSORS if (algo, dr, s) in agg]
        title = f"Table {number}: {algo.upper()}{' with domain randomization' if dr else ''}"
        lines += [f"## {title}", ""]
        if not present:
            lines += ["No runs yet.", ""]
            continue
        lines += ["| config | runs (n, steps) | " + " | ".join(f"{t} ours / paper" for t in METRIC_TITLES) + " |",
                  "|---|---|" + "---|" * len(METRICS)]
        for s in SENSORS:
            paper = PAPER[(algo, dr)][s]
            if (algo, dr, s) in agg:
                e = agg[(algo, dr, s)]
                steps = "/".join(f"{k // 1000}k" if k >= 1000 else str(k) for k in e["steps"])
                tag = f"{e['n']}, {steps}{'' if e['final'] else ' partial'}"
                cells = [f"{_fmt(e[m])} / {_fmt(p)}" for m, p in zip(METRICS, paper)]
            else:
                tag = "—"
                cells = [f"— / {_fmt(p)}" for p in paper]
            lines.append(f"| {s} | {tag} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["## Learning curves", ""]
    lines += [f"![{os.path.basename(f)}]({os.path.basename(f)})" for f in figures] or ["No episode logs yet."]
    lines += ["", "Training-episode return against env steps (stochastic policy), mean over repeats; the band spans "
              "the repeats (min to max). The paper's Figures 4-9 plot the same quantity to 3 M steps.", ""]
    lines += ["## The paper's claims, checked on these runs", ""] + claims(agg, rows) + [""]
    return "\n".join(lines)


RUNNING_MEAN_EPISODES = 20
"""Training episodes in the running mean of the return that the convergence measures use."""
COMMON_LEVEL = 0.9
"""Learning speed with and without DR (claim 5): env steps until the running-mean return first reaches this share
of the lowest best running mean among the compared runs (a level every one of them reaches)."""
PLATEAU_SHARE = 0.9
"""Convergence (claim 4): env steps until the running-mean return first covers this share of its own rise, from its
first value to its best."""


def running_mean_curve(folder: str, window: int = RUNNING_MEAN_EPISODES) -> tuple[np.ndarray, np.ndarray]:
    """(env steps, running mean of the last ``window`` training-episode returns) of a run; empty if it has fewer
    episodes than ``window``."""
    steps, returns = read_curve(folder)
    if returns.size < window:
        return np.zeros(0), np.zeros(0)
    mean = np.convolve(returns, np.ones(window) / window, mode="valid")
    return steps[window - 1:], mean


def steps_to_reach(steps: np.ndarray, values: np.ndarray, level: float) -> int | None:
    """First env step at which ``values`` reaches ``level`` (None: never)."""
    hit = np.flatnonzero(values >= level)
    return int(steps[hit[0]]) if hit.size else None


def convergence(rows: list[dict], groups: list[tuple[str, bool, str]]) -> tuple[float, dict] | None:
    """Time to a common level for the run groups (algo, randomize, sensors): the level is COMMON_LEVEL x the lowest
    of the groups' best running-mean returns (mean over each group's repeats); per group, the mean over repeats of
    the env steps to reach it, and the group's best. None if a group has no curve."""
    curves: dict = {}
    for g in groups:
        cs = [running_mean_curve(r["folder"]) for r in rows
              if (r["algo"], bool(r["randomize"]), r["sensors"]) == g and "folder" in r]
        cs = [c for c in cs if c[1].size]
        if not cs:
            return None
        curves[g] = cs
    best = {g: float(np.mean([c[1].max() for c in cs])) for g, cs in curves.items()}
    level = COMMON_LEVEL * min(best.values())
    out = {}
    for g, cs in curves.items():
        reached = [steps_to_reach(c[0], c[1], level) for c in cs]
        out[g] = dict(best=best[g], steps=None if None in reached else float(np.mean(reached)),
                      end=min(int(c[0][-1]) for c in cs))
    return level, out


def plateau(rows: list[dict], group: tuple[str, bool, str]) -> dict | None:
    """Time to converge of a run group (algo, randomize, sensors): per repeat, the env steps until the running mean
    first covers PLATEAU_SHARE of its rise from its first value to its best; mean over repeats, with the mean first
    and best running means. None if the group has no curve."""
    cs = [running_mean_curve(r["folder"]) for r in rows
          if (r["algo"], bool(r["randomize"]), r["sensors"]) == group and "folder" in r]
    cs = [c for c in cs if c[1].size]
    if not cs:
        return None
    steps = [steps_to_reach(c[0], c[1], c[1][0] + PLATEAU_SHARE * (c[1].max() - c[1][0])) for c in cs]
    return dict(steps=float(np.mean(steps)), start=float(np.mean([c[1][0] for c in cs])),
                best=float(np.mean([c[1].max() for c in cs])))


def _ksteps(x: float | None) -> str:
    return "never" if x is None else f"{x / 1000:.0f} k"


def claims(agg: dict, rows: list[dict] | None = None) -> list[str]:
    """Each claim of the paper with what these runs say (or that they cannot say); ``rows`` (with their run
    folders) give the learning curves for the convergence claims 4 and 5."""
    rows = rows or []
    def vx(algo, s, dr=False):
        e = agg.get((algo, dr, s))
        return None if e is None else e["vx"]

    def walks(algo, s, dr=False):
        v = vx(algo, s, dr)
        return None if v is None else v > WALKING_VX

    def listing(algo, configs, dr=False):
        return ", ".join(f"{s} {vx(algo, s, dr):.2f}" for s in configs if vx(algo, s, dr) is not None)

    out = []
    text = []
    for a in ALGOS:
        have = [s for s in SENSORS if vx(a, s) is not None]
        if len(have) < 2:
            continue
        walkers = [s for s in have if walks(a, s)]
        if not walkers:
            text.append(f"{a.upper()} (v_x [m/s]: {listing(a, have)}): no configuration walks yet, so no ranking")
        else:
            best = min(walkers, key=lambda s: abs(0.5 - vx(a, s)))
            verdict = "holds" if best in ("v2", "v3", "v4") else "does not hold"
            text.append(f"{a.upper()} (v_x [m/s]: {listing(a, have)}): best {best}, the claim {verdict}")
    out.append("1. *v2-v4 best for all three algorithms.* " + ("; ".join(text) + "." if text else
               "Not testable: fewer than two configurations per algorithm."))
    imu = [(a, s) for a in ALGOS for s in ("v5", "v6") if walks(a, s) is not None]
    if imu:
        line = ", ".join(f"{a.upper()} {s}: {'walks' if walks(a, s) else 'does not walk'} (v_x {vx(a, s):.2f} m/s)"
                         for a, s in imu)
        missing = [a.upper() for a in ALGOS if not any(k == a for k, _ in imu)]
        sac_walks = any(walks(a, s) for a, s in imu if a == "sac")
        others_walk = any(walks(a, s) for a, s in imu if a != "sac")
        verdict = ("the claim holds" if sac_walks and not others_walk else
                   "not supported: SAC does not walk on them either" if not sac_walks and not others_walk else
                   "does not hold: another algorithm walks on them")
        out.append(f"2. *Only SAC walks with IMU inputs (v5, v6).* {line}; walking = average v_x > {WALKING_VX} m/s"
                   + (f". No v5/v6 runs of {', '.join(missing)}: the comparison is incomplete." if missing
                      else f": {verdict}."))
    else:
        out.append("2. *Only SAC walks with IMU inputs.* Not testable: no v5/v6 runs.")
    low_algos = {a for a in ALGOS for s in ("v0", "v1") if vx(a, s) is not None}
    if len(low_algos) >= 2:
        out.append("3. *PPO best on v0/v1.* " + "; ".join(f"{a.upper()}: {listing(a, ('v0', 'v1'))}"
                                                          for a in ALGOS if a in low_algos) + " (v_x [m/s]).")
    else:
        out.append("3. *PPO best on v0/v1.* Not testable: v0/v1 runs of fewer than two algorithms.")
    speed = []
    for s in SENSORS:
        algos = [a for a in ALGOS if (a, False, s) in agg]
        if "td3" not in algos or len(algos) < 2:
            continue
        per = {a: plateau(rows, (a, False, s)) for a in algos}
        if None in per.values():
            continue
        slowest = max(algos, key=lambda a: per[a]["steps"])
        speed.append(f"{s}: " + ", ".join(
            f"{a.upper()} {_ksteps(per[a]['steps'])} ({per[a]['start']:.0f} → {per[a]['best']:.0f})" for a in algos)
            + f"; slowest {slowest.upper()}: the claim {'holds' if slowest == 'td3' else 'does not hold'}")
    out.append("4. *TD3 slowest to converge.* " + (
        "; ".join(speed) + f" (env steps until the mean return of {RUNNING_MEAN_EPISODES} training episodes first "
        f"covers {PLATEAU_SHARE:.0%} of its rise from its first value to its best, in brackets; mean over repeats)."
        if speed else "Not testable: no configuration with TD3 and another algorithm."))
    dr = [(a, s) for (a, r, s) in agg if r and (a, False, s) in agg]
    text = []
    for a, s in dr:
        line = (f"{a.upper()} {s}: final return {agg[(a, False, s)]['return']:.0f} without, "
                f"{agg[(a, True, s)]['return']:.0f} with DR")
        conv = convergence(rows, [(a, False, s), (a, True, s)])
        if conv is not None and conv[0] <= 0:
            line += "; no common level: a best running-mean return is not positive"
        elif conv is not None:
            level, per = conv
            without, with_dr = per[(a, False, s)], per[(a, True, s)]
            line += (f"; best running-mean return {without['best']:.0f} without, {with_dr['best']:.0f} with; "
                     f"running mean {level:.0f} reached at {_ksteps(without['steps'])} without, "
                     f"{_ksteps(with_dr['steps'])} with DR")
            if without["steps"] is not None and with_dr["steps"] is not None:
                line += f" (DR slower by {_ksteps(with_dr['steps'] - without['steps'])})"
        text.append(line)
    out.append("5. *DR lowers the maximum reward and slows PPO by about 300 k steps.* " + (
        "; ".join(text) + "." if text else "Not testable: no pair of runs with and without DR."))
    return out


def plot_curves(rows: list[dict], report: str) -> list[str]:
    """curves_{algo}_dr{0|1}.png: one line per configuration, band over repeats."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = []
    for algo in ALGOS:
        for dr in (False, True):
            selected = [r for r in rows if r["algo"] == algo and bool(r["randomize"]) == dr]
            if not selected:
                continue
            fig, ax = plt.subplots(figsize=(7, 4))
            drawn = False
            for s in SENSORS:
                curves = [read_curve(r["folder"]) for r in selected if r["sensors"] == s]
                curves = [c for c in curves if c[0].size]
                if not curves:
                    continue
                end = min(c[0][-1] for c in curves)
                grid = np.linspace(0, end, 100)
                ys = np.array([np.interp(grid, c[0], _smooth(c[1])) for c in curves])
                ax.plot(grid, ys.mean(axis=0), label=f"{s} (n={len(curves)})")
                ax.fill_between(grid, ys.min(axis=0), ys.max(axis=0), alpha=0.25)
                drawn = True
            if not drawn:
                plt.close(fig)
                continue
            ax.set_xlabel("env steps")
            ax.set_ylabel("episode return (1000 steps max)")
            ax.set_title(f"{algo.upper()}{' with domain randomization' if dr else ''}")
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
            path = os.path.join(report, f"curves_{algo}_dr{int(dr)}.png")
            fig.tight_layout()
            fig.savefig(path, dpi=100)
            plt.close(fig)
            figures.append(path)
    return figures


def _smooth(y: np.ndarray, window: int = 10) -> np.ndarray:
    if y.size < window:
        return y
    kernel = np.ones(window) / window
    padded = np.r_[np.full(window - 1, y[0]), y]
    return np.convolve(padded, kernel, mode="valid")


# --- leglab bench ant ------------------------------------------------------------------------------------
def bench(quick: bool = False) -> list:
    """Agent steps/s of leglab/AntSensors-v0 (random actions, seeded), per configuration, with and without DR,
    and the cost of a reset; one process, no learning."""
    steps = 300 if quick else 2000
    results = []
    base = None
    for sensors, randomize in (("v2", False), ("v6", False), ("v6", True)):
        env = task.make_env(sensors=sensors, randomize=randomize)
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        n, t0, c0 = 0, time.perf_counter(), time.process_time()
        while n < steps:
            _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 8).astype(np.float32))
            n += 1
            if term or trunc:
                env.reset(seed=n)
        rate, cpu_rate = n / (time.perf_counter() - t0), n / (time.process_time() - c0)
        base = base or rate
        name = f"AntSensors-v0 {sensors}{' DR' if randomize else ''}"
        results.append(BenchResult(f"{name} agent steps/s", rate, "/s", ratio=rate / base,
                                   baseline="v2" if base != rate else "",
                                   note="50 ms agent step = 5 SAP steps of 10 ms, random actions"))
        results.append(BenchResult(f"{name} agent steps per CPU s", cpu_rate, "/s",
                                   note="process CPU time: less sensitive to a shared machine's load"))
        if randomize:
            times = []
            for k in range(10 if quick else 50):
                t = time.perf_counter()
                env.reset(seed=k)
                times.append(time.perf_counter() - t)
            results.append(BenchResult("AntSensors-v0 reset with DR", 1e3 * float(np.median(times)), "ms",
                                       p95=1e3 * float(np.percentile(times, 95))))
    return results
