"""The terrain heights of the Go2 critic (env.critic_heights): TerrainSurface against Drake's geometry, the encoded
heights on flat ground, box stairs and slopes, the observation size, the env checks, bad config values."""


import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder
from stable_baselines3.common.vec_env import DummyVecEnv

from leglab.cli import main
from leglab.config import validate_config
from leglab.errors import ConfigError
from leglab.examples.go2 import Go2TaskConfig, make_ppo
from leglab.models.go2 import Go2PlantConfig, TerrainBox, make_go2_plant
from leglab.models.terrain import TerrainSurface, ground_height, ground_pose_in_context, set_ground_pose
from leglab.systems.quadruped.height_scan import HeightScanConfig
from leglab.training.tasks.go2 import (Go2EnvConfig, Go2TerrainConfig, actor_observation_size, make_env,
                                       terrain_boxes)

torch.set_num_threads(1)
GRID = 77
"""Points of the default grid: 11 x 7."""


def _config(kind: str = "flat", **heights) -> Go2EnvConfig:
    config = Go2EnvConfig(episode_time_sec=1.0, terrain=Go2TerrainConfig(kind=kind),
                          critic_heights=HeightScanConfig(**{"enabled": True, **heights}))
    config.locomotion.plant.time_step = 0.01
    return config


def _place_base(env, x: float, y: float, yaw: float, z: float = 0.5) -> np.ndarray:
    """Moves the base to (x, y, z) with heading yaw (level); returns the observation."""
    h = env.handles
    pc = h.plant_context(env.context)
    h.plant.SetFreeBodyPose(pc, h.go2.base, RigidTransform(RollPitchYaw(0.0, 0.0, yaw), [x, y, z]))
    return env.observation_port.Eval(env.context)


def _grid_W(x: float, y: float, yaw: float) -> np.ndarray:
    """The default grid around (x, y) with heading yaw, world xy (computed here independently of HeightScan)."""
    gx, gy = np.meshgrid(np.linspace(-0.5, 0.5, 11), np.linspace(-0.3, 0.3, 7), indexing="ij")
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack([x + c * gx.ravel() - s * gy.ravel(), y + s * gx.ravel() + c * gy.ravel()])


def _encode(base_z: float, h: np.ndarray) -> np.ndarray:
    return np.clip(base_z - 0.3 - h, -1.0, 1.0) * 5.0


def _terrain_distances(scene_graph, context, plant, points: np.ndarray) -> list[np.ndarray]:
    """Signed distances (m) from each point to the terrain geometries within 0.01 m (ground and world boxes)."""
    terrain = set(plant.GetCollisionGeometriesForBody(plant.GetBodyByName("ground")))
    terrain |= set(plant.GetCollisionGeometriesForBody(plant.world_body()))
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    return [np.array([d.distance for d in query.ComputeSignedDistanceToPoint(p, 0.01) if d.id_G in terrain])
            for p in points]


def _check_against_drake(surface, scene_graph, context, plant, xy: np.ndarray) -> None:
    """Just above each surface height Drake finds no terrain geometry below 0, just below it one."""
    X_WG = ground_pose_in_context(plant, plant.GetMyContextFromRoot(context))
    h = surface.heights(xy, X_WG)
    eps = 1e-4
    above = _terrain_distances(scene_graph, context, plant, np.column_stack([xy, h + eps]))
    below = _terrain_distances(scene_graph, context, plant, np.column_stack([xy, h - eps]))
    assert all(len(d) and d.min() > 0 for d in above)
    assert all(len(d) and d.min() < 0 for d in below)


@pytest.mark.parametrize("kind", ["steps", "obstacles"])
def test_surface_of_the_env_terrains_matches_drake(kind):
    env = make_env(_config(kind))
    env.reset(seed=0)
    h = env.handles
    xy = np.random.default_rng(1).uniform(-2.5, 2.5, (150, 2))
    _check_against_drake(h.height_scan.surface, h.go2.scene_graph, env.context, h.plant, xy)


