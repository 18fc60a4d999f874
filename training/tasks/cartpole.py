"""leglab/CartPole-v0: the RoboCup one-leg thesis's cart-pole balance task on Drake's cart-pole, and its CLI task.

Episode: 10 s of 10 ms agent steps (1000 steps); the pole fails past 12 deg, the cart past 0.4 m
(``terminated``, ``info["reason"]`` = ``"fall"`` / ``"cart_limit"``); 10 s reached ->
``truncated`` (``"time_limit"``). Observation [x, phi, xdot, phidot] (SI, phi from upright),
action: normalized cart-speed command in [-1, 1] (x 5 m/s). Reward: see
``leglab.diagrams.cart_pole.CartPoleReward``.

    leglab train cartpole --algo sac --steps 30000 --out runs/cartpole
    leglab eval cartpole [--policy PATH] [--episodes 20] [--pushes] [--record out.html]
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field

from leglab.config import Check, add_config_flag, resolve_config, validate_config
from leglab.diagrams.cart_pole import CartPoleConfig, CartPoleReset, CartPoleTermination, make_cart_pole
from leglab.diagrams.recording import make_meshcat
from leglab.errors import check_output_file, check_range
from leglab.training import rllib_runner, sb3_runner
from leglab.training.drake_env import DrakeEnv
from leglab.training.policies import shipped_policy_dir
from leglab.training.sb3_runner import MAX_SEED, TrainConfig, positive_int

ENV_ID = "leglab/CartPole-v0"
POLICY_DIR = shipped_policy_dir("cartpole")
DEFAULT_POLICY = os.path.join(POLICY_DIR, "policy.zip")


@dataclass
class CartPoleEnvConfig:
    """Env timing around the cart-pole diagram."""

    control_period_sec: float = 0.01
    """Agent step [s] (the action is held this long)."""
    episode_time_sec: float = 10.0
    """Episode length [s] -> truncated with reason "time_limit"."""
    model: CartPoleConfig = field(default_factory=CartPoleConfig)
    """The cart-pole diagram and reward."""

    def validate(self, check: Check) -> None:
        check.range("control_period_sec", self.model.plant_time_step_sec, 10.0)
        check.range("episode_time_sec", self.control_period_sec, 1e5)


def make_env(config: CartPoleEnvConfig | None = None, *, meshcat=None, render_mode: str | None = None,
             **overrides) -> DrakeEnv:
    """Builds a cart-pole DrakeEnv. ``overrides`` replace CartPoleEnvConfig or CartPoleConfig fields
    by name (e.g. ``make_env(pushes=True, episode_time_sec=5)``)."""
    config = config or CartPoleEnvConfig()
    env_fields = {f.name for f in dataclasses.fields(CartPoleEnvConfig)}
    model_fields = {f.name for f in dataclasses.fields(CartPoleConfig)}
    unknown = set(overrides) - env_fields - model_fields
    if unknown:
        raise TypeError(f"make_env: unknown keyword(s) {sorted(unknown)}; allowed: {sorted(env_fields | model_fields)}")
    model = dataclasses.replace(config.model, **{k: v for k, v in overrides.items() if k in model_fields})
    config = dataclasses.replace(config, model=model, **{k: v for k, v in overrides.items() if k in env_fields})
    validate_config(config)
    handles = make_cart_pole(config.model, meshcat=meshcat)
    return DrakeEnv(
        handles.diagram,
        action_port=handles.action_port,
        observation_port=handles.observation_port,
        reward=handles.reward_port,
        control_period_sec=config.control_period_sec,
        episode_time_sec=config.episode_time_sec,
        termination=CartPoleTermination(handles, config.model),
        reset_handler=CartPoleReset(handles, config.model),
        render_mode=render_mode,
        meshcat=handles.meshcat,
        visualizer=handles.visualizer,
    )


# --- CLI task: leglab train|eval cartpole -----------------------------------------------------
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
