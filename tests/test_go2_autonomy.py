"""The Go2 behaviour layer (issue 15): each system on constructed inputs, then odometry and stuck detection in closed
loop on the simulated Go2 (the trotting prior or the shipped low-speed policy walking)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from pydrake.math import RollPitchYaw
from pydrake.systems.analysis import Simulator

from leglab import cli
from leglab.diagrams.go2_course import Go2CourseConfig, make_go2_course
from leglab.examples.go2_course import match_events
from leglab.models.course import (COURSE_FILES, CourseBox, CourseConfig, CourseSection, course_boxes, load_course,
                                  obstacle_rectangles, section_index)
from leglab.models.go2 import LEGS, P_BH, nominal_joint_vector
from leglab.systems.autonomy.escape_strategy import EscapeConfig, EscapeStrategy, choice_commands
from leglab.systems.autonomy.leg_odometry import leg_velocities, odometry_velocity
from leglab.systems.autonomy.path_follower import PathFollower, PathFollowerConfig, repulsive_vy
from leglab.systems.autonomy.policy_switcher import (HIGH_SPEED, LOW_SPEED, STATIONARY, PolicySwitcher,
                                                     PolicySwitcherConfig, next_policy)
from leglab.systems.autonomy.range_scan import RangeScan, cast_rays
from leglab.systems.autonomy.recovery_sequence import (FOLDED_POSE, NORMAL, RELAX, RISE, ROLL, STAND, RecoveryConfig,
                                                       RecoverySequence, mirrored_pose)
from leglab.systems.autonomy.stand_controller import StandController
from leglab.systems.autonomy.stuck_detector import StuckDetector, StuckDetectorConfig
from leglab.systems.quadruped.fall_detector import FallDetector, gravity_in_base
from leglab.systems.quadruped.leg_kinematics import foot_jacobian, foot_position, side_sign
from leglab.systems.quadruped.observation import rotation_wb
from leglab.training import sb3_runner

NQ, NV = 19, 18
POLICY = "training/policies/go2/low_speed_tg.zip"


def _state(roll: float = 0.0, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    q = RollPitchYaw(roll, 0.0, yaw).ToQuaternion()
    s = np.zeros(NQ + NV)
    s[0:4] = [q.w(), q.x(), q.y(), q.z()]
    s[4:7] = [x, y, 0.3]
    return s


def _advance(system, context, t: float) -> None:
    sim = Simulator(system, context)
    sim.AdvanceTo(t)


# --- PolicySwitcher ------------------------------------------------------------------------------
def test_switcher_hysteresis():
    c = PolicySwitcherConfig()
    assert next_policy(STATIONARY, [0.1, 0, 0], c) == STATIONARY  # below stand_exit: stays
    assert next_policy(STATIONARY, [0.2, 0, 0], c) == LOW_SPEED
    assert next_policy(LOW_SPEED, [0.08, 0, 0], c) == LOW_SPEED  # above stand_enter: stays
    assert next_policy(LOW_SPEED, [0.02, 0, 0], c) == STATIONARY
    assert next_policy(LOW_SPEED, [0.0, 0, 0.5], c) == LOW_SPEED  # turning in place keeps walking
    assert next_policy(LOW_SPEED, [0.7, 0, 0], c) == LOW_SPEED  # between high_exit and high_enter: stays
    assert next_policy(LOW_SPEED, [0.9, 0, 0], c) == HIGH_SPEED
    assert next_policy(HIGH_SPEED, [0.7, 0, 0], c) == HIGH_SPEED
    assert next_policy(HIGH_SPEED, [0.5, 0, 0], c) == LOW_SPEED
    assert next_policy(HIGH_SPEED, [0.0, 0, 0], c) == STATIONARY
    assert next_policy(STATIONARY, [0.6, 0.6, 0], c) == HIGH_SPEED  # |v_xy| = 0.85


def test_switcher_system_runs_at_its_period():
    switcher = PolicySwitcher(PolicySwitcherConfig(period_sec=0.02))
    context = switcher.CreateDefaultContext()
    switcher.get_command_input_port().FixValue(context, [0.9, 0.0, 0.0])
    _advance(switcher, context, 0.001)  # the update at t = 0: stationary -> low -> high in one tick
    assert switcher.get_policy_index_output_port().Eval(context)[0] == HIGH_SPEED
    switcher.get_command_input_port().FixValue(context, [0.7, 0.0, 0.0])
    _advance(switcher, context, 0.5)
    assert switcher.get_policy_index_output_port().Eval(context)[0] == HIGH_SPEED
    switcher.get_command_input_port().FixValue(context, [0.0, 0.0, 0.0])
    _advance(switcher, context, 0.55)
    assert switcher.get_policy_index_output_port().Eval(context)[0] == STATIONARY


# --- FallDetector and RecoverySequence -----------------------------------------------------------
@pytest.mark.parametrize("roll_deg, fires", [(70.0, True), (50.0, False)])
def test_fall_detection_timing(roll_deg, fires):
    fall = FallDetector(NQ + NV, period_sec=0.02)
    context = fall.CreateDefaultContext()
    fall.get_plant_state_input_port().FixValue(context, _state(np.deg2rad(roll_deg)))
    _advance(fall, context, 0.97)
    assert fall.get_fallen_output_port().Eval(context)[0] == 0.0  # not before 1 s held
    _advance(fall, context, 1.05)
    assert fall.get_fallen_output_port().Eval(context)[0] == (1.0 if fires else 0.0)


def test_recovery_relaxes_rolls_rises_stands_and_retries():
    """The mode machine on constructed inputs: a robot held lying on its side relaxes, rolls (the lower side's legs
    push, since it is on a side), rolls again while still tilted (at most roll_repeats more), rises, stands, and
    relaxes again when the stand times out; upright, it returns to NORMAL."""
    c = RecoveryConfig(relax_sec=1.0, stand_timeout_sec=2.0, roll_prep_sec=0.5, roll_push_sec=0.1, roll_hold_sec=0.3,
                       roll_fold_sec=0.3, roll_repeats=1, rise_sec=0.5, rise_hold_sec=0.5)
    rec = RecoverySequence(c, nq=NQ, nv=NV, q_indices=np.arange(7, 19))
    context = rec.CreateDefaultContext()
    rec.get_plant_state_input_port().FixValue(context, _state(np.deg2rad(90)))  # roll +90: the right side is down
    rec.get_fallen_input_port().FixValue(context, [1.0])
    _advance(rec, context, 0.5)
    assert rec.get_mode_output_port().Eval(context)[0] == RELAX
    targets = rec.get_joint_targets_output_port().Eval(context)
    # reduced torque: the target lies torque_fraction of the way from q to the folded pose
    np.testing.assert_allclose(targets, c.torque_fraction * np.array(c.folded_pose), atol=1e-12)
    _advance(rec, context, 1.0 + c.roll_prep_sec + 0.06)  # prepared, pushing
    assert rec.get_mode_output_port().Eval(context)[0] == ROLL
    prep = mirrored_pose(c.roll_prep_pose)  # the right (lower) legs push
    np.testing.assert_allclose(rec.roll_targets(c.roll_prep_sec, 1), prep)
    np.testing.assert_allclose(rec.roll_targets(c.roll_prep_sec + c.roll_push_sec, 1), mirrored_pose(c.roll_push_pose))
    one_roll = c.roll_prep_sec + c.roll_push_sec + c.roll_hold_sec + c.roll_fold_sec
    _advance(rec, context, 1.0 + one_roll + 0.1)  # still tilted: the repeat
    assert rec.get_mode_output_port().Eval(context)[0] == ROLL
    _advance(rec, context, 1.0 + 2 * one_roll + 0.1)
    assert rec.get_mode_output_port().Eval(context)[0] == RISE
    _advance(rec, context, 1.0 + 2 * one_roll + c.rise_sec + c.rise_hold_sec + 0.1)
    assert rec.get_mode_output_port().Eval(context)[0] == STAND
    _advance(rec, context, 1.0 + 2 * one_roll + c.rise_sec + c.rise_hold_sec + c.stand_timeout_sec + 0.1)
    assert rec.get_mode_output_port().Eval(context)[0] == RELAX  # not upright within the timeout: again
    assert rec.get_attempts_output_port().Eval(context)[0] == 2
    rec.get_plant_state_input_port().FixValue(context, _state(0.0))  # upright now
    rec.get_fallen_input_port().FixValue(context, [0.0])
    _advance(rec, context, 12.0)
    assert rec.get_mode_output_port().Eval(context)[0] == NORMAL


def test_recovery_starts_when_the_robot_stays_tilted_without_a_detected_fall():
    """A robot lying at 40 deg (on its hips and legs, below the fall detector's 60 deg) starts a recovery after
    tilted_sec; standing tilted at 30 deg (the stance's sag on a 10 deg slope) does not."""
    c = RecoveryConfig(tilted_sec=3.0)
    rec = RecoverySequence(c, nq=NQ, nv=NV, q_indices=np.arange(7, 19))
    for roll, mode in ((40.0, RELAX), (30.0, NORMAL)):
        context = rec.CreateDefaultContext()
        rec.get_plant_state_input_port().FixValue(context, _state(np.deg2rad(roll)))
        rec.get_fallen_input_port().FixValue(context, [0.0])
        _advance(rec, context, 2.9)
        assert rec.get_mode_output_port().Eval(context)[0] == NORMAL
        _advance(rec, context, 3.1)
        assert rec.get_mode_output_port().Eval(context)[0] == mode


def test_gravity_in_base_and_mirrored_poses():
    rng = np.random.default_rng(0)
    for _ in range(5):
        rpy = RollPitchYaw(*rng.uniform(-3, 3, 3))
        q = rpy.ToQuaternion()
        wxyz = 1.3 * np.array([q.w(), q.x(), q.y(), q.z()])  # any length (a plant state's drifts)
        R = rpy.ToRotationMatrix().matrix()
        np.testing.assert_allclose(gravity_in_base(wxyz), R.T @ [0.0, 0.0, -1.0], atol=1e-12)
    pose = np.arange(12.0) + 1.0  # FL, FR, RL, RR x [hip, thigh, calf]
    np.testing.assert_array_equal(mirrored_pose(pose), [-4, 5, 6, -1, 2, 3, -10, 11, 12, -7, 8, 9])
    np.testing.assert_array_equal(mirrored_pose(mirrored_pose(pose)), pose)


def test_rise_levels_the_stance_on_a_slope():
    """level_stance lengthens the downhill legs: with the left side 10 deg down, the left feet end lower in B than
    the right ones by level_gain x the height the level plane asks for; level: the rise pose itself."""
    rec = RecoverySequence(RecoveryConfig(), nq=NQ, nv=NV, q_indices=np.arange(7, 19))
    np.testing.assert_allclose(rec.level_stance(np.array([0.0, 0.0, -1.0])), nominal_joint_vector(), atol=1e-9)
    a = np.deg2rad(10.0)
    q = rec.level_stance(np.array([0.0, math.sin(a), -math.cos(a)]))  # gravity toward +y: the left side is down
    z = {leg: foot_position(q[3 * i:3 * i + 3], side_sign(leg))[2] for i, leg in enumerate(LEGS)}
    z0 = {leg: foot_position(nominal_joint_vector()[3 * i:3 * i + 3], side_sign(leg)) for i, leg in enumerate(LEGS)}
    for leg in LEGS:
        y = P_BH[leg][1] + z0[leg][1]
        expected = z0[leg][2] - RecoveryConfig().level_gain * math.tan(a) * y
        assert z[leg] == pytest.approx(expected, abs=1e-3)
    assert z["FL"] < z["FR"] and z["RL"] < z["RR"]


@pytest.mark.parametrize("roll_deg", [170.0, -170.0, 95.0])
def test_recovery_rights_a_go2_from_its_back_and_side(roll_deg):
    """The Go2 plant dropped on its back (either way) or its side, under FallDetector + RecoverySequence alone:
    the roll-over lands it on its belly, it rises, and the recovery ends upright within 12 s in one attempt."""
    from pydrake.math import RigidTransform
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, Multiplexer

    from leglab.models.go2 import Go2PlantConfig, make_go2_plant
    from leglab.systems.quadruped.fall_detector import base_tilt

    builder = DiagramBuilder()
    go2 = make_go2_plant(builder, Go2PlantConfig(time_step=0.01))
    plant = go2.plant
    state = plant.get_state_output_port(go2.model)
    fall = builder.AddSystem(FallDetector(NQ + NV, period_sec=0.02))
    rec = builder.AddSystem(RecoverySequence(RecoveryConfig(), nq=NQ, nv=NV, q_indices=go2.q_indices))
    mux = builder.AddSystem(Multiplexer([12, 12]))
    zeros = builder.AddSystem(ConstantVectorSource(np.zeros(12)))
    builder.Connect(state, fall.get_input_port())
    builder.Connect(fall.get_fallen_output_port(), rec.get_fallen_input_port())
    builder.Connect(state, rec.get_plant_state_input_port())
    builder.Connect(rec.get_joint_targets_output_port(), mux.get_input_port(0))
    builder.Connect(zeros.get_output_port(), mux.get_input_port(1))
    builder.Connect(mux.get_output_port(), plant.get_desired_state_input_port(go2.model))
    diagram = builder.Build()
    sim = Simulator(diagram)
    context = sim.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(pc, go2.model, np.concatenate([[1, 0, 0, 0, 0, 0, 0], list(FOLDED_POSE)]))
    plant.SetFreeBodyPose(pc, go2.base, RigidTransform(RollPitchYaw(np.deg2rad(roll_deg), 0.1, 0.5), [0, 0, 0.25]))
    sim.Initialize()
    rc = rec.GetMyContextFromRoot(context)
    modes, tilt = set(), []
    for k in range(1, 241):  # 0.05 s samples; the harness has no locomotion slot, so it stops at the hand-over
        sim.AdvanceTo(0.05 * k)
        mode = int(rec.get_mode_output_port().Eval(rc)[0])
        if modes >= {RELAX, RISE} and mode == NORMAL:
            break
        modes.add(mode)
        tilt.append(base_tilt(plant.GetPositions(pc, go2.model)[0:4]))
    assert mode == NORMAL, f"modes visited {sorted(modes)}"
    assert ROLL in modes and rec.get_attempts_output_port().Eval(rc)[0] == 1
    assert max(tilt[-19:]) < np.deg2rad(25.0)  # upright for the last second of RISE


def test_stand_controller_ramps_between_righting_and_nominal():
    stand = StandController(nq=NQ, nv=NV, q_nominal=np.arange(12.0))
    np.testing.assert_array_equal(stand.targets(_state(0.2)[0:4], 0.0), np.arange(12.0))
    left = stand.targets(_state(np.deg2rad(90))[0:4], 1.0)  # roll +90: the right side is down
    right = stand.targets(_state(np.deg2rad(-90))[0:4], 1.0)
    np.testing.assert_allclose(left[0::3], -right[0::3])  # hips mirrored
    context = stand.CreateDefaultContext()
    stand.get_plant_state_input_port().FixValue(context, _state(np.deg2rad(90)))
    _advance(stand, context, 0.5)  # lying: the righting weight rises at 1 / ramp_sec
    half = stand.get_joint_targets_output_port().Eval(context)
    w = (half - np.arange(12.0)) / (left - np.arange(12.0))
    np.testing.assert_allclose(w, 0.5, atol=0.021)  # one 0.02 s update either way
    _advance(stand, context, 1.5)
    np.testing.assert_allclose(stand.get_joint_targets_output_port().Eval(context), left)


# --- LegOdometry ---------------------------------------------------------------------------------
def test_odometry_kinematics_of_a_still_foot():
    """A base moving at v, turning at w, over still feet: Eq. 2 returns v from every leg."""
    q = nominal_joint_vector()
    v = np.array([0.3, -0.1, 0.05])
    w = np.array([0.0, 0.0, 0.4])
    qd = np.zeros(12)
    for i, leg in enumerate(LEGS):
        s = side_sign(leg)
        p_BF = P_BH[leg] + foot_position(q[3 * i:3 * i + 3], s)
        # foot still in W: d/dt p_BF (in B) = -v - w x p_BF
        qd[3 * i:3 * i + 3] = np.linalg.solve(foot_jacobian(q[3 * i:3 * i + 3], s), -v - np.cross(w, p_BF))
    v_legs = leg_velocities(q, qd, w)
    np.testing.assert_allclose(v_legs, np.tile(v, (4, 1)), atol=1e-9)
    np.testing.assert_allclose(odometry_velocity(v_legs + np.array([[0, 0, 0], [9, 9, 9], [0, 0, 0], [0, 0, 0]]),
                                                 [1, 0, 1, 1]), v, atol=1e-9)  # only the feet in contact count
    np.testing.assert_array_equal(odometry_velocity(v_legs, [0, 0, 0, 0]), np.zeros(3))


# --- StuckDetector -------------------------------------------------------------------------------
def test_stuck_detector_on_constructed_inputs():
    c = StuckDetectorConfig(filter_sec=0.0)
    stuck = StuckDetector(c)
    context = stuck.CreateDefaultContext()
    stuck.get_base_velocity_input_port().FixValue(context, [0.01, 0.0, 0.0])
    stuck.get_command_input_port().FixValue(context, [0.5, 0.0, 0.0])
    stuck.get_paused_input_port().FixValue(context, [0.0])
    _advance(stuck, context, 1.9)
    assert stuck.get_stuck_output_port().Eval(context)[0] == 0.0
    _advance(stuck, context, 2.1)
    assert stuck.get_stuck_output_port().Eval(context)[0] == 1.0
    stuck.get_command_input_port().FixValue(context, [0.0, 0.0, 0.0])  # no motion commanded: never stuck
    _advance(stuck, context, 5.0)
    assert stuck.get_stuck_output_port().Eval(context)[0] == 0.0


# --- EscapeStrategy ------------------------------------------------------------------------------
def _escape_trace(strategy: str, seed: int, seconds: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    esc = EscapeStrategy(EscapeConfig(strategy=strategy, max_escape_sec=100.0), seed=0)
    context = esc.CreateDefaultContext()
    esc.set_seed(context, seed)
    esc.get_stuck_input_port().FixValue(context, [1.0])
    esc.get_speed_input_port().FixValue(context, [0.0])  # never escapes
    esc.get_navigation_command_input_port().FixValue(context, [0.5, 0.0, 0.0])
    sim = Simulator(esc, context)
    times, commands = [], []
    for k in range(1, int(seconds / 0.02)):
        sim.AdvanceTo(0.02 * k + 0.001)
        times.append(0.02 * k + 0.001)
        commands.append(esc.get_command_output_port().Eval(context).copy())
    return np.array(times), np.array(commands)


def test_random_choice_draws_from_the_27_commands_held_0_3_s():
    table = choice_commands(EscapeConfig())
    assert table.shape == (27, 3) and len({tuple(r) for r in table}) == 27
    t, cmds = _escape_trace("random_choice", seed=3)
    assert all(any(np.allclose(c, r) for r in table) for c in cmds)
    changes = t[1:][np.any(np.diff(cmds, axis=0) != 0, axis=1)]
    # a new draw only at the re-evaluations, every 0.3 s after the escape started at t = 0
    assert len(changes) >= 3
    assert np.all(np.abs((changes - 0.001) / 0.3 - np.round((changes - 0.001) / 0.3)) < 0.07)
    np.testing.assert_array_equal(cmds, _escape_trace("random_choice", seed=3)[1])  # seeded, repeatable
    assert not np.array_equal(cmds, _escape_trace("random_choice", seed=4)[1])


def test_random_uniform_draws_inside_the_limits():
    c = EscapeConfig()
    _, cmds = _escape_trace("random_uniform", seed=5, seconds=6.0)
    lo = [c.vx_limits_mps[0], c.vy_limits_mps[0], c.wz_limits_radps[0]]
    hi = [c.vx_limits_mps[1], c.vy_limits_mps[1], c.wz_limits_radps[1]]
    assert np.all(cmds >= lo) and np.all(cmds <= hi)
    table = choice_commands(c)
    assert not any(np.allclose(cmds[0], r) for r in table)
    assert len({tuple(r) for r in cmds}) >= 10


def test_escape_passes_navigation_through_and_ends_on_motion():
    esc = EscapeStrategy(EscapeConfig(min_escape_sec=0.3), seed=1)
    context = esc.CreateDefaultContext()
    esc.get_stuck_input_port().FixValue(context, [0.0])
    esc.get_speed_input_port().FixValue(context, [0.0])
    esc.get_navigation_command_input_port().FixValue(context, [0.4, 0.1, 0.2])
    _advance(esc, context, 0.1)
    np.testing.assert_array_equal(esc.get_command_output_port().Eval(context), [0.4, 0.1, 0.2])
    esc.get_stuck_input_port().FixValue(context, [1.0])
    _advance(esc, context, 0.2)
    assert esc.get_escaping_output_port().Eval(context)[0] == 1.0
    esc.get_stuck_input_port().FixValue(context, [0.0])
    esc.get_speed_input_port().FixValue(context, [0.5])  # moving again
    _advance(esc, context, 0.9)
    assert esc.get_escaping_output_port().Eval(context)[0] == 0.0
    assert esc.get_escape_count_output_port().Eval(context)[0] == 1.0


# --- RangeScan and PathFollower ------------------------------------------------------------------
def test_ray_casts_hit_boxes_at_their_faces():
    boxes = np.array([[2.0, 0.0, 0.5, 0.5, 0.0], [0.0, -1.0, 0.2, 0.2, np.pi / 4]])
    dirs = np.array([[1.0, 0.0], [0.0, -1.0], [-1.0, 0.0]])
    r = cast_rays((0.0, 0.0), dirs, boxes, 5.0)
    np.testing.assert_allclose(r, [1.5, 1.0 - 0.2 * math.sqrt(2), 5.0], atol=1e-9)
    scan = RangeScan(boxes, nq=NQ, nv=NV, angles_rad=[0.0, np.pi / 2])
    context = scan.CreateDefaultContext()
    scan.get_plant_state_input_port().FixValue(context, _state(yaw=-np.pi / 2))  # facing -y: box 2 ahead, box 1 left
    np.testing.assert_allclose(scan.get_ranges_output_port().Eval(context), [1.0 - 0.2 * math.sqrt(2), 1.5],
                               atol=1e-9)


def test_path_follower_steers_away_from_an_obstacle():
    c = PathFollowerConfig()
    angles = np.linspace(-np.pi / 2, np.pi / 2, 37)
    free = np.full(37, 2.0)
    assert repulsive_vy(free, angles, c) == 0.0
    left = free.copy()
    left[angles > 0.3] = 0.35  # an obstacle on the left
    assert repulsive_vy(left, angles, c) < -0.05
    right = free.copy()
    right[angles < -0.3] = 0.35
    assert repulsive_vy(right, angles, c) > 0.05
    # closed loop over the ray casts: a pillar just left of a straight path
    pillar = np.array([[1.0, 0.25, 0.125, 0.125, 0.0]])
    follower = PathFollower([[0, 0], [3, 0]], c, nq=NQ, nv=NV, angles_rad=angles)
    scan = RangeScan(pillar, nq=NQ, nv=NV, angles_rad=angles)
    cmd, _ = follower.command(0.5, 0.0, 0.0, scan.scan(0.5, 0.0, 0.0))
    assert cmd[0] > 0.3 and cmd[1] < -0.05  # walks on, pushed to the right
    cmd, _ = follower.command(0.5, 0.0, 0.0, free)
    assert abs(cmd[1]) < 1e-12 and abs(cmd[2]) < 1e-9
    cmd, _ = follower.command(0.0, -0.5, 0.0, free)  # right of the path: turns left toward it
    assert cmd[2] > 0.3


# --- the course ----------------------------------------------------------------------------------
def test_shipped_course_has_the_qrc_sections():
    course = load_course(COURSE_FILES["qrc"])
    kinds = {s.kind for s in course.sections}
    assert len(course.sections) >= 5 and {"ramps", "steps", "obstacles", "narrow", "bar_grid"} <= kinds
    assert len(course_boxes(course)) > 20 and len(obstacle_rectangles(course)) >= 6
    assert section_index(course, -0.5) == -1 and section_index(course, course.goal_x_m + 0.1) == len(course.sections)
    boxes = [CourseBox(center_m=[0.5, 0.0, 0.05], size_m=[0.2, 0.2, 0.1])]
    small = CourseConfig(sections=[CourseSection(kind="boxes", x_start_m=1.0, boxes=boxes)], corridor_width_m=0)
    assert course_boxes(small)[0].center_m == [1.5, 0.0, 0.05]


def test_the_path_follower_walks_over_the_goal_line_of_every_shipped_course():
    """The follower stops within goal_tolerance_m of the last waypoint: a path that ended on the goal line left
    runs standing 0.1 m short of it until the time limit."""
    c = PathFollowerConfig()
    angles = np.linspace(-np.pi / 2, np.pi / 2, 37)
    for name, path in COURSE_FILES.items():
        course = load_course(path)
        follower = PathFollower(course.waypoints_m, c, nq=NQ, nv=NV, angles_rad=angles)
        y_goal = float(np.interp(course.goal_x_m, *np.array(course.waypoints_m).T))
        for x in (course.goal_x_m - 0.3, course.goal_x_m - 0.05):
            cmd, _ = follower.command(x, y_goal, 0.0, np.full(37, 2.0))
            assert cmd[0] > 0.3, (name, x, cmd)


# --- closed loop on the simulated Go2 ------------------------------------------------------------
def _policy_fn():
    model = sb3_runner.load_model(POLICY, observation_space=gym.spaces.Box(-np.inf, np.inf, (202,), np.float32),
                                  action_space=gym.spaces.Box(-1.0, 1.0, (13,), np.float32))
    return sb3_runner.policy_fn(model, "training/policies/go2/vecnormalize.pkl")


def _walk(course: CourseConfig, seconds: float, *, slots=("stand", "policy", "policy")):
    """Runs the course diagram; returns per-0.05 s samples of time, true v_WB_B, odometry, stuck, x."""
    import torch

    torch.set_num_threads(1)
    h = make_go2_course(Go2CourseConfig(slots=list(slots)), course=course,
                        policy=_policy_fn() if "policy" in slots else None)
    sim = Simulator(h.diagram)
    context = sim.get_context()
    h.initialize(context)
    sim.Initialize()
    rows = []
    nq = h.plant.num_positions()
    for k in range(1, int(seconds / 0.05) + 1):
        sim.AdvanceTo(0.05 * k)
        x = h.output(context, "plant_state")
        v_B = rotation_wb(x[0:4]).T @ x[nq + 3:nq + 6]
        rows.append(np.r_[0.05 * k, v_B, h.output(context, "odometry_velocity"), h.output(context, "stuck"), x[4],
                          h.output(context, "escaping")])
    return np.array(rows)


def _flat(wall_x: float | None = None) -> CourseConfig:
    sections = []
    if wall_x is not None:
        sections = [CourseSection(kind="boxes", x_start_m=wall_x, length_m=0.2,
                                  boxes=[CourseBox(center_m=[0.1, 0.0, 0.25], size_m=[0.2, 1.5, 0.5])])]
    return CourseConfig(sections=sections, waypoints_m=[[0.0, 0.0], [20.0, 0.0]], goal_x_m=20.0, corridor_width_m=0)


def test_odometry_tracks_the_true_base_velocity_on_flat_ground():
    rows = _walk(_flat(), 6.0)
    walking = rows[rows[:, 0] >= 2.0]
    true_xy, odo_xy = walking[:, 1:3], walking[:, 4:6]
    assert np.mean(true_xy[:, 0]) > 0.25  # it walks
    # averaged over the walk the estimate matches within 0.06 m/s; sample by sample within 0.15 m/s RMS
    assert np.all(np.abs(odo_xy.mean(axis=0) - true_xy.mean(axis=0)) < 0.06)
    assert np.sqrt(np.mean(np.sum((odo_xy - true_xy) ** 2, axis=1))) < 0.15
    assert walking[:, 7].max() == 0.0  # never stuck while walking


def test_stuck_fires_within_2_5_s_on_a_trapped_robot():
    """Walking into a wall: the detector fires within 2.5 s of the base stalling, and not before."""
    rows = _walk(_flat(wall_x=1.2), 6.5)
    t, x = rows[:, 0], rows[:, 8]
    # ground truth: the first time the base gains less than 3 cm along x over the next 1 s (20 samples)
    onset = next(t[i] for i in range(len(t) - 20) if t[i] > 1.0 and np.max(x[i + 1:i + 21]) - x[i] < 0.03)
    fired = t[rows[:, 7] > 0.5]
    assert len(fired) > 0, onset
    assert onset - 0.3 <= fired[0] <= onset + 2.5, (onset, fired[0])
    assert np.all(np.diff(x[t < onset - 0.5]) > -0.02)  # it walked toward the wall until then


# --- the verbs ------------------------------------------------------------------------------------
def test_event_matching_for_precision_and_recall():
    assert match_events(np.array([5.0, 20.0]), np.array([5.5, 40.0])) == (1, 1)
    assert match_events(np.array([]), np.array([3.0])) == (0, 0)


@pytest.mark.slow
def test_run_and_eval_go2_course_write_their_outputs(tmp_path, capsys):
    assert cli.main(["run", "go2-course", "--seed", "1", "--time-limit", "2", "--plots", str(tmp_path)]) == 0
    assert (tmp_path / "go2_course_timeline.png").stat().st_size > 10_000
    out = tmp_path / "eval"
    assert cli.main(["eval", "go2-course", "--runs", "1", "--falls", "2", "--time-limit", "2", "--out", str(out),
                     "--set", "fall_time_sec=2", "--set", "strategies=[random_uniform]",
                     "--set", "autonomy.slots=[stand,prior,prior]"]) == 0
    report = (out / "report.md").read_text()
    assert "| random_uniform | 1 |" in report and "| flat | 1 |" in report and "precision" in report
    merged = tmp_path / "merged"  # the same course table rebuilt from the run log
    assert cli.main(["eval", "go2-course", "--time-limit", "2", "--out", str(merged), "--set",
                     f"from_logs=[{out / 'eval_runs.log'}]", "--set", "strategies=[random_uniform]"]) == 0
    row = [line for line in report.splitlines() if line.startswith("| random_uniform | 1 |")][0]
    assert row in (merged / "report.md").read_text()
