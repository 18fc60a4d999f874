"""leglab/CartPole-v0: the RoboCup one-leg thesis's cart-pole balance task on Drake's cart-pole.

Episode: 10 s of 10 ms agent steps (1000 steps); the pole fails past 12 deg, the cart past 0.4 m
(``terminated``, ``info["reason"]`` = ``"fall"`` / ``"cart_limit"``); 10 s reached ->
``truncated`` (``"time_limit"``). Observation [x, phi, xdot, phidot] (SI, phi from upright),
action: normalized cart-speed command in [-1, 1] (x 5 m/s). Reward: see
``leglab.diagrams.cart_pole.CartPoleReward``.

Trained and evaluated by ``leglab train|eval cartpole`` (``leglab.examples.cart_pole``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from leglab.config import Check, replace_fields, validate_config
from leglab.diagrams.cart_pole import CartPoleConfig, CartPoleReset, CartPoleTermination, make_cart_pole
from leglab.training.drake_env import DrakeEnv
from leglab.training.policies import shipped_policy_dir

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
    config = replace_fields(config, overrides, nested="model")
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
