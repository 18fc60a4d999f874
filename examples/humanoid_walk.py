"""`leglab run humanoid-walk`: the Unitree G1 walks a footstep plan under IS-MPC + inverse-dynamics QP.

    leglab run humanoid-walk                                    # straight at 0.2 m/s, writes out/humanoid_walk.html
    leglab run humanoid-walk --scenario validation_route --plots out/
    leglab run humanoid-walk --scenario straight --speed 0.3 --forces random --slope 3,1 --seed 0 \\
        --record walk.html --plots out/
    leglab run humanoid-walk --push 0,40,0 --push-time 4.1     # 0.1 s, 40 N lateral push on the torso

Scenarios are YAML files of `HumanoidWalkingConfig` in examples/ (``walk_on_spot``, ``straight``,
``validation_route``) or any path; ``--config`` and ``--set`` layer over the scenario.
Prints the outcome: completed steps of the plan, termination reason, wall time and real-time factor.
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass, field

import numpy as np
import yaml
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from leglab.config import add_config_flag, load_config, resolve_config
from leglab.diagrams.humanoid_walking import HumanoidWalkingConfig, make_humanoid_walking
from leglab.diagrams.recording import make_meshcat, save_recording, start_recording
from leglab.errors import UsageError, check_output_dir, check_output_file, check_range
from leglab.models.g1 import SOLE_HALF_LENGTH, SOLE_HALF_WIDTH
from leglab.systems.disturbances.scheduled_push import Push
from leglab.systems.estimators.walking_monitor import NONE, REASON_NAMES, sole_corners
from leglab.systems.planners.footstep_plan import DOUBLE_SUPPORT
from leglab.systems.planners.footstep_planner import plan_footsteps

EXAMPLES_DIR = os.path.dirname(os.path.abspath(__file__))
SCENARIOS = ("walk_on_spot", "straight", "validation_route")


@dataclass
class WalkOutcome:
    """Result of one walking episode."""

    reason: str
    """Termination reason name (plan_finished on success; none if the time limit came first)."""
    steps_completed: int
    """Single supports of the plan finished before the end."""
    steps_planned: int
    """Steps in the plan."""
    sim_time: float
    """Simulated time, s."""
    wall_time: float
    """Wall-clock time of the simulation, s."""
    cpu_time: float
    """CPU time of this process during the simulation, s."""
    logs: dict = field(default_factory=dict)
    """name -> (times (n,), values (n, k)) when logging was on."""
    footsteps: np.ndarray | None = None
    """(M, 4) final (displaced) footstep plan."""

    @property
    def success(self) -> bool:
        return self.reason in ("plan_finished", "none") and self.steps_completed >= self.steps_planned

    @property
    def real_time_factor(self) -> float:
        return self.sim_time / max(self.wall_time, 1e-9)


def scenario_path(name: str) -> str:
    """Path of a named scenario (examples/<name>.yaml) or a YAML file path."""
    if name in SCENARIOS:
        return os.path.join(EXAMPLES_DIR, f"{name}.yaml")
    if name.endswith((".yaml", ".yml")):
        if not os.path.isfile(name):
            raise UsageError(f"--scenario {name!r}: no such file")
        return name
    raise UsageError(f"--scenario {name!r} is not known; allowed: {', '.join(SCENARIOS)} or a .yaml file")


def load_scenario(name: str) -> HumanoidWalkingConfig:
    """The HumanoidWalkingConfig of a scenario (defaults < the scenario's YAML), not yet validated: the
    command line layers over it before validation."""
    return load_config(HumanoidWalkingConfig, scenario_path(name), validate=False)


def with_disturbances(config, *, random_forces: bool | None = None, slope_deg: tuple | None = None,
                      seed: int | None = None, pushes=None, speed: float | None = None):
    """A copy of a walking config with forces, slope (deg about world x, y), seed, pushes or speed changed."""
    g1 = config.g1
    if slope_deg is not None:
        g1 = dataclasses.replace(g1, slope_x_rad=float(np.deg2rad(slope_deg[0])),
                                 slope_y_rad=float(np.deg2rad(slope_deg[1])))
    rf = config.random_forces
    if seed is not None:
        rf = dataclasses.replace(rf, seed=int(seed))
    planner = config.planner
    if speed is not None:
        segs = [[s[0], float(np.sign(s[1])) * speed if s[1] != 0 else 0.0, s[2], s[3]]
                for s in planner.velocity_segments]
        planner = dataclasses.replace(planner, velocity_segments=segs)
    return dataclasses.replace(
        config, g1=g1, random_forces=rf, planner=planner,
        random_forces_enabled=config.random_forces_enabled if random_forces is None else bool(random_forces),
        pushes=list(config.pushes) if pushes is None else list(pushes))


def run_episode(config, *, duration: float | None = None, record: str | None = None,
                log_period_sec: float | None = None, seed: int | None = None) -> WalkOutcome:
    """Builds the walking diagram, walks until the plan is finished, a failure, or ``duration`` (s)."""
    meshcat = make_meshcat() if record is not None else None
    h = make_humanoid_walking(config, meshcat=meshcat, log_period_sec=log_period_sec)
    plan = h.planner.nominal_plan
    t_end = plan.t_end + 0.5 if duration is None else float(duration)
    simulator = Simulator(h.diagram)
    root = simulator.get_mutable_context()
    h.set_initial_state(root, seed=seed)
    reason_port = h.diagram.GetOutputPort("termination_reason")

    def monitor(context):
        if int(reason_port.Eval(context)[0]) != NONE:
            return EventStatus.ReachedTermination(h.diagram, "walking ended")
        return EventStatus.DidNothing()

    simulator.set_monitor(monitor)
    if h.visualizer is not None:
        start_recording(h.visualizer)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    simulator.Initialize()
    simulator.AdvanceTo(t_end)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    t = root.get_time()
    reason = REASON_NAMES[h.termination_reason(root)]
    info = plan.phase_at(t)
    done = info.step_index if (info.phase == DOUBLE_SUPPORT or info.finished) else info.step_index - 1
    if reason == "plan_finished":
        done = plan.num_footsteps - 2
    logs = {}
    for name, logger in h.loggers.items():
        log = logger.FindLog(root)
        logs[name] = (log.sample_times().copy(), log.data().T.copy())
    footsteps = h.planner.displaced_footsteps(h.planner.GetMyContextFromRoot(root))
    if record is not None:
        save_recording(h.meshcat, h.visualizer, record)
    return WalkOutcome(reason=reason, steps_completed=max(0, int(done)), steps_planned=plan.num_footsteps - 2,
                       sim_time=t, wall_time=wall, cpu_time=cpu, logs=logs, footsteps=footsteps)


# ----- plots ---------------------------------------------------------------------------------------------------
def write_plots(outcome: WalkOutcome, config, folder: str) -> list[str]:
    """PNGs: top view (footsteps, CoM, ZMP), ZMP vs bounds, solve times, contact forces. Returns paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    os.makedirs(folder, exist_ok=True)
    L = outcome.logs
    paths = []
    t, com = L["com"]
    _, zmp = L["zmp"]
    _, zmp_d = L["desired_zmp_position"]

    fig, ax = plt.subplots(figsize=(9, 5))
    for k, fs in enumerate(outcome.footsteps):
        corners = sole_corners(fs, SOLE_HALF_LENGTH, SOLE_HALF_WIDTH)
        ax.add_patch(Polygon(corners, closed=True, fill=False, ec="tab:gray", lw=1))
        box = sole_corners(fs, config.mpc.zmp_half_length, config.mpc.zmp_half_width)
        ax.add_patch(Polygon(box, closed=True, fill=True, fc="tab:green", alpha=0.15, ec="none"))
    ax.plot(com[:, 0], com[:, 1], label="CoM", color="tab:blue")
    ax.plot(zmp_d[:, 0], zmp_d[:, 1], label="ZMP (IS-MPC)", color="tab:green", lw=1)
    ax.plot(zmp[:, 0], zmp[:, 1], label="ZMP (measured)", color="tab:red", lw=0.6, alpha=0.7)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"top view: footsteps (grey soles, green ZMP boxes), {outcome.reason}")
    ax.legend(loc="best", fontsize=8)
    paths.append(os.path.join(folder, "humanoid_top_view.png"))
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)

    plan = plan_footsteps(config.planner).with_footsteps(outcome.footsteps)
    centre = plan.zmp_reference(t)
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for i, (axis, half) in enumerate((("x", config.mpc.zmp_half_length), ("y", config.mpc.zmp_half_width))):
        # bound of the sole-aligned box projected on the world axis (exact for yaw 0)
        c, s = np.abs(np.cos(centre[:, 3])), np.abs(np.sin(centre[:, 3]))
        ext = (config.mpc.zmp_half_length * c + config.mpc.zmp_half_width * s) if i == 0 else \
            (config.mpc.zmp_half_length * s + config.mpc.zmp_half_width * c)
        axes[i].fill_between(t, centre[:, i] - ext, centre[:, i] + ext, color="tab:green", alpha=0.2,
                             label="IS-MPC ZMP bounds")
        axes[i].plot(t, zmp_d[:, i], color="tab:green", lw=1, label="ZMP (IS-MPC)")
        axes[i].plot(t, zmp[:, i], color="tab:red", lw=0.6, label="ZMP (measured)")
        axes[i].plot(t, com[:, i], color="tab:blue", lw=1, label="CoM")
        axes[i].set_ylabel(f"{axis} [m]")
    axes[0].legend(loc="best", fontsize=7)
    axes[1].set_xlabel("t [s]")
    paths.append(os.path.join(folder, "humanoid_zmp.png"))
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 3.5))
    for name, label in (("mpc_solve_time", "IS-MPC tick"), ("id_solve_time", "ID QP (osqp solve)")):
        tt, v = L[name]
        ax.plot(tt, 1e3 * v[:, 0], lw=0.7, label=f"{label}: median {1e3 * np.median(v[1:, 0]):.2f} ms")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("solve time [ms]")
    ax.legend(loc="best", fontsize=8)
    paths.append(os.path.join(folder, "humanoid_solve_times.png"))
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 3.5))
    tt, fn = L["foot_normal_forces"]
    ax.plot(tt, fn[:, 0], lw=0.8, label="left foot")
    ax.plot(tt, fn[:, 1], lw=0.8, label="right foot")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("normal contact force [N]")
    ax.legend(loc="best", fontsize=8)
    paths.append(os.path.join(folder, "humanoid_contact_forces.png"))
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)
    return paths


