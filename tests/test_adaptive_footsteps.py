"""IS-MPC with automatic footstep placement and step timing adaptation: fixed mode unchanged (the same as a
recording of the fixed-footstep controller: bit-identical on the CPU that recorded it, see `assert_matches_recording`), kinematic boxes respected, ZMP boxes following the chosen footsteps,
the swing target frozen at the end of a swing, and timing adaptation on a constructed infeasible case."""

from __future__ import annotations

import os

import numpy as np
import pytest

from leglab.errors import UsageError
from leglab.systems.controllers.adaptive_is_mpc_problem import AdaptiveIsMpcProblem
from leglab.systems.controllers.is_mpc import IsMpc, IsMpcConfig
from leglab.systems.controllers.is_mpc_problem import IsMpcProblem, MpcStatus, OsqpSettings, StepTimingConfig
from leglab.systems.controllers.lip import lip_discrete_matrices
from leglab.systems.planners.footstep_plan import LEFT, FootstepPlan
from leglab.systems.planners.footstep_planner import FootstepPlannerConfig, plan_footsteps

DATA = os.path.join(os.path.dirname(__file__), "data")
TOL = 2e-3  # m: OSQP tolerances are 1e-4


def g1_plan(segments=((8.0, 0.2, 0.0, 0.0),)) -> FootstepPlan:
    """The G1 walking timing and stance (T_ss 0.6 s, T_ds 0.2 s, feet 0.237 m apart)."""
    return plan_footsteps(FootstepPlannerConfig(
        ss_duration=0.6, ds_duration=0.2, initial_left=[0.0, 0.1185, 0.0], initial_right=[0.0, -0.1185, 0.0],
        lateral_offset=0.1185, velocity_segments=[list(s) for s in segments]))


def record_fixed(ticks: int = 400) -> np.ndarray:
    """The fixed-footstep IS-MPC on an exact LIP along a turning plan (how tests/data/is_mpc_fixed_reference.npy
    was recorded, before footstep adaptation existed)."""
    plan = plan_footsteps(FootstepPlannerConfig(velocity_segments=[[4.0, 0.15, 0.0, 0.2], [3.0, 0.1, 0.03, -0.2]]))
    problem = IsMpcProblem(IsMpcConfig())
    Ad, Bd = lip_discrete_matrices(problem.eta, 0.01)
    xx, xy = np.zeros(3), np.zeros(3)
    warm = (None, None)
    out = []
    for k in range(ticks):
        sol = problem.solve(xx, xy, plan, 0.01 * k, *warm)
        warm = problem.shifted_warm_start(sol.primal, sol.dual)
        out.append(np.concatenate([sol.zmp_velocity, sol.predicted_zmp[::10].ravel(), [sol.status, sol.iterations]]))
        xx, xy = Ad @ xx + Bd * sol.zmp_velocity[0], Ad @ xy + Bd * sol.zmp_velocity[1]
    return np.array(out)


def assert_matches_recording(actual: np.ndarray, name: str, atol: float) -> None:
    """``actual`` against tests/data/``name``: bit-identical on the machine that recorded it (checked then), and
    within ``atol`` on others. numpy picks its SIMD kernels by CPU (AVX-512 or AVX2), so another CPU changes the
    last bits of a matrix product, and a closed loop carries them on (measured on an AVX2 machine: 4e-12 for the
    fixed IS-MPC, 2e-8 adaptive, 2e-6 m after the 4 s walk). A change of the controller moves them by far more."""
    recorded = np.load(os.path.join(DATA, name))
    assert actual.shape == recorded.shape
    if not np.array_equal(actual, recorded):
        np.testing.assert_allclose(actual, recorded, rtol=0.0, atol=atol)


def test_fixed_mode_matches_the_recording():
    assert_matches_recording(record_fixed(), "is_mpc_fixed_reference.npy", atol=1e-9)


