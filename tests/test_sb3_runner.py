"""The runner loads every shipped model with the right algorithm (PPO, SAC, TD3 and DDPG zips)."""

from __future__ import annotations

import os

import pytest

from leglab.errors import UsageError
from leglab.training.policies import SHIPPED_DIR
from leglab.training.sb3_runner import load_model

POLICIES = SHIPPED_DIR


@pytest.mark.parametrize("relative, algo", [
    ("cartpole/policy.zip", "SAC"),
    ("biped3/policy.zip", "TD3"),
    ("biped3/ddpg.zip", "DDPG"),
    ("humanoid_footstep/approach3_xi09/policy.zip", "PPO"),
    ("humanoid_footstep/hybrid/policy.zip", "PPO"),
])
def test_load_model_detects_the_algorithm(relative, algo):
    assert type(load_model(os.path.join(POLICIES, relative))).__name__ == algo


def test_load_model_rejects_a_non_model(tmp_path):
    bad = tmp_path / "x.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(UsageError, match="not an SB3 model zip"):
        load_model(str(bad))


def test_reward_normalization_needs_the_observation_normalizer():
    from leglab.config import validate_config
    from leglab.training.sb3_runner import TrainConfig

    validate_config(TrainConfig(normalize_observations=True, normalize_rewards=True))
    with pytest.raises(UsageError, match="normalize_rewards=True: needs normalize_observations=true"):
        validate_config(TrainConfig(normalize_rewards=True))


def _ppo(tmp_path, name: str, **kw):
    from leglab.training.sb3_runner import TrainConfig

    settings = dict(algo="ppo", total_steps=64, n_steps=32, batch_size=32, n_epochs=1, envs=1, eval_every=0,
                    checkpoint_every=0, normalize_observations=True, progress=False, out=str(tmp_path / name))
    return TrainConfig(**{**settings, **kw})


def _weights(path: str):
    return [p.detach().numpy().copy() for p in load_model(path).policy.parameters()]


def test_init_from_starts_a_new_run_from_a_checkpoints_weights(tmp_path):
    """A run with ``train.init_from`` starts from the weights (and observation statistics) of another run's
    checkpoint, counts its own steps from 0, and with a vanishing learning rate ends where it started; a fresh run
    with the same seed does not."""
    import numpy as np

    from leglab.training import checkpoints
    from leglab.training.sb3_runner import train

    source = train(_ppo(tmp_path, "a", seed=1), "Pendulum-v1")
    folder = checkpoints.latest(str(tmp_path / "a")).path
    warm = train(_ppo(tmp_path, "b", seed=2, init_from=folder, learning_rate=1e-12, total_steps=32), "Pendulum-v1")
    fresh = train(_ppo(tmp_path, "c", seed=2, learning_rate=1e-12, total_steps=32), "Pendulum-v1")
    for a, b in zip(_weights(source), _weights(warm)):
        np.testing.assert_allclose(a, b, atol=1e-8)
    assert any(not np.allclose(a, c, atol=1e-3) for a, c in zip(_weights(source), _weights(fresh)))
    assert load_model(warm).num_timesteps == 32
    assert os.path.isfile(os.path.join(checkpoints.latest(str(tmp_path / "b")).path, "vecnormalize.pkl"))
    train(_ppo(tmp_path, "d", seed=2, init_from=source, learning_rate=1e-12, total_steps=32), "Pendulum-v1")
    # resuming the warm-started run continues its own checkpoint (32 -> 64 steps), not the source's weights again
    resumed = train(_ppo(tmp_path, "b", seed=2, init_from=folder, learning_rate=1e-12, total_steps=64),
                    "Pendulum-v1", resume=True)
    assert load_model(resumed).num_timesteps == 64


@pytest.mark.parametrize("case, message", [
    ("missing", "no such checkpoint folder or model zip"),
    ("folder", "not a checkpoint folder"),
    ("algo", "a sac model, this run trains 'ppo'"),
])
def test_init_from_refuses_bad_sources(tmp_path, case, message):
    from leglab.training.policies import SHIPPED_DIR
    from leglab.training.sb3_runner import train

    source = {"missing": str(tmp_path / "nothing"), "folder": str(tmp_path),
              "algo": os.path.join(SHIPPED_DIR, "cartpole", "policy.zip")}[case]
    with pytest.raises(UsageError, match=message):
        train(_ppo(tmp_path, "run", init_from=source), "Pendulum-v1")
