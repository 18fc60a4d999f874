r"""Hybrid Gaussian-Bernoulli policy for SB3 PPO (IS-MPC report, "Hybrid Policy").

The agent decides *whether* to act and *how much*:

    Delta ~ N(mu_theta(s), diag(sigma^2))      (n continuous components, e.g. footstep dx, dy, dtheta)
    b     ~ Bernoulli(p_theta(s)),  p_theta(s) = sigmoid(l_theta(s)) in [0, 1]

Delta and b are independent given s, so for the joint action a = [Delta, b]

    log pi(a | s) = sum_i log N(Delta_i; mu_i, sigma_i) + b log p + (1 - b) log(1 - p)
    H[pi(. | s)]  = sum_i (1/2) log(2 pi e sigma_i^2) + H_Bern(p),

which is what PPO's ratio and entropy bonus need. sigma is a learned, state-independent
parameter (SB3's ``log_std``), mu and l come from one linear head on the policy latent.

Action space contract
---------------------
``HybridActorCriticPolicy`` needs a 1-D ``gymnasium.spaces.Box`` of size n + 1 whose last
component's bounds contain [0, 1] (e.g. low = [-1]*n + [0], high = [1]*n + [1]). The action
vector is [Delta_1..Delta_n, b] with b exactly 0.0 or 1.0 (a float). The environment applies
``b * Delta`` (the displacement acts only when the agent decides to act): either write the env
that way (``apply_hybrid_action``) or wrap an env that takes Delta alone with
``HybridActionWrapper``. PPO clips the Delta part to the Box bounds before the env sees it
(the stored, unclipped sample is what the log-probability uses, as for any SB3 Box policy).
``predict(obs, deterministic=True)`` returns [mu, 1 if p > 0.5 else 0].

Usage::

    from stable_baselines3 import PPO
    from leglab.training.policies.hybrid_policy import HybridActorCriticPolicy, HybridActionWrapper
    env = HybridActionWrapper(FootstepEnv(...))            # inner env: Box(n) displacement
    model = PPO(HybridActorCriticPolicy, env, policy_kwargs=dict(act_logit_init=-2.0), seed=0)
    model.learn(100_000)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn
from torch.distributions import Bernoulli, Normal

from leglab.errors import UsageError


class HybridGaussianBernoulliDistribution(DiagGaussianDistribution):
    """Independent diagonal Gaussian over Delta (n) and Bernoulli over b; actions are [Delta, b].

    Parameters come as one tensor ``params`` (..., n + 1): [mu (n), logit of p (1)], plus the
    state-independent ``log_std`` (n). Subclasses SB3's DiagGaussianDistribution so that
    ``ActorCriticPolicy`` builds and calls it through its Gaussian code path.

    :param action_dim: n, the number of continuous components (the action has n + 1).
    """

    bernoulli: Bernoulli

    def __init__(self, action_dim: int):
        super().__init__(action_dim)

    def proba_distribution_net(self, latent_dim: int, log_std_init: float = 0.0) -> tuple[nn.Module, nn.Parameter]:
        """Linear head latent -> [mu (n), logit (1)] and log_std (n)."""
        head = nn.Linear(latent_dim, self.action_dim + 1)
        log_std = nn.Parameter(th.ones(self.action_dim) * log_std_init, requires_grad=True)
        return head, log_std

    def proba_distribution(self, mean_actions: th.Tensor, log_std: th.Tensor) -> "HybridGaussianBernoulliDistribution":
        n = self.action_dim
        mu, logit = mean_actions[..., :n], mean_actions[..., n]
        self.distribution = Normal(mu, th.ones_like(mu) * log_std.exp())
        self.bernoulli = Bernoulli(logits=logit)
        return self

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        n = self.action_dim
        b = (actions[..., n] > 0.5).to(actions.dtype)
        return self.distribution.log_prob(actions[..., :n]).sum(dim=-1) + self.bernoulli.log_prob(b)

    def entropy(self) -> th.Tensor:
        return self.distribution.entropy().sum(dim=-1) + self.bernoulli.entropy()

    def sample(self) -> th.Tensor:
        delta = self.distribution.rsample()
        b = self.bernoulli.sample().unsqueeze(-1).to(delta.dtype)
        return th.cat([delta, b], dim=-1)

    def mode(self) -> th.Tensor:
        b = (self.bernoulli.logits > 0).unsqueeze(-1).to(self.distribution.mean.dtype)
        return th.cat([self.distribution.mean, b], dim=-1)

    def act_probability(self) -> th.Tensor:
        """p_theta(s), the probability of acting."""
        return self.bernoulli.probs


class HybridActorCriticPolicy(ActorCriticPolicy):
    """SB3 ActorCriticPolicy whose action is [Delta (n), b] (see the module docstring).

    :param act_logit_init: initial bias of the logit of p (0 -> p = 0.5; -2 -> p = 0.12, an
        agent that starts mostly passive).
    All other arguments are ActorCriticPolicy's (net_arch, activation_fn, log_std_init, ...);
    gSDE is not supported.
    """

    def __init__(self, observation_space, action_space, lr_schedule, *args, act_logit_init: float = 0.0, **kwargs):
        check_hybrid_action_space(action_space)
        if kwargs.get("use_sde", False):
            raise UsageError("HybridActorCriticPolicy does not support use_sde=True")
        self._act_logit_init = float(act_logit_init)
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)

    def _build(self, lr_schedule) -> None:
        n = int(self.action_space.shape[0]) - 1
        self.action_dist = HybridGaussianBernoulliDistribution(n)
        super()._build(lr_schedule)
        with th.no_grad():
            self.action_net.bias[n] = self._act_logit_init
        # the optimizer was created in super()._build over the same parameter objects

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["act_logit_init"] = self._act_logit_init
        return data

    def act_probability(self, obs: th.Tensor) -> th.Tensor:
        """p_theta(s) for a batch of (preprocessed) observations."""
        return self.get_distribution(obs).act_probability()


def check_hybrid_action_space(action_space) -> None:
    """UsageError unless action_space is a 1-D Box of size >= 2 whose last bounds contain [0, 1]."""
    if not isinstance(action_space, spaces.Box) or len(action_space.shape) != 1 or action_space.shape[0] < 2:
        raise UsageError(
            f"action space {action_space!r} is not allowed for the hybrid policy; allowed: a 1-D Box of size n + 1 >= 2"
        )
    if action_space.low[-1] > 0.0 or action_space.high[-1] < 1.0:
        raise UsageError(
            f"hybrid action space: last component bounds [{action_space.low[-1]}, {action_space.high[-1]}] "
            "do not contain [0, 1] (the act/no-act decision b)"
        )


def hybrid_action_space(low, high) -> spaces.Box:
    """Box for [Delta, b] from the bounds of Delta."""
    low = np.asarray(low, dtype=np.float32).reshape(-1)
    high = np.asarray(high, dtype=np.float32).reshape(-1)
    return spaces.Box(np.r_[low, 0.0].astype(np.float32), np.r_[high, 1.0].astype(np.float32), dtype=np.float32)


def split_hybrid_action(action) -> tuple[np.ndarray, bool]:
    """(Delta, b) of a hybrid action vector."""
    action = np.asarray(action)
    return action[:-1], bool(action[-1] > 0.5)


def apply_hybrid_action(action) -> np.ndarray:
    """b * Delta: the displacement the environment applies."""
    delta, b = split_hybrid_action(action)
    return delta * float(b)


class HybridActionWrapper(gym.ActionWrapper):
    """Exposes [Delta, b] on an env whose action is Delta (a Box); passes b * Delta to it."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        inner = env.action_space
        if not isinstance(inner, spaces.Box) or len(inner.shape) != 1:
            raise UsageError(f"HybridActionWrapper needs a 1-D Box action space; got {inner!r}")
        if np.any(inner.low > 0) or np.any(inner.high < 0):
            raise UsageError("HybridActionWrapper: the inner action space must contain 0 (the no-act action)")
        self.action_space = hybrid_action_space(inner.low, inner.high)

    def action(self, action):
        return apply_hybrid_action(action).astype(self.env.action_space.dtype)
