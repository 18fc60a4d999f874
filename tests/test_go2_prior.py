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
