"""`leglab run go2-course` and `leglab eval go2-course`: the Unitree Go2 on a QRC-like course under the behaviour
layer of the QRC 2024 Go2 paper (policy switching, fall detection and recovery, stuck detection by leg odometry,
randomized escape, path following with potential-field obstacle avoidance; ``leglab.diagrams.go2_course``).

    leglab run go2-course --escape random_choice --seed 3 --record out/go2_course/course.html --plots out/go2_course
    leglab eval go2-course --runs 20 --falls 100 --seed 0        # markdown tables in out/go2_course/report.md

Locomotion: the shipped low-speed prior + residual policy (``training/policies/go2/low_speed_tg.zip``) fills the
low- and high-speed slots and the scripted StandController the stationary one (there is no trained high-speed
policy); ``--set autonomy.slots=[stand,prior,prior]`` runs the trotting prior alone, and
``--set autonomy.slots=[stationary_policy,prior,prior] --set stationary_policy_file=PATH.zip`` a trained stationary
policy (default ``training/policies/go2/stationary/model.zip``) in the stationary slot and the recovery's STAND.

Randomness: one root ``seed`` per run: it seeds the escape draws (a Context parameter of EscapeStrategy) and the
start pose jitter (``start_jitter_m``, ``start_yaw_jitter_rad``, the gait phase), from numpy Generators made from
it; run i of an experiment uses seed + i. The simulation itself is deterministic.

``train go2-course`` has nothing to train (the locomotion policy is trained by ``leglab train go2``) and says so.
"""

from __future__ import annotations

import dataclasses
import glob
import math
import os
import re
import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch
from pydrake.math import RollPitchYaw
from pydrake.systems.analysis import Simulator

from leglab.config import add_config_flag, resolve_config
from leglab.diagrams.go2_course import (Go2CourseConfig, Go2CourseHandles, StationaryPolicy, course_of,
                                        make_go2_course)
from leglab.diagrams.recording import make_meshcat, save_recording, start_recording
from leglab.errors import UsageError, check_output_dir, check_output_file
from leglab.examples.stats import mean_interval, wilson_interval
from leglab.models.course import CourseConfig, section_index
from leglab.models.terrain import set_ground_pose
from leglab.systems.autonomy.escape_strategy import STRATEGIES
from leglab.systems.autonomy.locomotion_selector import SLOT_NAMES
from leglab.systems.autonomy.recovery_sequence import NORMAL
from leglab.systems.quadruped.observation import rotation_wb
from leglab.training import sb3_runner
from leglab.training.tasks import go2 as go2_task

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED_POLICY = os.path.join("training", "policies", "go2", "low_speed_tg.zip")
STATIONARY_POLICY = os.path.join("training", "policies", "go2", "stationary", "model.zip")
"""The shipped stationary policy of ``leglab train go2 --policy stationary --prior none`` (vecnormalize.pkl and
config.yaml beside it), for the ``stationary_policy`` slot."""
OBSERVATION_SIZE = 202
"""Size of the Go2 policy's observation (192 actor + 3 base velocity + 7 privileged)."""
ACTION_SIZE = 13
SAMPLE_SEC = 0.05
"""Logging period of a run, s."""


@dataclass
class Go2CourseRunConfig:
    """What ``--config`` / ``--set`` address for ``leglab run go2-course``."""

    autonomy: Go2CourseConfig = field(default_factory=lambda: Go2CourseConfig(slots=["stand", "policy", "policy"]))
    """The course diagram (course file, slots, behaviour systems)."""
    policy_file: str = SHIPPED_POLICY
    """SB3 zip of ``leglab train go2`` for the ``policy`` slots (relative paths from the repository root)."""
    stationary_policy_file: str = STATIONARY_POLICY
    """SB3 zip of ``leglab train go2 --policy stationary --prior none`` for the ``stationary_policy`` slot, with its
    vecnormalize.pkl and config.yaml in the same folder (relative paths from the repository root)."""
    seed: int = 0
    """Root seed of the run (escape draws, start jitter)."""
    time_limit_sec: float = 300.0
    """The run ends after this long, s (the QRC's 5 minutes per task)."""
    start_jitter_m: float = 0.05
    """Start position drawn in +-this box around (0, 0), m."""
    start_yaw_jitter_rad: float = 0.1
    """Start yaw drawn in +-this, rad."""
    reset_after_sec: float = 15.0
    """A manual reset (as the QRC allows, and the paper used once): after this long in an unsuccessful recovery the
    robot is put back, standing still, at its last upright pose from at least 2 s before the fall, s (0: never)."""

    max_resets: int = 0
    """The run ends (not done) at the next fall after this many manual resets (0: no limit)."""

    def validate(self, check) -> None:
        check.range("seed", 0, 2**31 - 1)
        check.range("reset_after_sec", 0.0, 3600.0)
        check.range("max_resets", 0, 10_000)
        check.range("time_limit_sec", 0.1, 3600.0)
        check.range("start_jitter_m", 0.0, 1.0)
        check.range("start_yaw_jitter_rad", 0.0, math.pi)


