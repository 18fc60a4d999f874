"""`leglab run|train|eval cartpole`: the RoboCup one-leg thesis's cart-pole validation task (leglab/CartPole-v0).

    leglab run cartpole                         # the shipped policy balances 10 s; writes out/cartpole.html
    leglab run cartpole --pushes --plots out/   # +-25 N pushes once a second; PNG of x and phi
    leglab run cartpole --policy runs/cartpole/final.zip --record my.html --seed 3
    leglab train cartpole --algo sac --steps 30000 --out runs/cartpole
    leglab eval cartpole [--policy PATH] [--episodes 20] [--pushes] [--record out.html] [--seed S]
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field

import numpy as np
import torch

from leglab.config import add_config_flag, resolve_config
from leglab.diagrams.recording import make_meshcat
from leglab.errors import check_output_dir, check_output_file, check_range
from leglab.training import rllib_runner, sb3_runner
from leglab.training.sb3_runner import MAX_SEED, TrainConfig, positive_int
from leglab.training.tasks.cartpole import DEFAULT_POLICY, ENV_ID, CartPoleEnvConfig, make_env

# --- leglab train|eval cartpole -------------------------------------------------------------
def _default_train() -> TrainConfig:
    return TrainConfig(algo="sac", total_steps=40_000, out="runs/cartpole", eval_every=5_000,
                       checkpoint_every=5_000, learning_rate=1e-3, gamma=0.99, net_arch=[64, 64])


@dataclass
class CartPoleTaskConfig:
    """What ``--config`` / ``--set`` address for ``leglab train|eval cartpole``."""

    train: TrainConfig = field(default_factory=_default_train)
    """Training run (see leglab.training.sb3_runner.TrainConfig)."""
    env: CartPoleEnvConfig = field(default_factory=CartPoleEnvConfig)
    """Environment and reward."""


def add_train_arguments(parser) -> None:
    sb3_runner.add_train_arguments(parser, default_out="runs/cartpole")


def train(args) -> int:
    config = sb3_runner.load_task_config(CartPoleTaskConfig, args)
    final = sb3_runner.train(config.train, ENV_ID, env_kwargs={"config": config.env}, resume=args.resume,
                             task_config=config)
    print(f"saved {final}")
    return 0


def add_pushes_flag(parser) -> None:
    """``--pushes``: an alias of ``env.model.pushes=true``."""
    add_config_flag(parser, "--pushes", to_sets=lambda _: ["env.model.pushes=true"], example=None,
                    takes_value=False,
                    help="robustness: +-25 N pushes on the pole once a second, as in the RoboCup one-leg thesis's "
                         "cart-pole validation (env.model.pushes=true)")


def add_eval_arguments(parser) -> None:
    parser.add_argument("--policy", metavar="PATH", default=DEFAULT_POLICY,
                        help="SB3 zip or RLlib run directory (default: the shipped training/policies/cartpole/policy.zip)")
    parser.add_argument("--episodes", type=positive_int, default=20, help="episodes of 10 s (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="episode i is reset with seed + i")
    add_pushes_flag(parser)
    parser.add_argument("--record", metavar="FILE.html", help="also record one episode (seed) to HTML")
    parser.add_argument("--stochastic", action="store_true", help="sample actions instead of the mean")


def evaluate(args) -> int:
    import torch

    torch.set_num_threads(1)
    config = resolve_config(CartPoleTaskConfig, args).env
    check_range("--seed", args.seed, 0, MAX_SEED)
    if args.record:
        check_output_file("--record", args.record, ".html")
    env = make_env(config)
    if rllib_runner.is_rllib_checkpoint(args.policy):  # a `leglab train cartpole --backend rllib` run
        act = rllib_runner.load_policy_fn(args.policy, deterministic=not args.stochastic,
                                          observation_space=env.observation_space, action_space=env.action_space)
    else:
        model = sb3_runner.load_model(args.policy, observation_space=env.observation_space,
                                      action_space=env.action_space)
        act = sb3_runner.policy_fn(model, os.path.join(os.path.dirname(os.path.abspath(args.policy)),
                                                       "vecnormalize.pkl"), deterministic=not args.stochastic)
    result = sb3_runner.evaluate(act, env, args.episodes, seed=args.seed)
    pushes = f", pushes +-{config.model.push_force_N:g} N every {config.model.push_period_sec:g} s" if config.model.pushes else ""
    print(f"leglab/CartPole-v0 {args.policy}{pushes}")
    print(result.summary())
    if args.record:
        path = record_episode(act, config, args.record, seed=args.seed)
        print(f"recorded {path}")
    return 0


def record_episode(act, config: CartPoleEnvConfig, path: str, seed: int = 0, on_step=None) -> str:
    """Runs one episode with Meshcat (headless) and writes the HTML replay to ``path``."""
    env = make_env(config, meshcat=make_meshcat())
    obs, info = env.reset(seed=seed)
    env.start_recording()
    while True:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        if on_step is not None:
            on_step(env, obs, info)
        if terminated or truncated:
            break
    return env.save_recording(path)


# --- leglab run cartpole ------------------------------------------------------------------------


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
