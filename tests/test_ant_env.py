"""leglab/AntSensors-v0: reward (eq. 14) against a hand computation, gym API, options, flip, domain randomization."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import leglab  # noqa: F401  registers the ids
from leglab.config import load_config
from leglab.errors import UsageError
from leglab.models.ant import ACTUATED_JOINTS, TORSO_BODY
from leglab.examples.ant import AntTaskConfig, train_config
from leglab.training.tasks.ant_sensors import AntEnvConfig, AntRewardConfig, make_env, reward_terms


def test_reward_terms_by_hand():
    a = np.array([0.5, -0.5, 1.0, 0, 0, 0, 0, 0.2])
    omega = np.array([1.0, -2.0, 0, 0, 0, 0, 0, 0.5])
    v = np.array([0.3, -0.1, 0.05])
    q = np.array([-0.9, 0.1, -0.2, 0.3])  # any sign: the reward uses qw >= 0, i.e. [0.9, -0.1, 0.2, -0.3]
    terms = reward_terms(a, omega, v, q, AntRewardConfig())
    # 1 - 0.05 (0.25 + 0.25 + 1 + 0.04) - 0.05 (1 + 4 + 0.25) - 1 |0.5 - 0.3| - 0.5 |-0.1|
    #   - 0.5 (|1 - 0.9| + |0.1| + |0.2| + |0.3|)
    hand = 1 - 0.05 * 1.54 - 0.05 * 5.25 - 0.2 - 0.05 - 0.5 * 0.7
    assert sum(terms.values()) == pytest.approx(hand, abs=1e-12)
    assert terms["quaternion"] == pytest.approx(-0.35)
    flipped = reward_terms(a, omega, v, q, AntRewardConfig(), flipped=True)
    assert sum(flipped.values()) == pytest.approx(hand - 1.0)


def test_env_reward_equals_eq14_of_its_own_state():
    env = make_env(sensors="v2")
    obs, info = env.reset(seed=3)
    action = np.linspace(-0.8, 0.8, 8).astype(np.float32)
    obs, reward, terminated, truncated, info = env.step(action)
    plant, pc = env.task.plant, env.task.plant.GetMyContextFromRoot(env.context)
    torso = plant.GetBodyByName(TORSO_BODY)
    v = plant.EvalBodySpatialVelocityInWorld(pc, torso).translational()
    q = plant.EvalBodyPoseInWorld(pc, torso).rotation().ToQuaternion().wxyz()
    q = -q if q[0] < 0 else q
    omega = np.array([plant.GetJointByName(n).get_angular_rate(pc) for n in ACTUATED_JOINTS])
    hand = (1 - 0.05 * np.sum(action.astype(float) ** 2) - 0.05 * np.sum(omega**2) - abs(0.5 - v[0]) - 0.5 * abs(v[1])
            - 0.5 * np.sum(np.abs(np.array([1, 0, 0, 0]) - q)))
    assert reward == pytest.approx(hand, abs=1e-6)
    assert info["vx"] == pytest.approx(v[0])


@pytest.mark.parametrize("sensors,size", [("v0", 4), ("v4", 32), ("v6", 86)])
def test_gym_make_options_and_check_env(sensors, size):
    env = gym.make("leglab/AntSensors-v0", sensors=sensors)
    assert env.observation_space.shape == (size,)
    assert env.action_space.shape == (8,) and env.action_space.low.min() == -1 and env.action_space.high.max() == 1
    if sensors == "v4":
        check_env(env.unwrapped, skip_render_check=True)


def test_timing_and_seeded_resets_repeat():
    env = make_env(sensors="v6", randomize=True)
    assert env.step_duration_sec == pytest.approx(0.05)
    assert env.episode_time_sec == pytest.approx(50.0)  # 1000 agent steps
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=11)
        seq = [obs]
        for k in range(5):
            seq.append(env.step(np.full(8, 0.3 * (-1) ** k, np.float32))[0])
        runs.append(np.array(seq))
    assert np.array_equal(runs[0], runs[1])


def test_set_options_from_the_command_line_config():
    config = load_config(AntTaskConfig, None, ["env.sensors=v4", "env.randomize=true"])
    assert (config.env.sensors, config.env.randomize) == ("v4", True)
    with pytest.raises(UsageError, match="env.sensors"):
        load_config(AntTaskConfig, None, ["env.sensors=v9"])


def test_table3_settings():
    ppo, td3, sac = (train_config(a) for a in ("ppo", "td3", "sac"))
    assert (ppo.net_arch, ppo.learning_rate, ppo.n_steps, ppo.batch_size, ppo.n_epochs) == \
        ([64, 64], 3e-4, 2048, 64, 10)
    assert (td3.net_arch, td3.learning_rate, td3.batch_size, td3.action_noise) == ([256, 256], 1e-3, 100, 0.1)
    assert (sac.net_arch, sac.learning_rate, sac.batch_size, sac.ent_coef) == ([256, 256], 3e-4, 256, None)
    for off in (td3, sac):  # updates once per (full) episode
        assert (off.train_freq, off.gradient_steps) == (1000, 1000)


def test_flip_ends_the_episode():
    env = make_env(sensors="v0")
    env.reset(seed=0)
    from pydrake.math import RigidTransform, RotationMatrix

    plant = env.task.plant
    pc = plant.GetMyMutableContextFromRoot(env.context)
    upside_down = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0, 0, 0.5])
    plant.SetFreeBodyPose(pc, plant.GetBodyByName(TORSO_BODY), upside_down)
    obs, reward, terminated, truncated, info = env.step(np.zeros(8, np.float32))
    assert terminated and not truncated and info["reason"] == "flip"
    assert info["reward_terms"]["alive"] == 0.0


def test_domain_randomization_changes_the_dynamics_within_ranges():
    env = make_env(sensors="v2", randomize=True)
    task = env.task
    plant = task.plant
    masses = []
    for seed in (1, 2):
        env.reset(seed=seed)
        pc = plant.GetMyContextFromRoot(env.context)
        masses.append(np.array([b.get_mass(pc) for b in task.bodies]))
        nominal = np.array([task.nominal_inertia[int(b.index())].get_mass() for b in task.bodies])
        assert np.all(masses[-1] >= 0.8 * nominal - 1e-12) and np.all(masses[-1] <= 1.2 * nominal + 1e-12)
        damping = np.array([j.GetDampingVector(pc)[0] for j in task.joints])
        assert np.all((damping >= 0.5) & (damping <= 1.5)) and np.ptp(damping) > 0
        rotor = np.array([a.rotor_inertia(pc) for a in task.actuators])
        assert np.all(rotor * np.array([a.default_gear_ratio() ** 2 for a in task.actuators]) <= 1.2 + 1e-9)
        friction = task.h.joint_friction.get_friction(task.h.joint_friction.GetMyContextFromRoot(env.context))
        assert np.all((friction >= 0) & (friction <= 0.3))
        dk = task.h.stiffness_offset.get_offset(task.h.stiffness_offset.GetMyContextFromRoot(env.context))
        assert np.all(np.abs(dk) <= 0.2 * 100.0 + 1e-9) and np.ptp(dk) > 0
        inspector = env.task.h.ant.scene_graph.get_query_output_port().Eval(
            env.task.h.ant.scene_graph.GetMyContextFromRoot(env.context)).inspector()
        mu = inspector.GetProximityProperties(task.geometries[0]).GetProperty("material", "coulomb_friction")
        assert 0.5 <= mu.static_friction() <= 1.25
    assert not np.allclose(masses[0], masses[1])
    # Without randomization the nominal model comes back on reset.
    plain = make_env(sensors="v2")
    plain.reset(seed=1)
    pc = plain.task.plant.GetMyContextFromRoot(plain.context)
    assert [b.get_mass(pc) for b in plain.task.bodies] == pytest.approx(
        [plain.task.nominal_inertia[int(b.index())].get_mass() for b in plain.task.bodies])


def test_unknown_option_is_an_error():
    with pytest.raises(TypeError, match="unknown keyword"):
        make_env(sensor="v2")
    with pytest.raises(UsageError, match="env.sensors"):
        make_env(AntEnvConfig(sensors="v7"))