@dataclass
class Go2CourseEvalConfig(Go2CourseRunConfig):
    """What ``--config`` / ``--set`` address for ``leglab eval go2-course`` (the experiments of issue 15)."""

    runs: int = 20
    """Course runs per escape strategy (run i: seed + i)."""
    strategies: list[str] = field(default_factory=lambda: list(STRATEGIES))
    """Escape strategies compared."""
    falls: int = 100
    """Seeded falls for the recovery experiment (half on flat ground, half on the slope)."""
    fall_slope_deg: float = 10.0
    """Slope of the sloped half, deg (direction drawn per fall)."""
    fall_time_sec: float = 20.0
    """A fall is recovered when the recovery ends (upright held) within this, s."""
    experiments: list[str] = field(default_factory=lambda: ["course", "falls"])
    """course (course times, completion, stuck precision/recall) and/or falls."""
    out: str = os.path.join("out", "go2_course")
    """Folder of report.md and the per-run CSV."""
    from_logs: list[str] = field(default_factory=list)
    """Instead of running: rebuild the course tables from the per-run lines of these eval logs (glob patterns),
    e.g. of runs split over processes."""

    def validate(self, check) -> None:
        super().validate(check)
        check.range("runs", 1, 10_000)
        check.choice("strategies", STRATEGIES)
        check.range("falls", 0, 100_000)
        check.range("fall_slope_deg", 0.0, 45.0)
        check.range("fall_time_sec", 1.0, 600.0)
        check.choice("experiments", ("course", "falls"))


# --- building and running ----------------------------------------------------------------------
def _repo_file(key: str, path: str) -> str:
    """``path`` as given or from the repository root; UsageError naming ``key`` when it is no file."""
    full = path if os.path.isabs(path) or os.path.exists(path) else os.path.join(ROOT, path)
    if not os.path.isfile(full):
        raise UsageError(f"{key}={path!r}: no such file")
    return full


def load_policy(path: str):
    """observation -> action of an SB3 zip (+ its vecnormalize.pkl), for the ``policy`` slots."""
    torch.set_num_threads(1)
    full = _repo_file("policy_file", path)
    model = sb3_runner.load_model(full, observation_space=gym.spaces.Box(-np.inf, np.inf, (OBSERVATION_SIZE,),
                                                                          np.float32),
                                  action_space=gym.spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32))
    norm = os.path.join(os.path.dirname(full), "vecnormalize.pkl")
    return sb3_runner.policy_fn(model, norm if os.path.isfile(norm) else None)


def load_stationary_policy(path: str) -> StationaryPolicy:
    """The ``stationary_policy`` slot (leglab.training.tasks.go2.load_stationary_policy)."""
    return go2_task.load_stationary_policy(path, key="stationary_policy_file")


def build(config: Go2CourseRunConfig, *, meshcat=None, course: CourseConfig | None = None) -> Go2CourseHandles:
    slots = config.autonomy.slots
    policy = load_policy(config.policy_file) if "policy" in slots else None
    stationary = load_stationary_policy(config.stationary_policy_file) if "stationary_policy" in slots else None
    return make_go2_course(config.autonomy, meshcat=meshcat, course=course, policy=policy,
                           stationary_policy=stationary)


