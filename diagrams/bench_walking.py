"""`leglab bench walking`: IS-MPC solve time per solver variant (then, when their modules exist, the
inverse-dynamics QP and the closed-loop walking real-time factor).

IS-MPC scenario (identical for every variant): N = 150 (1.5 s), dt = 0.01 s, a turning footstep plan
(vx 0.15 m/s, omega +-0.15 rad/s, so the ZMP-constraint coefficients change as well as the bounds), the MPC in
closed loop on an exact discrete LIP (what the MPC commands is what happens). Each tick is timed twice:
  * solve: the solver call alone (OSQP's solve, or Drake's ``OsqpSolver.Solve`` which includes OSQP's setup);
  * tick: the whole MPC step (reference from the plan, cost/bound/coefficient updates, warm start, solve,
    extraction of the first input and the predicted ZMP).
Ratios compare each variant's median tick with the Drake-OsqpSolver-from-scratch variant (>1 = faster).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from leglab.bench import BenchResult
from leglab.systems.controllers.is_mpc import IsMpcConfig, IsMpcProblem, MpcStatus, OsqpSettings, geometric_blocks
from leglab.systems.controllers.lip import lip_discrete_matrices
from leglab.systems.planners.footstep_planner import FootstepPlannerConfig, plan_footsteps

BASELINE = "is_mpc drake_osqp"


def is_mpc_variants() -> dict[str, tuple[IsMpcConfig, bool]]:
    """name -> (config, warm start) of the benchmarked IS-MPC variants (all N = 150)."""
    base = IsMpcConfig()
    blocks = geometric_blocks(base.horizon)
    return {
        BASELINE: (dataclasses.replace(base, solver="drake_osqp"), True),
        "is_mpc drake_osqp blocked": (dataclasses.replace(base, solver="drake_osqp", move_blocks=blocks), True),
        "is_mpc osqp_persistent cold": (base, False),
        "is_mpc osqp_persistent": (base, True),
        "is_mpc osqp_persistent eps1e-3": (
            dataclasses.replace(base, osqp=OsqpSettings(eps_abs=1e-3, eps_rel=1e-3)), True),
        "is_mpc osqp_persistent blocked": (dataclasses.replace(base, move_blocks=blocks), True),
    }


def run_is_mpc(config: IsMpcConfig, warm: bool, ticks: int) -> dict[str, np.ndarray]:
    """Solve/tick times (s), iterations and statuses of `ticks` MPC steps on the benchmark scenario."""
    plan = plan_footsteps(FootstepPlannerConfig(velocity_segments=[[8.0, 0.15, 0.0, 0.15],
                                                                   [8.0, 0.15, 0.0, -0.15]]))
    problem = IsMpcProblem(config)
    Ad, Bd = lip_discrete_matrices(problem.eta, config.dt)
    xx, xy = np.zeros(3), np.zeros(3)
    w = (None, None)
    out = {k: np.empty(ticks) for k in ("solve", "tick", "iterations", "status")}
    for k in range(ticks):
        t0 = time.perf_counter()
        sol = problem.solve(xx, xy, plan, k * config.dt, *w)
        if warm:
            w = problem.shifted_warm_start(sol.primal, sol.dual)
        t1 = time.perf_counter()
        out["solve"][k], out["tick"][k] = sol.solve_time, t1 - t0
        out["iterations"][k], out["status"][k] = sol.iterations, int(sol.status)
        xx, xy = Ad @ xx + Bd * sol.zmp_velocity[0], Ad @ xy + Bd * sol.zmp_velocity[1]
    return out


def _bench_is_mpc(quick: bool) -> list[BenchResult]:
    ticks = 300 if quick else 1500
    results: list[BenchResult] = []
    runs = {name: run_is_mpc(cfg, warm, ticks) for name, (cfg, warm) in is_mpc_variants().items()}
    base_tick = float(np.median(runs[BASELINE]["tick"]))
    for name, r in runs.items():
        cfg, warm = is_mpc_variants()[name]
        solved = float(np.mean(r["status"] == MpcStatus.SOLVED))
        nvars = 2 * (len(cfg.move_blocks) if cfg.move_blocks else cfg.horizon)
        note = (f"{nvars} vars, {int(np.median(r['iterations']))} iters median, solved {100 * solved:.0f}%, "
                f"{ticks} ticks")
        med_tick = float(np.median(r["tick"]))
        results.append(BenchResult(f"{name} tick", 1e3 * med_tick, "ms", p95=1e3 * float(np.percentile(r["tick"], 95)),
                                   ratio=base_tick / med_tick, baseline=f"{BASELINE} tick", note=note))
        results.append(BenchResult(f"{name} solve", 1e3 * float(np.median(r["solve"])), "ms",
                                   p95=1e3 * float(np.percentile(r["solve"], 95)), note="solver call only"))
    return results


def _bench_inverse_dynamics_qp(quick: bool) -> list[BenchResult]:
    """Placeholder for the inverse-dynamics QP median (walking-diagram engineer)."""
    try:
        import leglab.systems.controllers.inverse_dynamics_qp as module
    except ImportError:
        return []
    fn = getattr(module, "bench_inverse_dynamics_qp", None)
    return list(fn(quick)) if callable(fn) else []


def _bench_closed_loop(quick: bool) -> list[BenchResult]:
    """Placeholder for the closed-loop walking real-time factor (walking-diagram engineer)."""
    try:
        import leglab.diagrams.humanoid_walking as module
    except ImportError:
        return []
    fn = getattr(module, "bench_closed_loop", None)
    return list(fn(quick)) if callable(fn) else []


def bench(quick: bool) -> list[BenchResult]:
    """All walking benchmarks (IS-MPC variants, then the QP and closed loop when available)."""
    return _bench_is_mpc(quick) + _bench_inverse_dynamics_qp(quick) + _bench_closed_loop(quick)


if __name__ == "__main__":
    import sys

    from leglab.bench import format_results

    print(format_results(bench("--quick" in sys.argv)))
