"""``leglab run biped3``: the three-link biped walks N steps with the PD controller or a trained agent.

    leglab run biped3                                   # 20 steps, virtual-constraint PD
    leglab run biped3 --steps 100 --policy training/policies/biped3/policy.zip
    leglab run biped3 --record out/biped3.html --plots out/biped3_plots
    leglab run biped3 --push 40 --push-step 10          # 40 N forward push at step 10 for 0.2 s
    leglab run biped3 --set pd.alpha=0.3 --set walker.biped.m3=15

Prints the gait metrics (mean velocity, step length/frequency, cost of transport, torques, steps to
steady state, impact energy loss) and how the walk ended.
"""

from __future__ import annotations

import os
import time

from leglab.config import resolve_config
from leglab.diagrams.biped3 import Biped3Config, StepPush, make_biped3, simulate_walk
from leglab.diagrams.recording import make_meshcat, save_recording
from leglab.errors import check_output_dir, check_output_file, check_range
from leglab.examples.biped3_report import gait_figure
from leglab.systems.biped3.gait_metrics import summarize
from leglab.examples.biped3_report import load_actor, run_report
from leglab.training import rllib_runner, sb3_runner
from leglab.training.sb3_runner import MAX_SEED, check_policy_spaces
from leglab.training.tasks.biped3 import (ACTION_SPACE, DEFAULT_POLICY, ENV_ID, OBSERVATION_SPACE, Biped3TaskConfig,
                                          behaviour_cloned_model)


def add_run_arguments(parser) -> None:
    parser.add_argument("--steps", type=int, default=20, help="heel strikes to walk (default 20)")
    parser.add_argument("--policy", metavar="PATH", help="SB3 TD3/DDPG zip: walk with the agent instead of the PD")
    parser.add_argument("--record", metavar="FILE.html", help="write a self-contained Meshcat replay")
    parser.add_argument("--plots", metavar="DIR", help="write gait figures (PNG) into DIR")
    parser.add_argument("--push", type=float, default=0.0, metavar="N", help="hip push force [N] (negative: pull)")
    parser.add_argument("--push-step", type=int, default=10, help="heel strike at which the push starts")
    parser.add_argument("--push-duration", type=float, default=0.2, help="push duration [s]")


def run(args) -> int:
    config = resolve_config(Biped3Config, args)
    check_range("--steps", args.steps, 1, 100_000)
    check_range("--push", args.push, -1e4, 1e4)
    check_range("--push-step", args.push_step, 0, 100_000)
    check_range("--push-duration", args.push_duration, 0.0, 10.0)
    if args.record:
        check_output_file("--record", args.record, ".html")
    if args.plots:
        check_output_dir("--plots", args.plots)
    if args.policy and not rllib_runner.is_rllib_checkpoint(args.policy):
        check_policy_spaces(args.policy, OBSERVATION_SPACE, ACTION_SPACE)
    actor = load_actor(args.policy) if args.policy else None
    meshcat = None
    if args.record:
        meshcat = make_meshcat()
    handles = make_biped3(config, controller="agent" if actor else "pd", actor=actor, meshcat=meshcat)
    push = StepPush(args.push, args.push_step, args.push_duration) if args.push else None
    result = simulate_walk(handles, args.steps, push=push, meshcat_record=meshcat is not None)
    who = f"agent {args.policy}" if actor else "virtual-constraint PD"
    print(f"biped3 ({who}): {result.steps} steps, {result.reason}, {result.sim_time_sec:.2f} s simulated "
          f"in {result.wall_time_sec:.2f} s wall ({result.sim_time_sec / max(result.wall_time_sec, 1e-9):.1f}x real time)")
    if result.steps >= 3:
        t, hx = result.logs["hybrid_state"]
        _, hip = result.logs["p_WHip"]
        _, u = result.logs["u"]
        p = config.walker.biped
        s = summarize(t, hx[:, :6], hip[:, 0], u, result.impacts, p.m1 + p.m2 + p.m3, p.g)
        print(f"  mean velocity {s.mean_velocity:.3f} m/s  step length {s.step_length:.3f} m  "
              f"step frequency {s.step_frequency:.2f} steps/s")
        print(f"  cost of transport {s.cost_of_transport:.3f} (mechanical)  effort/distance {s.effort_per_distance:.3f} s/m")
        print(f"  torques: mean |u| {s.mean_abs_torque:.2f} N m, max |u| {s.max_abs_torque:.1f} N m")
        print(f"  steps to steady state {s.steps_to_steady_state}  kinetic energy lost per impact "
              f"{100 * s.impact_loss_fraction:.1f} %")
    if args.plots:
        path = gait_figure(result, config, f"biped3 {who}: {result.steps} steps ({result.reason})",
                           os.path.join(args.plots, "gait.png"))
        print(f"  wrote {path}")
    if meshcat is not None:
        print(f"  recorded {save_recording(meshcat, handles.visualizer, args.record)}")
    return 0


# --- leglab train|eval biped3 ------------------------------------------------------------------
def add_train_arguments(parser) -> None:
    sb3_runner.add_train_arguments(parser, default_out="runs/biped3")


def train(args) -> int:
    config = sb3_runner.load_task_config(Biped3TaskConfig, args)
    t0 = time.time()
    factory = None
    if config.bc_init_episodes > 0:
        def factory(train_config, venv, tensorboard_log):
            return behaviour_cloned_model(config, venv, tensorboard_log)
    final = sb3_runner.train(config.train, ENV_ID, env_kwargs={"config": config.env}, resume=args.resume,
                             task_config=config, success_reasons=("success", "time_limit"), model_factory=factory,
                             extra_meta={"bc_init_episodes": config.bc_init_episodes})
    print(f"saved {final} ({time.time() - t0:.0f} s wall)")
    return 0


def add_eval_arguments(parser) -> None:
    parser.add_argument("--report", metavar="DIR", default="out/biped3_report",
                        help="report directory: report.md + PNG figures (default out/biped3_report)")
    parser.add_argument("--controller", choices=("pd", "agent", "both"), default="both",
                        help="which controller the experiments run (default both)")
    parser.add_argument("--policy", metavar="PATH", default=DEFAULT_POLICY,
                        help="SB3 TD3/DDPG zip for the agent (default training/policies/biped3/policy.zip)")
    parser.add_argument("--quick", action="store_true", help="short runs and coarse sweeps (smoke test)")
    parser.add_argument("--seed", type=int, default=0, help="noise seed")


def evaluate(args) -> int:
    config = resolve_config(Biped3TaskConfig, args)
    check_range("--seed", args.seed, 0, MAX_SEED)
    check_output_dir("--report", args.report)
    if args.controller != "pd" and not rllib_runner.is_rllib_checkpoint(args.policy):
        sb3_runner.check_policy_spaces(args.policy, OBSERVATION_SPACE, ACTION_SPACE)
    path = run_report(config.env.model, args.report, controller=args.controller, policy=args.policy,
                      quick=args.quick, seed=args.seed)
    print(f"wrote {path}")
    return 0