def reset(h: Go2CourseHandles, context, seed: int, config: Go2CourseRunConfig) -> None:
    """Seeds the escape, draws the start pose jitter and the gait phase from ``seed``."""
    rng = np.random.default_rng(seed)
    h.set_seed(context, seed)
    pc = h.plant_context(context)
    q = h.go2.q0.copy()
    j = config.start_jitter_m
    q[4:6] = rng.uniform(-j, j, 2)
    quat = RollPitchYaw(0.0, 0.0, rng.uniform(-config.start_yaw_jitter_rad, config.start_yaw_jitter_rad)).ToQuaternion()
    q[0:4] = [quat.w(), quat.x(), quat.y(), quat.z()]
    h.plant.SetPositions(pc, q)
    h.plant.SetVelocities(pc, np.zeros(h.plant.num_velocities()))
    h.tg.set_phase(h.tg.GetMyMutableContextFromRoot(context), rng.uniform(0, 2 * np.pi))
    h.initialize(context)


TRACE_COLUMNS = ("t", "x", "y", "z", "vx_true", "vy_true", "vx_odom", "vy_odom", "cmd_vx", "cmd_vy", "cmd_wz",
                 "nav_vx", "nav_vy", "policy_index", "active_policy", "fallen", "recovery_mode", "recovery_attempts", "stuck",
                 "odometry_speed", "escaping", "escape_count", "section", "tilt")


def manual_reset(h: Go2CourseHandles, context, q) -> None:
    """Puts the robot at plant positions q, still, with the recovery, fall detector and stand controller cleared."""
    pc = h.plant_context(context)
    h.plant.SetPositions(pc, q)
    h.plant.SetVelocities(pc, np.zeros(h.plant.num_velocities()))
    for system in (h.fall, h.stand):
        sc = system.GetMyMutableContextFromRoot(context)
        sc.SetDiscreteState(0, np.zeros(sc.get_discrete_state(0).size()))
    rc = h.recovery.GetMyMutableContextFromRoot(context)
    memory = rc.get_discrete_state(0).get_value().copy()
    memory[:3] = 0.0  # NORMAL, timers cleared; the attempt count stays
    rc.SetDiscreteState(0, memory)
    h.initialize(context)


def run_course(h: Go2CourseHandles, simulator: Simulator, time_limit_sec: float, *, stop_at_goal: bool = True,
               reset_after_sec: float = 0.0, max_resets: int = 0) -> dict:
    """Advances in SAMPLE_SEC steps until the base passes the goal or the time limit; returns the trace (columns
    TRACE_COLUMNS) and the outcome. With reset_after_sec > 0, manual resets (see Go2CourseRunConfig); with
    max_resets > 0 the run stops at the first fall after that many resets."""
    context = simulator.get_context()
    nq = h.plant.num_positions()
    rows = []
    goal_time = None
    k = 0
    good = [(0.0, h.output(context, "plant_state")[:nq].copy())]  # (time, q) of upright poses, every 0.5 s
    recovering_since, resets, falls, mode_before, stopped = None, 0, 0, 0.0, False
    while k * SAMPLE_SEC < time_limit_sec - 1e-9:
        k += 1
        simulator.AdvanceTo(k * SAMPLE_SEC)
        x = h.output(context, "plant_state")
        mode = h.output(context, "recovery_mode")[0]
        if mode > 0.5 and mode_before < 0.5:
            falls += 1
            recovering_since = k * SAMPLE_SEC
            if 0 < max_resets <= resets:
                stopped = True
        mode_before = mode
        if mode < 0.5:
            recovering_since = None
            if k % 10 == 0 and x[6] > 0.2 and rotation_wb(x[0:4])[2, 2] > math.cos(math.radians(20)):
                good = (good + [(k * SAMPLE_SEC, x[:nq].copy())])[-20:]
        elif reset_after_sec > 0 and k * SAMPLE_SEC - recovering_since >= reset_after_sec - 1e-9:
            # the fall is detected 1 s after the tilt began: go back to a pose from at least 3 s before the detection
            before = [q for t_q, q in good if t_q <= recovering_since - 3.0] or [good[0][1]]
            manual_reset(h, context, before[-1])
            resets += 1
            recovering_since, mode_before = None, 0.0
            x = h.output(context, "plant_state")
        R = rotation_wb(x[0:4])
        v_B = R.T @ x[nq + 3:nq + 6]
        odo = h.output(context, "odometry_velocity")
        cmd = h.output(context, "command")
        rows.append([k * SAMPLE_SEC, x[4], x[5], x[6], v_B[0], v_B[1], odo[0], odo[1], cmd[0], cmd[1], cmd[2],
                     *h.output(context, "navigation_command")[:2], h.output(context, "policy_index")[0],
                     h.output(context, "active_policy")[0], h.output(context, "fallen")[0],
                     h.output(context, "recovery_mode")[0], h.output(context, "recovery_attempts")[0],
                     h.output(context, "stuck")[0], h.output(context, "odometry_speed")[0],
                     h.output(context, "escaping")[0], h.output(context, "escape_count")[0],
                     section_index(h.course, x[4]), math.acos(min(max(R[2, 2], -1.0), 1.0))])
        if goal_time is None and x[4] >= h.course.goal_x_m:
            goal_time = k * SAMPLE_SEC
            if stop_at_goal:
                break
        if stopped:
            break
    trace = np.array(rows)
    return dict(trace=trace, goal_time=goal_time, completed=goal_time is not None,
                sections_reached=min(int(trace[:, TRACE_COLUMNS.index("section")].max()) + 1, len(h.course.sections)),
                falls=falls, resets=resets, recovery_attempts=int(trace[-1, TRACE_COLUMNS.index("recovery_attempts")]),
                escapes=int(trace[-1, TRACE_COLUMNS.index("escape_count")]))