# ----- CLI -----------------------------------------------------------------------------------------------------
def _floats(text: str, n: int, name: str) -> tuple:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n:
        raise UsageError(f"{name} {text!r}: expected {n} comma-separated numbers")
    return values


PUSHED_STEP = 3
"""Step whose mid single support ``--push`` hits when ``--push-time`` is not given."""


def _speed_sets(speed: float, config) -> list[str]:
    """--speed: the forward speed of every segment that moves forward (or backward), m/s."""
    segs = [[s[0], float(np.sign(s[1])) * speed if s[1] != 0 else 0.0, s[2], s[3]]
            for s in config.planner.velocity_segments]
    return [f"planner.velocity_segments={segs}"]


def _slope_sets(slope_deg: tuple) -> list[str]:
    return [f"g1.slope_x_rad={float(np.deg2rad(slope_deg[0]))!r}", f"g1.slope_y_rad={float(np.deg2rad(slope_deg[1]))!r}"]


def mid_single_support_time(config, step: int = PUSHED_STEP) -> float:
    """Middle of the single support of plan step ``step`` (s): where a push tests stepping, not double support."""
    plan = plan_footsteps(config.planner)
    return plan.step_start_time(step) + 0.5 * plan.ss_duration


def _push_sets(force: tuple, config, args) -> list[str]:
    start = args.push_time if args.push_time is not None else mid_single_support_time(config)
    push = Push(start_sec=float(start), body_name=args.push_body, force_W=[float(f) for f in force],
                duration_sec=float(args.push_duration))
    pushes = [dataclasses.asdict(p) for p in [*config.pushes, push]]
    return [f"pushes={yaml.safe_dump(pushes, default_flow_style=True).strip()}"]


