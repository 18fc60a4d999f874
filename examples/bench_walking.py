"""`leglab bench walking`: IS-MPC solve time per solver variant (fixed and adaptive footsteps), then the G1
walking diagram per closed-loop variant: CPU time per control period, real-time factor, inverse-dynamics QP and
IS-MPC times (`_bench_is_mpc`, `_bench_closed_loop_and_qp`).

IS-MPC scenario (identical for every variant): N = 150 (1.5 s), dt = 0.01 s, a turning footstep plan
(vx 0.15 m/s, omega +-0.15 rad/s, so the ZMP-constraint coefficients change as well as the bounds), the MPC in
closed loop on an exact discrete LIP (what the MPC commands is what happens). Each tick is timed twice:
  * solve: the solver call alone (OSQP's solve, or Drake's ``OsqpSolver.Solve`` which includes OSQP's setup);
  * tick: the whole MPC step (reference from the plan, cost/bound/coefficient updates, warm start, solve,
    extraction of the first input and the predicted ZMP).
Wall-time p95 on a shared machine is dominated by preemption (other processes' time slices, ~4 ms); the note
also gives the tick's thread CPU time (median/p95), which excludes it.
Ratios compare each variant's median tick with the Drake-OsqpSolver-from-scratch variant on leglab's
formulation (ZMP knots as variables; >1 = faster). Two more lines time the direct 600-variable formulation
(ZMP positions and velocities as variables, dynamics as equalities) through Drake's OsqpSolver, with a linear
or a dense quadratic cost update per tick (`SparseUzMpc`).
"""

from __future__ import annotations

import dataclasses
import gc
import time

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions
from pydrake.systems.analysis import Simulator

from leglab.bench import BenchResult
from leglab.diagrams.humanoid_walking import HumanoidWalkingConfig, make_humanoid_walking
from leglab.systems.controllers.is_mpc import (AdaptiveIsMpcProblem, IsMpcConfig, IsMpcProblem, MpcStatus, OsqpSettings,
                                               geometric_blocks)
from leglab.systems.controllers.lip import lip_discrete_matrices, stability_weights
from leglab.systems.planners.footstep_planner import FootstepPlannerConfig, plan_footsteps

BASELINE = "is_mpc drake_osqp"


def is_mpc_variants() -> dict[str, tuple[IsMpcConfig, bool]]:
    """name -> (config, warm start) of the benchmarked IS-MPC variants (all N = 150)."""
    base = IsMpcConfig()
    blocks = geometric_blocks(base.horizon)
    return {
        BASELINE: (dataclasses.replace(base, solver="drake_osqp"), True),
        "is_mpc drake_osqp cold": (dataclasses.replace(base, solver="drake_osqp"), False),
        "is_mpc drake_osqp blocked": (dataclasses.replace(base, solver="drake_osqp", move_blocks=blocks), True),
        "is_mpc osqp_persistent cold": (base, False),
        "is_mpc osqp_persistent": (base, True),
        "is_mpc osqp_persistent eps1e-3": (
            dataclasses.replace(base, osqp=OsqpSettings(eps_abs=1e-3, eps_rel=1e-3)), True),
        "is_mpc osqp_persistent blocked": (dataclasses.replace(base, move_blocks=blocks), True),
    }