def write_timeline(result: dict, h: Go2CourseHandles, path: str, title: str) -> str:
    """The paper's Fig. 6 for one run: command, policy in use, fall and stuck events, section reached."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = result["trace"]
    col = {name: tr[:, i] for i, name in enumerate(TRACE_COLUMNS)}
    t = col["t"]
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    ax = axes[0]
    ax.plot(t, col["cmd_vx"], label="vx cmd (m/s)")
    ax.plot(t, col["cmd_vy"], label="vy cmd (m/s)")
    ax.plot(t, col["cmd_wz"], label="wz cmd (rad/s)", alpha=0.7)
    ax.plot(t, np.hypot(col["vx_true"], col["vy_true"]), "k", lw=0.8, label="|v| true (m/s)")
    ax.set_ylabel("command")
    ax.legend(loc="upper right", fontsize=7, ncol=4)
    ax = axes[1]
    ax.step(t, col["active_policy"], where="post")
    ax.set_yticks([0, 1, 2, 3])
    ax.set_yticklabels([f"{n} ({k})" for n, k in zip(SLOT_NAMES, h.config.slots)] + ["recovery relax/roll"], fontsize=7)
    ax.set_ylabel("policy in use")
    ax = axes[2]
    ax.fill_between(t, 0, col["escaping"], step="post", alpha=0.4, label="escaping")
    ax.fill_between(t, 0, (col["recovery_mode"] > 0).astype(float), step="post", alpha=0.4, label="recovering")
    for name, marker in (("stuck", "v"), ("fallen", "x")):
        on = np.flatnonzero(np.diff(np.r_[0.0, col[name]]) > 0.5)
        ax.plot(t[on], np.full(len(on), 1.1), marker, ls="none", label=f"{name} detected")
    ax.set_ylim(-0.1, 1.3)
    ax.set_ylabel("events")
    ax.legend(loc="upper right", fontsize=7, ncol=4)
    ax = axes[3]
    ax.step(t, col["section"], where="post")
    names = ["start"] + [s.name for s in h.course.sections] + ["goal"]
    ax.set_yticks(range(-1, len(h.course.sections) + 1))
    ax.set_yticklabels(names, fontsize=7)
    ax.set_ylabel("section reached")
    ax.set_xlabel("time (s)")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --- leglab run go2-course ----------------------------------------------------------------------
def _common_flags(parser) -> None:
    add_config_flag(parser, "--escape", choices=STRATEGIES, example="random_uniform",
                    to_sets=lambda v: [f"autonomy.escape.strategy={v}"],
                    help="escape strategy (autonomy.escape.strategy; default random_choice)")
    add_config_flag(parser, "--seed", type=int, metavar="S", example="3", to_sets=lambda v: [f"seed={v}"],
                    help="root seed: escape draws and start jitter (seed)")
    add_config_flag(parser, "--time-limit", type=float, metavar="SEC", example="60",
                    to_sets=lambda v: [f"time_limit_sec={v!r}"], help="seconds per run (time_limit_sec)")
    add_config_flag(parser, "--policy-file", metavar="ZIP", example=SHIPPED_POLICY,
                    to_sets=lambda v: [f"policy_file={v}"], help="locomotion policy of the policy slots (policy_file)")


def add_run_arguments(parser) -> None:
    _common_flags(parser)
    parser.add_argument("--record", metavar="FILE.html", nargs="?", const=os.path.join("out", "go2_course",
                                                                                      "course.html"),
                        help="write an HTML replay (default file out/go2_course/course.html)")
    parser.add_argument("--plots", metavar="DIR", help="write DIR/go2_course_timeline.png")


def run(args) -> int:
    config = resolve_config(Go2CourseRunConfig, args)
    if args.record:
        check_output_file("--record", args.record, ".html")
    if args.plots:
        check_output_dir("--plots", args.plots)
    meshcat = make_meshcat() if args.record else None
    h = build(config, meshcat=meshcat)
    simulator = Simulator(h.diagram)
    reset(h, simulator.get_context(), config.seed, config)
    simulator.Initialize()
    if args.record:
        start_recording(h.visualizer)
        h.diagram.ForcedPublish(simulator.get_context())
    t0 = time.time()
    result = run_course(h, simulator, config.time_limit_sec, reset_after_sec=config.reset_after_sec,
                             max_resets=config.max_resets)
    wall = time.time() - t0
    tr = result["trace"]
    outcome = f"goal at {result['goal_time']:.1f} s" if result["completed"] else \
        f"not done in {config.time_limit_sec:g} s (x = {tr[-1, 1]:.2f} m)"
    print(f"go2-course  {h.course.name}  escape {config.autonomy.escape.strategy}  seed {config.seed}  "
          f"slots {','.join(config.autonomy.slots)}")
    print(f"  {outcome}; sections reached {result['sections_reached']}/{len(h.course.sections)}, falls "
          f"{result['falls']} (recovery attempts {result['recovery_attempts']}, manual resets {result['resets']}), "
          f"escapes {result['escapes']}; {tr[-1, 0]:.1f} s simulated in {wall:.1f} s wall")
    if args.record:
        print(f"  recorded {save_recording(h.meshcat, h.visualizer, args.record)}")
    if args.plots:
        path = write_timeline(result, h, os.path.join(args.plots, "go2_course_timeline.png"),
                              f"go2-course, escape {config.autonomy.escape.strategy}, seed {config.seed}: {outcome}")
        print(f"  wrote {path}")
    return 0


# --- leglab eval go2-course ---------------------------------------------------------------------
def rate_interval(successes: int, n: int) -> tuple[float, float, float]:
    """Rate and its 95 % Wilson interval (NaN for n = 0)."""
    if n == 0:
        return math.nan, math.nan, math.nan
    return (successes / n, *wilson_interval(successes, n))


def stuck_events(trace: np.ndarray, config: Go2CourseConfig) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) the detector fired and times the ground truth says the robot became stuck: the same rule as
    StuckDetector (filtered speed below the threshold for hold_sec while motion is commanded, reset while an
    escape or a recovery runs) on the simulator's true base velocity instead of the leg odometry."""
    col = {name: trace[:, i] for i, name in enumerate(TRACE_COLUMNS)}
    t = col["t"]
    # every detection starts an escape (the detector is paused during escapes and recoveries), and the stuck flag
    # is up for only two 0.02 s ticks, shorter than the SAMPLE_SEC log: count the escape starts
    fired = t[np.flatnonzero(np.diff(np.r_[0.0, col["escape_count"]]) > 0.5)]
    c = config.stuck
    alpha = min(SAMPLE_SEC / c.filter_sec, 1.0) if c.filter_sec > 0 else 1.0
    fx, fy, held, truth = 0.0, 0.0, 0.0, []
    for i in range(len(t)):
        fx = (1 - alpha) * fx + alpha * col["vx_true"][i]
        fy = (1 - alpha) * fy + alpha * col["vy_true"][i]
        speed = math.hypot(fx, fy)
        paused = col["escaping"][i] > 0.5 or col["recovery_mode"][i] > 0.5
        moving = math.hypot(col["nav_vx"][i], col["nav_vy"][i]) > c.command_min_mps
        before = held
        held = held + SAMPLE_SEC if (moving and not paused and speed < c.speed_threshold_mps) else 0.0
        if before < c.hold_sec - 1e-9 <= held:
            truth.append(t[i])
    return fired, np.array(truth)