def _floats_of(n: int, name: str):
    def parse(text: str) -> tuple:
        return _floats(text, n, name)
    return parse


def add_run_arguments(parser) -> None:
    parser.add_argument("--scenario", default="straight",
                        help=f"{', '.join(SCENARIOS)} or a scenario .yaml: the base config (default straight)")
    add_config_flag(parser, "--speed", type=float, metavar="M/S", example="0.15", to_sets=_speed_sets,
                    help="forward speed of the segments that move forward, m/s (planner.velocity_segments)")
    add_config_flag(parser, "--forces", choices=("none", "random"), example="random",
                    to_sets=lambda v: [f"random_forces_enabled={'true' if v == 'random' else 'false'}"],
                    help="random: the Sapienza RL-augmented IS-MPC report's protocol (30-87 N, 3%% per 10 ms, "
                         "torso/pelvis/feet) (random_forces_enabled)")
    add_config_flag(parser, "--slope", type=_floats_of(2, "--slope"), metavar="X,Y", example="-3,1",
                    to_sets=_slope_sets,
                    help="ground rotation about world x and y, degrees (e.g. 3,1); unknown to the controllers "
                         "(g1.slope_x_rad, g1.slope_y_rad)")
    add_config_flag(parser, "--seed", type=int, example="3", to_sets=lambda v: [f"random_forces.seed={v}"],
                    help="random-force seed (random_forces.seed)")
    add_config_flag(parser, "--push", type=_floats_of(3, "--push"), metavar="FX,FY,FZ", example="0,-40,0",
                    to_sets=_push_sets,
                    help="one more push on --push-body, N, world frame, at --push-time for --push-duration (pushes)")
    parser.add_argument("--push-time", type=float,
                        help=f"push start, s (default: mid single support of plan step {PUSHED_STEP})")
    parser.add_argument("--push-duration", type=float, default=0.1, help="push duration, s (default 0.1)")
    parser.add_argument("--push-body", default="torso_link", help="pushed body (default torso_link)")
    parser.add_argument("--duration", type=float, help="simulated seconds (default: until the plan ends)")
    parser.add_argument("--record", metavar="FILE.html", default=os.path.join("out", "humanoid_walk.html"),
                        help="HTML replay (default out/humanoid_walk.html; 'none' to skip)")
    parser.add_argument("--plots", metavar="DIR", help="write PNG plots into DIR")


