"""leglab/Go2Velocity-v0: gymnasium's and SB3's env checks, seeded resets repeat exactly, observation layout,
reward terms per term, domain randomization in the Context, latency, the asymmetric actor-critic."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

import leglab  # noqa: F401  registers the ids
from leglab.systems.quadruped.action_latency import ActionLatency
from leglab.systems.quadruped.reward_terms import TERMS
from leglab.training.tasks.go2 import ENV_ID, Go2EnvConfig, actor_observation_size, make_env, reward_weights


def _config(**changes) -> Go2EnvConfig:
    config = Go2EnvConfig(**{"episode_time_sec": 1.0, **changes})
    config.locomotion.plant.time_step = 0.01
    return config


@pytest.fixture(scope="module")
def env():
    return make_env(_config())


def test_gymnasium_and_sb3_env_checks(env):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=True)


def test_registered_id_builds_the_env():
    e = gym.make(ENV_ID, config=_config())
    obs, info = e.reset(seed=0)
    assert obs.shape == (202,)


def test_seeded_resets_and_steps_repeat_exactly(env):
    actions = np.random.default_rng(1).uniform(-1, 1, (20, 13)).astype(np.float32)

    def rollout():
        obs, info = env.reset(seed=7)
        out = [obs]
        for a in actions:
            obs, reward, terminated, truncated, info = env.step(a)
            out.append(np.r_[obs, reward])
            if terminated or truncated:
                break
        return np.concatenate(out), dict(env.task.draw)

    (a, draw_a), (b, draw_b) = rollout(), rollout()
    np.testing.assert_array_equal(a, b)
    assert draw_a == draw_b
    obs_other, _ = env.reset(seed=8)
    assert not np.array_equal(obs_other, a[:202])


def test_observation_layout_and_privileged_part(env):
    obs, info = env.reset(seed=3)
    assert env.handles.actor_size == actor_observation_size(env.task.config) == 4 * 48
    s = obs[:48]
    np.testing.assert_allclose(s[24 + 3:24 + 6], [0, 0, -1], atol=0.05)  # gravity in B, standing level
    np.testing.assert_allclose(s[30:33], info["command"] * [2.0, 2.0, 0.25], atol=1e-6)
    np.testing.assert_allclose(obs[48:96], s, atol=1e-6)  # every EMA starts at s_0
    d = env.task.draw
    np.testing.assert_allclose(obs[-7:], [d["friction"], d["added_mass_kg"], d["payload_kg"], d["payload_x_m"],
                                          d["payload_y_m"], d["payload_z_m"], d["latency_sec"]], rtol=1e-6)
    no_prior = _config()
    no_prior.locomotion.prior = "none"
    assert make_env(no_prior).observation_space.shape == (4 * 45 + 10,)


def test_reward_terms_are_weighted_and_logged(env):
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.zeros(13, np.float32))
    terms = info["reward_terms"]
    assert set(terms) == set(TERMS) | {"termination"}
    w = reward_weights("low_speed", 1)
    assert w["tracking_lin_vel_var"] == 1.0 and w["slip"] == -0.1 and w["feet_contact_count_gt"] == 0.0
    assert reward_weights("low_speed", 2)["feet_contact_count_gt"] == -5.0
    assert reward == pytest.approx(max(sum(terms.values()), 0.0), abs=1e-9)


def test_randomization_reaches_the_plant(env):
    env.reset(seed=11)
    d = env.task.draw
    h = env.handles
    pc = h.plant_context(env.context)
    m = h.go2.base.CalcSpatialInertiaInBodyFrame(pc).get_mass()
    assert m == pytest.approx(env.task.base_inertia.get_mass() + d["added_mass_kg"] + d["payload_kg"])
    inspector = h.go2.scene_graph.get_query_output_port().Eval(
        h.go2.scene_graph.GetMyContextFromRoot(env.context)).inspector()
    ground = h.plant.GetCollisionGeometriesForBody(h.plant.GetBodyByName("ground"))[0]
    mu = inspector.GetProximityProperties(ground).GetProperty("material", "coulomb_friction")
    assert mu.static_friction() == pytest.approx(d["friction"])
    assert h.latency.delay(h.latency.GetMyContextFromRoot(env.context)) == pytest.approx(d["latency_sec"])
    assert 0.015 <= d["latency_sec"] <= 0.035 and 0.175 <= d["friction"] <= 0.9  # the paper's contact friction


def test_drawn_friction_is_averaged_with_the_terrains_as_in_legged_gym():
    """Table 5's [0.05, 1.5] is the robot's friction in Legged Gym; PhysX averages it with the terrain's 0.3: the
    paper's "between 0.175 and 0.9". ``direct`` (the earlier runs) gives the drawn value to the contacts."""
    r = Go2EnvConfig().randomization
    assert (r.contact_friction(0.05), r.contact_friction(1.5)) == pytest.approx((0.175, 0.9))
    direct = dataclasses.replace(r, friction_combine="direct")
    assert direct.contact_friction(0.05) == 0.05