def match_events(fired: np.ndarray, truth: np.ndarray, tolerance_sec: float = 1.0) -> tuple[int, int]:
    """(detections within tolerance of a true event, true events with a detection within tolerance)."""
    tp_det = sum(1 for f in fired if len(truth) and np.min(np.abs(truth - f)) <= tolerance_sec)
    tp_true = sum(1 for g in truth if len(fired) and np.min(np.abs(fired - g)) <= tolerance_sec)
    return tp_det, tp_true


def _fmt(m: tuple[float, float, float], digits: int = 1) -> str:
    if math.isnan(m[0]):
        return "-"
    if math.isnan(m[1]):
        return f"{m[0]:.{digits}f}"
    return f"{m[0]:.{digits}f} [{m[1]:.{digits}f}, {m[2]:.{digits}f}]"


RUN_LINE = re.compile(r"course (\S+) seed (\d+): (?:goal ([\d.]+) s|not done, x [\d.-]+ m), sections (\d+), "
                      r"falls (\d+), resets (\d+), escapes (\d+), stuck fired (\d+) \(matched (\d+)\) / "
                      r"true (\d+) \(matched (\d+)\)")


def rows_from_logs(patterns: list[str]) -> list[dict]:
    """The course-run rows of ``course_experiment`` read back from its log lines."""
    rows = []
    for pattern in patterns:
        paths = sorted(glob.glob(pattern))
        if not paths:
            raise UsageError(f"from_logs: {pattern!r} matches no file")
        for path in paths:
            with open(path) as f:
                for line in f:
                    m = RUN_LINE.search(line)
                    if m:
                        g = m.groups()
                        rows.append(dict(strategy=g[0], seed=int(g[1]), completed=g[2] is not None,
                                         time=float(g[2]) if g[2] else None, sections=int(g[3]), falls=int(g[4]),
                                         resets=int(g[5]), escapes=int(g[6]), stuck_fired=int(g[7]),
                                         stuck_fired_matched=int(g[8]), stuck_true=int(g[9]),
                                         stuck_true_matched=int(g[10])))
    return rows


