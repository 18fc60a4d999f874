"""`leglab.training.imitation`: DART rollouts of an expert and the fit of an SB3 policy's mean to its actions; and
the footstep task's imitation warm start (``imitation.episodes``) on the LIP env."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest

from leglab.errors import UsageError
from leglab.training import imitation

W = np.array([[0.8, -0.5, 0.2], [0.1, 0.4, -0.7]])


class _Drift(gym.Env):
    """A 3-d state that drifts under the action; 20 steps per episode."""

    observation_space = gym.spaces.Box(-5.0, 5.0, (3,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._x, self._k = self.np_random.uniform(-1, 1, 3), 0
        return self._x.astype(np.float32), {}

    def step(self, action):
        self._x = np.clip(0.9 * self._x + 0.1 * np.r_[action, 0.0] + 0.05 * self.np_random.standard_normal(3), -5, 5)
        self._k += 1
        return self._x.astype(np.float32), 0.0, False, self._k >= 20, {"reason": "time_limit"}


def test_dart_rollouts_and_the_fit_of_the_policy_mean():
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    torch.set_num_threads(1)
    expert = lambda obs: np.tanh(W @ obs)  # noqa: E731
    obs, labels = imitation.collect_dart(_Drift(), expert, episodes=30, noise_std=0.3, seed=0)
    assert obs.shape == (600, 3) and labels.shape == (600, 2)
    np.testing.assert_allclose(labels, np.tanh(obs @ W.T), rtol=1e-6)  # every visited state labelled
    again, _ = imitation.collect_dart(_Drift(), expert, episodes=30, noise_std=0.3, seed=0)
    np.testing.assert_array_equal(obs, again)  # seeded
    quiet, _ = imitation.collect_dart(_Drift(), expert, episodes=30, noise_std=0.0, seed=0)
    assert not np.allclose(obs, quiet), "the noise changes the visited states"
    zero = lambda o: np.zeros(2)  # noqa: E731
    same, _ = imitation.collect_dart(_Drift(), expert, episodes=30, noise_std=0.3, seed=0, learner=zero, beta=1.0)
    np.testing.assert_array_equal(same, obs)  # beta 1: the expert acts at every step
    own, own_labels = imitation.collect_dart(_Drift(), expert, episodes=30, noise_std=0.0, seed=0, learner=zero,
                                             beta=0.0)
    assert not np.allclose(own, quiet), "beta 0: the learner's actions move the states"
    np.testing.assert_allclose(own_labels, np.tanh(own @ W.T), rtol=1e-6)  # labelled by the expert all the same

    venv = VecNormalize(DummyVecEnv([_Drift]), norm_reward=False)
    imitation.set_observation_statistics(venv, obs)
    np.testing.assert_allclose(venv.obs_rms.mean, obs.mean(axis=0), rtol=1e-5)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs=dict(net_arch=[32, 32]))
    x = venv.normalize_obs(obs)

    def error() -> float:
        with torch.no_grad():
            mean = model.policy.action_net(model.policy.mlp_extractor.forward_actor(torch.as_tensor(x)))
        return float(np.mean((mean.numpy() - labels) ** 2))

    before = error()
    losses = imitation.fit_policy_mean(model.policy, x, labels, epochs=60, batch_size=64, learning_rate=3e-3, seed=0)
    assert losses[-1] < 0.1 * losses[0] and error() < 0.01 < before, (before, losses[0], losses[-1], error())
    action, _ = model.predict(x[:5], deterministic=True)
    np.testing.assert_allclose(action, np.clip(labels[:5], -1, 1), atol=0.15)


def test_footstep_training_warm_starts_from_the_expert(tmp_path, capsys):
    """``imitation.episodes`` > 0: the run's imitation/ folder holds a policy that eval loads, fit on the expert's
    labels (the loss falls), and PPO continues from it."""
    from leglab import cli

    out = str(tmp_path / "run")
    assert cli.main(["train", "humanoid-footstep", "--model", "lip", "--set", "env.plans=[forward]", "--set",
                     "imitation.episodes=2", "--set", "imitation.epochs=20", "--set",
                     "imitation.dagger_rounds=1", "--set", "imitation.dagger_episodes=1", "--set", "train.n_steps=32", "--set",
                     "train.batch_size=32", "--steps", "32", "--envs", "1", "--out", out, "--no-progress",
                     "--set", "env.max_rate_xy=3.0", "--set", "env.action_repeat=1"]) == 0
    folder = os.path.join(out, "imitation")
    assert sorted(os.listdir(folder)) == ["config.yaml", "dataset.npz", "imitation.csv", "model.zip",
                                          "vecnormalize.pkl"]
    table = np.loadtxt(os.path.join(folder, "imitation.csv"), delimiter=",", skiprows=1)  # round, epoch, loss, samples
    assert set(table[:, 0]) == {0, 1} and table[-1, 3] > table[0, 3], "one DAgger round added its data"
    loss = table[table[:, 0] == 0, 2]
    assert loss[-1] < 0.5 * loss[0], loss
    assert "imitation: " in capsys.readouterr().out
    assert cli.main(["eval", "humanoid-footstep", "--policy", os.path.join(folder, "model.zip"), "--episodes", "1",
                     "--conditions", "nominal", "--plan", "forward"]) == 0
    assert "agent    success" in capsys.readouterr().out
    assert cli.main(["train", "humanoid-footstep", "--model", "lip", "--set", "imitation.episodes=2", "--init-from",
                     os.path.join(folder, "model.zip"), "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    assert "imitation.episodes" in capsys.readouterr().err


@pytest.mark.parametrize("folder, obs_size", [("imitation_g1", 28), ("imitation_g1_fixed_labels", 28),
                                              ("imitation_g1_hybrid_force", 30)])
def test_the_shipped_g1_imitation_policy_fits_the_env_of_its_config(folder, obs_size):
    """training/policies/humanoid_footstep/imitation_g1*: its config builds the G1 env with the live-offset entries
    (28 observations; 30 with the external force of the hybrid learner), the zip's spaces match it, and its action at
    the first observation is finite and in range."""
    from leglab.examples.humanoid_footstep import load_policy, load_policy_task_config
    from leglab.training.policies import SHIPPED_DIR
    from leglab.training.sb3_runner import check_policy_spaces, policy_fn
    from leglab.training.tasks.humanoid_footstep import make_env

    path = os.path.join(SHIPPED_DIR, "humanoid_footstep", folder, "model.zip")
    config = load_policy_task_config(path)
    assert config.env.model == "g1" and config.env.observe_next_delta
    env = make_env(config.env)
    assert env.observation_space.shape == (obs_size,)
    assert config.env.observe_external_force == (obs_size == 30)
    check_policy_spaces(path, env.observation_space, env.action_space)
    obs, _ = env.reset(seed=5000, options={"plan": "validation"})
    act = policy_fn(load_policy(path, env), os.path.join(os.path.dirname(path), "vecnormalize.pkl"))(obs)
    assert np.all(np.isfinite(act)) and np.all(np.abs(act) <= 1.0)


def test_footstep_imitation_resumes_from_an_imitation_folder(tmp_path, capsys):
    """``imitation.resume_from``: the next DAgger round starts from the folder's policy, statistics and data (its
    labelled steps first in the new dataset, rounds numbered on); a folder without dataset.npz gives the policy
    alone; a folder that is not one is a config error naming the key."""
    import shutil

    from leglab import cli

    common = ["train", "humanoid-footstep", "--model", "lip", "--set", "env.plans=[forward]", "--set",
              "imitation.epochs=5", "--set", "imitation.dagger_episodes=1", "--set", "train.n_steps=32", "--set",
              "train.batch_size=32", "--steps", "32", "--envs", "1", "--no-progress", "--set", "env.max_rate_xy=3.0",
              "--set", "env.action_repeat=1"]
    first = str(tmp_path / "first")
    assert cli.main(common + ["--set", "imitation.episodes=1", "--set", "imitation.dagger_rounds=1",
                              "--out", first]) == 0
    before = np.load(os.path.join(first, "imitation", "dataset.npz"))
    assert set(before["rounds"]) == {0, 1} and before["observations"].shape[0] == before["labels"].shape[0]
    second = str(tmp_path / "second")
    assert cli.main(common + ["--set", f"imitation.resume_from={os.path.join(first, 'imitation')}", "--set",
                              "imitation.dagger_rounds=1", "--out", second]) == 0
    after = np.load(os.path.join(second, "imitation", "dataset.npz"))
    n = before["observations"].shape[0]
    np.testing.assert_array_equal(after["observations"][:n], before["observations"])
    assert set(after["rounds"][n:]) == {2} and after["observations"].shape[0] > n
    table = np.loadtxt(os.path.join(second, "imitation", "imitation.csv"), delimiter=",", skiprows=1)
    assert set(table[:, 0]) == {0, 1, 2} and table[-1, 3] == after["observations"].shape[0]
    assert "resumed from" in capsys.readouterr().out

    bare = tmp_path / "bare"
    shutil.copytree(os.path.join(first, "imitation"), bare)
    os.remove(bare / "dataset.npz")
    third = str(tmp_path / "third")
    assert cli.main(common + ["--set", f"imitation.resume_from={bare}", "--set", "imitation.dagger_rounds=1",
                              "--out", third]) == 0
    alone = np.load(os.path.join(third, "imitation", "dataset.npz"))
    assert set(alone["rounds"]) == {2}

    assert cli.main(common + ["--set", f"imitation.resume_from={tmp_path}", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "imitation.resume_from" in err and "model.zip" in err

    # refit: a fresh policy of another size fit on the folder's data, then the next round
    fourth = str(tmp_path / "fourth")
    assert cli.main(common + ["--set", f"imitation.resume_from={os.path.join(first, 'imitation')}", "--set",
                              "imitation.refit=true", "--set", "train.net_arch=[32,32]", "--set",
                              "imitation.dagger_rounds=1", "--out", fourth]) == 0
    refit = np.load(os.path.join(fourth, "imitation", "dataset.npz"))
    np.testing.assert_array_equal(refit["observations"][:n], before["observations"])
    assert set(refit["rounds"][n:]) == {2}
    table = np.loadtxt(os.path.join(fourth, "imitation", "imitation.csv"), delimiter=",", skiprows=1)
    assert set(table[:, 0]) == {1, 2} and table[0, 3] == n  # the refit on the folder's data, numbered as its round 1
    from leglab.examples.humanoid_footstep import load_policy
    assert load_policy(os.path.join(fourth, "imitation", "model.zip")).policy.net_arch == dict(pi=[32, 32], vf=[32, 32])
    assert cli.main(common + ["--set", f"imitation.resume_from={bare}", "--set", "imitation.refit=true",
                              "--out", str(tmp_path / "y")]) == 2
    assert "imitation.refit" in capsys.readouterr().err
    assert cli.main(common + ["--set", "imitation.refit=true", "--set", "imitation.episodes=1",
                              "--out", str(tmp_path / "z")]) == 2
    assert "imitation.refit" in capsys.readouterr().err


def test_hybrid_imitation_labels_the_act_decision_from_the_disturbance_schedule(tmp_path):
    """``env.policy_type=hybrid``: the expert's b is 1 from each scheduled push's start until
    ``imitation.act_window_sec`` later and 0 elsewhere; the fit learns the act logit beside the displacement (an
    in-sample check: p(act) above 0.5 on most labelled acting steps, below it on most others)."""
    import dataclasses
    import pickle

    import torch

    from leglab import cli
    from leglab.examples.humanoid_footstep import disturbance_onsets, expert_policy, load_policy, load_policy_task_config
    from leglab.training.policies.hybrid_policy import HybridActorCriticPolicy
    from leglab.training.tasks.humanoid_footstep import make_env

    out = str(tmp_path / "run")
    common = ["--model", "lip", "--set", "env.plans=[forward]", "--set", "env.policy_type=hybrid", "--set",
              "env.strong_pushes.enabled=true", "--set", "env.strong_pushes.high_n=30.0", "--set",
              "env.max_rate_xy=3.0", "--set", "env.action_repeat=1", "--set", "imitation.act_window_sec=0.5"]
    assert cli.main(["train", "humanoid-footstep", *common, "--set", "imitation.episodes=3", "--set",
                     "imitation.epochs=40", "--set", "imitation.curriculum_level=100", "--set", "train.n_steps=32",
                     "--set", "train.batch_size=32", "--steps", "32", "--envs", "1", "--out", out,
                     "--no-progress"]) == 0
    folder = os.path.join(out, "imitation")
    data = np.load(os.path.join(folder, "dataset.npz"))
    b = data["labels"][:, -1]
    assert set(np.unique(b)) == {0.0, 1.0} and 0.05 < b.mean() < 0.6, b.mean()
    model = load_policy(os.path.join(folder, "model.zip"))
    assert isinstance(model.policy, HybridActorCriticPolicy)
    with open(os.path.join(folder, "vecnormalize.pkl"), "rb") as f:
        norm = pickle.load(f)
    with torch.no_grad():
        p = model.policy.act_probability(torch.as_tensor(norm.normalize_obs(data["observations"]))).numpy()
    assert np.mean(p[b == 1] > 0.5) > 0.6 and np.mean(p[b == 0] < 0.5) > 0.8, (np.mean(p[b == 1] > 0.5),
                                                                             np.mean(p[b == 0] < 0.5))

    # the window, at the steps of two episodes in a row (the second's schedule replaces the first's): b is 1
    # exactly within act_window_sec after each push start
    cfg = load_policy_task_config(os.path.join(folder, "model.zip"))
    env = make_env(dataclasses.replace(cfg.env, expert=True))
    act = expert_policy(env, 0.5)
    starts = []
    for seed in (3, 4):
        obs, _ = env.reset(seed=seed, options={"plan": "forward"})
        pe = env.unwrapped.current
        onsets = np.asarray(disturbance_onsets(pe.h.walking, pe.env.context, pe.t_end))
        assert onsets.size >= 1
        starts.append(onsets[0])
        seen = []
        for _ in range(400):
            t = pe.env.context.get_time()
            a = act(obs)
            seen.append((t, a[-1]))
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
        t, bs = np.array(seen).T
        inside = np.array([np.any((ti >= onsets - 1e-9) & (ti < onsets + 0.5)) for ti in t])
        np.testing.assert_array_equal(bs, inside.astype(float))
        assert inside.any() and not inside.all()
    assert starts[0] != starts[1]
    with pytest.raises(UsageError, match="act_window_sec"):
        expert_policy(env)
