"""An asymmetric actor-critic policy for SB3's PPO: the actor sees the first ``actor_size`` observation entries,
the critic sees all of them (actor entries + privileged ones), as in the QRC 2024 Go2 paper (Pinto et al.,
"Asymmetric Actor Critic", 2017).

SB3's ``ActorCriticPolicy`` feeds one feature vector to an ``MlpExtractor`` whose actor and critic networks take
the same input. Here the features are the whole (flattened) observation and the extractor slices it:

    latent_pi = pi_net(obs[:, :actor_size])       latent_vf = vf_net(obs)

so PPO itself (rollouts, GAE, clipping, VecNormalize) is SB3's, unchanged. At deployment only the actor
entries are needed: ``act_inference(actor_obs)`` returns the mean action from them alone.

    from leglab.training.asymmetric_policy import AsymmetricActorCriticPolicy
    model = PPO(AsymmetricActorCriticPolicy, venv, policy_kwargs=dict(actor_size=192,
                net_arch=dict(pi=[128, 256, 128], vf=[256, 256]), activation_fn=torch.nn.ELU))
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn


def _mlp(n_in: int, sizes: list[int], activation: type[nn.Module]) -> tuple[nn.Sequential, int]:
    layers: list[nn.Module] = []
    for n in sizes:
        layers += [nn.Linear(n_in, int(n)), activation()]
        n_in = int(n)
    return nn.Sequential(*layers), n_in


class AsymmetricMlpExtractor(nn.Module):
    """Actor MLP on the first ``actor_size`` features, critic MLP on all of them."""

    def __init__(self, feature_dim: int, actor_size: int, pi: list[int], vf: list[int], activation: type[nn.Module]):
        super().__init__()
        if not 0 < actor_size <= feature_dim:
            raise ValueError(f"actor_size={actor_size} must be in [1, {feature_dim}] (the observation size)")
        self.actor_size = int(actor_size)
        self.policy_net, self.latent_dim_pi = _mlp(self.actor_size, pi, activation)
        self.value_net, self.latent_dim_vf = _mlp(feature_dim, vf, activation)

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.policy_net(features[..., :self.actor_size])

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.value_net(features)


class AsymmetricActorCriticPolicy(ActorCriticPolicy):
    """SB3 ``ActorCriticPolicy`` whose actor sees only ``observation[:actor_size]``.

    :param actor_size: number of leading observation entries the actor sees (the rest is privileged).
    ``net_arch`` must be ``dict(pi=[...], vf=[...])``; the features extractor is SB3's default flatten.
    """

    def __init__(self, observation_space, action_space, lr_schedule, *args, actor_size: int, **kwargs):
        self.actor_size = int(actor_size)
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        arch = self.net_arch if isinstance(self.net_arch, dict) else dict(pi=self.net_arch, vf=self.net_arch)
        self.mlp_extractor = AsymmetricMlpExtractor(self.features_dim, self.actor_size, list(arch.get("pi", [])),
                                                    list(arch.get("vf", [])), self.activation_fn)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["actor_size"] = self.actor_size
        return data

    @th.no_grad()
    def act_inference(self, actor_obs: np.ndarray) -> np.ndarray:
        """Mean action from the actor entries only (already normalized like the training observations)."""
        x = th.as_tensor(np.asarray(actor_obs, np.float32).reshape(-1, self.actor_size))
        mean = self.action_net(self.mlp_extractor.policy_net(x))
        return mean.cpu().numpy()
