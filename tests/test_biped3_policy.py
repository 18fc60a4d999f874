"""The numpy actor and its Drake system reproduce SB3's deterministic TD3/DDPG actions."""

from __future__ import annotations

import os

import numpy as np
import pytest

from leglab.systems.biped3.policy import MlpActor, MlpPolicy


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_numpy_actor_matches_sb3(algo, tmp_path):
    import gymnasium as gym
    import stable_baselines3 as sb3
    import torch

    torch.set_num_threads(1)
    space_o = gym.spaces.Box(-np.inf, np.inf, (6,), np.float32)
    space_a = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    class Dummy(gym.Env):
        observation_space, action_space = space_o, space_a

        def reset(self, *, seed=None, options=None):
            return np.zeros(6, np.float32), {}

        def step(self, action):
            return np.zeros(6, np.float32), 0.0, False, False, {}

    cls = {"td3": sb3.TD3, "ddpg": sb3.DDPG}[algo]
    model = cls("MlpPolicy", Dummy(), policy_kwargs=dict(net_arch=[16, 16]), seed=0, device="cpu")
    path = os.path.join(tmp_path, "m.zip")
    model.save(path)
    actor = MlpActor.load(path)
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs = rng.normal(size=6).astype(np.float32)
        expected, _ = model.predict(obs, deterministic=True)
        np.testing.assert_allclose(actor(obs), expected, atol=1e-5)
    # the Drake system holds torque_limit * action, updated every period
    system = MlpPolicy(actor, torque_limit=30.0, period_sec=0.01)
    context = system.CreateDefaultContext()
    system.get_observation_input_port().FixValue(context, obs.astype(float))
    np.testing.assert_allclose(system.get_u_output_port().Eval(context), 0.0)  # nothing sampled yet
    from pydrake.systems.analysis import Simulator

    sim = Simulator(system, context)
    sim.AdvanceTo(0.001)
    np.testing.assert_allclose(system.get_u_output_port().Eval(context), 30.0 * actor(obs), atol=1e-9)


def test_missing_policy_is_usage_error(tmp_path):
    from leglab.errors import UsageError

    with pytest.raises(UsageError, match="no such file"):
        MlpActor.load(os.path.join(tmp_path, "nope.zip"))