class SparseUzMpc:
    """Reference formulation for the benchmark only: the same IS-MPC QP written the direct way, with the ZMP
    positions z_1..z_N AND velocities u_0..u_{N-1} of both axes as variables (4N = 600 at N = 150), the
    dynamics z_{k+1} = z_k + dt u_k as equality constraints, solved by Drake's OsqpSolver. With
    ``dense_cost_update`` the whole quadratic cost (600 x 600 Q and b) is replaced every tick, as a first
    implementation typically does; otherwise only a linear cost is updated."""

    def __init__(self, config: IsMpcConfig, dense_cost_update: bool):
        self.config, self.dense = config, dense_cost_update
        self.problem = IsMpcProblem(dataclasses.replace(config, solver="drake_osqp"))  # for tick data only
        N, dt = config.horizon, config.dt
        self.N = N
        prog = MathematicalProgram()
        z = prog.NewContinuousVariables(2 * N, "z")  # [zx_1..zx_N, zy_1..zy_N]
        u = prog.NewContinuousVariables(2 * N, "u")
        self.vars = np.concatenate([z, u])
        n = 4 * N
        self.Q = np.diag(np.concatenate([np.full(2 * N, 2 * config.weight_zmp_tracking),
                                         np.full(2 * N, 2 * config.weight_zmp_velocity)]))
        self.quad = prog.AddQuadraticCost(self.Q, np.zeros(n), self.vars, is_convex=True)
        self.lin = None if dense_cost_update else prog.AddLinearCost(np.zeros(n), 0.0, self.vars)
        # dynamics: z_k - z_{k-1} - dt u_{k-1} = 0 (z_0 = current ZMP on the right-hand side)
        rows, cols, vals = [], [], []
        for a in range(2):
            for k in range(N):
                r = a * N + k
                rows += [r, r]
                cols += [a * N + k, 2 * N + a * N + k]
                vals += [1.0, -dt]
                if k > 0:
                    rows.append(r), cols.append(a * N + k - 1), vals.append(-1.0)
        Adyn = sp.csc_matrix((vals, (rows, cols)), shape=(2 * N, n))
        self.dyn = prog.AddLinearEqualityConstraint(Adyn, np.zeros(2 * N), self.vars)
        self.Adyn = Adyn
        self.zmp = prog.AddLinearConstraint(sp.csc_matrix((2 * N, n)) + self._zmp_A(np.zeros(N)), -np.ones(2 * N),
                                            np.ones(2 * N), self.vars)
        w = stability_weights(self.problem.eta, dt, N)
        Aeq = np.zeros((2, n))
        Aeq[0, 2 * N:3 * N], Aeq[1, 3 * N:] = w, w
        self.Astab = Aeq
        self.stab = prog.AddLinearEqualityConstraint(Aeq, np.zeros(2), self.vars)
        self.prog, self.solver, self.options = prog, OsqpSolver(), SolverOptions()
        o = config.osqp
        for k, v in (("eps_abs", o.eps_abs), ("eps_rel", o.eps_rel)):
            self.options.SetOption(OsqpSolver.id(), k, float(v))
        self.options.SetOption(OsqpSolver.id(), "polishing", 0)
        self.guess = np.zeros(n)

    def _zmp_A(self, theta):
        N = self.N
        c, s = np.cos(theta), np.sin(theta)
        k = np.arange(N)
        rows = np.concatenate([2 * k, 2 * k, 2 * k + 1, 2 * k + 1])
        cols = np.concatenate([k, N + k, k, N + k])
        vals = np.concatenate([c, s, -s, c])
        return sp.csc_matrix((vals, (rows, cols)), shape=(2 * N, 4 * N))

    def solve(self, xx, xy, plan, t):
        cfg, N = self.config, self.N
        q, l_zmp, u_zmp, beq, theta, r = self.problem.tick_data(xx, xy, plan, t)
        # box bounds without the z0 offset (the direct formulation has z_k as variables)
        c, s = np.cos(theta), np.sin(theta)
        cx, cy = c * r[:, 0] + s * r[:, 1], -s * r[:, 0] + c * r[:, 1]
        centre = np.empty(2 * N)
        centre[0::2], centre[1::2] = cx, cy
        half = np.tile([cfg.zmp_half_length, cfg.zmp_half_width], N)
        b = np.concatenate([-2 * cfg.weight_zmp_tracking * r[:, 0], -2 * cfg.weight_zmp_tracking * r[:, 1],
                            np.zeros(2 * N)])
        if self.dense:
            self.quad.evaluator().UpdateCoefficients(self.Q, b, 0.0, True)
        else:
            self.lin.evaluator().UpdateCoefficients(b, 0.0)
        self.zmp.evaluator().UpdateCoefficients(self._zmp_A(theta), centre - half, centre + half)
        rhs = np.zeros(2 * N)
        rhs[0], rhs[N] = xx[2], xy[2]
        self.dyn.evaluator().UpdateCoefficients(self.Adyn, rhs)
        xu = np.array([xx[0] + xx[1] / self.problem.eta - xx[2], xy[0] + xy[1] / self.problem.eta - xy[2]])
        if cfg.tail == "periodic":
            xu *= 1.0 - self.problem.rho_tail
        self.stab.evaluator().UpdateCoefficients(self.Astab, xu)
        t1 = time.perf_counter()
        result = self.solver.Solve(self.prog, self.guess, self.options)
        t2 = time.perf_counter()
        x = result.get_x_val()
        self.guess = x
        status = MpcStatus.SOLVED if result.is_success() else MpcStatus.FAILURE
        return status, int(result.get_solver_details().iter), x[2 * N], x[3 * N], t2 - t1


