"""`leglab run cartpole`: the shipped policy balances Drake's cart-pole for 10 s.

    leglab run cartpole                         # writes out/cartpole.html
    leglab run cartpole --pushes --plots out/   # +-25 N pushes once a second; PNG of x and phi
    leglab run cartpole --policy runs/cartpole/final.zip --record my.html --seed 3
"""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import torch

from leglab.config import add_config_flag, resolve_config
from leglab.errors import check_output_dir, check_output_file, check_range
from leglab.training import sb3_runner
from leglab.training.sb3_runner import MAX_SEED
from leglab.training.tasks.cartpole import (DEFAULT_POLICY, CartPoleTaskConfig, add_pushes_flag, make_env,
                                            record_episode)


def add_run_arguments(parser) -> None:
    parser.add_argument("--policy", metavar="PATH", default=DEFAULT_POLICY, help="SB3 zip (default: shipped policy)")
    parser.add_argument("--record", metavar="FILE.html", default=os.path.join("out", "cartpole.html"),
                        help="HTML replay (default out/cartpole.html)")
    parser.add_argument("--plots", metavar="DIR", help="write DIR/cartpole.png (cart position, pole angle)")
    parser.add_argument("--seed", type=int, default=0, help="initial-state (and push) seed")
    add_pushes_flag(parser)
    add_config_flag(parser, "--duration", type=float, metavar="SEC", example="3.5",
                    to_sets=lambda v: [f"env.episode_time_sec={v!r}"],
                    help="seconds to run (env.episode_time_sec; default 10)")


def run(args) -> int:
    torch.set_num_threads(1)
    config = resolve_config(CartPoleTaskConfig, args).env
    check_range("--seed", args.seed, 0, MAX_SEED)
    check_output_file("--record", args.record, ".html")
    if args.plots:
        check_output_dir("--plots", args.plots)
    duration = config.episode_time_sec
    n_push = int(math.ceil(duration / config.model.push_period_sec)) + 1
    config = dataclasses.replace(config, model=dataclasses.replace(config.model, max_pushes=max(config.model.max_pushes, n_push)))
    spaces = make_env(config)  # ~30 ms: the policy zip is checked against this task's spaces before the run
    model = sb3_runner.load_model(args.policy, observation_space=spaces.observation_space,
                                  action_space=spaces.action_space)
    spaces.close()
    act = sb3_runner.policy_fn(model)

    log: dict[str, list] = {"t": [], "x": [], "phi": [], "reward": []}

    def on_step(env, obs, info):
        log["t"].append(info["time"])
        log["x"].append(float(obs[0]))
        log["phi"].append(float(obs[1]))

    path = record_episode(act, config, args.record, seed=args.seed, on_step=on_step)
    t_end = log["t"][-1] if log["t"] else 0.0
    balanced = t_end >= duration - 1e-6
    outcome = "balanced" if balanced else "failed"
    print(f"cart-pole {outcome} for {t_end:.2f} s of {duration:g} s"
          f"{' with pushes' if config.model.pushes else ''}; max |phi| {math.degrees(max(map(abs, log['phi']))):.2f} deg, "
          f"max |x| {max(map(abs, log['x'])):.3f} m")
    print(f"recorded {path}")
    if args.plots:
        png = plot(log, args.plots)
        print(f"plot {png}")
    return 0 if balanced else 1


def plot(log: dict, folder: str) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(folder, exist_ok=True)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    ax1.plot(log["t"], log["x"])
    ax1.set_ylabel("cart position x [m]")
    ax1.axhline(0.4, color="r", lw=0.8, ls="--")
    ax1.axhline(-0.4, color="r", lw=0.8, ls="--")
    ax2.plot(log["t"], np.degrees(log["phi"]))
    ax2.set_ylabel("pole angle from upright [deg]")
    ax2.axhline(12, color="r", lw=0.8, ls="--")
    ax2.axhline(-12, color="r", lw=0.8, ls="--")
    ax2.set_xlabel("time [s]")
    fig.tight_layout()
    path = os.path.join(folder, "cartpole.png")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