def test_stage_two_torque_multiplier_scales_the_pd_torque():
    """Stage 2 draws the paper's torque multiplier into a PdTorqueScale: standing still, the PD's torque over its
    joint error (its effective stiffness) is m times Kp on the loaded joints."""
    config = _config(stage=2, episode_time_sec=2.0)
    config.locomotion.prior = "none"
    env = make_env(config)
    assert env.handles.torque_scale is not None and make_env(_config()).handles.torque_scale is None
    draws = []
    for seed in range(5):
        env.reset(seed=seed)
        draws.append(env.task.draw["torque_multiplier"])
        assert env.handles.torque_scale.get_scale(env.handles.torque_scale.GetMyContextFromRoot(env.context)) == \
            draws[-1]
    assert all(0.95 <= m <= 1.05 for m in draws) and len(set(draws)) == 5

    def stiffness(m):
        env.reset(seed=3)
        env.handles.set_torque_scale(env.context, m)
        for _ in range(75):  # 1.5 s standing still
            env.step(np.zeros(env.action_space.shape, np.float32))
        h = env.handles
        pc = h.plant_context(env.context)
        error = h.diagram.GetOutputPort("joint_targets").Eval(env.context) - h.plant.GetPositions(pc)[h.go2.q_indices]
        torque = h.plant.get_net_actuation_output_port(h.go2.model).Eval(pc)
        loaded = [1, 2, 4, 5, 7, 8, 10, 11]  # thighs and calves
        return np.mean(torque[loaded] / error[loaded])

    kp = config.locomotion.plant.pd_kp
    assert stiffness(1.0) == pytest.approx(kp, rel=0.15)
    assert stiffness(0.5) / stiffness(1.0) == pytest.approx(0.5, rel=0.05)