def course_tables(rows: list[dict], strategies: list[str], n_sections: int, time_limit_sec: float) -> str:
    """The course and stuck-detection tables of a list of run rows."""
    lines = ["| escape strategy | runs | completed (95 % CI) | mean course time of completed runs, s (95 % CI) | "
             "mean time, unfinished = limit, s (95 % CI) | mean sections reached | falls / run | manual resets / run | "
             "escapes / run |",
             "|---|---|---|---|---|---|---|---|---|"]
    for strategy in strategies:
        rs = [r for r in rows if r["strategy"] == strategy]
        if not rs:
            continue
        done = [r["time"] for r in rs if r["completed"]]
        capped = [r["time"] if r["completed"] else time_limit_sec for r in rs]
        rate = rate_interval(len(done), len(rs))
        lines.append(f"| {strategy} | {len(rs)} | {len(done)}/{len(rs)} = {100 * rate[0]:.0f} % "
                     f"[{100 * rate[1]:.0f}, {100 * rate[2]:.0f}] | {_fmt(mean_interval(done))} | "
                     f"{_fmt(mean_interval(capped))} | {np.mean([r['sections'] for r in rs]):.1f} / {n_sections} | "
                     f"{np.mean([r['falls'] for r in rs]):.2f} | {np.mean([r['resets'] for r in rs]):.2f} | "
                     f"{np.mean([r['escapes'] for r in rs]):.2f} |")
    lines += ["", "Stuck detection (leg odometry) against the simulator's ground truth (the same rule on the true base "
              "velocity); a detection and a true event match within 1 s:", "",
              "| escape strategy | detections | true stuck events | precision (95 % CI) | recall (95 % CI) |",
              "|---|---|---|---|---|"]
    for strategy in strategies + ["all"]:
        rs = [r for r in rows if strategy == "all" or r["strategy"] == strategy]
        fired, fired_ok = sum(r["stuck_fired"] for r in rs), sum(r["stuck_fired_matched"] for r in rs)
        true, true_ok = sum(r["stuck_true"] for r in rs), sum(r["stuck_true_matched"] for r in rs)
        p, rc = rate_interval(fired_ok, fired), rate_interval(true_ok, true)
        lines.append(f"| {strategy} | {fired} | {true} | "
                     + ("-" if fired == 0 else f"{fired_ok}/{fired} = {p[0]:.2f} [{p[1]:.2f}, {p[2]:.2f}]") + " | "
                     + ("-" if true == 0 else f"{true_ok}/{true} = {rc[0]:.2f} [{rc[1]:.2f}, {rc[2]:.2f}]") + " |")
    return "\n".join(lines)


