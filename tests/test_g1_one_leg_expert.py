"""The one-leg QP acting through the agent's velocity commands balances on one leg; the DAgger experiment runs."""

from __future__ import annotations

import csv
import os

import numpy as np
import pytest

from leglab.errors import UsageError
from leglab.examples import g1_one_leg_dagger
from leglab.models.g1 import actuated_position_indices
from leglab.training.tasks.g1_one_leg import G1OneLegTaskEnvConfig, make_env
from leglab.training.tasks.g1_one_leg_expert import QpVelocityExpert


def _expert_episode(config: G1OneLegTaskEnvConfig, seed: int = 0):
    env = make_env(config)
    expert = QpVelocityExpert(env, config)
    env.reset(seed=seed)
    expert.reset()
    actions = []
    while True:
        a = expert.action()
        actions.append(a)
        _, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            return env, info, np.array(actions), terminated


def test_qp_expert_lifts_the_foot_and_balances_through_velocity_commands():
    config = G1OneLegTaskEnvConfig(episode_time_sec=5.0)  # the schedule lifts the foot at 2.3-3.3 s
    env, info, actions, terminated = _expert_episode(config)
    f = info["features"]
    assert not terminated and info["reason"] == "time_limit"
    assert 0.035 <= f["lift_foot_height"] <= 0.06, f  # the thesis's 5 +- 1 cm (4.3-4.4 cm measured)
    assert f["lift_contacts"] == 0 and f["support_contacts"] == 4
    assert f["com_in_support"] == 1.0
    assert actions.shape == (250, len(env.handles.action_joints))
    assert np.abs(actions).max() < 1.0  # within the 10 % cap throughout: the expert's action is an agent's action
    assert np.abs(actions).max() > 0.05


def test_zero_actions_from_the_same_start_never_lift_the_foot():
    """Against the test above: standing still (the env's zero action) does not do the task by itself."""
    env = make_env(G1OneLegTaskEnvConfig(episode_time_sec=5.0))
    env.reset(seed=0)
    for _ in range(250):
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert info["features"]["lift_foot_height"] < 0.01


def test_expert_refuses_the_residual_env():
    config = G1OneLegTaskEnvConfig(episode_time_sec=0.1)
    env = make_env(config)
    config.residual.enabled = True
    with pytest.raises(ValueError, match="residual.enabled"):
        QpVelocityExpert(env, config)


def test_dagger_experiment_writes_its_rounds_and_policy(tmp_path):
    out = str(tmp_path / "dagger")
    config = g1_one_leg_dagger.DaggerConfig(out=out, expert_episodes=1, episode_sec=0.4, betas=(0.5, 0.0),
                                            episodes_per_round=1, epochs=3, eval_episodes=1, eval_sec=0.2)
    summary = g1_one_leg_dagger.run(config, log=lambda *_: None)
    with open(os.path.join(out, "rounds.csv")) as f:
        rows = list(csv.DictReader(f))
    assert [r["round"] for r in rows] == ["0", "1", "2"]
    assert [float(r["beta"]) for r in rows] == [1.0, 0.5, 0.0]
    assert [int(r["samples"]) for r in rows] == [20, 40, 60]  # aggregated: 20 agent steps per 0.4 s episode
    assert os.path.isfile(os.path.join(out, "policy.pt"))
    assert summary["episodes"] == 1 and summary["mean_sec"] == pytest.approx(0.2)


def test_the_expert_action_moves_the_pd_targets_to_the_qps_within_one_step():
    config = G1OneLegTaskEnvConfig(episode_time_sec=1.0)
    env = make_env(config)
    expert = QpVelocityExpert(env, config)
    env.reset(seed=0)
    expert.reset()
    for _ in range(30):  # into the CoM shift
        env.step(expert.action())
    plant, command = env.handles.plant, env.handles.command
    iq = actuated_position_indices(plant)[expert.action_actuators]
    q_start = np.array(env.handles.diagram.GetOutputPort("plant_state").Eval(env.simulator.get_context()))[iq]
    offsets = expert.pd_target_offsets()
    a = expert.velocity_action(offsets)
    assert 0.0 < np.abs(a).max() < 1.0  # inside the cap: the targets reach q* = q + offsets within the step
    env.step(a)
    q_d = command.targets(command.GetMyContextFromRoot(env.simulator.get_context()))[expert.action_actuators]
    np.testing.assert_allclose(q_d, q_start + offsets, atol=1e-9)


def test_dagger_options_add_the_clock_and_base_state_inputs_and_target_outputs(tmp_path):
    config = g1_one_leg_dagger.DaggerConfig(out=str(tmp_path / "d"), expert_episodes=1, episode_sec=0.2, betas=(0.0,),
                                            episodes_per_round=1, epochs=2, eval_episodes=0, output="target",
                                            clock=True, base_state=True)
    rollouts = g1_one_leg_dagger.Rollouts(config)
    obs, _ = rollouts.env.reset(seed=0)
    rollouts.expert.reset()
    x = rollouts.learner_input(obs)
    n_obs, n_act = len(obs), len(rollouts.expert.action_actuators)
    assert len(x) == rollouts.input_size == n_obs + n_act + 1 + 6
    assert x[n_obs + n_act] == 0.0  # the clock at t = 0
    np.testing.assert_allclose(x[-6:-3], [0.0, 0.0, -1.0], atol=0.02)  # standing: gravity along -z of the pelvis
    g1_one_leg_dagger.run(config, log=lambda *_: None)
    with open(os.path.join(config.out, "rounds.csv")) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 and float(rows[1]["rms_gap"]) >= 0.0
    with pytest.raises(UsageError, match="--output"):
        g1_one_leg_dagger.DaggerConfig(output="torque").validate()


def test_learner_fit_reduces_its_loss():
    config = g1_one_leg_dagger.DaggerConfig(epochs=1)
    rng = np.random.default_rng(0)
    x = rng.standard_normal((512, 6))
    y = np.tanh(x[:, :2] @ np.array([[0.5, -0.2], [0.1, 0.3]]))
    learner = g1_one_leg_dagger.Learner(6, 2, config)
    first = learner.fit(x, y, 1, 64, rng)
    later = learner.fit(x, y, 30, 64, rng)
    assert later < 0.2 * first
    assert np.abs(learner.act(x[0]) - y[0]).max() < 0.1


def test_bad_dagger_settings_are_named():
    with pytest.raises(UsageError, match="--betas"):
        g1_one_leg_dagger.DaggerConfig(betas=(0.5, 1.5)).validate()
    with pytest.raises(UsageError, match="--velocity-fraction"):
        g1_one_leg_dagger.DaggerConfig(velocity_fraction=0.0).validate()