def record_adaptive(ticks: int = 450) -> np.ndarray:
    """Adaptive footsteps on an exact LIP along a short turning G1 plan (its end inside the horizon, so fewer valid
    slots), pushed at mid single support (the footsteps move 7 cm) and then too hard (softened, infeasible): per
    second tick the ZMP velocity, status, iterations, the slack and footstep variables, every 15th ZMP variable,
    every 31st dual and the chosen footsteps (how tests/data/is_mpc_adaptive_reference.npy was recorded, before
    the tick was sped up)."""
    plan = plan_footsteps(FootstepPlannerConfig(
        ss_duration=0.6, ds_duration=0.2, initial_left=[0.0, 0.1185, 0.0], initial_right=[0.0, -0.1185, 0.0],
        lateral_offset=0.1185, velocity_segments=[[1.6, 0.15, 0.0, 0.3]]))
    problem = AdaptiveIsMpcProblem(IsMpcConfig(h=0.66, footsteps="adaptive"))
    cfg, N = problem.config, problem.N
    Ad, Bd = lip_discrete_matrices(problem.eta, cfg.dt)
    mid = 0.5 * (plan.footsteps[0, :2] + plan.footsteps[1, :2])
    xx, xy = np.array([mid[0], 0.0, mid[0]]), np.array([mid[1], 0.0, mid[1]])
    warm, chosen, first = (None, None), None, None
    out = []
    for k in range(ticks):
        t = k * cfg.dt
        xy[1] += {300: -0.15, 400: 0.5}.get(k, 0.0)  # m/s
        sol = problem.solve(xx, xy, plan, t, *warm, chosen=chosen)
        nxt = plan.first_unlanded(t + cfg.dt)
        warm = problem.shifted_warm_start(sol.primal, sol.dual, 0 if first is None else nxt - first)
        first, chosen = nxt, sol.footsteps
        if k % 2 == 0:
            out.append(np.concatenate([sol.zmp_velocity, [sol.status, sol.iterations], sol.primal[2 * N:],
                                       sol.primal[:2 * N:15], sol.dual[::31], sol.footsteps[:, :2].ravel()]))
        xx, xy = Ad @ xx + Bd * sol.zmp_velocity[0], Ad @ xy + Bd * sol.zmp_velocity[1]
    return np.array(out)


def test_adaptive_mode_matches_the_recording():
    """The adaptive-footstep tick (solved, with fewer valid slots at the plan's end, and softened) gives the same
    QP solutions, iteration counts and footsteps as before it was sped up (every README figure was measured on that
    code)."""
    assert_matches_recording(record_adaptive(), "is_mpc_adaptive_reference.npy", atol=1e-6)


def test_zmp_reference_weights_reproduce_the_reference():
    plan = g1_plan([(4.0, 0.15, 0.0, 0.3), (2.0, 0.0, 0.05, 0.0)])
    t = np.linspace(-1.0, plan.t_end + 1.0, 2001)
    A, theta = plan.zmp_reference_weights(t)
    r = plan.zmp_reference(t)
    np.testing.assert_allclose(A @ plan.footsteps[:, :3], r[:, :3], atol=1e-12)
    np.testing.assert_allclose(theta, r[:, 3], atol=1e-12)


def pushed_solve(vy: float, segments=((8.0, 0.2, 0.0, 0.0),), adaptive=True, chosen=None, t_in_ss=0.3):
    plan = g1_plan(segments)
    t = plan.step_start_time(3) + t_in_ss
    F = plan.footsteps[3]  # support sole of step 3
    cfg = IsMpcConfig(h=0.66, footsteps="adaptive" if adaptive else "fixed")
    problem = AdaptiveIsMpcProblem(cfg) if adaptive else IsMpcProblem(cfg)
    xx, xy = np.array([F[0], 0.2, F[0]]), np.array([F[1], vy, F[1]])
    return plan, t, problem, problem.solve(xx, xy, plan, t, chosen=chosen, soften=False)


@pytest.mark.parametrize("vy", [-0.3, -0.35])
def test_push_that_fixed_footsteps_cannot_take_is_feasible_with_boxes_respected(vy):
    plan, t, _, fixed = pushed_solve(vy, adaptive=False)
    assert fixed.status == MpcStatus.INFEASIBLE
    plan, t, problem, sol = pushed_solve(vy)
    assert sol.status == MpcStatus.SOLVED
    ad = problem.config.adaptation
    F, nominal = sol.footsteps, plan.footsteps
    first = plan.first_unlanded(t)
    np.testing.assert_array_equal(F[:first], nominal[:first])  # landed footsteps untouched
    moved = np.abs(F[first:, :2] - nominal[first:, :2]).max()
    assert moved > 0.01  # the footsteps really moved
    for j in range(first, min(first + ad.max_footsteps, plan.num_footsteps)):
        th = nominal[j - 1, 3]
        R = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])
        rel, rel_nom = R @ (F[j, :2] - F[j - 1, :2]), R @ (nominal[j, :2] - nominal[j - 1, :2])
        assert abs(rel[0] - rel_nom[0]) <= ad.box_forward + TOL
        assert abs(rel[1] - rel_nom[1]) <= ad.box_lateral + TOL
        side = 1.0 if plan.feet[j] == LEFT else -1.0
        assert side * rel[1] >= ad.min_lateral_separation - TOL
        np.testing.assert_array_equal(F[j, 2:], nominal[j, 2:])  # height and orientation stay the planner's