def course_experiment(config: Go2CourseEvalConfig, log) -> tuple[str, list[dict]]:
    """Course runs per strategy: times, completion, falls, escapes, stuck precision/recall."""
    rows = []
    for strategy in config.strategies:
        run_config = dataclasses.replace(config, autonomy=dataclasses.replace(
            config.autonomy, escape=dataclasses.replace(config.autonomy.escape, strategy=strategy)))
        h = build(run_config)
        simulator = Simulator(h.diagram)
        for i in range(config.runs):
            context = h.diagram.CreateDefaultContext()
            simulator.reset_context(context)
            reset(h, context, config.seed + i, run_config)
            simulator.Initialize()
            t0 = time.time()
            r = run_course(h, simulator, config.time_limit_sec, reset_after_sec=config.reset_after_sec,
                             max_resets=config.max_resets)
            fired, truth = stuck_events(r["trace"], config.autonomy)
            tp_f, tp_t = match_events(fired, truth)
            row = dict(strategy=strategy, seed=config.seed + i, completed=r["completed"], time=r["goal_time"],
                       sections=r["sections_reached"], falls=r["falls"], resets=r["resets"], escapes=r["escapes"],
                       stuck_fired=len(fired), stuck_true=len(truth), stuck_fired_matched=tp_f, stuck_true_matched=tp_t,
                       wall=time.time() - t0)
            rows.append(row)
            log(f"course {strategy} seed {row['seed']}: "
                + (f"goal {r['goal_time']:.1f} s" if r["completed"] else f"not done, x {r['trace'][-1, 1]:.2f} m")
                + f", sections {row['sections']}, falls {row['falls']}, resets {row['resets']}, escapes {row['escapes']}, "
                  f"stuck fired {len(fired)} (matched {tp_f}) / true {len(truth)} (matched {tp_t}), "
                  f"{row['wall']:.0f} s wall")
    return course_tables(rows, config.strategies, len(h.course.sections), config.time_limit_sec), rows


def fall_experiment(config: Go2CourseEvalConfig, log) -> str:
    """Seeded falls: the robot dropped in a random fallen pose (tilt 70-180 deg, joints +-0.4 rad from nominal),
    on flat ground (first half) or on a slope (second half, direction drawn); recovered when the recovery sequence
    ends (upright held) within fall_time_sec."""
    flat_course = CourseConfig(sections=[], waypoints_m=[[0.0, 0.0], [0.01, 0.0]], goal_x_m=1e3, corridor_width_m=0)
    h = build(config, course=flat_course)
    simulator = Simulator(h.diagram)
    outcomes = {"flat": [], "slope": []}
    times = {"flat": [], "slope": []}
    for i in range(config.falls):
        kind = "flat" if i < (config.falls + 1) // 2 else "slope"
        rng = np.random.default_rng([config.seed, 7, i])
        context = h.diagram.CreateDefaultContext()
        simulator.reset_context(context)
        pc = h.plant_context(context)
        lift = 0.0
        if kind == "slope":
            s, d = math.radians(config.fall_slope_deg), rng.uniform(0, 2 * math.pi)
            set_ground_pose(h.plant, pc, slope_x_rad=-s * math.sin(d), slope_y_rad=s * math.cos(d))
            lift = 0.4 * math.tan(s)
        q = h.go2.q0.copy()
        q[h.go2.q_indices] += rng.uniform(-0.4, 0.4, 12)
        roll = rng.choice([-1.0, 1.0]) * rng.uniform(math.radians(70), math.pi)
        quat = RollPitchYaw(roll, rng.uniform(-0.3, 0.3), rng.uniform(-math.pi, math.pi)).ToQuaternion()
        q[0:4] = [quat.w(), quat.x(), quat.y(), quat.z()]
        q[6] = 0.35 + lift
        h.plant.SetPositions(pc, q)
        h.set_seed(context, config.seed + i)
        h.initialize(context)
        simulator.Initialize()
        recovered = None
        k = 0
        while k * 0.1 < config.fall_time_sec - 1e-9:
            k += 1
            simulator.AdvanceTo(0.1 * k)
            if h.output(context, "recovery_attempts")[0] > 0 and h.output(context, "recovery_mode")[0] == NORMAL:
                recovered = 0.1 * k
                break
        outcomes[kind].append(recovered is not None)
        if recovered is not None:
            times[kind].append(recovered)
        log(f"fall {i} ({kind}, roll {math.degrees(roll):+.0f} deg): "
            + (f"recovered at {recovered:.1f} s" if recovered else "not recovered")
            + f", attempts {int(h.output(context, 'recovery_attempts')[0])}")
    lines = ["| ground | falls | recovered (95 % CI) | mean time to recover, s (95 % CI) |", "|---|---|---|---|"]
    for kind in ("flat", "slope"):
        n, k_ok = len(outcomes[kind]), int(sum(outcomes[kind]))
        if n == 0:
            continue
        rate = rate_interval(k_ok, n)
        label = "flat" if kind == "flat" else f"slope {config.fall_slope_deg:g} deg"
        lines.append(f"| {label} | {n} | {k_ok}/{n} = {100 * rate[0]:.0f} % [{100 * rate[1]:.0f}, {100 * rate[2]:.0f}] "
                     f"| {_fmt(mean_interval(times[kind]))} |")
    return "\n".join(lines)


