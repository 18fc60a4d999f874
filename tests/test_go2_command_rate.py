"""The Go2's command rate limit (``env.locomotion.max_command_rate``, a CommandRateLimiter after the command
schedule): what the prior, the policy and the reward follow sets off from rest at a bounded rate; the schedule's
command (what the evaluation measures against) is unchanged."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from leglab.config import validate_config
from leglab.diagrams.go2 import Go2LocomotionConfig
from leglab.errors import ConfigError
from leglab.systems.quadruped.command_rate_limiter import CommandRateLimiter
from leglab.training.tasks.go2 import Go2EnvConfig, make_env

STATIONARY = "training/policies/go2/stationary/model.zip"


def test_limiter_ramps_each_axis_at_its_rate_and_holds_the_command():
    limiter = CommandRateLimiter([1.0, 0.5, 2.0], period_sec=0.01)
    context = limiter.CreateDefaultContext()
    limiter.get_command_input_port().FixValue(context, [0.8, -0.4, 0.6])
    simulator = Simulator(limiter, context)
    out = []
    for k in range(120):
        simulator.AdvanceTo((k + 1) * 0.01)
        out.append(limiter.get_command_output_port().Eval(context).copy())
    out = np.array(out)
    # one update per 0.01 s: vx at 1 m/s^2 reaches 0.8 m/s after 0.8 s, vy at 0.5 m/s^2 -0.4 m/s after 0.8 s,
    # wz at 2 rad/s^2 0.6 rad/s after 0.3 s
    np.testing.assert_allclose(out[0], [0.01, -0.005, 0.02])
    np.testing.assert_allclose(out[39], [0.40, -0.20, 0.6])
    np.testing.assert_allclose(out[-1], [0.8, -0.4, 0.6])
    assert np.all(np.abs(np.diff(out, axis=0)) <= np.array([0.01, 0.005, 0.02]) + 1e-12)
    limiter.set_command(context)  # at rest again
    np.testing.assert_array_equal(limiter.get_command_output_port().Eval(context), np.zeros(3))


def test_limiter_rejects_bad_rates():
    with pytest.raises(ValueError, match=r"3 rates > 0 \(got \[1.0, 0.0, 1.0\]\)"):
        CommandRateLimiter([1.0, 0.0, 1.0], period_sec=0.01)
    with pytest.raises(ConfigError, match=r"max_command_rate\[1\]=-1"):
        validate_config(Go2LocomotionConfig(max_command_rate=[1.0, -1.0, 1.0]))
    with pytest.raises(ConfigError, match="needs 3 rates"):
        validate_config(Go2LocomotionConfig(max_command_rate=[1.0, 1.0]))
    with pytest.raises(ConfigError, match="all three rates > 0, or all 0"):
        validate_config(Go2LocomotionConfig(max_command_rate=[1.0, 0.0, 1.0]))


def _env(**changes):
    config = Go2EnvConfig(episode_time_sec=2.0, command_vx=[0.8, 0.8], command_vy=[-0.5, -0.5],
                          command_wz=[0.1, 0.1], zero_command_probability=0.0, **changes)
    config.locomotion.plant.time_step = 0.01
    config.locomotion.max_command_rate = [1.0, 1.0, 1.0]
    return make_env(config)


def _followed(env):
    h = env.handles
    return h.command_limiter.get_command_output_port().Eval(h.command_limiter.GetMyContextFromRoot(env.context))


@pytest.mark.parametrize("idle", [False, True])
def test_the_policy_and_the_prior_follow_the_limited_command_from_rest(idle):
    extra = dict(idle_probability=1.0, idle_max_sec=1.0, idle_policy=STATIONARY) if idle else {}
    env = _env(**extra)
    h = env.handles
    env.reset(seed=1)
    assert (env.context.get_time() > 0) == idle  # an idle period ran before the episode
    np.testing.assert_array_equal(_followed(env), np.zeros(3))  # from rest, after the idle period too
    command = h.get_command(env.context)  # the schedule's, unlimited
    np.testing.assert_allclose(command, [0.8, -0.5, 0.1])
    for _ in range(10):  # 0.2 s: at most 0.2 m/s (rad/s) towards the command on each axis
        env.step(np.zeros(env.action_space.shape, np.float32))
    followed = _followed(env)
    np.testing.assert_allclose(followed, [0.2, -0.2, 0.1], atol=0.01 + 1e-9)
    # the prior, the observation and the reward read the limited command
    tg = h.tg.get_command_input_port().Eval(h.tg.GetMyContextFromRoot(env.context))
    obs = h.observation.get_command_input_port().Eval(h.observation.GetMyContextFromRoot(env.context))
    reward = h.rewards.get_command_input_port().Eval(h.rewards.GetMyContextFromRoot(env.context))
    for seen in (tg, obs, reward):
        np.testing.assert_array_equal(seen, followed)
    np.testing.assert_array_equal(h.get_command(env.context), command)


def test_without_a_rate_limit_the_diagram_has_no_limiter():
    config = Go2EnvConfig(episode_time_sec=1.0)
    config.locomotion.plant.time_step = 0.01
    env = make_env(config)
    assert env.handles.command_limiter is None
    assert not env.handles.diagram.HasSubsystemNamed("command_rate_limiter")