def test_zmp_boxes_follow_the_chosen_footsteps():
    plan, t, problem, sol = pushed_solve(-0.37)
    cfg = problem.config
    chosen = plan.with_footsteps(sol.footsteps)
    times = t + cfg.dt * np.arange(1, problem.N + 1)
    centre = chosen.zmp_reference(times)
    np.testing.assert_allclose(sol.zmp_reference[:, :2], centre[:, :2], atol=1e-9)
    d = sol.predicted_zmp - centre[:, :2]
    c, s = np.cos(centre[:, 3]), np.sin(centre[:, 3])
    assert np.all(np.abs(c * d[:, 0] + s * d[:, 1]) <= cfg.zmp_half_length + TOL)
    assert np.all(np.abs(-s * d[:, 0] + c * d[:, 1]) <= cfg.zmp_half_width + TOL)
    # in the next single support the ZMP sits on the chosen swing target, outside the nominal footstep's box
    j = plan.first_unlanded(t)
    in_next_ss = (times > plan.step_start_time(4) + 0.05) & (times < plan.step_start_time(4) + 0.55)
    off_nominal = np.abs(sol.predicted_zmp[in_next_ss, 1] - plan.footsteps[j, 1])
    assert np.abs(sol.footsteps[j, 1] - plan.footsteps[j, 1]) > cfg.zmp_half_width
    assert off_nominal.max() > cfg.zmp_half_width


def test_swing_target_is_frozen_at_the_end_of_the_swing():
    plan, t, problem, sol = pushed_solve(-0.1)
    j = plan.first_unlanded(t)
    chosen = plan.footsteps.copy()
    chosen[j, 1] -= 0.03  # what an earlier tick chose
    late = problem.config.adaptation.freeze_time - 0.05
    _, _, _, frozen = pushed_solve(-0.1, chosen=chosen, t_in_ss=0.6 - late)
    np.testing.assert_allclose(frozen.footsteps[j, :2], chosen[j, :2], atol=1e-6)
    _, _, _, free = pushed_solve(-0.1, chosen=chosen, t_in_ss=0.3)
    assert abs(free.footsteps[j, 1] - chosen[j, 1]) > 1e-3


def test_adaptive_needs_the_persistent_solver():
    with pytest.raises(UsageError):
        AdaptiveIsMpcProblem(IsMpcConfig(footsteps="adaptive", solver="drake_osqp"))
    with pytest.raises(UsageError):
        IsMpcProblem(IsMpcConfig(footsteps="sideways"))


def mpc_tick(config: IsMpcConfig, plan: FootstepPlan, t: float, p: np.ndarray, v: np.ndarray):
    """One initialization tick of the IsMpc system with fixed inputs; returns (system, context)."""
    from pydrake.common.value import AbstractValue

    mpc = IsMpc(config)
    context = mpc.CreateDefaultContext()
    context.SetTime(t)
    mpc.get_com_position_input_port().FixValue(context, p)
    mpc.get_com_velocity_input_port().FixValue(context, v)
    mpc.get_footstep_plan_input_port().FixValue(context, AbstractValue.Make(plan))
    state = mpc.AllocateDiscreteVariables()
    mpc.CalcForcedDiscreteVariableUpdate(context, state)
    context.SetDiscreteState(state)
    return mpc, context


