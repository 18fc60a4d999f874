"""leglab/HumanoidFootstep-v0 on the real G1 walking diagram: seeded resets, the slope as a re-tilted ground,
the energy residual (quiet in nominal walking, large under a push), and a PPO smoke run that saves and
resumes a checkpoint (slow)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from leglab import cli
from leglab.training import checkpoints
from leglab.examples.stats import wilson_interval
from leglab.systems.policies.footstep_observation import OBSERVATION_NAMES
from leglab.training.tasks.humanoid_footstep import make_env


def test_wilson_interval():
    lo, hi = wilson_interval(45, 50)
    assert 0.78 < lo < 0.79 and 0.95 < hi < 0.96  # textbook values for 45/50
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == pytest.approx(1.0)


@pytest.fixture(scope="module")
def spot_env():
    return make_env(plans=["spot"], random_forces=False, slope="none")


def test_seeded_reset_repeats_and_spaces(spot_env):
    env = spot_env
    assert env.observation_space.shape == (25,) and env.action_space.shape == (3,)
    o1, _ = env.reset(seed=7)
    a = np.array([0.3, -0.2, 0.1], np.float32)
    s1 = [env.step(a)[0] for _ in range(3)]
    o2, _ = env.reset(seed=7)
    s2 = [env.step(a)[0] for _ in range(3)]
    np.testing.assert_array_equal(o1, o2)
    # not bit-exact: IS-MPC and the inverse-dynamics QP keep warm-started OSQP solvers in the system objects
    np.testing.assert_allclose(np.array(s1), np.array(s2), atol=1e-4)
    # the action moved the next footstep (observation entries 17:19 vs the nominal 21:23)
    assert np.linalg.norm(s1[-1][17:19] - s1[-1][21:23]) > 0.01


@pytest.mark.slow
def test_energy_residual_quiet_then_large_under_a_push():
    """|r| in 2.5 s of nominal walking vs during a 40 N, 0.1 s forward push on the torso (then 0.3 s),
    sampled every control period."""
    from pydrake.multibody.math import SpatialForce
    from pydrake.multibody.plant import ExternallyAppliedSpatialForce

    env = make_env(plans=["spot"], random_forces=False, slope="none", action_repeat=1)
    env.reset(seed=0)
    pe = env.current
    zero = np.zeros(3, np.float32)
    quiet = []
    for _ in range(250):
        _, _, term, trunc, info = env.step(zero)
        assert not (term or trunc)
        quiet.append(abs(info["residual"]))
    plant = pe.h.walking.plant
    push = ExternallyAppliedSpatialForce()
    push.body_index = plant.GetBodyByName("torso_link").index()
    push.p_BoBq_B = np.zeros(3)
    push.F_Bq_W = SpatialForce(np.zeros(3), np.array([40.0, 0.0, 0.0]))
    forces = pe.h.walking.diagram.GetSubsystemByName("forces")
    ctx = forces.GetMyMutableContextFromRoot(pe.env.context)
    forces.get_spatial_forces_input_port(1).FixValue(ctx, [push])
    pushed = []
    for k in range(40):
        if k == 10:
            forces.get_spatial_forces_input_port(1).FixValue(ctx, [])
        _, _, term, trunc, info = env.step(zero)
        pushed.append(abs(info["residual"]))
        if term or trunc:
            break
    # the residual tracks the external power v.f / (m eta^2) through a 1/G = 0.05 s filter
    assert max(quiet) < 0.35 * max(pushed), (max(quiet), max(pushed))
    assert max(quiet) < env.config.energy_threshold < max(pushed)


def test_hybrid_and_gated_variants_build_and_gate(spot_env):
    env = make_env(plans=["spot"], random_forces=False, slope="none", policy_type="hybrid", learn_xi=True,
                   residual_gate=True, frame_stack=2)
    assert env.action_space.shape == (5,) and env.observation_space.shape == (50,)
    assert env.action_space.low[-1] == 0.0
    obs, _ = env.reset(seed=1)
    obs, *_ = env.step(np.array([1.0, 1.0, 0.0, 0.0, 1.0], np.float32))
    # no disturbance detected at rest: the residual gate blocks the displacement (newest frame: next = nominal)
    newest = obs[len(OBSERVATION_NAMES):]
    nxt, nom = OBSERVATION_NAMES.index("next_x"), OBSERVATION_NAMES.index("nom_x")
    np.testing.assert_allclose(newest[nxt:nxt + 2], newest[nom:nom + 2], atol=1e-9)


@pytest.mark.slow
def test_training_smoke_saves_and_resumes(tmp_path):
    from leglab.examples import humanoid_footstep as verb

    out = str(tmp_path / "run")
    common = ["train", "humanoid-footstep", "--set", "train.n_steps=32", "--set", "train.batch_size=32",
              "--checkpoint-every", "32", "--set", "env.plans=[spot]", "--envs", "1", "--out", out, "--no-progress",
              "--approach", "3"]
    assert cli.main(common + ["--steps", "64"]) == 0
    ckpt = checkpoints.latest(out)
    assert ckpt.timesteps == 64 and ckpt.file("vecnormalize.pkl") is not None
    assert cli.main(common + ["--steps", "128", "--resume"]) == 0
    assert checkpoints.latest(out).timesteps == 128
    model = verb.load_policy(os.path.join(out, "final.zip"))
    assert model.num_timesteps == 128


def test_slope_range_tilts_the_ground_per_episode_and_stands_on_it():
    """Each reset draws a slope, tilts the ground of the one reused Simulator to it and stands both soles
    flat on the tilted plane (normal along the ground normal, centre on the surface)."""
    from leglab.models.g1 import FOOT_BODIES, SOLE_CENTER_F
    from leglab.models.terrain import ground_pose, ground_pose_in_context

    env = make_env(plans=["spot"], random_forces=False, slope="range", slope_range_deg=[2.0, 4.0])
    plant = env.current.h.walking.plant
    slopes = []
    for seed in range(3):
        _, info = env.reset(seed=seed)
        sx, sy = np.deg2rad(info["slope_x_deg"]), np.deg2rad(info["slope_y_deg"])
        slopes.append((sx, sy))
        assert all(2.0 <= abs(np.rad2deg(v)) <= 4.0 for v in slopes[-1])
        pc = plant.GetMyContextFromRoot(env.drake_env.context)
        X_WG = ground_pose_in_context(plant, pc)
        assert X_WG.IsNearlyEqualTo(ground_pose(slope_x_rad=sx, slope_y_rad=sy), 1e-12)
        n = X_WG.rotation().matrix()[:, 2]
        for name in FOOT_BODIES:
            X_WF = plant.EvalBodyPoseInWorld(pc, plant.GetBodyByName(name))
            np.testing.assert_allclose(X_WF.rotation().matrix()[:, 2], n, atol=1e-6)
            assert abs(n @ (X_WF @ SOLE_CENTER_F)) < 1e-5  # on the plane through the origin
    assert len(set(slopes)) == 3


def test_constant_action_probe_rejects_bad_values(capsys):
    from leglab.cli import main

    assert main(["eval", "humanoid-footstep", "--constant-action", "0,0.5", "--episodes", "1"]) == 2
    assert "'0,0.5': 2 values; this env's action has 3" in capsys.readouterr().err
    assert main(["eval", "humanoid-footstep", "--constant-action", "0,1.5,0", "--episodes", "1"]) == 2
    assert "--constant-action[1]" in capsys.readouterr().err


@pytest.mark.slow
def test_constant_action_probe_displaces_the_plan_and_counts_early_failures(capsys):
    """A constant +y action moves the landed footsteps off the nominal plan; IS-MPC alone stays on it. The
    summary counts the failures that came before the first touchdown."""
    import re

    from leglab.cli import main

    assert main(["eval", "humanoid-footstep", "--constant-action", "0,0.3,0", "--episodes", "1", "--plan", "spot",
                 "--conditions", "forces", "--per-episode"]) == 0
    out = capsys.readouterr().out
    dist = {who: float(m) for who, m in re.findall(r"(IS-MPC|agent)\s.*plan distance ([0-9.]+) m", out)}
    assert dist["IS-MPC"] == 0.0 and dist["agent"] > 0.02, out
    assert out.count("before the first touchdown") == 2
    line = re.search(r"seed 1000 slope \(\+0\.00, \+0\.00\) deg  IS-MPC (\w+) t ([0-9.]+) s landed (\d+)", out)
    assert line and (line.group(1) != "plan_finished" or float(line.group(2)) > 6.0), out


def test_frame_stacking_is_gymnasiums_wrapper_oldest_first():
    from gymnasium.wrappers import FrameStackObservation

    env = make_env(plans=["spot"], frame_stack=2)
    n = env.unwrapped.observation_space.shape[0]
    assert env.observation_space.shape == (2 * n,)
    assert isinstance(env.env, FrameStackObservation)
    obs0, _ = env.reset(seed=0)
    assert np.array_equal(obs0[:n], obs0[n:])  # padded with the reset observation
    obs1, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
    assert np.array_equal(obs1[:n], obs0[n:]) and not np.array_equal(obs1[n:], obs0[n:])


def test_strong_pushes_reach_the_g1_torso():
    """env.strong_pushes on the full G1 env: a schedule per episode, on the torso (the push source resolved it)."""
    from leglab.systems.disturbances.scheduled_push import StrongPushConfig

    env = make_env(plans=["spot"], random_forces=False, strong_pushes=StrongPushConfig(enabled=True))
    env.reset(seed=5)
    walking = env.unwrapped.current.h.walking
    source = walking.pushes
    ctx = source.GetMyContextFromRoot(env.unwrapped.drake_env.context)
    pushes = source.pushes(ctx)
    assert len(pushes) >= 2 and all(p.body_name == "torso_link" for p in pushes)
