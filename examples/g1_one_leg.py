"""`leglab run|train|eval g1-one-leg`: the G1 stands on one leg, by model (QP) or by a learned policy (SAC).

    leglab run g1-one-leg --controller qp                        # 60 s, writes out/g1_one_leg.html
    leglab run g1-one-leg --controller qp --push 0,60,0 --push-time 5 --plots out/g1_one_leg
    leglab run g1-one-leg --controller sac --policy runs/g1_one_leg/final.zip
    leglab train g1-one-leg --out runs/g1_one_leg                # SAC, the RoboCup one-leg thesis's defaults
    leglab eval g1-one-leg --controller qp --seed 0              # 20 seeds of 60 s + the push table
    leglab eval g1-one-leg --controller sac --policy P --part seeds --report out/g1_one_leg_eval
    leglab eval g1-one-leg --curve runs/g1_one_leg                  # the run's episode-length learning curve
    leglab run g1-one-leg --controller residual --policy training/policies/g1_one_leg/residual/policy.zip

Per controller, ``eval`` measures over ``eval.seeds`` seeded episodes (seed S + i: the initial joint noise)
of up to ``eval.duration_sec``:

* survived: time until the robot fails (torso tilt > 30 deg, or the support sole up > 2 cm), capped;
* one-leg time: time with the lifted foot off the ground (no sensor in contact, sole above 1 cm);
* foot held: from the first time the lifted sole reaches 5 +- 1 cm, the share of samples (every 20 ms)
  within 5 +- 1 cm until the end, and the mean, min and max height there;

and the largest 0.1 s push at the torso (+x, -x, +y, -y in W) survived, by bisection over
[0, ``eval.push_max_N``]: pushed at ``eval.push_time_sec``, survived when no failure follows within
``eval.push_settle_sec``. ``--controller residual``: a policy trained on the residual env
(``env.residual``: its action is added to the QP's joint torques; the QP has no joint position targets).
"""

from __future__ import annotations

import dataclasses
import glob
import os
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator

from leglab.examples.bisection import largest_passing
from leglab.config import Check, add_config_flag, load_config, resolve_config
from leglab.diagrams.g1_one_leg import G1OneLegQpConfig, make_g1_one_leg_qp, with_pushes
from leglab.diagrams.recording import make_meshcat, save_recording, start_recording
from leglab.errors import UsageError, check_output_dir, check_output_file, check_range
from leglab.systems.disturbances.scheduled_push import Push
from leglab.systems.estimators.one_leg_balance_features import FEATURE
from leglab.systems.rewards.one_leg_reward import OneLegRewardConfig, failure_reason
from leglab.training import checkpoints, rllib_runner, sb3_runner
from leglab.training.sb3_runner import MAX_SEED
from leglab.training.tasks.g1_one_leg import (ENV_ID, POLICY_DIR, G1OneLegTaskConfig, G1OneLegTaskEnvConfig,
                                              OneLegCurriculumConfig, add_train_arguments, make_env, train)

__all__ = ["add_train_arguments", "train", "add_run_arguments", "run", "add_eval_arguments", "evaluate", "ENV_ID",
           "TASK_CONFIG"]

TASK_CONFIG = G1OneLegTaskConfig
"""The training config (``leglab sweep g1-one-leg`` builds its trials from it)."""