def run_sparse_uz(config: IsMpcConfig, dense_cost_update: bool, ticks: int) -> dict[str, np.ndarray]:
    """As `run_is_mpc`, for the direct 600-variable formulation `SparseUzMpc`."""
    plan = _plan()
    mpc = SparseUzMpc(config, dense_cost_update)
    Ad, Bd = lip_discrete_matrices(mpc.problem.eta, config.dt)
    xx, xy = np.zeros(3), np.zeros(3)
    out = {k: np.empty(ticks) for k in ("solve", "tick", "tick_cpu", "iterations", "status")}
    for k in range(ticks):
        t0, c0 = time.perf_counter(), time.thread_time()
        status, iters, ux, uy, solve = mpc.solve(xx, xy, plan, k * config.dt)
        out["tick"][k], out["solve"][k] = time.perf_counter() - t0, solve
        out["tick_cpu"][k] = time.thread_time() - c0
        out["iterations"][k], out["status"][k] = iters, int(status)
        xx, xy = Ad @ xx + Bd * ux, Ad @ xy + Bd * uy
    return out


def _plan():
    return plan_footsteps(FootstepPlannerConfig(velocity_segments=[[8.0, 0.15, 0.0, 0.15], [8.0, 0.15, 0.0, -0.15]]))


def run_is_mpc(config: IsMpcConfig, warm: bool, ticks: int) -> dict[str, np.ndarray]:
    """Solve/tick times (s), iterations and statuses of `ticks` MPC steps on the benchmark scenario."""
    plan = _plan()
    problem = IsMpcProblem(config)
    Ad, Bd = lip_discrete_matrices(problem.eta, config.dt)
    xx, xy = np.zeros(3), np.zeros(3)
    w = (None, None)
    out = {k: np.empty(ticks) for k in ("solve", "tick", "tick_cpu", "iterations", "status")}
    for k in range(ticks):
        t0, c0 = time.perf_counter(), time.thread_time()
        sol = problem.solve(xx, xy, plan, k * config.dt, *w)
        if warm:
            w = problem.shifted_warm_start(sol.primal, sol.dual)
        t1, c1 = time.perf_counter(), time.thread_time()
        out["solve"][k], out["tick"][k], out["tick_cpu"][k] = sol.solve_time, t1 - t0, c1 - c0
        out["iterations"][k], out["status"][k] = sol.iterations, int(sol.status)
        xx, xy = Ad @ xx + Bd * sol.zmp_velocity[0], Ad @ xy + Bd * sol.zmp_velocity[1]
    return out


