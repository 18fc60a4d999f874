"""`leglab run go2-walk`: the Unitree Go2 walks one velocity command, under the trotting prior alone or a trained
policy, with an HTML replay (headless Meshcat) and velocity plots.

    leglab run go2-walk --record                                   # prior alone, 0.5 m/s forward, out/go2_walk.html
    leglab run go2-walk --command 0,0,0.5 --duration 8 --plots out/go2
    leglab run go2-walk --policy runs/go2/final.zip --command 0.3,0.2,0 --record out/go2_policy.html
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import torch

from leglab.config import add_config_flag, resolve_config
from leglab.errors import UsageError, check_output_dir, check_output_file
from leglab.diagrams.recording import make_meshcat
from leglab.training import sb3_runner
from leglab.examples.go2 import Go2TaskConfig, parse_command, vecnormalize_path, write_plots
from leglab.training.tasks.go2 import make_env


def add_run_arguments(parser) -> None:
    parser.add_argument("--policy", metavar="PATH|prior", default="prior",
                        help="'prior' (the trotting generator alone, zero action; default) or an SB3 zip of "
                             "leglab train go2")
    parser.add_argument("--command", default="0.5,0,0", metavar="VX,VY,WZ", help="velocity command (default 0.5,0,0)")
    parser.add_argument("--record", metavar="FILE.html", nargs="?", const=os.path.join("out", "go2_walk.html"),
                        help="write an HTML replay (default file out/go2_walk.html)")
    parser.add_argument("--plots", metavar="DIR", help="write DIR/go2_velocity_tracking.png")
    parser.add_argument("--seed", type=int, default=0, help="reset seed (randomization draws)")
    add_config_flag(parser, "--duration", type=float, metavar="SEC", example="4",
                    to_sets=lambda v: [f"env.episode_time_sec={v!r}"], help="seconds to run (env.episode_time_sec)")
    add_config_flag(parser, "--no-randomization", takes_value=False, example=None,
                    to_sets=lambda _: ["env.randomization.enabled=false"],
                    help="nominal model, friction 1, 15 ms latency (env.randomization.enabled=false)")


def run(args) -> int:
    torch.set_num_threads(1)
    base = Go2TaskConfig()
    base.env.episode_time_sec = 10.0
    config = resolve_config(Go2TaskConfig, args, base=base).env
    cmd = parse_command(args.command)
    if args.record:
        check_output_file("--record", args.record, ".html")
    if args.plots:
        check_output_dir("--plots", args.plots)
    loco = dataclasses.replace(config.locomotion, command_count=1)
    config = dataclasses.replace(config, locomotion=loco, command_vx=[cmd[0]] * 2, command_vy=[cmd[1]] * 2,
                                 command_wz=[cmd[2]] * 2, zero_command_probability=0.0, idle_probability=0.0,
                                 terminate_on_base_contact=False)
    meshcat = None
    if args.record:
        meshcat = make_meshcat()
    env = make_env(config, meshcat=meshcat)
    if args.policy == "prior":
        if config.locomotion.prior != "tg":
            raise UsageError("--policy prior needs env.locomotion.prior=tg")
        act = lambda obs: np.zeros(env.action_space.shape, np.float32)  # noqa: E731
    else:
        model = sb3_runner.load_model(args.policy, env)
        act = sb3_runner.policy_fn(model, vecnormalize_path(args.policy))
    obs, info = env.reset(seed=args.seed)
    if args.record:
        env.start_recording()
    t, measured = [], []
    while True:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        t.append(info["time"])
        measured.append(np.r_[info["base_velocity_B"][:2], info["yaw_rate"]])
        if terminated or truncated:
            break
    measured = np.array(measured)
    settled = measured[np.array(t) >= 1.0] if t[-1] > 1.0 else measured
    mean = settled.mean(axis=0)
    print(f"go2-walk  policy {args.policy}  command vx {cmd[0]:+.2f} vy {cmd[1]:+.2f} m/s, wz {cmd[2]:+.2f} rad/s  "
          f"seed {args.seed}")
    print(f"  measured (mean after 1 s): vx {mean[0]:+.3f} vy {mean[1]:+.3f} m/s, wz {mean[2]:+.3f} rad/s; "
          f"end: {info['reason']} at {info['time']:.2f} s; base at {np.round(info['base_position'], 3).tolist()} m")
    if args.record:
        print(f"  recorded {env.save_recording(args.record)}")
    if args.plots:
        for path in write_plots(dict(t=np.array(t), measured=measured, command=np.array(cmd)), args.plots):
            print(f"  wrote {path}")
    return 0
