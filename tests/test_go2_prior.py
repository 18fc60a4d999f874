"""The trotting prior alone (zero residual, no randomization) walks the Go2 on flat ground at moderate commands,
at the 5 ms and the 10 ms plant step."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from leglab.diagrams.go2 import Go2LocomotionConfig, make_go2_locomotion
from leglab.models.go2 import Go2PlantConfig
from leglab.systems.quadruped.observation import rotation_wb
from leglab.systems.quadruped.trotting_generator import TrottingGenerator, TrottingGeneratorConfig


def _walk(command, time_step: float, seconds: float = 4.0):
    h = make_go2_locomotion(Go2LocomotionConfig(plant=Go2PlantConfig(time_step=time_step)))
    simulator = Simulator(h.diagram)
    context = simulator.get_mutable_context()
    h.diagram.GetInputPort("action").FixValue(context, np.zeros(13))
    h.set_command(context, command)
    h.latency.set_delay(h.latency.GetMyMutableContextFromRoot(context), 0.025)
    pc = h.plant_context(context)
    velocities, max_tilt = [], 0.0
    for k in range(int(seconds / 0.02)):
        simulator.AdvanceTo((k + 1) * 0.02)
        x = h.plant.GetPositionsAndVelocities(pc)
        R = rotation_wb(x[0:4])
        if k * 0.02 >= 1.0:
            velocities.append(np.r_[(R.T @ x[22:25])[:2], (R.T @ x[19:22])[2]])
        max_tilt = max(max_tilt, float(h.diagram.GetOutputPort("tilt").Eval(context)[0]))
    fallen = h.diagram.GetOutputPort("fallen").Eval(context)[0]
    return np.mean(velocities, axis=0), max_tilt, fallen


@pytest.mark.slow
@pytest.mark.parametrize("time_step", [0.005, 0.01])
@pytest.mark.parametrize("command, axis, at_least", [
    ([0.5, 0.0, 0.0], 0, 0.15),   # forward, m/s (measured 0.20-0.21)
    ([0.0, 0.2, 0.0], 1, 0.10),   # sideways, m/s (measured 0.17)
    ([0.0, 0.0, 0.5], 2, 0.15),   # turning, rad/s (measured 0.26)
])
def test_prior_walks_moderate_commands(time_step, command, axis, at_least):
    mean, max_tilt, fallen = _walk(command, time_step)
    assert fallen == 0.0 and max_tilt < np.deg2rad(20)
    assert mean[axis] > at_least  # moves the commanded way (the prior under-tracks; the residual is for that)


def test_trotting_generator_diagonal_pairs_and_swing_height():
    tg = TrottingGenerator(TrottingGeneratorConfig(), period_sec=0.005)
    feet, stance = tg.foot_targets(0.5 * np.pi, [0.0, 0.0, 0.0], 2.5)
    assert stance == [False, True, True, False]  # FL and RR swing together, FR and RL stand
    apex = TrottingGeneratorConfig().swing_height_m
    assert feet[0][2] - feet[1][2] == pytest.approx(apex, abs=1e-9)  # mid-swing apex above the stance foot
    feet_fwd, _ = tg.foot_targets(0.0, [0.5, 0.0, 0.0], 2.5)
    feet_0, _ = tg.foot_targets(0.0, [0.0, 0.0, 0.0], 2.5)
    assert feet_fwd[0][0] < feet_0[0][0]  # lift-off behind the nominal foot when walking forward


def _followed_commands(config: TrottingGeneratorConfig, command, seconds: float, period: float = 0.01):
    """The generator's followed command after each update (the system alone, inputs fixed)."""
    tg = TrottingGenerator(config, period_sec=period)
    context = tg.CreateDefaultContext()
    tg.get_command_input_port().FixValue(context, np.asarray(command, float))
    tg.get_frequency_offset_input_port().FixValue(context, [0.0])
    tg.get_base_velocity_input_port().FixValue(context, np.zeros(3))
    simulator = Simulator(tg, context)
    out = []
    for k in range(int(round(seconds / period))):
        simulator.AdvanceTo((k + 1) * period)
        out.append(tg.followed_command(context))
    return tg, context, np.array(out)


def test_command_rate_limit_ramps_the_followed_command():
    config = TrottingGeneratorConfig(max_command_rate=[1.0, 0.5, 0.0])  # wz: not limited
    tg, context, followed = _followed_commands(config, [0.8, -0.4, 0.6], 1.2)
    # one update per 0.01 s: vx reaches 0.8 m/s after 0.8 s at 1 m/s^2, vy -0.4 m/s after 0.8 s at 0.5 m/s^2
    assert followed[0] == pytest.approx([0.01, -0.005, 0.6])
    assert followed[39][0] == pytest.approx(0.40) and followed[39][1] == pytest.approx(-0.20)
    assert followed[-1] == pytest.approx([0.8, -0.4, 0.6])
    assert np.all(np.diff(followed[:, 0]) <= 0.01 + 1e-12)  # never faster than the limit
    # the held targets follow the limited command, not the input
    unlimited = TrottingGenerator(TrottingGeneratorConfig(), period_sec=0.01)
    q_ramp = tg._targets_at(0.3, followed[10], 2.5, None)
    assert not np.allclose(q_ramp, unlimited._targets_at(0.3, [0.8, -0.4, 0.6], 2.5, None))
    tg.set_followed_command(context)  # back to rest (a reset, or the end of an idle period)
    assert tg.followed_command(context) == pytest.approx(np.zeros(3))


def test_no_rate_limit_follows_the_input():
    tg, context, followed = _followed_commands(TrottingGeneratorConfig(), [0.8, -0.4, 0.6], 0.05)
    assert followed == pytest.approx(np.tile([0.8, -0.4, 0.6], (5, 1)))


def test_command_rate_limit_config_errors():
    from leglab.config import validate_config
    from leglab.errors import ConfigError
    with pytest.raises(ConfigError, match=r"max_command_rate\[1\]=-1"):
        validate_config(TrottingGeneratorConfig(max_command_rate=[1.0, -1.0, 0.0]))
    with pytest.raises(ConfigError, match="needs 3 rates"):
        validate_config(TrottingGeneratorConfig(max_command_rate=[1.0, 1.0]))
