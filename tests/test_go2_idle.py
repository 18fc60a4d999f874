"""The QRC 2024 Go2 paper's idle-period trick (Sec. 5.1.4): before some episodes a trained stationary policy moves
the robot, then the policy in training starts from the state it leaves (``env.idle_policy``, ``IdleSwitch``, a
gated ``PolicyAction``)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from leglab.errors import UsageError
from leglab.systems.autonomy.policy_action import PolicyAction
from leglab.systems.quadruped.idle_switch import IdleSwitch
from leglab.training.tasks.go2 import Go2EnvConfig, make_env

STATIONARY = "training/policies/go2/stationary/model.zip"
"""The shipped stationary policy (prior none)."""


def _config(**changes) -> Go2EnvConfig:
    config = Go2EnvConfig(**{"episode_time_sec": 1.0, "idle_probability": 1.0, "idle_max_sec": 1.0,
                             "idle_policy": STATIONARY, **changes})
    config.locomotion.plant.time_step = 0.01
    return config


def test_idle_switch_passes_the_policy_targets_unless_active():
    builder = DiagramBuilder()
    switch = builder.AddSystem(IdleSwitch(2))
    policy = builder.AddSystem(ConstantVectorSource([1.0, 2.0]))
    idle = builder.AddSystem(ConstantVectorSource([3.0, 4.0]))
    builder.Connect(policy.get_output_port(), switch.get_policy_targets_input_port())
    builder.Connect(idle.get_output_port(), switch.get_idle_targets_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    sc = switch.GetMyMutableContextFromRoot(context)
    np.testing.assert_array_equal(switch.get_joint_targets_output_port().Eval(sc), [1.0, 2.0])
    switch.set_active(sc, True)
    np.testing.assert_array_equal(switch.get_joint_targets_output_port().Eval(sc), [3.0, 4.0])
    assert switch.get_idle_active_output_port().Eval(sc)[0] == 1.0
    context.SetTimeStateAndParametersFrom(diagram.CreateDefaultContext())  # a reset ends the idle period
    np.testing.assert_array_equal(switch.get_joint_targets_output_port().Eval(sc), [1.0, 2.0])


@pytest.mark.parametrize("enabled", [0.0, 1.0])
def test_gated_policy_action_calls_the_policy_only_when_enabled(enabled):
    calls = []

    def policy(obs):
        calls.append(obs.copy())
        return np.full(2, 0.5)

    builder = DiagramBuilder()
    action = builder.AddSystem(PolicyAction(policy, observation_size=3, action_size=2, period_sec=0.02, gated=True))
    obs = builder.AddSystem(ConstantVectorSource(np.ones(3)))
    gate = builder.AddSystem(ConstantVectorSource([enabled]))
    builder.Connect(obs.get_output_port(), action.get_observation_input_port())
    builder.Connect(gate.get_output_port(), action.get_enabled_input_port())
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.1)
    held = action.get_action_output_port().Eval(action.GetMyContextFromRoot(simulator.get_context()))
    assert (len(calls) > 0) == bool(enabled)
    np.testing.assert_array_equal(held, np.full(2, 0.5 * enabled))


@pytest.fixture(scope="module")
def idle_env():
    return make_env(_config(pushes_per_episode=2, episode_time_sec=3.0))


def test_the_stationary_policy_moves_the_robot_before_the_episode_and_hands_it_over(idle_env):
    env, h = idle_env, idle_env.handles
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        idle_sec = env.context.get_time()
        assert 0.0 < idle_sec <= 1.0 + 1e-9
        switch = h.idle_switch.GetMyContextFromRoot(env.context)
        assert not h.idle_switch.is_active(switch)  # the policy in training has the robot now
        # the stationary policy acted (it was called: its held action is not the zero it started from) and left
        # the robot upright (the zero action trots the prior with the episode's command and can tip it over)
        held = h.idle_action.get_action_output_port().Eval(h.idle_action.GetMyContextFromRoot(env.context))
        assert np.abs(held).max() > 0.05
        assert np.degrees(h.diagram.GetOutputPort("tilt").Eval(env.context)[0]) < 20.0
        # what the policy in training observes starts afresh: its EMAs equal s_t
        single = h.observation.single_size
        np.testing.assert_allclose(obs[single:2 * single], obs[:single], atol=1e-6)
        # the episode's pushes come after the idle period (they are drawn from 1 s of the episode on)
        pushes = h.pushes.pushes(h.pushes.GetMyContextFromRoot(env.context))
        assert pushes and min(p.start_sec for p in pushes) >= 1.0 + idle_sec - 1e-9
        # and the episode is as long as without it
        steps, done = 0, False
        while not done:
            _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
            steps, done = steps + 1, term or trunc
        assert info["reason"] != "time_limit" or steps == 150


def test_idle_policy_must_be_a_stationary_policy_without_the_prior():
    with pytest.raises(UsageError, match=r"env.idle_policy='nowhere.zip': no such file"):
        make_env(_config(idle_policy="nowhere.zip"))
    with pytest.raises(UsageError, match=r"env.idle_policy=.*prior recovery; needs a stationary policy with prior none"):
        make_env(_config(idle_policy="training/policies/go2/stationary_recovery/model.zip"))
