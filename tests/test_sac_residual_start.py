"""Residual SAC starts at the zero action, its critic warm-up keeps the actor fixed, and its actor can learn more
slowly than its critic (issue #18)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from leglab.training.tasks.g1_one_leg import actor_schedule, zero_initial_action

sb3 = pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")


def _sac(seed: int = 0, use_sde: bool = False):
    torch.set_num_threads(1)
    return sb3.SAC("MlpPolicy", gym.make("Pendulum-v1"), learning_starts=0, batch_size=32, seed=seed, device="cpu",
                   policy_kwargs=dict(net_arch=[32, 32]), use_sde=use_sde)


@pytest.mark.parametrize("use_sde", [False, True])
def test_zero_initial_action_gives_small_actions_around_zero(use_sde):
    model = _sac(use_sde=use_sde)  # with gSDE the actor's mean is a Sequential (Linear, Hardtanh)
    obs = np.stack([model.observation_space.sample() for _ in range(64)])
    before = np.abs(model.predict(obs, deterministic=False)[0]).mean()
    zero_initial_action(model.actor, log_std_init=-3.0)
    mean = model.predict(obs, deterministic=True)[0]
    noisy = model.predict(obs, deterministic=False)[0]
    scale = model.action_space.high[0]
    assert np.all(mean == 0.0)
    assert np.abs(noisy).mean() < 0.1 * scale < before  # std exp(-3) ~ 0.05 of the range, SB3's start ~ 0.5


def test_actor_schedule_freezes_the_actor_then_releases_it():
    model = _sac()
    actor0 = [p.detach().clone() for p in model.actor.parameters()]
    critic0 = [p.detach().clone() for p in model.critic.parameters()]
    model.learn(300, callback=actor_schedule(200))
    assert model.num_timesteps == 300
    critic_moved = any(not torch.equal(a, b) for a, b in zip(critic0, model.critic.parameters()))
    assert critic_moved
    assert all(p.requires_grad for p in model.actor.parameters())  # released at 200 steps
    moved = any(not torch.equal(a, b) for a, b in zip(actor0, model.actor.parameters()))
    assert moved  # trained for the last 100 steps

    frozen = _sac(seed=1)
    actor1 = [p.detach().clone() for p in frozen.actor.parameters()]
    ent1 = float(frozen.log_ent_coef.detach())
    frozen.learn(150, callback=actor_schedule(1000))
    assert all(torch.equal(a, b) for a, b in zip(actor1, frozen.actor.parameters()))
    assert abs(float(frozen.log_ent_coef.detach()) - ent1) < 1e-3  # held (one update of lr 3e-4 at most)


def test_actor_lr_scale_slows_the_actor_only():
    moved = {}
    for scale in (1.0, 1e-3):
        model = _sac(seed=2)
        actor0 = [p.detach().clone() for p in model.actor.parameters()]
        model.learn(200, callback=actor_schedule(0, scale))
        moved[scale] = max(float((a - b.detach()).abs().max()) for a, b in zip(actor0, model.actor.parameters()))
        assert all(g["lr"] == model.lr_schedule(model._current_progress_remaining) for g in model.actor.optimizer.param_groups)
    assert moved[1e-3] < 0.01 * moved[1.0]  # Adam: each weight moves about lr per update
