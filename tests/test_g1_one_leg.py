"""G1 one-leg balance (the RoboCup one-leg thesis): sensors, features, reward, velocity commands, the QP schedule,
the env (gymnasium/SB3 checks, seeded resets) and the eval measurements."""

from __future__ import annotations

import math
import os

import gymnasium as gym
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

import leglab  # noqa: F401  registers the env ids
from leglab import cli
from leglab.diagrams.g1_one_leg import G1OneLegQpConfig, make_g1_one_leg_qp
from leglab.examples.g1_one_leg import (OneLegEvalConfig, Trace, episode_metrics, learning_curve, run_qp_episode,
                                       write_curve)
from leglab.models.g1 import SOLE_CENTER_F, SOLE_POINTS_F
from leglab.systems.controllers.joint_velocity_command import JointVelocityCommand, remap_action
from leglab.systems.controllers.one_leg_balance import OneLegBalanceConfig, ResidualTorque, quintic
from leglab.systems.estimators.one_leg_balance_features import FEATURE, FEATURE_NAMES, support_rectangle
from leglab.systems.rewards.one_leg_reward import (TERM_NAMES, OneLegRewardConfig, failure_reason, foot_height_reward,
                                                 reward, reward_terms)
from leglab.training.tasks.g1_one_leg import (ENV_ID, POLICY_DIR, G1OneLegTaskConfig, G1OneLegTaskEnvConfig,
                                              OneLegCurriculumConfig, OneLegResidualConfig, make_env)

WEIGHT_N = 33.34 * 9.81


@pytest.fixture(scope="module")
def env():
    return make_env()


def _features(**values) -> np.ndarray:
    f = np.zeros(len(FEATURE_NAMES))
    f[FEATURE["torso_cos_tilt"]] = 1.0
    for name, value in values.items():
        f[FEATURE[name]] = value
    return f


# --- reward (against a hand computation) ------------------------------------------------------------
def test_foot_height_reward_rises_to_the_target_then_falls():
    assert foot_height_reward(0.02, 0.05) == pytest.approx(0.02)
    assert foot_height_reward(0.05, 0.05) == pytest.approx(0.05)
    assert foot_height_reward(0.07, 0.05) == pytest.approx(0.1 - 0.07)  # the thesis: 0.1 - y above 5 cm


def test_reward_terms_match_a_hand_computation():
    c = OneLegRewardConfig(foot_height=15.0, contact_points=1.0, com_above_support=1.0, com_distance=20.0,
                           torso_upright=0.5)
    tilt = math.radians(10.0)
    f = _features(lift_foot_height=0.03, support_foot_height=0.0, support_contacts=3, com_in_support=1,
                  com_distance=0.02, torso_cos_tilt=math.cos(tilt))
    terms = dict(zip(TERM_NAMES, reward_terms(f, c)))
    assert terms["foot_height"] == pytest.approx(15.0 * 0.03)
    assert terms["contact_points"] == pytest.approx((3 / 4) ** 2)
    assert terms["com_above_support"] == pytest.approx(1.0)
    assert terms["com_distance"] == pytest.approx(-20.0 * 0.02)
    assert terms["torso_upright"] == pytest.approx(0.5 * math.cos(tilt) ** 3)
    assert reward(f, c) == pytest.approx(0.45 + 0.5625 + 1.0 - 0.4 + 0.5 * math.cos(tilt) ** 3)
    # a zero multiplier removes its term (the thesis's ablations)
    assert reward_terms(f, OneLegRewardConfig(foot_height=0.0))[0] == 0.0


def test_failures_replace_the_reward_with_the_penalty():
    c = OneLegRewardConfig()
    assert failure_reason(_features(), c) is None
    tilted = _features(torso_cos_tilt=math.cos(math.radians(31.0)))
    assert failure_reason(tilted, c) == "fall" and reward(tilted, c) == -10.0
    assert failure_reason(_features(torso_cos_tilt=math.cos(math.radians(29.0))), c) is None
    lifted = _features(support_foot_height=0.021)
    assert failure_reason(lifted, c) == "support_lift" and reward(lifted, c) == -10.0


def test_support_rectangle_is_the_shrunken_sole_point_box():
    centre, half = support_rectangle(SOLE_POINTS_F, 0.5)
    np.testing.assert_allclose(centre, [0.035, 0.0])
    np.testing.assert_allclose(half, [0.5 * 0.085, 0.5 * 0.025])


