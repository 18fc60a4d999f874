"""Tests of leglab.training.policies.hybrid_policy (distribution math and SB3 PPO integration)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from torch.distributions import Bernoulli, Normal

from leglab.errors import UsageError
from leglab.training.policies.hybrid_policy import (
    HybridActionWrapper,
    HybridActorCriticPolicy,
    HybridGaussianBernoulliDistribution,
    apply_hybrid_action,
    hybrid_action_space,
    split_hybrid_action,
)

th.set_num_threads(1)


def _dist(mu, logit, log_std):
    d = HybridGaussianBernoulliDistribution(mu.shape[-1])
    return d.proba_distribution(th.cat([mu, logit[..., None]], dim=-1), log_std)


def test_log_prob_and_entropy_match_hand_computation():
    g = th.Generator().manual_seed(0)
    mu = th.randn(5, 3, generator=g)
    logit = th.randn(5, generator=g)
    log_std = th.tensor([-0.5, 0.0, 0.3])
    d = _dist(mu, logit, log_std)
    delta = th.randn(5, 3, generator=g)
    b = th.tensor([0.0, 1.0, 1.0, 0.0, 1.0])
    actions = th.cat([delta, b[:, None]], dim=1)
    sigma = log_std.exp()
    p = th.sigmoid(logit)
    # by hand: Gaussian density formula + Bernoulli mass
    log_n = (-0.5 * ((delta - mu) / sigma) ** 2 - th.log(sigma) - 0.5 * np.log(2 * np.pi)).sum(dim=1)
    log_b = b * th.log(p) + (1 - b) * th.log(1 - p)
    th.testing.assert_close(d.log_prob(actions), log_n + log_b)
    # and against torch.distributions
    ref = Normal(mu, sigma.expand_as(mu)).log_prob(delta).sum(1) + Bernoulli(probs=p).log_prob(b)
    th.testing.assert_close(d.log_prob(actions), ref)
    h_n = (0.5 * th.log(2 * np.pi * np.e * sigma**2)).sum().expand(5)
    h_b = -(p * th.log(p) + (1 - p) * th.log(1 - p))
    th.testing.assert_close(d.entropy(), h_n + h_b)
    th.testing.assert_close(d.act_probability(), p)


def test_sampling_frequencies_and_mode():
    n_samples = 20000
    for p in (0.03, 0.3, 0.8):
        mu = th.zeros(n_samples, 2)
        logit = th.full((n_samples,), float(np.log(p / (1 - p))))
        d = _dist(mu, logit, th.log(th.tensor([0.5, 2.0])))
        th.manual_seed(1)
        a = d.sample()
        assert a.shape == (n_samples, 3)
        b = a[:, 2]
        assert set(b.unique().tolist()) <= {0.0, 1.0}
        sd = np.sqrt(p * (1 - p) / n_samples)
        assert abs(b.mean().item() - p) < 4 * sd
        np.testing.assert_allclose(a[:, :2].std(dim=0).numpy(), [0.5, 2.0], rtol=0.03)
        mode = d.mode()
        th.testing.assert_close(mode[:, :2], mu)
        assert bool((mode[:, 2] == float(p > 0.5)).all())
    # gradients flow to mu and the logit through log_prob
    mu = th.zeros(4, 2, requires_grad=True)
    logit = th.zeros(4, requires_grad=True)
    d = _dist(mu, logit, th.zeros(2))
    d.log_prob(th.tensor([[0.1, 0.2, 1.0]] * 4)).sum().backward()
    assert mu.grad.abs().sum() > 0 and logit.grad.abs().sum() > 0


class PenaltyEnv(gym.Env):
    """Displacement env: reward -||Delta_applied||^2 - 0.5 * [acted]; best is not to act."""

    def __init__(self):
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self.action_space = spaces.Box(-0.2, 0.2, shape=(2,), dtype=np.float32)
        self._t = 0
        self.applied = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return self.np_random.uniform(-1, 1, 3).astype(np.float32), {}

    def step(self, action):
        self._t += 1
        self.applied.append(np.array(action))
        acted = float(np.any(action != 0))
        reward = -float(np.sum(np.square(action))) - 0.5 * acted
        obs = self.np_random.uniform(-1, 1, 3).astype(np.float32)
        return obs, reward, False, self._t >= 16, {}


def test_wrapper_and_helpers():
    env = HybridActionWrapper(PenaltyEnv())
    assert env.action_space.shape == (3,)
    np.testing.assert_array_equal(env.action_space.low, np.float32([-0.2, -0.2, 0.0]))
    np.testing.assert_array_equal(env.action_space.high, np.float32([0.2, 0.2, 1.0]))
    env.reset(seed=0)
    env.step(np.array([0.1, -0.1, 0.0], dtype=np.float32))
    env.step(np.array([0.1, -0.1, 1.0], dtype=np.float32))
    inner = env.unwrapped.applied
    np.testing.assert_array_equal(inner[0], [0.0, 0.0])
    np.testing.assert_allclose(inner[1], [0.1, -0.1])
    delta, b = split_hybrid_action([0.3, 0.4, 1.0])
    assert b and np.allclose(delta, [0.3, 0.4])
    np.testing.assert_array_equal(apply_hybrid_action([0.3, 0.4, 0.0]), [0.0, 0.0])
    assert hybrid_action_space([-1], [1]).shape == (2,)


def test_bad_action_space():
    obs = spaces.Box(-1, 1, shape=(2,))
    with pytest.raises(UsageError, match="last component"):
        HybridActorCriticPolicy(obs, spaces.Box(0.5, 1, shape=(3,)), lambda _: 1e-3)
    with pytest.raises(UsageError, match="1-D Box"):
        HybridActorCriticPolicy(obs, spaces.Discrete(3), lambda _: 1e-3)


def test_ppo_updates_run_and_learn_to_stay_passive(tmp_path):
    env = HybridActionWrapper(PenaltyEnv())
    model = PPO(
        HybridActorCriticPolicy,
        env,
        n_steps=128,
        batch_size=64,
        n_epochs=10,
        learning_rate=3e-3,
        ent_coef=0.0,
        seed=0,
        device="cpu",
        policy_kwargs=dict(net_arch=[16], act_logit_init=0.0),
    )
    policy = model.policy
    assert isinstance(policy.action_dist, HybridGaussianBernoulliDistribution)
    obs = th.as_tensor(np.random.default_rng(0).uniform(-1, 1, (256, 3)), dtype=th.float32)
    with th.no_grad():
        p_before = policy.act_probability(obs).mean().item()
    before = [p.detach().clone() for p in policy.parameters()]
    model.learn(total_timesteps=128 * 10)
    after = list(policy.parameters())
    assert any(not th.equal(a, b) for a, b in zip(after, before))
    with th.no_grad():
        p_after = policy.act_probability(obs).mean().item()
    assert abs(p_before - 0.5) < 0.05
    assert p_after < 0.25, (p_before, p_after)  # acting is penalized: p goes down (0.5 -> 0.03 measured)
    action, _ = model.predict(np.zeros(3, dtype=np.float32), deterministic=False)
    assert action.shape == (3,) and action[2] in (0.0, 1.0)
    # save / load keeps the class and act_logit_init
    path = tmp_path / "hybrid.zip"
    model.save(path)
    loaded = PPO.load(path, device="cpu")
    assert isinstance(loaded.policy, HybridActorCriticPolicy)
    with th.no_grad():
        th.testing.assert_close(loaded.policy.act_probability(obs), policy.act_probability(obs))


def test_act_logit_init_sets_initial_probability():
    env = HybridActionWrapper(PenaltyEnv())
    model = PPO(HybridActorCriticPolicy, env, n_steps=32, batch_size=32, seed=0, device="cpu",
                policy_kwargs=dict(act_logit_init=-2.0))
    obs = th.zeros(1, 3)
    with th.no_grad():
        p = model.policy.act_probability(obs).item()
    assert abs(p - 1 / (1 + np.exp(2.0))) < 0.02