def test_mixed_terrain_heights_follow_each_episodes_draw():
    """A mixed terrain re-tilts the ground per episode and builds its stairs away from the origin: the heights
    around the base match Drake's geometry in a flat, a slope and a stairs episode of one env."""
    config = _config("mixed")
    env = make_env(config)
    h = env.handles
    seen = {}
    for seed in range(40):
        env.reset(seed=seed)
        kind = env.task.terrain_kind
        if kind in seen:
            continue
        seen[kind] = seed
        base = h.plant.GetPositions(h.plant_context(env.context))[4:6]
        xy = base + np.random.default_rng(seed).uniform(-1.0, 1.0, (100, 2))
        _check_against_drake(h.height_scan.surface, h.go2.scene_graph, env.context, h.plant, xy)
        X_WG = ground_pose_in_context(h.plant, h.plant_context(env.context))
        heights = h.height_scan.surface.heights(xy, X_WG)
        if kind == "steps":
            assert np.hypot(*base) > 40.0 and heights.max() > 0.04  # on the far stairs, risers under the grid
        elif kind == "slope":
            assert np.ptp(heights) > 0.02  # the tilted plane, no box near the origin
        else:
            np.testing.assert_allclose(heights, 0.0, atol=1e-9)
        if len(seen) == 3:
            break
    assert set(seen) == {"flat", "slope", "steps"}


def test_surface_with_yawed_overlapping_boxes_on_a_tilted_plane_matches_drake():
    boxes = [TerrainBox(center_m=[0.5, 0.2, 0.05], size_m=[0.6, 0.3, 0.1], yaw_rad=0.4),
             TerrainBox(center_m=[0.6, 0.3, 0.1], size_m=[0.2, 0.5, 0.12], yaw_rad=-1.1),  # floats, on top
             TerrainBox(center_m=[-0.4, -0.3, 0.0], size_m=[0.5, 0.5, 0.08], yaw_rad=2.5),  # half under the plane
             TerrainBox(center_m=[5.0, 0.0, 0.1], size_m=[0.2, 0.2, 0.2])]
    builder = DiagramBuilder()
    go2 = make_go2_plant(builder, Go2PlantConfig(terrain_boxes=boxes))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    pc = go2.plant.GetMyMutableContextFromRoot(context)
    set_ground_pose(go2.plant, pc, slope_x_rad=0.1, slope_y_rad=-0.15, height_m=0.02)
    go2.plant.SetFreeBodyPose(pc, go2.base, RigidTransform([0.0, 0.0, 3.0]))  # out of the way
    xy = np.random.default_rng(2).uniform(-1.0, 1.2, (300, 2))
    surface = TerrainSurface(boxes)
    _check_against_drake(surface, go2.scene_graph, context, go2.plant, xy)
    X_WG = ground_pose_in_context(go2.plant, pc)
    assert (surface.heights(xy, X_WG) > TerrainSurface().heights(xy, X_WG) + 1e-3).sum() > 10  # boxes were hit


def test_flat_ground_reads_the_nominal_value_everywhere():
    env = make_env(_config("flat"))
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        base_z = env.handles.plant.GetPositions(env.handles.plant_context(env.context))[6]
        np.testing.assert_allclose(obs[-GRID:], _encode(base_z, np.zeros(GRID)), atol=1e-6)
        obs, *_ = env.step(np.zeros(13, np.float32))
    obs = _place_base(env, 0.3, -0.2, 2.0, z=2.0)
    np.testing.assert_allclose(obs[-GRID:], 5.0)  # clipped: 1.7 m above the offset


def test_points_over_a_stair_read_its_top():
    config = _config("steps")
    env = make_env(config)
    env.reset(seed=0)
    boxes = terrain_boxes(config.terrain)
    x, y, yaw = 0.93, 0.11, 0.37  # over the first steps up, no grid point on an edge
    obs = _place_base(env, x, y, yaw)
    expected = []
    for px, py in _grid_W(x, y, yaw):
        tops = [b.center_m[2] + b.size_m[2] / 2 for b in boxes
                if abs(px - b.center_m[0]) <= b.size_m[0] / 2 and abs(py - b.center_m[1]) <= b.size_m[1] / 2]
        expected.append(max(tops, default=0.0))
    expected = np.array(expected)
    assert len(np.unique(expected)) >= 3  # ground and two steps at least
    np.testing.assert_allclose(obs[-GRID:], _encode(0.5, expected), atol=1e-6)


