"""The runner loads every shipped model with the right algorithm (PPO, SAC, TD3 and DDPG zips)."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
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


class _PendulumWithExtras(gym.ObservationWrapper):
    """Pendulum-v1 with two entries appended to its observation (a privileged input added after pretraining)."""

    def __init__(self):
        super().__init__(gym.make("Pendulum-v1"))
        low, high = self.env.observation_space.low, self.env.observation_space.high
        self.observation_space = gym.spaces.Box(np.concatenate([low, [-1.0, 0.0]]).astype(np.float32),
                                                np.concatenate([high, [1.0, 2.0]]).astype(np.float32))

    def observation(self, obs):
        return np.concatenate([obs, [np.sin(3.0 * obs[2]), 1.5]]).astype(np.float32)


def test_init_pad_observation_starts_a_longer_observation_from_the_init_policy(tmp_path):
    """``train.init_pad_observation``: the input layers keep the init policy's weights and get zeros for the
    appended entries (so actor and critic start as the init's), the observation statistics grow by mean 0 /
    variance 1; without it the longer observation is refused, and a shorter one is refused with it; an equal one is a
    plain init."""
    import pickle

    from leglab.training import checkpoints
    from leglab.training.sb3_runner import PADDED_COUNT_CAP, train

    env_id = "leglab-test/PendulumWithExtras-v0"
    if env_id not in gym.registry:
        # a function as the entry point: gymnasium reads a class entry point's metadata attribute
        gym.register(id=env_id, entry_point=lambda: _PendulumWithExtras(), max_episode_steps=200)
    source = train(_ppo(tmp_path, "a", seed=1), "Pendulum-v1")
    folder = checkpoints.latest(str(tmp_path / "a")).path
    with pytest.raises(UsageError, match="not a policy of this task"):
        train(_ppo(tmp_path, "b", seed=2, init_from=folder, total_steps=32), env_id)
    warm = train(_ppo(tmp_path, "c", seed=2, init_from=folder, init_pad_observation=True, learning_rate=1e-12,
                      total_steps=32), env_id)
    old, new = load_model(source).policy.state_dict(), load_model(warm).policy.state_dict()
    padded = 0
    for name, a in old.items():
        b = new[name].numpy()
        if b.shape != tuple(a.shape):
            padded += 1
            assert b.shape == (a.shape[0], 5)
            np.testing.assert_allclose(b[:, :3], a.numpy(), atol=1e-8)
            np.testing.assert_allclose(b[:, 3:], 0.0, atol=1e-8)
        else:
            np.testing.assert_allclose(b, a.numpy(), atol=1e-8)
    assert padded == 2  # the actor's and the critic's input layers

    def stats(run: str):
        with open(os.path.join(checkpoints.latest(str(tmp_path / run)).path, "vecnormalize.pkl"), "rb") as f:
            return pickle.load(f).obs_rms

    before, after = stats("a"), stats("c")
    assert before.mean.shape == (3,) and after.mean.shape == (5,)
    seen = after.count - min(before.count, PADDED_COUNT_CAP)  # observations of the warm run (32 steps, resets)
    assert 32 <= seen <= 34
    np.testing.assert_allclose(after.mean[4], 1.5 * seen / after.count, rtol=1e-6)  # from 0 toward the constant
    with pytest.raises(UsageError, match="allowed: the same actions and the same or a shorter observation"):
        train(_ppo(tmp_path, "d", seed=2, init_from=warm, init_pad_observation=True, total_steps=32), "Pendulum-v1")
    # the same observation (a padded run's config starting the next run): a plain init
    again = train(_ppo(tmp_path, "e", seed=3, init_from=warm, init_pad_observation=True, learning_rate=1e-12,
                       total_steps=32), env_id)
    for name, b in load_model(again).policy.state_dict().items():
        np.testing.assert_allclose(b.numpy(), new[name].numpy(), atol=1e-8)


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


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_fused_optimizer_is_the_same_adam_up_to_rounding(algo):
    """``train.fused_optimizer`` builds every Adam of the model as torch's fused kernel (PPO keeps SB3's eps 1e-5),
    and a few updates from the same seed land on the same weights as the default Adam, up to rounding."""
    import gymnasium as gym
    import numpy as np
    from stable_baselines3.common.vec_env import DummyVecEnv

    from leglab.training.sb3_runner import TrainConfig, make_model

    def trained(fused: bool):
        config = TrainConfig(algo=algo, net_arch=[16, 16], n_steps=64, batch_size=32, n_epochs=2, learning_starts=32,
                             buffer_size=1000, fused_optimizer=fused, seed=3)
        venv = DummyVecEnv([lambda: gym.make("Pendulum-v1")])
        model = make_model(config, venv, None)
        model.learn(128)
        optimizers = ([model.policy.optimizer] if algo == "ppo"
                      else [model.actor.optimizer, model.critic.optimizer])
        return model, optimizers

    model, optimizers = trained(True)
    assert all(o.defaults["fused"] for o in optimizers)
    if algo == "ppo":
        assert optimizers[0].defaults["eps"] == 1e-5
    reference, ref_optimizers = trained(False)
    assert not any(o.defaults.get("fused") for o in ref_optimizers)
    a = np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()])
    b = np.concatenate([p.detach().numpy().ravel() for p in reference.policy.parameters()])
    initial = np.concatenate([p.detach().numpy().ravel()
                              for p in make_model(TrainConfig(algo=algo, net_arch=[16, 16], seed=3, n_steps=64,
                                                              batch_size=32, buffer_size=1000),
                                                  DummyVecEnv([lambda: gym.make("Pendulum-v1")]), None)
                              .policy.parameters()])
    assert not np.allclose(a, initial, atol=1e-4)  # it trained
    np.testing.assert_allclose(a, b, atol=2e-4)


def test_fused_optimizer_is_refused_by_the_rllib_backend():
    from leglab.training.rllib_runner import ClusterConfig, algorithm_config
    from leglab.training.sb3_runner import TrainConfig

    with pytest.raises(UsageError, match="fused_optimizer=true is an SB3 option"):
        algorithm_config(TrainConfig(algo="ppo", fused_optimizer=True), "leglab/CartPole-v0", None, ClusterConfig())