CONTROLLERS = ("qp", "sac", "residual")
DIRECTIONS = {"+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0), "-y": (0.0, -1.0, 0.0)}
"""Push directions in W (x forward, y to the robot's left)."""
DEFAULT_POLICY = os.path.join(POLICY_DIR, "policy.zip")
DEFAULT_RESIDUAL_POLICY = os.path.join(POLICY_DIR, "residual", "policy.zip")


@dataclass
class OneLegEvalConfig:
    """How ``run`` and ``eval`` measure one-leg balance."""

    duration_sec: float = 60.0
    """Episode cap [s] (the issue: 60 s)."""
    seeds: int = 20
    """Seeded episodes per controller."""
    sample_period_sec: float = 0.02
    """Sampling period of the measurements [s] (the agent step)."""
    foot_target_m: float = 0.05
    """Foot height target [m]."""
    foot_tolerance_m: float = 0.01
    """Held: the lifted sole within target +- this [m]."""
    lifted_min_m: float = 0.01
    """The foot counts as lifted above this height (and with no sensor in contact) [m]."""
    push_time_sec: float = 5.0
    """Push start [s] (the QP holds the foot at 5 cm from 3.3 s)."""
    push_duration_sec: float = 0.1
    """Push duration [s]."""
    push_body: str = "torso_link"
    """The pushed body."""
    push_max_N: float = 200.0
    """Bisection upper bound [N]."""
    push_iterations: int = 6
    """Bisection steps."""
    push_settle_sec: float = 4.0
    """A push is survived when no failure follows within this time [s]."""

    def validate(self, check: Check) -> None:
        check.range("duration_sec", 0.02, 3600.0)
        check.range("seeds", 1, 10_000)
        check.range("sample_period_sec", 1e-3, 1.0)
        check.range("foot_target_m", 0.0, 0.5)
        check.range("foot_tolerance_m", 0.0, 0.5)
        check.range("lifted_min_m", 0.0, 0.5)
        check.range("push_time_sec", 0.0, 3600.0)
        check.range("push_duration_sec", 1e-3, 10.0)
        check.range("push_max_N", 0.0, 1e4)
        check.range("push_iterations", 0, 30)
        check.range("push_settle_sec", 0.0, 3600.0)


@dataclass
class G1OneLegRunConfig:
    """What ``--config`` / ``--set`` address for ``leglab run|eval g1-one-leg``."""

    qp: G1OneLegQpConfig = field(default_factory=G1OneLegQpConfig)
    """The model-based diagram (schedule, QP, plant)."""
    env: G1OneLegTaskEnvConfig = field(default_factory=G1OneLegTaskEnvConfig)
    """The agent's env (for --controller sac)."""
    eval: OneLegEvalConfig = field(default_factory=OneLegEvalConfig)
    """Measurements and the push study."""


# --- episodes ---------------------------------------------------------------------------------------
@dataclass
class Trace:
    """Samples of one episode."""

    times: np.ndarray
    """(n,) sample times [s]."""
    features: np.ndarray
    """(n, 7) ``OneLegBalanceFeatures`` values."""
    sole_forces: np.ndarray
    """(n, 8) sole sensor forces [N]."""
    reason: str
    """How it ended: "fall", "support_lift", "sim_failure" or "time_limit"."""
    end_time: float
    """Time of the end [s]."""
    wall_sec: float = 0.0
    """Wall-clock time of the simulation [s]."""


def run_qp_episode(config: G1OneLegQpConfig, duration: float, seed: int, sample_period: float, *,
                   meshcat=None, record: str | None = None) -> Trace:
    """Simulates the QP diagram from the seeded standing pose until a failure or ``duration``."""
    handles = make_g1_one_leg_qp(config, meshcat=meshcat)
    simulator = Simulator(handles.diagram)
    context = simulator.get_mutable_context()
    handles.set_initial_state(context, np.random.default_rng(seed))
    simulator.Initialize()
    if record:
        start_recording(handles.visualizer)
    features_port = handles.diagram.GetOutputPort("features")
    forces_port = handles.diagram.GetOutputPort("sole_forces")
    times, feats, forces = [], [], []
    reason = "time_limit"
    n = int(round(duration / sample_period))
    wall = time.perf_counter()
    for k in range(1, n + 1):
        try:
            simulator.AdvanceTo(k * sample_period)
        except RuntimeError:
            reason = "sim_failure"
            break
        f = np.array(features_port.Eval(context))
        times.append(context.get_time())
        feats.append(f)
        forces.append(np.array(forces_port.Eval(context)))
        why = failure_reason(f, config.reward)
        if why:
            reason = why
            break
    wall = time.perf_counter() - wall
    if record:
        save_recording(handles.meshcat, handles.visualizer, record)
    return Trace(np.array(times), np.array(feats).reshape(-1, len(FEATURE)), np.array(forces).reshape(-1, 8),
                 reason, context.get_time(), wall)


def run_policy_episode(config: G1OneLegTaskEnvConfig, act, duration: float, seed: int, *, meshcat=None,
                       record: str | None = None) -> Trace:
    """Runs the agent's env with ``act(obs) -> action`` until it ends or ``duration``."""
    config = dataclasses.replace(config, episode_time_sec=duration)
    env = make_env(config, meshcat=meshcat)
    obs, info = env.reset(seed=seed)
    if record:
        env.start_recording()
    times, feats, forces = [], [], []
    forces_port = env.diagram.GetOutputPort("sole_forces")
    wall = time.perf_counter()
    while True:
        obs, _, terminated, truncated, info = env.step(act(obs))
        times.append(info["time"])
        feats.append([info.get("features", {}).get(name, np.nan) for name in FEATURE])
        forces.append(np.array(forces_port.Eval(env.context)))
        if terminated or truncated:
            break
    wall = time.perf_counter() - wall
    if record:
        env.save_recording(record)
    return Trace(np.array(times), np.array(feats, float), np.array(forces), info["reason"] or "time_limit",
                 float(info["time"]), wall)


@dataclass
class EpisodeMetrics:
    """What ``eval`` reports of one episode."""

    seed: int
    reason: str
    survived_sec: float
    """Time until failure, or the cap [s]."""
    one_leg_sec: float
    """Time with the lifted foot off the ground [s]."""
    reached_sec: float
    """First time the lifted sole was within target +- tolerance [s] (nan: never)."""
    in_band: float
    """Share of samples from ``reached_sec`` to the end within target +- tolerance."""
    hold_mean_m: float
    hold_min_m: float
    hold_max_m: float

    @property
    def held(self) -> bool:
        """Survived the cap with the foot in the band at every sample after it first got there."""
        return self.reason == "time_limit" and self.in_band >= 1.0


def episode_metrics(trace: Trace, seed: int, config: OneLegEvalConfig) -> EpisodeMetrics:
    """The per-episode measurements of ``eval`` (see the module docstring)."""
    f = trace.features
    h = f[:, FEATURE["lift_foot_height"]] if len(f) else np.zeros(0)
    lifted = (h > config.lifted_min_m) & (f[:, FEATURE["lift_contacts"]] == 0) if len(f) else np.zeros(0, bool)
    band = np.abs(h - config.foot_target_m) <= config.foot_tolerance_m
    survived = trace.end_time if trace.reason != "time_limit" else min(trace.end_time, config.duration_sec)
    if not np.any(band):
        return EpisodeMetrics(seed, trace.reason, survived, float(np.sum(lifted)) * config.sample_period_sec,
                              float("nan"), 0.0, float("nan"), float("nan"), float("nan"))
    first = int(np.argmax(band))
    after = h[first:]
    return EpisodeMetrics(seed, trace.reason, survived, float(np.sum(lifted)) * config.sample_period_sec,
                          float(trace.times[first]), float(np.mean(band[first:])), float(np.mean(after)),
                          float(np.min(after)), float(np.max(after)))


# --- controllers ------------------------------------------------------------------------------------
def residual_env_config(config: G1OneLegRunConfig) -> G1OneLegTaskEnvConfig:
    """The residual controller's env: ``config.env`` with the residual on, on top of the run's ``qp`` config
    (so ``--set qp.*`` changes the QP of both ``--controller qp`` and ``residual``) and no curriculum."""
    return dataclasses.replace(config.env, qp=config.qp, curriculum=OneLegCurriculumConfig(),
                               residual=dataclasses.replace(config.env.residual, enabled=True))


POLICY_INTERFACE_KEYS = ("lift_foot", "shoulders", "velocity_fraction", "observation")
"""``env.model`` keys that define what a policy's actions and observations mean: ``run``/``eval`` take them from
the config.yaml the policy was trained with."""


def trained_env_config(policy: str) -> G1OneLegTaskEnvConfig | None:
    """The ``env`` of the training config next to a policy zip (its folder, or the run folder of a checkpoint:
    RUN/checkpoints/step_N/model.zip); None when there is none or it is not a one-leg training config."""
    path = checkpoints.run_config_path(policy)
    if path is None:
        return None
    try:
        return load_config(G1OneLegTaskConfig, path).env
    except UsageError:
        return None


def with_policy_interface(env: G1OneLegTaskEnvConfig, policy: str, log=print) -> G1OneLegTaskEnvConfig:
    """``env`` with the policy's ``POLICY_INTERFACE_KEYS`` from its training config (e.g. a policy trained with
    ``env.model.velocity_fraction=0.03`` runs with it); ``env`` itself when the policy has no config."""
    trained = trained_env_config(policy)
    if trained is None:
        return env
    changes = {k: getattr(trained.model, k) for k in POLICY_INTERFACE_KEYS
               if getattr(trained.model, k) != getattr(env.model, k)}
    for key, value in changes.items():
        log(f"policy {policy}: env.model.{key} = {value!r} from its training config")
    return dataclasses.replace(env, model=dataclasses.replace(env.model, **changes)) if changes else env


class Controller:
    """One controller under evaluation: ``episode(seed, pushes, duration, record) -> Trace``.

    ``qp``: the model-based diagram; ``sac``: a policy on the thesis's velocity-command env; ``residual``: a
    policy whose action is added to the QP's torques (``env.residual``)."""

    def __init__(self, name: str, config: G1OneLegRunConfig, policy: str | None = None):
        if name not in CONTROLLERS:
            raise UsageError(f"--controller {name!r}; allowed: {', '.join(CONTROLLERS)}")
        self.name = name
        self.config = config
        self._act = None
        if name == "sac":
            policy = policy or DEFAULT_POLICY
            env = dataclasses.replace(config.env, curriculum=OneLegCurriculumConfig())
            self._env = with_policy_interface(env, policy)
            self._act = load_policy(policy, self._env)
        elif name == "residual":
            policy = policy or DEFAULT_RESIDUAL_POLICY
            self._env = with_policy_interface(residual_env_config(config), policy)
            self._act = load_policy(policy, self._env)

    def episode(self, seed: int, pushes: list[Push], duration: float, *, record: str | None = None) -> Trace:
        meshcat = None
        if record:
            meshcat = make_meshcat()
        if self.name == "qp":
            return run_qp_episode(with_pushes(self.config.qp, pushes), duration, seed,
                                  self.config.eval.sample_period_sec, meshcat=meshcat, record=record)
        if self.name == "residual":
            env = dataclasses.replace(self._env, qp=with_pushes(self._env.qp, pushes))
        else:
            env = dataclasses.replace(self._env, model=with_pushes(self._env.model, pushes))
        return run_policy_episode(env, self._act, duration, seed, meshcat=meshcat, record=record)

    @property
    def reward_config(self) -> OneLegRewardConfig:
        return self.config.env.model.reward if self.name == "sac" else self.config.qp.reward


def load_policy(path: str, env_config: G1OneLegTaskEnvConfig):
    """obs -> action of an SB3 policy zip (with its run's vecnormalize.pkl when there is one) or of an RLlib run."""
    if rllib_runner.is_rllib_checkpoint(path):  # a `leglab train g1-one-leg --backend rllib` run
        spaces = make_env(dataclasses.replace(env_config, episode_time_sec=1.0))
        return rllib_runner.load_policy_fn(path, observation_space=spaces.observation_space,
                                           action_space=spaces.action_space)
    if not os.path.isfile(path):
        raise UsageError(f"--policy {path!r}: no such file (train one with `leglab train g1-one-leg`)")
    import torch

    torch.set_num_threads(1)
    spaces = make_env(dataclasses.replace(env_config, episode_time_sec=1.0))
    model = sb3_runner.load_model(path, observation_space=spaces.observation_space, action_space=spaces.action_space)
    return sb3_runner.policy_fn(model, os.path.join(os.path.dirname(os.path.abspath(path)), "vecnormalize.pkl"))


def _newtons(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def push(config: OneLegEvalConfig, direction, magnitude: float) -> Push:
    """The eval's torso push of ``magnitude`` N along ``direction`` (W)."""
    return Push(start_sec=config.push_time_sec, body_name=config.push_body,
                force_W=list(float(magnitude) * np.asarray(direction, float)), duration_sec=config.push_duration_sec)


def survives_push(controller: Controller, direction, magnitude: float, seed: int) -> tuple[bool, str]:
    """(no failure until push end + settle time, how the episode ended)."""
    c = controller.config.eval
    trace = controller.episode(seed, [push(c, direction, magnitude)],
                               c.push_time_sec + c.push_duration_sec + c.push_settle_sec)
    return trace.reason == "time_limit", trace.reason


def bisect_push(controller: Controller, direction, seed: int, log=print) -> dict:
    """Largest survived push magnitude in [0, push_max_N] N (assumes monotonic), with the failure at the bound."""
    c = controller.config.eval
    r = largest_passing(lambda m: survives_push(controller, direction, m, seed), c.push_max_N, c.push_iterations,
                        probe_low=True, log=log)
    return {"survived_N": r.passed, "failed_N": r.failed, "failure": r.failure}


# --- plots ------------------------------------------------------------------------------------------
def write_plots(traces: dict[str, Trace], path: str, config: OneLegEvalConfig) -> str:
    """One PNG: lifted-foot height, CoM distance to the support centre, torso tilt, support-sole force."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    for name, tr in traces.items():
        if not len(tr.times):
            continue
        f = tr.features
        axes[0].plot(tr.times, 100 * f[:, FEATURE["lift_foot_height"]], label=f"{name} ({tr.reason})")
        axes[1].plot(tr.times, 100 * f[:, FEATURE["com_distance"]], label=name)
        axes[2].plot(tr.times, np.degrees(np.arccos(np.clip(f[:, FEATURE["torso_cos_tilt"]], -1, 1))), label=name)
        axes[3].plot(tr.times, tr.sole_forces.sum(axis=1), label=f"{name} total")
    lo = 100 * (config.foot_target_m - config.foot_tolerance_m)
    hi = 100 * (config.foot_target_m + config.foot_tolerance_m)
    axes[0].axhspan(lo, hi, color="g", alpha=0.15)
    axes[0].set_ylabel("lifted sole [cm]")
    axes[1].set_ylabel("CoM to support\ncentre [cm]")
    axes[2].set_ylabel("torso tilt [deg]")
    axes[3].set_ylabel("sole sensors [N]")
    axes[3].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


# --- leglab run g1-one-leg --------------------------------------------------------------------------
def _add_common_arguments(parser) -> None:
    parser.add_argument("--policy", metavar="PATH",
                        help="SB3 zip for --controller sac or residual (default: training/policies/g1_one_leg/"
                             "policy.zip, residual/policy.zip)")
    parser.add_argument("--seed", type=int, default=0, help="initial-state seed (eval: episode i uses seed + i)")
    add_config_flag(parser, "--duration", type=float, metavar="SEC", example="5.0",
                    to_sets=lambda v, _c: [f"eval.duration_sec={v!r}"],
                    help="episode cap (eval.duration_sec; default 60)")


def _parse_vector(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not np.all(np.isfinite(values)):
        raise UsageError(f"--push {text!r}: expected FX,FY,FZ in N, e.g. 0,60,0")
    return values


def add_run_arguments(parser) -> None:
    parser.add_argument("--controller", choices=CONTROLLERS, default="qp", help="qp (model), sac (policy) or residual")
    _add_common_arguments(parser)
    parser.add_argument("--push", metavar="FX,FY,FZ",
                        help="one push on the torso, N in W (eval.push_duration_sec long)")
    add_config_flag(parser, "--push-time", type=float, metavar="SEC", example="5.0",
                    to_sets=lambda v, _c: [f"eval.push_time_sec={v!r}"], help="push start (eval.push_time_sec)")
    parser.add_argument("--record", metavar="FILE.html", default=os.path.join("out", "g1_one_leg.html"),
                        help="HTML replay (default out/g1_one_leg.html; 'none' for no replay)")
    parser.add_argument("--plots", metavar="DIR", help="write DIR/g1_one_leg_<controller>.png")


def run(args) -> int:
    config = resolve_config(G1OneLegRunConfig, args)
    check_range("--seed", args.seed, 0, MAX_SEED)
    record = None if args.record in ("", "none") else check_output_file("--record", args.record, ".html")
    if args.plots:
        check_output_dir("--plots", args.plots)
    pushes = []
    if args.push:
        pushes = [Push(start_sec=config.eval.push_time_sec, body_name=config.eval.push_body,
                       force_W=_parse_vector(args.push), duration_sec=config.eval.push_duration_sec)]
    controller = Controller(args.controller, config, args.policy)
    trace = controller.episode(args.seed, pushes, config.eval.duration_sec, record=record)
    m = episode_metrics(trace, args.seed, config.eval)
    rtf = trace.end_time / max(trace.wall_sec, 1e-9)
    print(f"g1-one-leg --controller {args.controller} seed {args.seed}: {m.reason} at {trace.end_time:.2f} s; "
          f"one leg {m.one_leg_sec:.2f} s; foot from {m.reached_sec:.2f} s: {100 * m.in_band:.1f} % in 5 +- 1 cm, "
          f"mean {100 * m.hold_mean_m:.2f} cm [{100 * m.hold_min_m:.2f}, {100 * m.hold_max_m:.2f}]; "
          f"wall {trace.wall_sec:.1f} s (real-time factor {rtf:.2f})")
    if record:
        print(f"recorded {record}")
    if args.plots:
        path = os.path.join(args.plots, f"g1_one_leg_{args.controller}.png")
        print("plots", write_plots({args.controller: trace}, path, config.eval))
    return 0


# --- leglab eval g1-one-leg -------------------------------------------------------------------------
def add_eval_arguments(parser) -> None:
    parser.add_argument("--controller", choices=CONTROLLERS + ("both", "all"), default="qp",
                        help="which controller(s): qp, sac, residual, both (qp and sac) or all")
    _add_common_arguments(parser)
    add_config_flag(parser, "--seeds", type=int, metavar="N", example="20",
                    to_sets=lambda v, _c: [f"eval.seeds={v!r}"], help="seeded episodes (eval.seeds; default 20)")
    parser.add_argument("--part", choices=("all", "seeds", "pushes"), default="all",
                        help="the seeded episodes, the push table, or both (default)")
    parser.add_argument("--report", metavar="DIR", help="write DIR/report_<controller>.md and plots of the first seed")
    parser.add_argument("--record", metavar="FILE.html",
                        help="also record the first seed's episode of each controller (FILE_<controller>.html)")
    parser.add_argument("--curve", metavar="RUN_DIR",
                        help="instead: print the learning curve (episode length) of a training run from its TensorBoard "
                             "logs (with --report: also DIR/learning_curve.png)")


def _seed_lines(name: str, metrics: list[EpisodeMetrics], config: OneLegEvalConfig) -> list[str]:
    survived = np.array([m.survived_sec for m in metrics])
    one_leg = np.array([m.one_leg_sec for m in metrics])
    held = sum(m.held for m in metrics)
    ends: dict[str, int] = {}
    for m in metrics:
        ends[m.reason] = ends.get(m.reason, 0) + 1
    band = np.array([m.in_band for m in metrics])
    lines = ["| controller | episodes | survived [s] mean (min) | one-leg time [s] mean (min) | foot in 5+-1 cm after "
             f"reaching it (mean share) | held {config.duration_sec:g} s at 5+-1 cm | ends |",
             "|---|---|---|---|---|---|---|",
             f"| {name} | {len(metrics)} | {survived.mean():.2f} ({survived.min():.2f}) | {one_leg.mean():.2f} "
             f"({one_leg.min():.2f}) | {100 * np.nanmean(band) if np.any(np.isfinite(band)) else 0.0:.1f} % | "
             f"{held}/{len(metrics)} | {', '.join(f'{k}: {v}' for k, v in sorted(ends.items()))} |", "",
             "| seed | end | survived [s] | one leg [s] | reached 5+-1 cm at [s] | in band | foot mean [cm] | min "
             "| max |",
             "|---|---|---|---|---|---|---|---|---|"]
    for m in metrics:
        lines.append(f"| {m.seed} | {m.reason} | {m.survived_sec:.2f} | {m.one_leg_sec:.2f} | {m.reached_sec:.2f} | "
                     f"{100 * m.in_band:.1f} % | {100 * m.hold_mean_m:.2f} | {100 * m.hold_min_m:.2f} | "
                     f"{100 * m.hold_max_m:.2f} |")
    return lines


CURVE_TAGS = ("rollout/ep_len_mean", "one_leg/episode_time_sec_standing", "one_leg/episode_time_sec_reference",
              "eval/mean_length")
"""TensorBoard scalars of a one-leg run's learning curve: SB3's mean length of the last 100 training episodes
[steps], the mean time of the training episodes that started standing / from a QP state in each log window [s]
(curriculum runs), and the mean length of the periodic deterministic evaluations (standing starts) [steps]."""


def curve_series(run_dir: str, tags=CURVE_TAGS) -> dict[str, dict[int, float]]:
    """{tag: {agent steps: value}} of a run's TensorBoard logs (all folders: a resumed run logs into a new one)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted(glob.glob(os.path.join(run_dir, "tb", "*", "events.out.tfevents.*")))
    if not files:
        raise UsageError(f"--curve {run_dir!r}: no TensorBoard logs under {os.path.join(run_dir, 'tb')}")
    series: dict[str, dict[int, float]] = {tag: {} for tag in tags}
    for path in files:
        acc = EventAccumulator(path, size_guidance={"scalars": 0})
        acc.Reload()
        for tag in tags:
            if tag in acc.Tags()["scalars"]:
                series[tag].update({e.step: e.value for e in acc.Scalars(tag)})
    return series


def learning_curve(run_dir: str, points: int = 12) -> list[tuple[int, float, float]]:
    """(agent steps, mean episode length [steps], mean episode time [s]) at about ``points`` evenly spaced log
    entries of a run's TensorBoard logs (SB3's ``rollout/ep_len_mean``, a mean over the last 100 episodes)."""
    rows = curve_series(run_dir, ("rollout/ep_len_mean",))["rollout/ep_len_mean"]
    steps = sorted(rows)
    if not steps:
        raise UsageError(f"--curve {run_dir!r}: no rollout/ep_len_mean logged yet")
    pick = sorted({steps[int(round(i))] for i in np.linspace(0, len(steps) - 1, min(points, len(steps)))})
    step_sec = G1OneLegTaskEnvConfig().agent_step_sec  # the default env's agent step (0.02 s)
    return [(k, rows[k], rows[k] * step_sec) for k in pick]


def write_curve(run_dir: str, folder: str) -> tuple[str, str]:
    """``folder``/learning_curve.csv (every logged step of ``CURVE_TAGS``, episode times in s) and
    ``folder``/learning_curve.png; returns both paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    step_sec = G1OneLegTaskEnvConfig().agent_step_sec
    series = curve_series(run_dir)
    seconds = {"train_all_sec": {k: v * step_sec for k, v in series["rollout/ep_len_mean"].items()},
               "train_standing_start_sec": series["one_leg/episode_time_sec_standing"],
               "train_reference_start_sec": series["one_leg/episode_time_sec_reference"],
               "eval_standing_sec": {k: v * step_sec for k, v in series["eval/mean_length"].items()}}
    steps = sorted(set().union(*[set(d) for d in seconds.values()]))
    csv = os.path.join(folder, "learning_curve.csv")
    with open(csv, "w") as f:
        f.write("agent_steps," + ",".join(seconds) + "\n")
        for k in steps:
            f.write(f"{k}," + ",".join(f"{d[k]:.4f}" if k in d else "" for d in seconds.values()) + "\n")
    fig, ax = plt.subplots(figsize=(8, 4))
    labels = {"train_all_sec": "training episodes (mean of last 100)",
              "train_standing_start_sec": "training, standing starts (log-window mean)",
              "train_reference_start_sec": "training, QP-state starts (log-window mean)",
              "eval_standing_sec": "periodic eval, standing, deterministic (3 episodes)"}
    for name, d in seconds.items():
        if d:
            ks = sorted(d)
            style = "o-" if name == "eval_standing_sec" else "-"
            ax.plot(ks, [d[k] for k in ks], style, label=labels[name], lw=1, ms=3,
                    alpha=0.5 if name == "train_standing_start_sec" else 1.0)
    ax.set_xlabel("agent steps")
    ax.set_ylabel("episode time [s]")
    ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    png = os.path.join(folder, "learning_curve.png")
    fig.savefig(png, dpi=90)
    plt.close(fig)
    return csv, png


def _print_curve(args) -> int:
    rows = learning_curve(args.curve)
    print(f"learning curve of {args.curve} (rollout/ep_len_mean: mean of the last 100 episodes)")
    print("| agent steps | episode length [steps] | episode time [s] |\n|---|---|---|")
    for k, n, sec in rows:
        print(f"| {k} | {n:.1f} | {sec:.2f} |")
    if args.report:
        print("curve", *write_curve(args.curve, args.report))
    return 0


def evaluate(args) -> int:
    config = resolve_config(G1OneLegRunConfig, args)
    check_range("--seed", args.seed, 0, MAX_SEED)
    if args.report:
        check_output_dir("--report", args.report)
    if args.curve:
        return _print_curve(args)
    if args.record:
        check_output_file("--record", args.record, ".html")
    names = {"both": ("qp", "sac"), "all": CONTROLLERS}.get(args.controller, (args.controller,))
    c = config.eval
    controllers = {name: Controller(name, config, args.policy) for name in names}  # a bad policy: before any work
    for name in names:
        controller = controllers[name]
        sets = " ".join(str(where) for where, *_ in getattr(args, "config_assignments", None) or [])
        lines = [f"# g1-one-leg eval, controller {name}", "",
                 f"`leglab eval g1-one-leg --controller {name} --seed {args.seed} --part {args.part} {sets}"
                 + (f" --policy {args.policy}" if name != "qp" and args.policy else "") + "`", ""]
        wall = time.perf_counter()
        first: Trace | None = None
        if args.part in ("all", "seeds"):
            metrics = []
            for i in range(c.seeds):
                seed = args.seed + i
                trace = controller.episode(seed, [], c.duration_sec)
                first = first or trace
                m = episode_metrics(trace, seed, c)
                metrics.append(m)
                print(f"  {name} seed {seed}: {m.reason} at {m.survived_sec:.2f} s, one leg {m.one_leg_sec:.2f} s, "
                      f"in band {100 * m.in_band:.1f} % (wall {trace.wall_sec:.1f} s)", flush=True)
            lines += _seed_lines(name, metrics, c) + [""]
        if args.part in ("all", "pushes"):
            lines += [f"Largest {c.push_duration_sec:g} s push at the `{c.push_body}` survived, pushed at "
                      f"{c.push_time_sec:g} s, survived = no failure within {c.push_settle_sec:g} s after it; "
                      f"bisection with {c.push_iterations} steps over [0, {c.push_max_N:g}] N, seed {args.seed}:", "",
                      "| direction (W) | survived [N] | fails at [N] | failure |", "|---|---|---|---|"]
            for label, direction in DIRECTIONS.items():
                print(f"  {name} push {label}", flush=True)
                r = bisect_push(controller, direction, args.seed)
                lines.append(f"| {label} | {_newtons(r['survived_N'])} | {_newtons(r['failed_N'])} | "
                             f"{r['failure'] or '-'} |")
        lines += ["", f"wall {time.perf_counter() - wall:.0f} s"]
        if args.record:
            path = f"{args.record[:-len('.html')]}_{name}.html"
            controller.episode(args.seed, [], c.duration_sec, record=path)
            lines.append(f"recorded {path} (seed {args.seed})")
        text = "\n".join(lines)
        print(text)
        if args.report:
            with open(os.path.join(args.report, f"report_{name}_{args.part}_seed{args.seed}.md"), "w") as f:
                f.write(text + "\n")
            if first is not None:
                path = os.path.join(args.report, f"g1_one_leg_{name}_seed{args.seed}.png")
                print("plots", write_plots({name: first}, path, c))
    return 0
