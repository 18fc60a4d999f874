"""Virtual-constraint PD controller and the hybrid walk."""

from __future__ import annotations

import math

import numpy as np
import pytest

from leglab.diagrams.biped3 import Biped3Config, StepPush, make_biped3, simulate_walk
from leglab.errors import UsageError
from leglab.systems.biped3.pd_controller import (VirtualConstraintPD, VirtualConstraintPDConfig,
                                                 virtual_constraint_outputs, virtual_constraint_torques)


def test_pd_torques_signs_and_saturation():
    c = VirtualConstraintPDConfig()
    a = c.step_angle
    # on the constraints (torso at alpha, swing mirrored at the end of the step): zero torque
    x = [a, -a, c.alpha, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(virtual_constraint_outputs(x, c), 0.0, atol=1e-12)
    np.testing.assert_allclose(virtual_constraint_torques(x, c), 0.0, atol=1e-12)
    # torso leaning too far forward: the torso torque -(u1 + u2) pushes it back
    u1, u2 = virtual_constraint_torques([a, -a, c.alpha + 0.05, 0, 0, 0], c)
    assert -(u1 + u2) < 0
    # swing leg behind its target (q2 too large): u2 < 0 pulls it forward
    u1, u2 = virtual_constraint_torques([a, -a + 0.05, c.alpha, 0, 0, 0], c)
    assert u2 < 0
    # saturation
    u = virtual_constraint_torques([a, -a, c.alpha + 2.0, 0, 0, 0], c)
    assert max(abs(v) for v in u) == pytest.approx(c.torque_limit)


def test_pd_system_matches_function():
    c = VirtualConstraintPDConfig()
    system = VirtualConstraintPD(c)
    context = system.CreateDefaultContext()
    x = np.array([0.1, -0.2, 0.3, 1.0, -0.5, 0.2])
    system.get_state_input_port().FixValue(context, x)
    np.testing.assert_allclose(system.get_u_output_port().Eval(context), virtual_constraint_torques(x, c))


def test_pd_config_validation():
    with pytest.raises(UsageError, match="step_angle"):
        VirtualConstraintPD(VirtualConstraintPDConfig(step_angle=0.0))


def test_pd_walks_and_heel_strikes_are_on_the_ground():
    handles = make_biped3(Biped3Config())
    result = simulate_walk(handles, 15)
    assert result.success and result.steps == 15
    imp = result.impacts
    # step lengths near 2 l sin(a) and positive forward progress
    a = handles.config.pd.step_angle
    assert np.all(np.abs(imp[:, 4] - 2 * 0.5 * math.sin(a)) < 0.03)
    assert np.all(np.diff(imp[:, 5]) > 0)
    # post-impact states sit on the limit cycle from the default initial state
    assert np.max(np.abs(imp[-1, 6:] - imp[-2, 6:])) < 1e-3
    # kinetic energy is lost at each impact (plastic)
    assert np.all(imp[:, 3] > 0.05) and np.all(imp[:, 3] < 0.6)


def test_push_too_strong_makes_it_fall():
    handles = make_biped3(Biped3Config())
    assert simulate_walk(handles, 14, push=StepPush(20.0, at_step=4)).success
    fell = simulate_walk(handles, 14, push=StepPush(400.0, at_step=4))
    assert not fell.success and fell.reason.startswith("fall")
    assert fell.steps >= 4


def test_agent_controller_needs_policy():
    with pytest.raises(UsageError, match="policy"):
        make_biped3(Biped3Config(), controller="agent")


@pytest.mark.slow
def test_pd_walks_1000_steps():
    config = Biped3Config()
    config.sim.accuracy = 1e-3  # own copy: ~2x faster than 1e-4, still on the limit cycle
    config.sim.log_period_sec = 0.0
    handles = make_biped3(config, log=False)
    result = simulate_walk(handles, 1000)
    assert result.success, result.reason
    imp = result.impacts
    assert np.max(np.abs(imp[-1, 6:] - imp[-500, 6:])) < 1e-3
    assert 0.6 < (imp[-1, 5] - imp[-101, 5]) / (imp[-1, 0] - imp[-101, 0]) < 1.0


def test_cli_run_biped3(capsys, tmp_path):
    from leglab.cli import main

    assert main(["run", "biped3", "--steps", "3", "--plots", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "3 steps, steps" in out and "mean velocity" in out
    assert (tmp_path / "gait.png").stat().st_size > 10_000
    assert main(["run", "biped3", "--steps", "3", "--set", "pd.step_angle=5"]) == 2
