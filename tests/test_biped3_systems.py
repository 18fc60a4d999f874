"""StateNoise, visual pose, Meshcat recording, PD tuning objective."""

from __future__ import annotations

import os

import numpy as np
import pytest

from leglab.diagrams.biped3 import Biped3Config, make_biped3, simulate_walk
from leglab.systems.biped3.state_noise import StateNoise


def test_state_noise_is_held_and_reproducible():
    from pydrake.systems.analysis import Simulator

    sigma = [0.1, 0.0, 0.0, 1.0, 0.0, 0.0]
    noise = StateNoise(sigma, period_sec=0.01, seed=5)
    context = noise.CreateDefaultContext()
    noise.get_state_input_port().FixValue(context, np.zeros(6))
    sim = Simulator(noise, context)
    values = []
    for k in range(200):
        sim.AdvanceTo(0.01 * k + 0.005)
        values.append(noise.get_noisy_state_output_port().Eval(context).copy())
    values = np.array(values)
    assert np.all(values[:, [1, 2, 4, 5]] == 0.0)
    assert np.std(values[:, 0]) == pytest.approx(0.1, rel=0.25)
    assert np.std(values[:, 3]) == pytest.approx(1.0, rel=0.25)
    np.testing.assert_allclose(values[7], noise.sample(7))  # sample k is a pure function of (seed, k)
    assert not np.allclose(StateNoise(sigma, seed=6).sample(7), noise.sample(7))


def test_noise_in_the_loop_changes_the_walk_but_small_noise_is_tolerated():
    base = simulate_walk(make_biped3(Biped3Config()), 12)
    noisy = simulate_walk(make_biped3(Biped3Config(noise_sigma=[0.005, 0, 0, 0, 0, 0], seed=1)), 12)
    assert base.success and noisy.success
    assert not np.allclose(base.impacts[:, 0], noisy.impacts[:, 0])


def test_meshcat_recording_html(tmp_path):
    from leglab.diagrams.recording import make_meshcat, save_recording

    meshcat = make_meshcat()
    handles = make_biped3(Biped3Config(), meshcat=meshcat)
    result = simulate_walk(handles, 2, meshcat_record=True)
    assert result.success
    path = save_recording(meshcat, handles.visualizer, os.path.join(tmp_path, "walk.html"))
    text = open(path).read()
    assert len(text) > 1_000_000 and "<html" in text.lower()


def test_visual_pose_keeps_leg_identity():
    from pydrake.geometry import SceneGraph

    from leglab.models.biped3 import Biped3Params
    from leglab.systems.biped3.visual_pose import Biped3VisualPose, make_biped3_visual_plant

    p = Biped3Params()
    plant, index = make_biped3_visual_plant(p, SceneGraph())
    pose = Biped3VisualPose(p, index)
    context = pose.CreateDefaultContext()
    q = [0.2, -0.2, 0.1]
    pose.get_hybrid_state_input_port().FixValue(context, [*q, 0, 0, 0, 1.0, 0.0])
    even = pose.get_positions_output_port().Eval(context).copy()
    pose.get_hybrid_state_input_port().FixValue(context, [*q, 0, 0, 0, 1.0, 1.0])
    odd = pose.get_positions_output_port().Eval(context).copy()
    assert even[index["leg_a"]] == pytest.approx(q[0] - q[2]) and odd[index["leg_a"]] == pytest.approx(q[1] - q[2])
    assert even[index["x"]] == pytest.approx(1.0 + p.l1 * np.sin(q[0]))
    # plant hip/foot positions agree with the model kinematics
    pc = plant.CreateDefaultContext()
    plant.SetPositions(pc, even)
    foot = plant.GetBodyByName("leg_b").body_frame().CalcPoseInWorld(pc).multiply([0, 0, -p.l2])
    from leglab.models.biped3 import swing_foot_position

    np.testing.assert_allclose(foot[[0, 2]], [1.0, 0.0] + swing_foot_position(q, p), atol=1e-12)


def test_tuning_objective():
    from leglab.examples.biped3_tuning import evaluate_params

    c = Biped3Config()
    good, summary = evaluate_params([c.pd.alpha, c.pd.step_angle, c.pd.k1p, c.pd.k2p, c.pd.k2d, 1.23], c, 0.8,
                                    n_steps=12, settle=4)
    assert summary is not None and abs(summary.mean_velocity - 0.8) < 0.1
    bad, none = evaluate_params([0.6, 0.45, 20.0, 20.0, 1.0, 0.5], c, 0.8, n_steps=12)
    assert none is None and bad > 10 > good


def test_bisect_survival_brackets_the_threshold():
    from leglab.examples.biped3_report import bisect_survival

    ok, bad = bisect_survival(lambda x: x <= 37.3, 0.0, 100.0, 10)
    assert ok <= 37.3 < bad and bad - ok < 0.1
    assert bisect_survival(lambda x: True, 0.0, 5.0, 3) == (5.0, float("inf"))


def test_impact_loss_figure(tmp_path):
    from leglab.examples.biped3_report import impact_loss_figure

    path = impact_loss_figure(Biped3Config(), str(tmp_path / "loss.png"))
    assert os.path.getsize(path) > 5_000


def test_a_nan_state_ends_the_walk_as_a_sim_failure_not_a_hang():
    """Past validation (here: a NaN initial velocity), the error-controlled integrator must not spin forever."""
    handles = make_biped3(Biped3Config())
    result = simulate_walk(handles, 5, dq0=[float("nan"), 0.0, 0.0])
    assert result.reason.startswith("sim_failure") and "non-finite" in result.reason


def test_one_bisection_for_every_push_table():
    from leglab.examples.bisection import largest_passing

    r = largest_passing(lambda m: (m <= 37.3, "ok" if m <= 37.3 else "fall"), 100.0, 10)
    assert 37.3 - 100 / 2**10 <= r.passed <= 37.3 < r.failed <= r.passed + 100 / 2**9 and r.failure == "fall"
    assert largest_passing(lambda m: (True, "ok"), 50.0, 4).passed == 50.0  # the bound itself passes
    never = largest_passing(lambda m: (True, "ok"), 50.0, 4, probe_high=False)
    assert never.failed is None and never.passed == 50.0 * (1 - 2**-4) and len(never.probes) == 4
    weak = largest_passing(lambda m: (False, "fall"), 50.0, 4, probe_low=True)
    assert weak.passed is None and weak.failed == 0.0 and len(weak.probes) == 1
