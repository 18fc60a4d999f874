"""The course diagram's ``stationary_policy`` slot: a (tiny, untrained) stationary policy of the Go2 env's spaces
runs in the stationary slot and drives the recovery's STAND phase; a missing policy file is a one-line error."""

from __future__ import annotations

import dataclasses
import os

import gymnasium as gym
import numpy as np
import pytest
import torch
from pydrake.systems.analysis import Simulator
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from leglab.config import dump_config, load_config
from leglab.diagrams.go2_course import Go2CourseConfig, make_go2_course
from leglab.errors import UsageError
from leglab.examples.go2 import Go2TaskConfig, make_ppo
from leglab.examples.go2_course import STATIONARY_POLICY, Go2CourseRunConfig, build, load_stationary_policy
from leglab.models.course import CourseConfig
from leglab.systems.autonomy.recovery_sequence import STAND
from leglab.training.tasks.go2 import actor_observation_size, make_env

OBSERVATION_SIZE = 190
"""The stationary env's observation: actor 4 x 45, base velocity (3), privileged (7)."""


class _Spaces(gym.Env):
    """Only the stationary env's spaces (PPO and VecNormalize need an env to build)."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (OBSERVATION_SIZE,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (12,), np.float32)

    def reset(self, *, seed=None, options=None):
        return np.zeros(OBSERVATION_SIZE, np.float32), {}

    def step(self, action):
        return np.zeros(OBSERVATION_SIZE, np.float32), 0.0, False, False, {}


def _stationary_config(*sets: str) -> Go2TaskConfig:
    """``leglab train go2 --policy stationary --prior none`` with ``sets`` on top."""
    return load_config(Go2TaskConfig, sets=["env.policy=stationary", "env.locomotion.prior=none",
                                            "env.locomotion.action_scale=0.5", *sets])


def _save_policy(folder) -> str:
    """An untrained PPO of ``leglab train go2 --policy stationary --prior none`` (small nets), its VecNormalize with
    non-trivial statistics and its config.yaml in ``folder``; returns the zip's path."""
    torch.set_num_threads(1)
    config = _stationary_config("env.locomotion.ema_alphas=[0.3, 0.6, 0.9]", "train.net_arch=[16]",
                                "policy.critic_arch=[16]", "policy.log_std_init=0.0")
    assert actor_observation_size(config.env) + 3 + 7 == OBSERVATION_SIZE
    venv = VecNormalize(DummyVecEnv([_Spaces]))
    rng = np.random.default_rng(0)
    venv.obs_rms.mean = rng.normal(0.0, 0.3, OBSERVATION_SIZE)
    venv.obs_rms.var = rng.uniform(0.2, 2.0, OBSERVATION_SIZE)
    model = make_ppo(config, venv, None)
    with torch.no_grad():  # actions well away from zero (SB3 initializes the action layer with gain 0.01)
        model.policy.action_net.weight.mul_(20.0)
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, "model.zip")
    model.save(path)
    venv.save(os.path.join(folder, "vecnormalize.pkl"))
    dump_config(config, os.path.join(folder, "config.yaml"))
    return path