def run_adaptive_is_mpc(config: IsMpcConfig, ticks: int) -> dict[str, np.ndarray]:
    """As `run_is_mpc` (warm-started), for IS-MPC with adaptive footsteps (`AdaptiveIsMpcProblem`): the chosen
    footsteps are carried from tick to tick and the footstep slots shift at each touchdown."""
    plan = _plan()
    problem = AdaptiveIsMpcProblem(config)
    Ad, Bd = lip_discrete_matrices(problem.eta, config.dt)
    xx, xy = np.zeros(3), np.zeros(3)
    w, chosen, first = (None, None), None, None
    out = {k: np.empty(ticks) for k in ("solve", "tick", "tick_cpu", "iterations", "status")}
    for k in range(ticks):
        t = k * config.dt
        t0, c0 = time.perf_counter(), time.thread_time()
        sol = problem.solve(xx, xy, plan, t, *w, chosen=chosen)
        nxt = plan.first_unlanded(t + config.dt)
        w = problem.shifted_warm_start(sol.primal, sol.dual, 0 if first is None else nxt - first)
        first, chosen = nxt, sol.footsteps
        t1, c1 = time.perf_counter(), time.thread_time()
        out["solve"][k], out["tick"][k], out["tick_cpu"][k] = sol.solve_time, t1 - t0, c1 - c0
        out["iterations"][k], out["status"][k] = sol.iterations, int(sol.status)
        xx, xy = Ad @ xx + Bd * sol.zmp_velocity[0], Ad @ xy + Bd * sol.zmp_velocity[1]
    return out


def _bench_is_mpc(quick: bool) -> list[BenchResult]:
    ticks = 300 if quick else 1500
    results: list[BenchResult] = []
    variants = is_mpc_variants()
    runs = {name: run_is_mpc(cfg, warm, ticks) for name, (cfg, warm) in variants.items()}
    nvars = {name: 2 * (len(cfg.move_blocks) if cfg.move_blocks else cfg.horizon) + 2
             for name, (cfg, _) in variants.items()}
    adaptive = IsMpcConfig(footsteps="adaptive")
    runs["is_mpc osqp_persistent adaptive footsteps"] = run_adaptive_is_mpc(adaptive, ticks)
    nvars["is_mpc osqp_persistent adaptive footsteps"] = 2 * adaptive.horizon + 2 + 2 * adaptive.adaptation.max_footsteps
    for dense in (True, False):
        name = "is_mpc drake_osqp z+u 600 vars" + (" dense cost update" if dense else "")
        runs[name] = run_sparse_uz(IsMpcConfig(), dense, ticks)
        nvars[name] = 4 * IsMpcConfig().horizon
    base_tick = float(np.median(runs[BASELINE]["tick"]))
    for name, r in runs.items():
        solved = float(np.mean(r["status"] == MpcStatus.SOLVED))
        note = (f"{nvars[name]} vars, {int(np.median(r['iterations']))} iters median, solved {100 * solved:.0f}%, "
                f"{ticks} ticks; thread CPU time median/p95 {1e3 * np.median(r['tick_cpu']):.3g}/"
                f"{1e3 * np.percentile(r['tick_cpu'], 95):.3g} ms")
        med_tick = float(np.median(r["tick"]))
        results.append(BenchResult(f"{name} tick", 1e3 * med_tick, "ms", p95=1e3 * float(np.percentile(r["tick"], 95)),
                                   ratio=base_tick / med_tick, baseline=f"{BASELINE} tick", note=note))
        results.append(BenchResult(f"{name} solve", 1e3 * float(np.median(r["solve"])), "ms",
                                   p95=1e3 * float(np.percentile(r["solve"], 95)), note="solver call only"))
    return results


CLOSED_LOOP_BASELINE = "ID QP osqp (old path)"
GC_FREEZE = "gc.freeze"
"""Pseudo config key of a closed-loop variant: call gc.freeze() after building the diagram (gc.unfreeze() after)."""


def closed_loop_variants() -> dict[str, dict]:
    """name -> {dotted config field: value} of the closed-loop variants (G1 default straight walk)."""
    return {CLOSED_LOOP_BASELINE: {"id_qp.solver": "osqp"},
            "ID QP daqp (default)": {"id_qp.solver": "daqp"},
            "ID QP daqp + gc.freeze()": {"id_qp.solver": "daqp", GC_FREEZE: True},
            "ID QP daqp, IS-MPC adaptive footsteps": {"id_qp.solver": "daqp", "mpc.footsteps": "adaptive"},
            "ID QP daqp, adaptive footsteps + step timing": {"id_qp.solver": "daqp", "mpc.footsteps": "adaptive",
                                                             "mpc.step_timing.enabled": True}}