# --- velocity commands ------------------------------------------------------------------------------
def test_action_remap_is_the_thesis_formula_with_zero_in_the_middle():
    lo, hi = np.array([-3.2, -1.0]), np.array([3.2, 3.0])
    np.testing.assert_allclose(remap_action([0.0, 0.0], lo, hi), [0.0, 1.0])
    np.testing.assert_allclose(remap_action([1.0, -1.0], lo, hi), [3.2, -1.0])


def test_velocity_command_integrates_and_stops_at_the_joint_limit():
    dt = 0.004
    system = JointVelocityCommand([1], [2.0], q_low=[-1.0, -0.5], q_high=[1.0, 0.5], q_nominal=[0.3, 0.49],
                                  period_sec=dt)
    context = system.CreateDefaultContext()
    system.get_action_input_port().FixValue(context, [1.0])
    x = system.get_desired_state_output_port().Eval(context)
    np.testing.assert_allclose(x, [0.3, 0.49, 0.0, 2.0])
    simulator = Simulator(system, context)
    simulator.AdvanceTo(dt * 10 + 1e-9)  # 0.49 + 2 * 0.04 > 0.5: clamped at the limit, the velocity target drops
    x = system.get_desired_state_output_port().Eval(context)
    np.testing.assert_allclose(x, [0.3, 0.5, 0.0, 0.0])


# --- the env ----------------------------------------------------------------------------------------
def test_env_spaces_rates_and_sensors(env):
    assert env.action_space.shape == (10,) and env.observation_space.shape == (34,)
    assert env.step_duration_sec == pytest.approx(0.02)  # 5 plant steps of 4 ms: 50 agent steps per second
    assert env.handles.action_joints[:6] == tuple(f"left_{j}_joint" for j in
                                                   ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch",
                                                    "ankle_roll"))
    env.reset(seed=3)
    for _ in range(25):  # 0.5 s with zero velocity commands: the joints hold, the robot settles on both feet
        obs, *_, info = env.step(np.zeros(10))
    forces = env.diagram.GetOutputPort("sole_forces").Eval(env.context)
    assert forces.sum() == pytest.approx(WEIGHT_N, rel=0.05)  # the sole sensors carry the weight
    # stiff soles (SOLE_NEAR_RIGID_THRESHOLD) and the reset's joint noise: a foot may rest on 3 of its 4 points
    assert np.all(forces >= 0) and np.sum(forces[:4] > 1.0) >= 3 and np.sum(forces[4:] > 1.0) >= 3
    assert obs[5] == pytest.approx(9.81 / 19.62, abs=0.02)  # accelerometer: +g along the torso z axis, /2 g
    np.testing.assert_allclose(obs[-8:], 2 * forces / 330.0 - 1, atol=1e-6)
    f = info["features"]
    assert f["support_contacts"] == np.sum(forces[:4] > 1.0) and f["lift_contacts"] == np.sum(forces[4:] > 1.0)
    assert f["support_contacts"] >= 3 and f["com_in_support"] == 0
    # the CoM starts between the feet: ~12 cm from the left sole centre
    assert f["com_distance"] == pytest.approx(0.12, abs=0.01)
    assert set(info["reward_terms"]) == set(TERM_NAMES)
    assert sum(info["reward_terms"].values()) == pytest.approx(env._reward(env.diagram, env.context), abs=1e-9)


def test_env_passes_gymnasium_and_sb3_checks():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(ENV_ID, episode_time_sec=1.0).unwrapped
    check_env(env, skip_render_check=True)
    sb3_check_env(env)


def test_seeded_resets_repeat_exactly(env):
    actions = np.random.default_rng(0).uniform(-1, 1, (15, 10))

    def rollout(seed):
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for a in actions:
            obs, r, *_ = env.step(a)
            out.append(np.append(obs, r))
        return out

    a, b, c = rollout(5), rollout(5), rollout(6)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])


def test_a_tilting_robot_fails_with_the_penalty(env):
    env.reset(seed=0)
    for _ in range(400):
        obs, r, terminated, truncated, info = env.step(np.r_[np.ones(4), np.zeros(6)])  # hips/knee of the support leg
        if terminated or truncated:
            break
    assert terminated and info["reason"] in ("fall", "support_lift") and r == -10.0


