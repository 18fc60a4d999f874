"""The G1 walking diagram: scenarios load, ports are exported, and the robot walks (slow end-to-end)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from leglab import cli
from leglab.diagrams.humanoid_walking import EXPORTED_OUTPUTS, HumanoidWalkingConfig, make_humanoid_walking
from leglab.errors import UsageError
from leglab.examples import humanoid_walk
from leglab.systems.planners.footstep_planner import plan_footsteps


@pytest.mark.parametrize("name", humanoid_walk.SCENARIOS)
def test_scenarios_have_at_least_20_steps(name):
    config = humanoid_walk.load_scenario(name)
    plan = plan_footsteps(config.planner)
    assert plan.num_footsteps - 2 >= 20


def _args(**kw):
    parser, _ = cli.verb_parser("run", "humanoid-walk")
    argv = []
    for k, v in kw.items():
        argv += [f"--{k.replace('_', '-')}", str(v)]
    return parser.parse_args(argv)


def test_command_line_to_config():
    config = humanoid_walk.config_from_args(_args(forces="random", slope="3,1", seed=7, speed=0.3, push="0,40,0"))
    assert config.random_forces_enabled and config.random_forces.seed == 7
    assert np.isclose(config.g1.slope_x_rad, np.deg2rad(3)) and np.isclose(config.g1.slope_y_rad, np.deg2rad(1))
    assert config.planner.velocity_segments[0][1] == pytest.approx(0.3)
    assert config.pushes[-1].force_W == [0.0, 40.0, 0.0] and config.pushes[-1].body_name == "torso_link"
    for bad in (dict(scenario="moon"), dict(speed=2.0)):
        with pytest.raises(UsageError):
            humanoid_walk.config_from_args(_args(**bad))
    with pytest.raises(SystemExit):  # one line from the argument parser, exit code 2
        _args(slope="3")


def test_exported_ports_and_initial_state_on_slope():
    from pydrake.systems.analysis import Simulator

    config = HumanoidWalkingConfig()
    config = dataclasses.replace(config, g1=dataclasses.replace(config.g1, slope_x_rad=np.deg2rad(3.0)))
    h = make_humanoid_walking(config)
    for name in EXPORTED_OUTPUTS:
        assert h.diagram.HasOutputPort(name)
    assert h.diagram.get_input_port(0).get_name() == h.displacement_input
    simulator = Simulator(h.diagram)
    h.set_initial_state(simulator.get_mutable_context())
    feet = h.output("feet_poses", simulator.get_context()).reshape(2, 4)
    # Soles on the slope: the left sole (y > 0) is higher by 2 y tan(3 deg).
    assert feet[0, 2] - feet[1, 2] == pytest.approx(2 * feet[0, 1] * np.tan(np.deg2rad(3.0)), abs=1e-3)
    simulator.AdvanceTo(0.5)
    assert h.termination_name(simulator.get_context()) == "none"


def test_com_height_reference_is_continuous_across_a_support_change_on_a_slope():
    """Both soles flat on a 4 deg / 2 deg slope: the CoM height reference is h above the ground plane under the
    CoM, the same whichever sole is the support (no step at support changes), with z velocity and
    acceleration following the plane."""

    from leglab.models.g1 import standing_positions_on_ground
    from leglab.models.terrain import ground_pose

    h = make_humanoid_walking(HumanoidWalkingConfig())
    plant, ref = h.plant, h.reference
    X_WG = ground_pose(slope_x_rad=np.deg2rad(4.0), slope_y_rad=np.deg2rad(2.0))
    q = standing_positions_on_ground(plant, X_WG, h.g1.q0)
    ctx = ref.CreateDefaultContext()
    ref.GetInputPort("plant_state").FixValue(ctx, np.concatenate([q, np.zeros(plant.num_velocities())]))
    p_c, v_c, a_c = np.array([0.05, 0.02, 0.7]), np.array([0.2, -0.1, 0.0]), np.array([0.5, 0.3, 0.0])
    for name, value in (("com_position", p_c), ("com_velocity", v_c), ("com_acceleration", a_c)):
        ref.GetInputPort(name).FixValue(ctx, value)
    for side in ("left", "right"):
        for kind, size in (("pose", 6), ("velocity", 6), ("acceleration", 6), ("in_contact", 1)):
            ref.GetInputPort(f"{side}_foot_{kind}").FixValue(ctx, np.ones(1) if kind == "in_contact" else np.zeros(size))
    n = X_WG.rotation().matrix()[:, 2]
    slope = -n[:2] / n[2]
    com = []
    for support in (0.0, 1.0):
        ref.GetInputPort("support_foot").FixValue(ctx, [support])
        com.append(ref.get_com_desired_output_port().Eval(ctx).copy())
    np.testing.assert_allclose(com[0], com[1], atol=2e-4)  # the IK puts the soles on the plane to ~1e-4
    z_plane = slope @ p_c[:2]  # the ground plane passes through the world origin
    assert com[0][2] == pytest.approx(0.66 + z_plane, abs=2e-4)
    assert com[0][5] == pytest.approx(slope @ v_c[:2], abs=1e-9)
    assert com[0][8] == pytest.approx(slope @ a_c[:2], abs=1e-9)


@pytest.mark.slow
def test_walks_ten_steps_straight():
    config = humanoid_walk.load_scenario("straight")
    planner = dataclasses.replace(config.planner, velocity_segments=[[8.0, 0.2, 0.0, 0.0]])
    config = dataclasses.replace(config, planner=planner)
    outcome = humanoid_walk.run_episode(config, log_period_sec=0.05)
    assert outcome.steps_planned == 11  # 10 steps + the closing step
    assert outcome.reason == "plan_finished"
    assert outcome.steps_completed == outcome.steps_planned
    t, com = outcome.logs["com"]
    final = outcome.footsteps[-2:, :2].mean(axis=0)
    assert com[-1, 0] > 1.4  # 10 steps of 0.16 m
    assert np.linalg.norm(com[-1, :2] - final) < 0.05
    assert np.all(com[:, 2] > 0.6)


@pytest.mark.slow
@pytest.mark.parametrize("slope_x_deg, slope_y_deg", [(0.0, -5.0), (5.0, 0.0)], ids=["uphill", "cross_slope"])
def test_walks_ten_steps_on_a_5_deg_slope(slope_x_deg, slope_y_deg):
    """Up a 5 deg slope (0.13 m of climb) and across one, with IS-MPC unaware of it."""
    config = humanoid_walk.load_scenario("straight")
    planner = dataclasses.replace(config.planner, velocity_segments=[[8.0, 0.2, 0.0, 0.0]])
    g1 = dataclasses.replace(config.g1, slope_x_rad=np.deg2rad(slope_x_deg), slope_y_rad=np.deg2rad(slope_y_deg))
    outcome = humanoid_walk.run_episode(dataclasses.replace(config, planner=planner, g1=g1), log_period_sec=0.05)
    assert outcome.reason == "plan_finished"
    assert outcome.steps_completed == outcome.steps_planned == 11
    t, com = outcome.logs["com"]
    assert com[-1, 0] > 1.4
    if slope_y_deg < 0:  # the CoM climbs with the ground (from standing, after the initial settling, to the end)
        k = int(np.searchsorted(t, 1.5))
        rise = (com[-1, 0] - com[k, 0]) * np.tan(np.deg2rad(5.0))
        assert com[-1, 2] - com[k, 2] == pytest.approx(rise, abs=0.01)


def test_nominal_and_displaced_upcoming_footsteps_agree_without_displacement():
    from pydrake.systems.analysis import Simulator

    h = make_humanoid_walking(HumanoidWalkingConfig())
    simulator = Simulator(h.diagram)
    h.set_initial_state(simulator.get_mutable_context())
    K = h.config.planner.num_displaced
    for t in (0.0, 2.3):
        simulator.AdvanceTo(t)
        ctx = simulator.get_context()
        up = h.output("upcoming_footsteps", ctx)
        assert up.shape == (4 * K,)
        assert np.allclose(up, h.output("nominal_upcoming_footsteps", ctx))
    # In the first single support (t = 2.3 s) the next footstep is the first swing target F_2.
    assert np.allclose(up[:4], h.planner.nominal_plan.footsteps[2])
    # Displacing the next footstep moves only the displaced output.
    context = simulator.get_mutable_context()
    disp = np.zeros(3 * K)
    disp[:2] = [0.03, -0.02]
    h.diagram.get_input_port(0).FixValue(context, disp)
    moved = h.output("upcoming_footsteps", context)
    assert np.allclose(moved[:2] - h.output("nominal_upcoming_footsteps", context)[:2], [0.03, -0.02])


def test_reset_repeats_exactly_on_one_simulator():
    """A reused Simulator (as in the gym adapter) repeats a seeded episode bit for bit: solvers restart."""
    from pydrake.systems.analysis import Simulator

    config = humanoid_walk.with_disturbances(HumanoidWalkingConfig(), random_forces=True, seed=0)
    h = make_humanoid_walking(config)
    simulator = Simulator(h.diagram)
    context = simulator.get_mutable_context()
    default = h.diagram.CreateDefaultContext()
    finals = []
    for _ in range(2):
        context.SetTimeStateAndParametersFrom(default)
        h.set_initial_state(context, seed=3)
        simulator.Initialize()
        simulator.AdvanceTo(0.6)
        finals.append(h.plant.GetPositionsAndVelocities(h.plant.GetMyContextFromRoot(context)).copy())
    np.testing.assert_array_equal(finals[0], finals[1])