@pytest.mark.parametrize("footsteps", ["fixed", "adaptive"])
def test_step_timing_adaptation_on_a_constructed_infeasible_case(footsteps):
    # mid single support of step 3 (left support), the CoM thrown 0.3 m/s (fixed) / 0.4 m/s (adaptive) towards
    # the swing side: infeasible with the nominal timing, feasible with a shorter single support
    plan = g1_plan()
    t = plan.step_start_time(3) + 0.2
    F = plan.footsteps[3]
    vy = -0.3 if footsteps == "fixed" else -0.4
    p, v = np.array([F[0], F[1], 0.66]), np.array([0.2, vy, 0.0])
    base = IsMpcConfig(h=0.66, footsteps=footsteps)
    mpc, context = mpc_tick(base, plan, t, p, v)
    assert mpc.get_solver_status_output_port().Eval(context)[0] == MpcStatus.INFEASIBLE
    assert mpc.get_time_shift_output_port().Eval(context)[0] == 0.0
    timed = IsMpcConfig(h=0.66, footsteps=footsteps, step_timing=StepTimingConfig(enabled=True))
    mpc, context = mpc_tick(timed, plan, t, p, v)
    assert mpc.get_solver_status_output_port().Eval(context)[0] == MpcStatus.SOLVED
    shift = mpc.get_time_shift_output_port().Eval(context)[0]
    assert shift in timed.step_timing.reductions
    # the first feasible reduction is the one taken: every smaller one is infeasible
    problem = IsMpcProblem(base) if footsteps == "fixed" else AdaptiveIsMpcProblem(base)
    x0x, x0y = np.array([p[0], v[0], p[0]]), np.array([p[1], v[1], p[1]])
    for r in timed.step_timing.reductions:
        if r >= shift:
            break
        assert problem.solve(x0x, x0y, plan.shifted(r), t, soften=False).status == MpcStatus.INFEASIBLE
    walked = mpc.get_footstep_plan_output_port().Eval(context)
    assert walked.phase_at(t).remaining_swing_time == pytest.approx(plan.phase_at(t).remaining_swing_time - shift)


def test_is_mpc_outputs_the_footsteps_it_chose():
    plan = g1_plan()
    t = plan.step_start_time(3) + 0.3
    F = plan.footsteps[3]
    mpc, context = mpc_tick(IsMpcConfig(h=0.66, footsteps="adaptive"), plan, t, np.array([F[0], F[1], 0.66]),
                            np.array([0.2, -0.3, 0.0]))
    assert mpc.get_solver_status_output_port().Eval(context)[0] == MpcStatus.SOLVED
    walked = mpc.get_footstep_plan_output_port().Eval(context)
    chosen = mpc.get_chosen_footsteps_output_port().Eval(context).reshape(-1, 4)
    j = plan.first_unlanded(t)
    np.testing.assert_allclose(chosen[0], walked.footsteps[j])
    assert abs(walked.footsteps[j, 1] - plan.footsteps[j, 1]) > 0.01
    np.testing.assert_array_equal(walked.footsteps[:j], plan.footsteps[:j])


@pytest.mark.slow
def test_fixed_footsteps_closed_loop_matches_the_recording():
    """4 s of the default G1 walk with fixed footsteps and the ID QP on OSQP (the controller before footstep
    adaptation, DAQP, the cached references, the monitor pre-check and the plan reuse existed): the same plant
    state (tests/data/walk_fixed_osqp_state_4s.npy, recorded before those changes; to the last bit on its CPU)."""
    import dataclasses

    from pydrake.systems.analysis import Simulator

    from leglab.diagrams.humanoid_walking import HumanoidWalkingConfig, make_humanoid_walking

    config = HumanoidWalkingConfig()
    config = dataclasses.replace(config, id_qp=dataclasses.replace(config.id_qp, solver="osqp"))
    handles = make_humanoid_walking(config)
    simulator = Simulator(handles.diagram)
    handles.set_initial_state(simulator.get_mutable_context())
    simulator.Initialize()
    simulator.AdvanceTo(4.0)
    state = handles.output("plant_state", simulator.get_context())
    assert_matches_recording(state, "walk_fixed_osqp_state_4s.npy", atol=1e-4)


@pytest.mark.slow
def test_g1_adaptive_footsteps_recover_a_push_that_fixed_footsteps_do_not():
    """A 40 N, 0.1 s torso push to the left (towards the stance foot) at mid single support of step 3 of the
    straight walk: fixed footsteps give up (mpc_failure, recovered up to 25 N in the battery), adaptive ones step
    and walk the plan to its end."""
    from leglab.examples.humanoid_walk import load_scenario
    from leglab.examples.push_battery import controller_config, push_time, recovers, scenario_config
    from leglab.systems.planners.footstep_planner import plan_footsteps

    base = scenario_config(load_scenario("straight"), "straight")
    outcomes = {}
    for controller in ("fixed", "adaptive"):
        config = controller_config(base, controller)
        plan = plan_footsteps(config.planner)
        outcomes[controller] = recovers(config, plan, push_time(plan, 3, "mid"), 90.0, 40.0)
    assert outcomes["fixed"] == (False, "mpc_failure")
    assert outcomes["adaptive"] == (True, "plan_finished")