# --- the model-based controller ---------------------------------------------------------------------
def test_quintic_is_rest_to_rest():
    assert quintic(0.0) == (0.0, 0.0, 0.0) and quintic(1.0)[0] == pytest.approx(1.0)
    assert quintic(1.0)[1] == pytest.approx(0.0) and quintic(0.5)[0] == pytest.approx(0.5)


def test_schedule_moves_the_com_over_the_support_sole_then_lifts_the_other_foot():
    handles = make_g1_one_leg_qp(G1OneLegQpConfig())
    controller = handles.controller
    context = controller.CreateDefaultContext()
    c = controller.config
    plant_context = handles.plant.CreateDefaultContext()
    X_WS = handles.plant.EvalBodyPoseInWorld(plant_context, handles.g1.foot_bodies[0])
    context.SetTime(c.lift_start_sec - 0.01)
    com = controller.get_com_desired_output_port().Eval(context)
    np.testing.assert_allclose(com[:2], (X_WS @ SOLE_CENTER_F)[:2], atol=1e-9)
    np.testing.assert_allclose(controller.get_contact_mode_output_port().Eval(context), [1, 1])
    context.SetTime(c.hold_start_sec + 1.0)
    np.testing.assert_allclose(controller.get_contact_mode_output_port().Eval(context), [1, 0])
    right = controller.get_foot_desired_output_port(1).Eval(context)
    assert right[2] == pytest.approx(c.lift_height_m, abs=1e-3)


def test_qp_lifts_the_foot_to_5_cm_on_the_left_leg():
    config = G1OneLegQpConfig(balance=OneLegBalanceConfig(settle_sec=0.2, shift_sec=1.0, dwell_sec=0.2, lift_sec=0.6))
    trace = run_qp_episode(config, 3.0, seed=1, sample_period=0.02)
    m = episode_metrics(trace, 1, OneLegEvalConfig(duration_sec=3.0))
    assert trace.reason == "time_limit"
    h = trace.features[:, FEATURE["lift_foot_height"]]
    assert abs(h[-1] - 0.05) < 0.005 and m.in_band == 1.0
    assert trace.features[-1, FEATURE["lift_contacts"]] == 0 and trace.features[-1, FEATURE["support_contacts"]] == 4
    assert trace.sole_forces[-1, :4].sum() == pytest.approx(WEIGHT_N, rel=0.05)


@pytest.mark.slow
def test_qp_balances_60_s_on_one_leg_with_the_foot_at_5_cm():
    trace = run_qp_episode(G1OneLegQpConfig(), 60.0, seed=0, sample_period=0.02)
    m = episode_metrics(trace, 0, OneLegEvalConfig())
    assert trace.reason == "time_limit" and trace.end_time == pytest.approx(60.0)
    assert m.held and m.reached_sec < 3.5
    assert 0.04 <= m.hold_min_m and m.hold_max_m <= 0.06
    assert m.one_leg_sec > 55.0


# --- eval measurements and the command line ---------------------------------------------------------
def test_episode_metrics_on_a_synthetic_trace():
    t = np.arange(1, 101) * 0.02
    f = np.zeros((100, len(FEATURE_NAMES)))
    f[:, FEATURE["lift_foot_height"]] = np.where(t < 1.0, 0.0, 0.05)
    f[80:, FEATURE["lift_foot_height"]] = 0.03  # out of the band for the last 20 samples
    f[:, FEATURE["lift_contacts"]] = np.where(t < 1.0, 4, 0)
    m = episode_metrics(Trace(t, f, np.zeros((100, 8)), "fall", 2.0), 0, OneLegEvalConfig())
    assert m.survived_sec == 2.0 and m.reached_sec == pytest.approx(1.0)
    assert m.one_leg_sec == pytest.approx(51 * 0.02) and m.in_band == pytest.approx(31 / 51)
    assert not m.held


def test_cli_rejects_bad_input(capsys):
    assert cli.main(["run", "g1-one-leg", "--controller", "residual", "--record", "none",
                     "--policy", "/nonexistent.zip"]) == 2
    assert cli.main(["run", "g1-one-leg", "--push", "1,2", "--record", "none"]) == 2
    assert cli.main(["eval", "g1-one-leg", "--controller", "sac", "--policy", "/nonexistent.zip"]) == 2
    assert cli.main(["eval", "g1-one-leg", "--set", "eval.seeds=0"]) == 2
    err = capsys.readouterr().err
    assert "nonexistent.zip" in err and "--push" in err and "eval.seeds=0" in err


