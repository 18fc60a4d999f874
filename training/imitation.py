"""Warm start of an SB3 actor-critic policy by imitation of a model-based expert.

    observations, labels = collect_dart(env, expert, episodes=100, noise_std=0.3, seed=0)
    set_observation_statistics(venv, observations)          # the VecNormalize the policy will train behind
    losses = fit_policy_mean(model.policy, venv.normalize_obs(observations), labels, epochs=30)

`collect_dart` runs the expert in ``env`` with Gaussian noise on the executed action (DART, Laskey et al. 2017: the
states a learner that deviates from the expert visits) and labels every visited observation with the expert's own
action; given a learner it executes the learner's action instead with probability 1 - beta per step (DAgger, Ross
et al. 2011: the states the learner itself visits, labelled by the expert). `fit_policy_mean` regresses the policy's deterministic action (the Gaussian mean, before clipping) on the
labels by mean squared error with Adam, in the normalized observation space. The result is an ordinary SB3 model,
which PPO then continues. Seeds: episode i resets with ``seed + i`` and draws its noise from ``seed + i``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from leglab.training.policies.hybrid_policy import HybridGaussianBernoulliDistribution


def collect_dart(env, expert: Callable[[np.ndarray], np.ndarray], *, episodes: int, noise_std: float, seed: int,
                 learner: Callable[[np.ndarray], np.ndarray] | None = None, beta: float = 1.0,
                 reset_options: Callable[[int], dict] | None = None,
                 log: Callable[[str], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(observations (n, obs), expert actions (n, act)) over ``episodes`` rollouts, each visited observation labelled
    with ``expert(obs)`` (called at the state the observation describes, before the step). The executed action is
    the expert's (with probability ``beta`` per step) or the ``learner``'s (DAgger's mixture; no learner: always the
    expert), plus N(0, noise_std^2) (DART), clipped to the action space. ``reset_options(i)`` gives episode i's reset
    options."""
    if learner is None and beta != 1.0:
        raise ValueError(f"collect_dart: beta={beta!r} needs a learner")
    low, high = env.action_space.low, env.action_space.high
    observations, labels = [], []
    for i in range(int(episodes)):
        rng = np.random.default_rng(seed + i)  # the noise
        mix = np.random.default_rng([seed + i, 1])  # who acts (apart, so that the noise does not depend on beta)
        obs, _ = env.reset(seed=seed + i, options=reset_options(i) if reset_options else None)
        steps = 0
        while True:
            label = np.asarray(expert(obs), np.float32)
            observations.append(np.asarray(obs, np.float32).copy())
            labels.append(label)
            act = label if learner is None or mix.random() < beta else np.asarray(learner(obs), np.float32)
            executed = np.clip(act + noise_std * rng.standard_normal(label.shape), low, high).astype(np.float32)
            obs, _, terminated, truncated, info = env.step(executed)
            steps += 1
            if terminated or truncated:
                break
        if log is not None:
            log(f"imitation: episode {i + 1}/{episodes}: {steps} steps, {info.get('reason', '')}")
    return np.asarray(observations), np.asarray(labels)


def set_observation_statistics(venv, observations: np.ndarray) -> None:
    """The VecNormalize ``venv``'s observation mean and variance from ``observations`` (as if it had seen them)."""
    venv.obs_rms.mean = observations.mean(axis=0).astype(np.float64)
    venv.obs_rms.var = observations.var(axis=0).astype(np.float64)
    venv.obs_rms.count = float(observations.shape[0])


def fit_policy_mean(policy, observations: np.ndarray, labels: np.ndarray, *, epochs: int, batch_size: int = 256,
                    learning_rate: float = 1e-3, seed: int = 0, act_loss_weight: float = 0.01,
                    log: Callable[[str], None] | None = None) -> list[float]:
    """Fits an SB3 ``ActorCriticPolicy``'s deterministic action to ``labels`` on (already normalized, Box)
    ``observations``: the actor's layers only, MSE, Adam; returns the mean loss of each epoch. For the hybrid
    Gaussian-Bernoulli policy (`HybridActorCriticPolicy`) the labels are [Delta (n), b in {0, 1}]: the MSE on the
    Gaussian mean against Delta plus ``act_loss_weight`` x the binary cross-entropy of the act logit against b."""
    import torch

    hybrid = isinstance(policy.action_dist, HybridGaussianBernoulliDistribution)
    generator = torch.Generator().manual_seed(int(seed))
    x = torch.as_tensor(observations, dtype=torch.float32)
    y = torch.as_tensor(labels, dtype=torch.float32)
    n = y.shape[1] - 1 if hybrid else y.shape[1]
    params = (list(policy.pi_features_extractor.parameters()) + list(policy.mlp_extractor.policy_net.parameters())
              + list(policy.action_net.parameters()))
    optimizer = torch.optim.Adam(params, lr=learning_rate)
    losses = []
    for epoch in range(int(epochs)):
        order = torch.randperm(x.shape[0], generator=generator)
        total = 0.0
        for start in range(0, x.shape[0], batch_size):
            idx = order[start:start + batch_size]
            features = policy.pi_features_extractor(x[idx])  # Box observations: no preprocessing
            out = policy.action_net(policy.mlp_extractor.forward_actor(features))
            loss = torch.nn.functional.mse_loss(out[:, :n], y[idx, :n])
            if hybrid:
                loss = loss + act_loss_weight * torch.nn.functional.binary_cross_entropy_with_logits(out[:, n],
                                                                                                     y[idx, n])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += float(loss.detach()) * idx.numel()
        losses.append(total / x.shape[0])
        if log is not None:
            log(f"imitation: epoch {epoch + 1}/{epochs}: loss {losses[-1]:.5f}")
    return losses