def config_from_args(args) -> HumanoidWalkingConfig:
    """The walking config a `leglab run humanoid-walk` command line describes: the scenario, then each
    --config, then the flags and --set in command-line order."""
    return resolve_config(HumanoidWalkingConfig, args, base=load_scenario(args.scenario))


def run(args) -> int:
    if args.push_time is not None:
        check_range("--push-time", args.push_time, 0.0, 3600.0)
    check_range("--push-duration", args.push_duration, 0.0, 10.0)
    config = config_from_args(args)
    record = None if args.record in (None, "", "none") else check_output_file("--record", args.record, ".html")
    if args.plots:
        check_output_dir("--plots", args.plots)
    if args.duration is not None:
        check_range("--duration", args.duration, 0.01, 3600.0)
    outcome = run_episode(config, duration=args.duration, record=record,
                          log_period_sec=0.01 if args.plots else None)
    verdict = "completed" if outcome.success else "FAILED"
    print(f"humanoid-walk {args.scenario}: {verdict}: {outcome.steps_completed}/{outcome.steps_planned} steps, "
          f"reason {outcome.reason}, {outcome.sim_time:.2f} s simulated in {outcome.wall_time:.1f} s wall "
          f"(real-time factor {outcome.real_time_factor:.2f}, CPU {outcome.sim_time / max(outcome.cpu_time, 1e-9):.2f})")
    if record is not None:
        print(f"replay: {record}")
    if args.plots:
        for path in write_plots(outcome, config, args.plots):
            print(f"plot: {path}")
    return 0 if outcome.success else 1