def test_action_latency_delays_by_the_parameter():
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource([0.0]))
    latency = builder.AddSystem(ActionLatency(1, period_sec=0.02, max_delay_sec=0.035))
    builder.Connect(source.get_output_port(), latency.get_action_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    lc = latency.GetMyMutableContextFromRoot(context)
    latency.set_delay(lc, 0.025)
    sc = source.GetMyMutableContextFromRoot(context)
    out = latency.get_delayed_action_output_port()
    values = []
    for k in range(6):  # the action is k at t = 0.02 k
        source.get_mutable_source_value(sc).SetFromVector([float(k)])
        for j in range(4):
            simulator.AdvanceTo(0.02 * k + 0.005 * j + 0.0025)
            values.append(out.Eval(lc)[0])
    # at t the robot sees the action chosen at the last t_j <= t - 0.025
    times = 0.005 * np.arange(24) + 0.0025  # between plant-step instants
    expected = [np.floor((t - 0.025) / 0.02) if t >= 0.025 else 0.0 for t in times]
    np.testing.assert_allclose(values, expected)


def test_asymmetric_actor_ignores_privileged_entries():
    import torch
    from stable_baselines3 import PPO

    from leglab.training.asymmetric_policy import AsymmetricActorCriticPolicy

    torch.manual_seed(0)
    obs_space = gym.spaces.Box(-np.inf, np.inf, (10,), np.float32)
    act_space = gym.spaces.Box(-1, 1, (2,), np.float32)

    class Dummy(gym.Env):
        observation_space, action_space = obs_space, act_space

        def reset(self, *, seed=None, options=None):
            return np.zeros(10, np.float32), {}

        def step(self, a):
            return np.zeros(10, np.float32), 0.0, False, False, {}

    model = PPO(AsymmetricActorCriticPolicy, Dummy(), n_steps=8, batch_size=8, device="cpu",
                policy_kwargs=dict(actor_size=6, net_arch=dict(pi=[16], vf=[16])))
    policy = model.policy
    x = torch.randn(5, 10)
    y = x.clone()
    y[:, 6:] += 10.0  # only the privileged part differs
    with torch.no_grad():
        mean = policy.get_distribution(x).distribution.mean
        assert torch.allclose(mean, policy.get_distribution(y).distribution.mean)
        assert not torch.allclose(policy.predict_values(x), policy.predict_values(y))
    np.testing.assert_allclose(policy.act_inference(x[:, :6].numpy()),
                               policy.get_distribution(x).distribution.mean.detach().numpy(), atol=1e-6)


@pytest.mark.slow
def test_ppo_trains_saves_and_loads(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from leglab.examples.go2 import Go2TaskConfig, make_ppo

    config = Go2TaskConfig()
    config.env = _config()
    config.train = dataclasses.replace(config.train, n_steps=64, batch_size=32, n_epochs=1, envs=1)
    venv = DummyVecEnv([lambda: make_env(config.env)])
    model = make_ppo(config, venv, None)
    model.learn(128)
    path = str(tmp_path / "go2.zip")
    model.save(path)
    loaded = PPO.load(path, device="cpu")
    obs = venv.reset()
    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


def test_terrain_from_boxes_and_per_episode_slopes():
    from leglab.models.terrain import ground_pose_in_context
    from leglab.training.tasks.go2 import Go2TerrainConfig, terrain_boxes

    steps = terrain_boxes(Go2TerrainConfig(kind="steps", steps=3, step_height_m=0.05))
    assert len(steps) == 12 and max(b.size_m[2] for b in steps) == pytest.approx(0.15)
    obstacles = terrain_boxes(Go2TerrainConfig(kind="obstacles", extent_m=1.0, step_depth_m=0.4))
    assert obstacles and all(b.size_m[2] <= 0.05 for b in obstacles)
    assert terrain_boxes(Go2TerrainConfig(kind="flat")) == []
    e = make_env(_config(terrain=Go2TerrainConfig(kind="slope", slope_deg=[10.0, 10.0])))
    e.reset(seed=0)
    X_WG = ground_pose_in_context(e.handles.plant, e.handles.plant_context(e.context))
    tilt = np.arccos(X_WG.rotation().matrix()[2, 2])
    assert tilt == pytest.approx(np.deg2rad(10.0), abs=2e-3)  # roll then pitch: within 0.1 deg of the draw
    e_steps = make_env(_config(terrain=Go2TerrainConfig(kind="steps", steps=2)))
    world = e_steps.handles.plant.world_body()
    assert len(e_steps.handles.plant.GetCollisionGeometriesForBody(world)) == 8


@pytest.mark.parametrize("start", ["drop", "standing"])
def test_slope_episode_starts_dropped_level_or_standing_on_the_plane(start):
    """``slope_start``: ``drop`` lifts the level base until every foot clears the tilted plane (0-9 cm up);
    ``standing`` tilts the standing pose with the plane: every foot sphere on it, the base's up axis its normal."""
    from leglab.models.go2 import FOOT_CENTER_F, FOOT_RADIUS
    from leglab.models.terrain import ground_pose_in_context
    from leglab.training.tasks.go2 import Go2TerrainConfig

    e = make_env(_config(terrain=Go2TerrainConfig(kind="slope", slope_deg=[10.0, 10.0], slope_start=start)))
    e.reset(seed=3)
    plant, go2 = e.handles.plant, e.handles.go2
    pc = e.handles.plant_context(e.context)
    X_GW = ground_pose_in_context(plant, pc).inverse()
    heights = [X_GW.multiply(plant.EvalBodyPoseInWorld(pc, f).multiply(FOOT_CENTER_F))[2] - FOOT_RADIUS
               for f in go2.feet]  # m, each foot sphere above the plane
    up_B = plant.EvalBodyPoseInWorld(pc, go2.base).rotation().matrix()[:, 2]
    normal = ground_pose_in_context(plant, pc).rotation().matrix()[:, 2]
    tilt_to_plane = np.degrees(np.arccos(np.clip(up_B @ normal, -1, 1)))
    if start == "standing":
        assert min(heights) == pytest.approx(0.0, abs=1e-6)
        assert max(heights) < 0.03  # the joint noise of the start pose (as on flat ground)
        assert tilt_to_plane < 1e-6
    else:
        assert min(heights) > 0.005 and max(heights) > 0.05  # the downhill feet start far above the plane
        assert tilt_to_plane == pytest.approx(10.0, abs=0.1)  # the base is level


def test_mixed_terrain_draws_flat_slope_or_the_stairs_per_episode():
    """A mixed terrain's stairs stand 60 m away; a steps episode starts there, flat and slope ones at the origin,
    in every order (a steps episode after a slope one, and the reverse)."""
    from leglab.models.terrain import ground_pose_in_context
    from leglab.training.tasks.go2 import Go2TerrainConfig

    e = make_env(_config(terrain=Go2TerrainConfig(kind="mixed", steps=2, slope_deg=[10.0, 10.0])))
    plant = e.handles.plant
    assert len(plant.GetCollisionGeometriesForBody(plant.world_body())) == 8
    kinds = []
    for seed in range(12):
        e.reset(seed=seed)
        kind = e.task.terrain_kind
        kinds.append(kind)
        pc = e.handles.plant_context(e.context)
        base = plant.GetPositions(pc)[4:7]
        tilt = np.arccos(ground_pose_in_context(plant, pc).rotation().matrix()[2, 2])
        assert tilt == pytest.approx(np.deg2rad(10.0) if kind == "slope" else 0.0, abs=2e-3)
        assert np.hypot(*base[:2]) == pytest.approx(60.0 if kind == "steps" else 0.0, abs=0.01)
        for _ in range(5):
            e.step(np.zeros(e.action_space.shape, np.float32))
    assert set(kinds) == {"flat", "slope", "steps"}
    assert any(a == "steps" and b == "slope" for a, b in zip(kinds, kinds[1:]))


def _stand_up_episode(stood_up_reward: str):
    """A stationary episode that starts level (blend 1), zero action: the PD pose lands it on four feet."""
    config = Go2EnvConfig(policy="stationary", episode_time_sec=4.0, fallen_start_blend=1.0,
                          stood_up_reward=stood_up_reward)
    config.locomotion.prior = "none"
    env = make_env(config)
    env.reset(seed=1)
    for k in range(int(4.0 / 0.02)):
        obs, reward, terminated, truncated, info = env.step(np.zeros(12, np.float32))
        if terminated or truncated:
            return k + 1, reward, info, terminated
    return k + 1, reward, info, False


def test_standing_up_pays_the_rest_of_the_episode():
    """With ``remaining`` the stood_up step adds its own reward once per agent step left to the limit, so standing
    up early never forfeits return; ``bonus`` adds only the termination weight."""
    w_termination = reward_weights("stationary", 1)["termination"]
    results = {}
    for mode in ("remaining", "bonus"):
        steps, reward, info, terminated = _stand_up_episode(mode)
        assert terminated and steps < 200
        step_reward = max(sum(v for k, v in info["reward_terms"].items() if k != "termination"), 0.0)
        assert step_reward > 0.1  # standing on four feet pays (feet_contact, joint_pose, body_pose)
        results[mode] = (steps, reward, step_reward)
    steps, reward, step_reward = results["remaining"]
    assert reward == pytest.approx(step_reward + w_termination + (200 - steps) * step_reward, rel=1e-9)
    assert results["bonus"][1] == pytest.approx(results["bonus"][2] + w_termination, rel=1e-9)
    assert results["bonus"][0] == steps  # the same episode: only the last reward differs


def test_folded_fallen_starts_take_the_recovery_pose():
    config = Go2EnvConfig(policy="stationary", episode_time_sec=0.1, fallen_start_folded_probability=1.0)
    config.locomotion.prior = "none"
    env = make_env(config)
    env.reset(seed=3)
    h = env.handles
    q = h.plant.GetPositions(h.plant_context(env.context))[h.go2.q_indices]
    folded = np.clip([0.0, 1.2, -2.6] * 4, h.go2.position_lower, h.go2.position_upper)
    assert np.max(np.abs(q - folded)) <= 0.2 + 1e-9


def test_recovery_prior_stands_a_fallen_start_up_with_zero_action():
    """``env.locomotion.prior=recovery`` (the stationary policy's prior): the episode starts the scripted recovery
    at once (RELAX, attempt 1), the action is a 12-joint residual, and with zero action a uniformly-oriented fallen
    start ends ``stood_up``; the walking policies refuse this prior."""
    from leglab.config import validate_config
    from leglab.errors import UsageError
    from leglab.systems.autonomy.recovery_sequence import NORMAL, RELAX, RISE

    config = Go2EnvConfig(policy="stationary", episode_time_sec=10.0, fallen_start_uniform_probability=1.0)
    config.locomotion.prior = "recovery"
    config.locomotion.plant.time_step = 0.01
    env = make_env(config)
    assert env.action_space.shape == (12,)
    env.reset(seed=4)
    h = env.handles
    rec = h.recovery.GetMyContextFromRoot(env.context)
    assert h.recovery.get_mode_output_port().Eval(rec)[0] == RELAX
    assert h.recovery.get_attempts_output_port().Eval(rec)[0] == 1
    for _ in range(500):
        _, _, terminated, truncated, info = env.step(np.zeros(12, np.float32))
        if terminated or truncated:
            break
    assert terminated and env.task.last_reason == "stood_up"
    assert h.recovery.get_mode_output_port().Eval(rec)[0] in (RISE, NORMAL)  # standing in the (levelled) stance
    walking = Go2EnvConfig(policy="low_speed")
    walking.locomotion.prior = "recovery"
    with pytest.raises(UsageError, match="'recovery' is the stationary policy's prior"):
        validate_config(walking)