def add_eval_arguments(parser) -> None:
    _common_flags(parser)
    add_config_flag(parser, "--runs", type=int, metavar="N", example="2", to_sets=lambda v: [f"runs={v}"],
                    help="course runs per escape strategy (runs)")
    add_config_flag(parser, "--falls", type=int, metavar="N", example="4", to_sets=lambda v: [f"falls={v}"],
                    help="seeded falls (falls)")
    add_config_flag(parser, "--out", metavar="DIR", example="out/go2_course", to_sets=lambda v: [f"out={v}"],
                    help="folder of report.md (out)")


def evaluate(args) -> int:
    config = resolve_config(Go2CourseEvalConfig, args)
    check_output_dir("--out", config.out)
    os.makedirs(config.out, exist_ok=True)
    log_path = os.path.join(config.out, "eval_runs.log")
    if not config.from_logs:  # one run per log: a rerun into the same --out must not be counted twice by from_logs
        open(log_path, "w").close()

    def log(text: str) -> None:
        print(text, flush=True)
        with open(log_path, "a") as f:
            f.write(text + "\n")

    slots = ", ".join(f"{n}: {k}" for n, k in zip(SLOT_NAMES, config.autonomy.slots))
    files = [f for kind, f in (("policy", config.policy_file), ("stationary_policy", config.stationary_policy_file))
             if kind in config.autonomy.slots]
    sections = [f"# Go2 course experiments\n\nSlots: {slots}" + (f" ({', '.join(files)})" if files else "") + "."]
    t0 = time.time()
    if config.from_logs:
        rows = rows_from_logs(config.from_logs)
        seeds = sorted({r["seed"] for r in rows})
        sections.append(f"## Course runs ({len(rows)} runs from {', '.join(config.from_logs)}, seeds "
                        f"{seeds[0] if seeds else '-'}..{seeds[-1] if seeds else '-'}, limit {config.time_limit_sec:g} s)"
                        f"\n\n{course_tables(rows, config.strategies, len(course_of(config.autonomy).sections), config.time_limit_sec)}")
    elif "course" in config.experiments:
        table, rows = course_experiment(config, log)
        sections.append(f"## Course runs ({config.runs} seeded runs per strategy, seeds {config.seed}.."
                        f"{config.seed + config.runs - 1}, limit {config.time_limit_sec:g} s)\n\n{table}")
        with open(os.path.join(config.out, "course_runs.csv"), "w") as f:
            f.write(",".join(rows[0]) + "\n")
            for r in rows:
                f.write(",".join("" if v is None else str(v) for v in r.values()) + "\n")
    if "falls" in config.experiments and config.falls > 0 and not config.from_logs:
        sections.append(f"## Fall recovery ({config.falls} seeded falls)\n\n{fall_experiment(config, log)}")
    text = "\n\n".join(sections) + f"\n\n({time.time() - t0:.0f} s wall)\n"
    path = os.path.join(config.out, "report.md")
    with open(path, "w") as f:
        f.write(text)
    print(text)
    print(f"wrote {path}")
    return 0


def add_train_arguments(parser) -> None:
    _common_flags(parser)


def train(args) -> int:
    resolve_config(Go2CourseRunConfig, args)
    raise UsageError("go2-course has nothing to train: the locomotion policy comes from `leglab train go2`; "
                     "run `leglab eval go2-course` for the experiments")