def _with(config, changes: dict):
    for key, value in changes.items():
        parts = key.split(".")
        objs = [config]
        for p in parts[:-1]:
            objs.append(getattr(objs[-1], p))
        new = dataclasses.replace(objs[-1], **{parts[-1]: value})
        for obj, p in zip(reversed(objs[:-1]), reversed(parts[:-1])):
            new = dataclasses.replace(obj, **{p: new})
        config = new
    return config


def run_closed_loop(changes: dict, sim_time: float) -> dict:
    """One walk of the G1 default straight scenario with the given config changes: wall and process CPU time,
    logged solve times, step index and termination reason."""
    changes = dict(changes)
    freeze = bool(changes.pop(GC_FREEZE, False))
    handles = make_humanoid_walking(_with(HumanoidWalkingConfig(), changes), log_period_sec=0.01)
    simulator = Simulator(handles.diagram)
    handles.set_initial_state(simulator.get_mutable_context())
    simulator.Initialize()
    if freeze:
        gc.collect()
        gc.freeze()
    t0, c0 = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(sim_time)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if freeze:
        gc.unfreeze()
    context = simulator.get_context()
    logs = {name: handles.loggers[name].FindLog(context).data() for name in ("id_solve_time", "mpc_solve_time",
                                                                               "step_index")}
    reason = handles.termination_name(context)
    return {"wall": wall, "cpu": cpu, "logs": logs, "reason": reason, "sim_time": context.get_time(),
            "periods": context.get_time() / handles.config.id_qp.period_sec}


def _bench_closed_loop_and_qp(quick: bool) -> list[BenchResult]:
    """G1 walking diagram (default config: straight walk), once per `closed_loop_variants` in the same process:
    CPU time per 10 ms control period (process time, so other jobs on the machine do not count), wall real-time
    factor, and the inverse-dynamics QP and IS-MPC tick times logged from their ``*_solve_time`` outputs. Ratios
    against the old path (ID QP on OSQP); the other closed-loop speedups (cached IS-MPC references, the monitor's
    collision pre-check, the planner's plan reuse) are in every variant (bit-identical, not switchable)."""
    sim_time = 3.0 if quick else 8.0
    out: list[BenchResult] = []
    runs = {name: run_closed_loop(changes, sim_time) for name, changes in closed_loop_variants().items()}
    base = runs[CLOSED_LOOP_BASELINE]
    base_cpu = base["cpu"] / base["periods"]
    for name, r in runs.items():
        steps = int(np.max(r["logs"]["step_index"])) if r["logs"]["step_index"].size else 0
        note = f"{r['sim_time']:g} s simulated, step index {steps}, {r['reason']}; 10 ms logging on"
        cpu = r["cpu"] / r["periods"]
        out.append(BenchResult(f"walking {name}: CPU per control period", 1e3 * cpu, "ms", ratio=base_cpu / cpu,
                               baseline=f"walking {CLOSED_LOOP_BASELINE}", note=note))
        out.append(BenchResult(f"walking {name}: real-time factor (wall)", r["sim_time"] / r["wall"], "x"))
        for log, label in (("id_solve_time", "ID QP solve"), ("mpc_solve_time", "IS-MPC tick")):
            v = r["logs"][log].ravel()
            v = v[v > 0]
            if v.size:
                out.append(BenchResult(f"walking {name}: {label}", 1e3 * float(np.median(v)), "ms",
                                       p95=1e3 * float(np.percentile(v, 95)), note=f"{v.size} samples"))
    return out


def bench(quick: bool) -> list[BenchResult]:
    """All walking benchmarks (IS-MPC variants, then the QP and closed loop when the walking diagram exists)."""
    return _bench_is_mpc(quick) + _bench_closed_loop_and_qp(quick)


if __name__ == "__main__":
    import sys

    from leglab.bench import format_results

    print(format_results(bench("--quick" in sys.argv)))