@pytest.mark.parametrize("tail", ["truncated", "periodic", "anticipative"])
def test_adaptive_footsteps_drive_an_exact_lip_through_a_turning_plan(tail):
    """Closed loop on the exact LIP with every tail: always solved, the ZMP in the boxes of the chosen footsteps,
    and (nothing pushes it) the chosen footsteps within 3 cm of the plan's."""
    plan = g1_plan([(3.0, 0.15, 0.0, 0.25), (2.0, 0.1, 0.0, -0.25)])
    problem = AdaptiveIsMpcProblem(IsMpcConfig(h=0.66, footsteps="adaptive", tail=tail))
    cfg = problem.config
    Ad, Bd = lip_discrete_matrices(problem.eta, cfg.dt)
    mid = 0.5 * (plan.footsteps[0, :2] + plan.footsteps[1, :2])
    xx, xy = np.array([mid[0], 0.0, mid[0]]), np.array([mid[1], 0.0, mid[1]])
    warm, chosen, first = (None, None), None, None
    for k in range(int(plan.t_end / cfg.dt)):
        t = k * cfg.dt
        sol = problem.solve(xx, xy, plan, t, *warm, chosen=chosen)
        assert sol.status == MpcStatus.SOLVED
        nxt = plan.first_unlanded(t + cfg.dt)
        warm = problem.shifted_warm_start(sol.primal, sol.dual, 0 if first is None else nxt - first)
        first, chosen = nxt, sol.footsteps
        if k % 25 == 0:
            d = sol.predicted_zmp - sol.zmp_reference[:, :2]
            c, s = np.cos(sol.zmp_reference[:, 3]), np.sin(sol.zmp_reference[:, 3])
            assert np.all(np.abs(c * d[:, 0] + s * d[:, 1]) <= cfg.zmp_half_length + TOL)
            assert np.all(np.abs(-s * d[:, 0] + c * d[:, 1]) <= cfg.zmp_half_width + TOL)
        xx, xy = Ad @ xx + Bd * sol.zmp_velocity[0], Ad @ xy + Bd * sol.zmp_velocity[1]
    assert np.abs(chosen[:, :2] - plan.footsteps[:, :2]).max() < 0.03


def test_osqp_scaling_off_solves_the_same_adaptive_qp():
    """``osqp.scaling=0`` (no Ruiz equilibration, which OSQP redoes at every matrix update) reaches the solver and
    gives the same closed loop on the exact LIP within OSQP's tolerance."""
    plan = g1_plan([(2.0, 0.15, 0.0, 0.25)])
    runs = {}
    for scaling in (10, 0):
        problem = AdaptiveIsMpcProblem(IsMpcConfig(h=0.66, footsteps="adaptive", osqp=OsqpSettings(scaling=scaling)))
        assert problem._osqp_settings["scaling"] == scaling
        cfg = problem.config
        Ad, Bd = lip_discrete_matrices(problem.eta, cfg.dt)
        mid = 0.5 * (plan.footsteps[0, :2] + plan.footsteps[1, :2])
        xx, xy = np.array([mid[0], 0.0, mid[0]]), np.array([mid[1], 0.0, mid[1]])
        warm, chosen, first, zmp = (None, None), None, None, []
        for k in range(int(plan.t_end / cfg.dt)):
            t = k * cfg.dt
            sol = problem.solve(xx, xy, plan, t, *warm, chosen=chosen)
            assert sol.status == MpcStatus.SOLVED
            nxt = plan.first_unlanded(t + cfg.dt)
            warm = problem.shifted_warm_start(sol.primal, sol.dual, 0 if first is None else nxt - first)
            first, chosen = nxt, sol.footsteps
            xx, xy = Ad @ xx + Bd * sol.zmp_velocity[0], Ad @ xy + Bd * sol.zmp_velocity[1]
            zmp.append([xx[2], xy[2]])
        runs[scaling] = (np.array(zmp), chosen)
    assert np.abs(runs[10][0] - runs[0][0]).max() < 2e-3  # m, the ZMP trajectories
    assert np.abs(runs[10][1][:, :2] - runs[0][1][:, :2]).max() < 2e-3  # m, the chosen footsteps