def test_the_stationary_policy_drives_the_stationary_slot_and_the_recovery_stand(tmp_path):
    stationary = load_stationary_policy(_save_policy(str(tmp_path)))
    assert (stationary.action_scale, stationary.ema_alphas) == (0.5, [0.3, 0.6, 0.9])
    seen = []  # the observations the PolicyAction gave the policy

    def act(observation):
        seen.append(np.array(observation))
        return stationary.act(observation)

    flat = CourseConfig(sections=[], waypoints_m=[[0.0, 0.0], [20.0, 0.0]], goal_x_m=20.0, corridor_width_m=0)
    h = make_go2_course(Go2CourseConfig(slots=["stationary_policy", "prior", "prior"]), course=flat,
                        stationary_policy=dataclasses.replace(stationary, act=act))
    assert h.stationary_observation.alphas.tolist() == [0.3, 0.6, 0.9]
    sim = Simulator(h.diagram)
    context = sim.get_context()
    recovery = h.recovery.GetMyMutableContextFromRoot(context)
    recovery.SetDiscreteState(0, [STAND, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0])  # after a RISE: the stationary policy stands
    h.initialize(context)
    sim.Initialize()
    policy, selector, nominal = h.stationary_action, h.selector, h.go2.q_nominal_joints
    for t in (0.205, 0.605):  # agent steps while STAND holds (upright for less than upright_hold_sec)
        sim.AdvanceTo(t)
        assert len(seen) == round(t / 0.02) + 1 and seen[-1].shape == (OBSERVATION_SIZE,)
        assert h.output(context, "recovery_mode")[0] == STAND
        action = policy.get_action_output_port().Eval(policy.GetMyContextFromRoot(context))
        np.testing.assert_allclose(action, np.clip(stationary.act(seen[-1]), -1.0, 1.0), atol=1e-6)
        assert np.max(np.abs(action)) > 0.05  # not a zero action
        targets = selector.get_joint_targets_output_port().Eval(selector.GetMyContextFromRoot(context))
        np.testing.assert_allclose(targets, nominal + 0.5 * action, atol=1e-9)
        # the actor part is the env's: joint angles about the nominal pose, zero command (stationary env)
        q = h.output(context, "plant_state")[h.go2.q_indices]
        assert np.all(np.abs(seen[-1][:12] - (q - nominal)) < 0.1) and np.all(seen[-1][30:33] == 0.0)
    sim.AdvanceTo(3.0)
    assert np.all(np.isfinite(h.output(context, "plant_state")))


def test_the_slot_observes_as_the_stationary_env(tmp_path):
    """From the env's state after a few steps of a fallen start: the same s_t (up to the previous action) and base
    velocity; at the env's reset (EMAs from the state, previous action zero) the same whole observation."""
    env = make_env(_stationary_config("env.randomization.enabled=false").env)  # privileged inputs at nominal
    stationary = load_stationary_policy(_save_policy(str(tmp_path)))
    h = make_go2_course(Go2CourseConfig(slots=["stationary_policy", "prior", "prior"]), stationary_policy=stationary,
                        course=CourseConfig(sections=[], waypoints_m=[[0.0, 0.0], [1.0, 0.0]], goal_x_m=1.0,
                                            corridor_width_m=0))
    context = h.diagram.CreateDefaultContext()
    mux = h.diagram.GetSubsystemByName("stationary_observation_mux")
    rng = np.random.default_rng(1)
    obs, _ = env.reset(seed=3)
    for steps in (0, 5):
        for _ in range(steps):
            obs, *_ = env.step(rng.uniform(-1.0, 1.0, 12).astype(np.float32))
        x = env.handles.plant.GetPositionsAndVelocities(env.handles.plant_context(env.context))
        h.plant.SetPositionsAndVelocities(h.plant_context(context), x)
        h.initialize(context)
        ours = mux.get_output_port().Eval(mux.GetMyContextFromRoot(context))
        same = np.r_[0:33, 180:190] if steps else np.arange(OBSERVATION_SIZE)
        np.testing.assert_allclose(ours[same], obs[same], atol=1e-5)


def test_a_missing_stationary_policy_file_is_a_one_line_error(tmp_path):
    with pytest.raises(UsageError) as missing_zip:
        load_stationary_policy(str(tmp_path / "stationary" / "model.zip"))
    path = _save_policy(str(tmp_path / "stationary"))
    os.remove(tmp_path / "stationary" / "vecnormalize.pkl")
    with pytest.raises(UsageError) as missing_norm:
        load_stationary_policy(path)
    assert "model.zip" in str(missing_zip.value) and "vecnormalize.pkl" in str(missing_norm.value)
    assert "\n" not in str(missing_zip.value) + str(missing_norm.value)
    config = Go2CourseRunConfig(stationary_policy_file=str(tmp_path / "none" / "model.zip"))
    config.autonomy.slots = ["stationary_policy", "prior", "prior"]
    with pytest.raises(UsageError, match="stationary_policy_file"):
        build(config)
    assert STATIONARY_POLICY == os.path.join("training", "policies", "go2", "stationary", "model.zip")