def test_learning_curve_reads_the_episode_length_from_tensorboard(tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    for run, steps in (("run_1", range(0, 50, 10)), ("run_2", range(50, 100, 10))):  # a resumed run: two folders
        writer = SummaryWriter(str(tmp_path / "tb" / run))
        for k in steps:
            writer.add_scalar("rollout/ep_len_mean", 20.0 + k, k)
        writer.close()
    rows = learning_curve(str(tmp_path), points=4)
    assert rows[0] == (0, 20.0, pytest.approx(0.4)) and rows[-1][:2] == (90, 110.0)
    assert len(rows) == 4
    csv, png = write_curve(str(tmp_path), str(tmp_path))
    lines = open(csv).read().splitlines()
    assert lines[0].startswith("agent_steps,train_all_sec") and lines[1].startswith("0,0.4000,")
    assert len(lines) == 11 and os.path.isfile(png)


def test_reduced_sweep_file_builds_its_trials():
    from leglab.examples.sweep import cells_of, load_sweep_config, trial_config

    sweep = load_sweep_config(os.path.join(os.path.dirname(__file__), "..", "examples", "sweep_g1_one_leg.yaml"))
    cells = cells_of(sweep)
    assert len(cells) == 6
    config = trial_config("g1-one-leg", cells[-1], 0, sweep)
    assert (config.train.learning_rate, config.train.gamma, config.train.total_steps) == (0.003, 0.999, 200_000)


def test_shoulders_option_gives_the_thesis_14_joint_action_space():
    env = make_env(shoulders=True, episode_time_sec=0.1)
    assert env.action_space.shape == (14,) and env.observation_space.shape == (42,)
    assert env.handles.action_joints[-4:] == ("left_shoulder_pitch_joint", "left_shoulder_roll_joint",
                                              "right_shoulder_pitch_joint", "right_shoulder_roll_joint")
    env.reset(seed=0)
    obs, *_ = env.step(np.zeros(14))
    assert np.all(np.abs(obs) <= 1.0)


def test_run_and_eval_commands_write_their_outputs(tmp_path, capsys):
    assert cli.main(["run", "g1-one-leg", "--controller", "qp", "--duration", "0.5", "--record", "none",
                     "--plots", str(tmp_path)]) == 0
    assert (tmp_path / "g1_one_leg_qp.png").is_file()
    assert cli.main(["eval", "g1-one-leg", "--controller", "qp", "--seeds", "2", "--duration", "0.3", "--part", "seeds",
                     "--report", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| qp | 2 | 0.30 (0.30) |" in out and "time_limit: 2" in out
    assert (tmp_path / "report_qp_seeds_seed0.md").is_file()


# --- the curriculum of start states -----------------------------------------------------------------
def test_curriculum_share_moves_linearly_over_the_anneal_steps():
    c = OneLegCurriculumConfig(reference_share_start=0.8, reference_share_end=0.2, anneal_steps=1000)
    assert c.enabled and c.share_at(0) == pytest.approx(0.8) and c.share_at(500) == pytest.approx(0.5)
    assert c.share_at(5000) == pytest.approx(0.2)
    assert OneLegCurriculumConfig(reference_share_start=0.3).share_at(10**6) == pytest.approx(0.3)
    assert not OneLegCurriculumConfig().enabled  # the default: the thesis's task, every episode standing


def test_reference_starts_take_the_qp_state_and_hold_its_torques():
    config = G1OneLegTaskEnvConfig(curriculum=OneLegCurriculumConfig(reference_share_start=1.0,
                                                                      reference_max_sec=4.0),
                                   episode_time_sec=5.0)
    env = make_env(config)
    ref = env.task.reference
    assert ref.times[0] == 0.0 and ref.times[-1] == pytest.approx(4.0) and len(ref.times) == 41
    k = len(ref.times) - 1  # foot held at 5 cm on the left leg
    env.task.reference = type(ref)(ref.times[k:], ref.q[k:], ref.v[k:], ref.tau[k:])
    obs, info = env.reset(seed=0)
    assert info["start"] == "reference@4.00"
    plant = env.handles.plant
    np.testing.assert_allclose(plant.GetPositions(plant.GetMyContextFromRoot(env.context)), ref.q[k])
    assert info["features"]["lift_foot_height"] == pytest.approx(0.05, abs=0.005)
    # 4 s of zero commands: the PD holds the QP's torques and the stance is statically stable on the stiff soles
    # (with SAP's default regularization the soles were soft and the robot tipped over at about 2.5 s)
    for _ in range(200):
        obs, r, terminated, truncated, info = env.step(np.zeros(10))
        assert not (terminated or truncated)
    assert info["features"]["com_in_support"] == 1 and info["features"]["lift_contacts"] == 0
    assert info["features"]["lift_foot_height"] == pytest.approx(0.05, abs=0.01)
    assert info["features"]["support_contacts"] == 4 and r > 2.0
    assert env.reset(seed=0)[0].tolist() == env.reset(seed=0)[0].tolist()  # seeded resets still repeat
    env.task.set_training_steps(0)
    env.task.curriculum = OneLegCurriculumConfig()  # share 0: standing
    assert env.reset(seed=0)[1]["start"] == "standing"


def test_train_config_keeps_the_thesis_defaults_and_the_curriculum_file_loads():
    from leglab.config import load_config

    default = G1OneLegTaskConfig()
    assert (default.train.learning_rate, default.train.gamma, default.train.batch_size,
            default.train.net_arch) == (3e-4, 0.99, 256, [256, 256])
    assert not default.env.curriculum.enabled and not default.sac.use_sde
    named = load_config(G1OneLegTaskConfig, os.path.join(POLICY_DIR, "sac_curriculum.yaml"))
    assert named.env.curriculum.enabled and named.sac.use_sde
    assert named.train.learning_rate == default.train.learning_rate and named.train.net_arch == default.train.net_arch
    assert named.train.gamma == 0.999  # the thesis's best run (legendary-cloud, its table 4.5)


# --- the residual controller ------------------------------------------------------------------------
def test_residual_torque_adds_the_scaled_action_and_clips_to_the_effort_limit():
    system = ResidualTorque([0, 2], [10.0, 1.0], effort_limit=[88.0, 139.0, 35.0])
    context = system.CreateDefaultContext()
    system.get_tau_qp_input_port().FixValue(context, [5.0, 7.0, 34.5])
    system.get_action_input_port().FixValue(context, [0.5, 2.0])  # the action is clipped to [-1, 1]
    np.testing.assert_allclose(system.get_tau_command_output_port().Eval(context), [10.0, 7.0, 35.0])


def test_residual_env_with_a_zero_action_is_the_qp():
    config = G1OneLegTaskEnvConfig(residual=OneLegResidualConfig(enabled=True), episode_time_sec=0.6)
    env = make_env(config)
    assert env.action_space.shape == (10,) and env.observation_space.shape == (35,)  # + the QP's phase
    assert env.step_duration_sec == pytest.approx(0.02)
    obs, info = env.reset(seed=1)
    assert obs[-1] == -1.0  # phase 0 (settle)
    qp = run_qp_episode(G1OneLegQpConfig(), 0.6, seed=1, sample_period=0.02)
    for k in range(30):
        obs, r, terminated, truncated, info = env.step(np.zeros(10))
    assert truncated and info["reason"] == "time_limit"
    # the same plant, QP and seed: the same motion (to solver round-off)
    np.testing.assert_allclose([info["features"][n] for n in FEATURE_NAMES], qp.features[-1], atol=1e-6)
    with pytest.raises(ValueError, match="curriculum"):
        make_env(config, curriculum=OneLegCurriculumConfig(reference_share_start=0.5))


def test_run_and_eval_take_the_policy_interface_from_its_training_config(tmp_path):
    from pydrake.common.yaml import yaml_dump_typed

    from leglab.config import load_config
    from leglab.examples.g1_one_leg import with_policy_interface

    trained = load_config(G1OneLegTaskConfig, None, ["env.model.velocity_fraction=0.03"])
    run = tmp_path / "run"
    (run / "checkpoints" / "step_000000010").mkdir(parents=True)
    (run / "config.yaml").write_text("# env_id: leglab/G1OneLeg-v0\n" + yaml_dump_typed(trained))
    lines = []
    for policy in (run / "final.zip", run / "checkpoints" / "step_000000010" / "model.zip"):
        env = with_policy_interface(G1OneLegTaskEnvConfig(), str(policy), log=lines.append)
        assert env.model.velocity_fraction == 0.03 and env.model.reward == trained.env.model.reward
    assert "env.model.velocity_fraction = 0.03" in lines[0]
    assert with_policy_interface(G1OneLegTaskEnvConfig(), str(tmp_path / "p.zip")) == G1OneLegTaskEnvConfig()
