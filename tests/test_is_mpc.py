"""IS-MPC: constraints and stability condition on random plans, both solver paths, move blocking, the LeafSystem
driving an ideal LIP in closed loop for 20+ steps, and status reporting on an infeasible plan."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from leglab.errors import UsageError
from leglab.systems.controllers.is_mpc import IsMpc, IsMpcConfig
from leglab.systems.controllers.is_mpc_problem import IsMpcProblem, MpcStatus, geometric_blocks
from leglab.systems.controllers.lip import lip_continuous_matrices, lip_discrete_matrices, stability_weights
from leglab.systems.planners.footstep_plan import FootstepPlan
from leglab.systems.planners.footstep_planner import FootstepPlanner, FootstepPlannerConfig, plan_footsteps

TOL = 2e-3  # m: OSQP tolerances are 1e-4 (absolute and relative)


def random_plan(seed: int) -> FootstepPlan:
    rng = np.random.default_rng(seed)
    segs = [[float(rng.uniform(2.0, 4.0)), float(rng.uniform(-0.05, 0.2)), float(rng.uniform(-0.05, 0.05)),
             float(rng.uniform(-0.3, 0.3))] for _ in range(3)]
    return plan_footsteps(FootstepPlannerConfig(velocity_segments=segs))


def check_solution(problem: IsMpcProblem, sol, x0x, x0y, plan, t):
    """Every predicted ZMP inside its rotated box; the stability condition with the configured tail."""
    cfg = problem.config
    r = sol.zmp_reference
    d = sol.predicted_zmp - r[:, :2]
    c, s = np.cos(r[:, 3]), np.sin(r[:, 3])
    local_x = c * d[:, 0] + s * d[:, 1]
    local_y = -s * d[:, 0] + c * d[:, 1]
    assert np.all(np.abs(local_x) <= cfg.zmp_half_length + TOL)
    assert np.all(np.abs(local_y) <= cfg.zmp_half_width + TOL)
    # stability: x_u - z0 = sum_i w_i zdot_i (+ tail), zdot from the predicted ZMP samples
    w = stability_weights(problem.eta, cfg.dt, problem.N)
    for a, x0 in enumerate((x0x, x0y)):
        z = np.concatenate([[x0[2]], sol.predicted_zmp[:, a]])
        zdot = np.diff(z) / cfg.dt
        horizon = float(w @ zdot)
        if cfg.tail == "periodic":
            horizon /= 1.0 - np.exp(-problem.eta * problem.N * cfg.dt)
        elif cfg.tail == "anticipative":
            ref = plan.zmp_reference(t + cfg.dt * np.arange(problem.N, problem.N + cfg.anticipative_tail_samples + 1))
            wt = stability_weights(problem.eta, cfg.dt, problem.N + cfg.anticipative_tail_samples)[problem.N:]
            horizon += float(wt @ (np.diff(ref[:, a]) / cfg.dt))
        xu = x0[0] + x0[1] / problem.eta
        assert horizon == pytest.approx(xu - x0[2], abs=TOL)


def run_lip(problem: IsMpcProblem, plan: FootstepPlan, t_end: float, check_every: int = 0):
    """IS-MPC (problem level) driving the exact discrete LIP; returns statuses and max |c - z|."""
    dt = problem.config.dt
    Ad, Bd = lip_discrete_matrices(problem.eta, dt)
    mid = 0.5 * (plan.footsteps[0, :2] + plan.footsteps[1, :2])
    xx, xy = np.array([mid[0], 0, mid[0]]), np.array([mid[1], 0, mid[1]])
    warm = (None, None)
    statuses, err = [], 0.0
    for k in range(int(round(t_end / dt))):
        t = k * dt
        sol = problem.solve(xx, xy, plan, t, *warm)
        statuses.append(int(sol.status))
        if check_every and k % check_every == 0:
            check_solution(problem, sol, xx, xy, plan, t)
        warm = problem.shifted_warm_start(sol.primal, sol.dual)
        xx, xy = Ad @ xx + Bd * sol.zmp_velocity[0], Ad @ xy + Bd * sol.zmp_velocity[1]
        err = max(err, abs(xx[0] - xx[2]), abs(xy[0] - xy[2]))
    return np.array(statuses), err, (xx, xy)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("tail", ["truncated", "periodic", "anticipative"])
def test_constraints_and_stability_on_random_plans(seed, tail):
    plan = random_plan(seed)
    problem = IsMpcProblem(IsMpcConfig(tail=tail))
    statuses, err, _ = run_lip(problem, plan, min(plan.t_end, 8.0), check_every=37)
    assert np.all(statuses == MpcStatus.SOLVED)
    assert err < 0.15


def test_move_blocking_and_drake_path_satisfy_constraints():
    plan = random_plan(3)
    for cfg in (IsMpcConfig(move_blocks=geometric_blocks(150)), IsMpcConfig(solver="drake_osqp")):
        problem = IsMpcProblem(cfg)
        assert problem.nb == (150 if not cfg.move_blocks else len(cfg.move_blocks))
        statuses, err, _ = run_lip(problem, plan, 6.0, check_every=53)
        assert np.all(statuses <= MpcStatus.INACCURATE)


def test_solver_paths_agree_with_a_tight_reference():
    plan = random_plan(4)
    x0x, x0y = np.array([0.01, 0.05, 0.0]), np.array([0.02, 0.1, 0.01])
    t = 2.5
    persistent = IsMpcProblem(IsMpcConfig())
    drake = IsMpcProblem(IsMpcConfig(solver="drake_osqp"))
    a = persistent.solve(x0x, x0y, plan, t)
    b = drake.solve(x0x, x0y, plan, t)
    assert a.status == MpcStatus.SOLVED and b.status == MpcStatus.SOLVED
    reference = ClarabelSolver().Solve(drake.prog)  # the MathematicalProgram as updated by the drake path
    assert reference.is_success()
    np.testing.assert_allclose(a.primal, reference.GetSolution(), atol=5e-3)
    np.testing.assert_allclose(b.primal, reference.GetSolution(), atol=5e-3)


class IdealLip(LeafSystem):
    """Continuous LIP on x and y driven by the ZMP velocity; outputs CoM position/velocity and the ZMP."""

    def __init__(self, eta: float, h: float, x0: np.ndarray):
        super().__init__()
        self._A, self._B = lip_continuous_matrices(eta)
        self._h = h
        self.DeclareContinuousState(6)
        self._x0 = x0
        self._u = self.DeclareVectorInputPort("zmp_velocity", 3)
        self.DeclareVectorOutputPort("com_position", 3, lambda c, o: o.SetFromVector(
            [self._xs(c)[0], self._xs(c)[3], h]), prerequisites_of_calc={self.all_state_ticket()})
        self.DeclareVectorOutputPort("com_velocity", 3, lambda c, o: o.SetFromVector(
            [self._xs(c)[1], self._xs(c)[4], 0.0]), prerequisites_of_calc={self.all_state_ticket()})
        self.DeclareVectorOutputPort("zmp", 3, lambda c, o: o.SetFromVector(
            [self._xs(c)[2], self._xs(c)[5], 0.0]), prerequisites_of_calc={self.all_state_ticket()})

    def _xs(self, context):
        return context.get_continuous_state_vector().CopyToVector()

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = self._xs(context)
        u = self._u.Eval(context)
        dx = np.concatenate([self._A @ x[:3] + self._B * u[0], self._A @ x[3:] + self._B * u[1]])
        derivatives.get_mutable_vector().SetFromVector(dx)

    def SetDefaultState(self, context, state):
        state.get_mutable_continuous_state().get_mutable_vector().SetFromVector(self._x0)


@pytest.mark.parametrize("state_feedback", ["closed_loop", "open_loop"])
def test_is_mpc_system_walks_an_ideal_lip_20_steps(state_feedback):
    """closed_loop: IS-MPC drives a continuous ideal LIP (the plant) fed back each tick. open_loop: the MPC
    integrates its own LIP (an unstable plant without feedback would diverge), whose state is the output."""
    planner_cfg = FootstepPlannerConfig(velocity_segments=[[12.0, 0.15, 0.0, 0.15], [10.0, 0.1, 0.0, -0.15]])
    mpc_cfg = IsMpcConfig(state_feedback=state_feedback)
    builder = DiagramBuilder()
    planner = builder.AddNamedSystem("planner", FootstepPlanner(planner_cfg))
    mpc = builder.AddNamedSystem("mpc", IsMpc(mpc_cfg))
    builder.Connect(planner.get_footstep_plan_output_port(), mpc.get_footstep_plan_input_port())
    if state_feedback == "closed_loop":
        lip = builder.AddNamedSystem("lip", IdealLip(mpc.eta, mpc_cfg.h, np.zeros(6)))
        builder.Connect(lip.GetOutputPort("com_position"), mpc.get_com_position_input_port())
        builder.Connect(lip.GetOutputPort("com_velocity"), mpc.get_com_velocity_input_port())
        builder.Connect(lip.GetOutputPort("zmp"), mpc.get_zmp_position_input_port())
        builder.Connect(mpc.get_desired_zmp_velocity_output_port(), lip.get_input_port())
        com_port, zmp_port = lip.GetOutputPort("com_position"), lip.GetOutputPort("zmp")
    else:
        rest = builder.AddSystem(ConstantVectorSource(np.array([0.0, 0.0, mpc_cfg.h])))
        still = builder.AddSystem(ConstantVectorSource(np.zeros(3)))
        builder.Connect(rest.get_output_port(), mpc.get_com_position_input_port())
        builder.Connect(still.get_output_port(), mpc.get_com_velocity_input_port())
        com_port, zmp_port = mpc.get_desired_com_position_output_port(), mpc.get_desired_zmp_position_output_port()
    logs = {}
    for name, port in (("zmp", zmp_port), ("com", com_port), ("status", mpc.get_solver_status_output_port()),
                       ("desired", mpc.get_desired_com_position_output_port())):
        logs[name] = builder.AddSystem(VectorLogSink(port.size(), publish_period=0.01))
        builder.Connect(port, logs[name].get_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    plan = planner.nominal_plan
    assert plan.num_footsteps - 3 >= 20
    sim.AdvanceTo(plan.t_end + 1.0)
    ctx = sim.get_context()
    zmp = logs["zmp"].FindLog(ctx).data().T
    com = logs["com"].FindLog(ctx).data().T
    times = logs["zmp"].FindLog(ctx).sample_times()
    status = logs["status"].FindLog(ctx).data()[0]
    assert np.all(status == MpcStatus.SOLVED)
    assert np.max(np.linalg.norm(com[:, :2] - zmp[:, :2], axis=1)) < 0.12  # bounded CoM-ZMP error
    # the ZMP stays in the moving box of the plan (up to the solver tolerance; open loop: 1 sample ahead)
    lead = 0.0 if state_feedback == "closed_loop" else mpc_cfg.reference_lookahead
    ref = plan.zmp_reference(times + lead)
    d = zmp[:, :2] - ref[:, :2]
    c, s = np.cos(ref[:, 3]), np.sin(ref[:, 3])
    assert np.all(np.abs(c * d[:, 0] + s * d[:, 1]) <= mpc_cfg.zmp_half_length + 5e-3)
    assert np.all(np.abs(-s * d[:, 0] + c * d[:, 1]) <= mpc_cfg.zmp_half_width + 5e-3)
    # it walks the plan: the CoM ends between the last two footsteps
    final_mid = 0.5 * (plan.footsteps[-1, :2] + plan.footsteps[-2, :2])
    assert np.linalg.norm(com[-1, :2] - final_mid) < 0.03
    assert np.linalg.norm(final_mid) > 2.0
    assert logs["desired"].FindLog(ctx).data()[2, 0] == pytest.approx(mpc_cfg.h)
    if state_feedback == "closed_loop":
        # the desired CoM output is the LIP one sample ahead
        desired = logs["desired"].FindLog(ctx).data().T
        assert np.max(np.abs(desired[:-1, :2] - com[1:, :2])) < 0.01


@pytest.mark.parametrize("on_infeasible", ["soften", "hold_zmp"])
def test_infeasible_plan_is_reported_not_raised(on_infeasible):
    steps = [[2.0, -0.12, 0.0], [2.0, 0.12, 0.0]]  # first step 2 m away
    plan = plan_footsteps(FootstepPlannerConfig(mode="explicit", explicit_footsteps=steps, initial_ds_duration=0.3))
    cfg = IsMpcConfig(on_infeasible=on_infeasible)
    mpc = IsMpc(cfg)
    context = mpc.CreateDefaultContext()
    mpc.get_footstep_plan_input_port().FixValue(context, plan)
    mpc.get_com_position_input_port().FixValue(context, [0.0, 0.0, 0.7])
    mpc.get_com_velocity_input_port().FixValue(context, [0.0, 0.0, 0.0])
    values = mpc.AllocateDiscreteVariables()
    mpc.CalcForcedDiscreteVariableUpdate(context, values)
    context.SetDiscreteState(values.get_vector(0).CopyToVector())
    status = mpc.get_solver_status_output_port().Eval(context)[0]
    assert status == MpcStatus.INFEASIBLE
    assert np.all(np.isfinite(mpc.get_desired_com_position_output_port().Eval(context)))
    assert mpc.get_solve_time_output_port().Eval(context)[0] > 0
    zdot = mpc.get_desired_zmp_velocity_output_port().Eval(context)
    pred = mpc.get_predicted_zmp_output_port().Eval(context).reshape(2, -1).T
    if on_infeasible == "hold_zmp":
        np.testing.assert_array_equal(zdot, 0.0)
    else:
        # best effort: the relaxed plan still keeps the ZMP in the boxes and heads for the far footstep
        ref = plan.zmp_reference(cfg.dt * np.arange(1, cfg.horizon + 1))
        d = pred - ref[:, :2]
        assert np.all(np.abs(d[:, 0]) <= cfg.zmp_half_length + TOL)
        assert np.all(np.abs(d[:, 1]) <= cfg.zmp_half_width + TOL)
        assert pred[-1, 0] > 1.9


def test_config_validation():
    with pytest.raises(UsageError, match="move_blocks"):
        IsMpcProblem(IsMpcConfig(move_blocks=[10, 10]))
    with pytest.raises(UsageError, match="tail"):
        IsMpcProblem(IsMpcConfig(tail="forever"))


@pytest.mark.parametrize("solver", ["osqp_persistent", "drake_osqp"])
def test_reset_repeats_exactly(solver):
    """The warm start lives in the Context and the solver forgets its history at initialization."""
    builder = DiagramBuilder()
    planner = builder.AddNamedSystem("planner", FootstepPlanner(FootstepPlannerConfig(
        velocity_segments=[[3.0, 0.15, 0.0, 0.2]])))
    mpc = builder.AddNamedSystem("mpc", IsMpc(IsMpcConfig(solver=solver)))
    lip = builder.AddNamedSystem("lip", IdealLip(mpc.eta, 0.7, np.zeros(6)))
    builder.Connect(planner.get_footstep_plan_output_port(), mpc.get_footstep_plan_input_port())
    builder.Connect(lip.GetOutputPort("com_position"), mpc.get_com_position_input_port())
    builder.Connect(lip.GetOutputPort("com_velocity"), mpc.get_com_velocity_input_port())
    builder.Connect(mpc.get_desired_zmp_velocity_output_port(), lip.get_input_port())
    diagram = builder.Build()
    runs = []
    for _ in range(2):
        sim = Simulator(diagram)  # a fresh integrator (its step-size history is not part of the Context)
        sim.AdvanceTo(3.3)
        ctx = mpc.GetMyContextFromRoot(sim.get_context())
        assert mpc.get_solver_status_output_port().Eval(ctx)[0] == MpcStatus.SOLVED
        runs.append((mpc.get_desired_com_position_output_port().Eval(ctx).copy(),
                     mpc.get_predicted_zmp_output_port().Eval(ctx).copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