def test_slope_heights_follow_the_plane():
    config = _config("slope")
    config.terrain.slope_deg = [8.0, 12.0]
    env = make_env(config)
    env.reset(seed=3)
    d = env.task.draw
    x, y, yaw = -0.4, 0.7, -1.2
    obs = _place_base(env, x, y, yaw)
    sx, sy = -d["slope_rad"] * np.sin(d["slope_direction_rad"]), d["slope_rad"] * np.cos(d["slope_direction_rad"])
    h = np.array([ground_height(px, py, slope_x_rad=sx, slope_y_rad=sy) for px, py in _grid_W(x, y, yaw)])
    assert np.ptp(h) > 0.1
    np.testing.assert_allclose(obs[-GRID:], _encode(0.5, h), atol=1e-6)


def test_observation_grows_by_the_grid_only_when_enabled():
    off = _config()
    off.critic_heights.enabled = False
    e_off, e_on = make_env(off), make_env(_config())
    e_small = make_env(_config(spacing_m=0.2, x_range_m=[-0.4, 0.4], y_range_m=[0.0, 0.0]))
    assert e_off.observation_space.shape == (202,) and e_off.handles.height_scan is None
    assert e_on.observation_space.shape == (202 + GRID,) and e_small.observation_space.shape == (202 + 5,)
    for e in (e_off, e_on, e_small):
        assert e.handles.actor_size == actor_observation_size(e.task.config) == 192
        assert e.handles.actor_size + e.handles.privileged_size == e.observation_space.shape[0]
    task = Go2TaskConfig()
    task.env = _config()
    model = make_ppo(task, DummyVecEnv([lambda: e_on]), None)
    extractor = model.policy.mlp_extractor
    assert extractor.policy_net[0].in_features == 192 and extractor.value_net[0].in_features == 202 + GRID


def test_gymnasium_env_check_passes_with_heights():
    check_env(make_env(_config("obstacles")), skip_render_check=True)


@pytest.mark.parametrize("key, value, fragment", [
    ("spacing_m", -0.1, "env.critic_heights.spacing_m=-0.1"),
    ("x_range_m", [0.5, -0.5], "env.critic_heights.x_range_m=[0.5, -0.5]: needs [low, high]"),
    ("y_range_m", [0.0], "env.critic_heights.y_range_m=[0.0]: needs [low, high]"),
    ("scale", 0.0, "env.critic_heights.scale=0.0"),
    ("offset_m", 5.0, "env.critic_heights.offset_m=5.0"),
])
def test_bad_config_values_name_the_key(key, value, fragment):
    config = _config(**{key: value})
    with pytest.raises(ConfigError) as e:
        validate_config(config, "env.")
    assert fragment in str(e.value) and len(str(e.value).splitlines()) == 1


def test_a_grid_too_fine_is_refused_on_the_command_line(capsys):
    args = ["eval", "go2", "--policy-file", "prior", "--set", "env.critic_heights.enabled=true",
            "--set", "env.critic_heights.spacing_m=0.01", "--set", "env.critic_heights.x_range_m=[-2.0, 2.0]"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "env.critic_heights.spacing_m=0.01" in err and "at most 4096" in err


def test_shipped_critic_heights_policy_values_the_terrain_its_actor_does_not_see():
    """The shipped policy trained with the heights (started from a policy without them by
    train.init_pad_observation): its critic reads the 77 heights, its actor only the first 192 entries."""
    from leglab.training.sb3_runner import load_model

    model = load_model("training/policies/go2/low_speed_critic_heights/model.zip")
    assert model.observation_space.shape == (202 + GRID,)
    extractor = model.policy.mlp_extractor
    assert extractor.policy_net[0].in_features == 192 and extractor.value_net[0].in_features == 202 + GRID
    obs = torch.zeros(2, 202 + GRID)
    obs[1, -GRID:] = 3.0  # the same robot state over other terrain
    with torch.no_grad():
        actions = model.policy.get_distribution(obs).distribution.mean
        values = model.policy.predict_values(obs).ravel()
    torch.testing.assert_close(actions[0], actions[1])
    assert abs(float(values[0] - values[1])) > 0.1  # 1.27 against 0.54 when shipped
