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
