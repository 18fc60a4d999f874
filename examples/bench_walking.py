"""`leglab bench walking`: IS-MPC solve time per solver variant (fixed and adaptive footsteps, `_bench_is_mpc`),
then the G1 walking closed loop and the footstep env against the old code path in the same run
(`_bench_closed_loop`): CPU time per 10 ms control period, real-time factor, the IS-MPC tick with adaptive
footsteps, footstep-env agent steps per CPU second.

Closed loop: each variant runs in a fresh interpreter, the variants interleaved and repeated (median); the old code
path is the tree of `BASELINE_COMMIT` (``git archive``), so it is the old code itself, not a switch in today's.
Times are process CPU time of ``AdvanceTo`` (the machine is shared: wall times are not comparable across runs);
no outputs are logged except the IS-MPC tick time in the adaptive variants (cheap: the estimator outputs are not
logged, which would cost about 0.5 ms per period in every variant, see `make_humanoid_walking`).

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
import io
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions

from leglab.bench import BenchResult
from leglab.systems.controllers.adaptive_is_mpc_problem import AdaptiveIsMpcProblem
from leglab.systems.controllers.is_mpc_problem import (IsMpcConfig, IsMpcProblem, MpcStatus, OsqpSettings,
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


BASELINE_COMMIT = "238746c"
"""The walking stack as issue #12 measured it, the parent of the issue's first commit (IS-MPC with fixed footsteps,
the inverse-dynamics QP on persistent OSQP, four scratch plant Contexts, no cached references): the old code path
of the ratios, run from ``git archive`` of this commit, so that nothing in today's code needs a switch to
reproduce it (tests/data/walk_fixed_osqp_state_4s.npy was recorded with it)."""
PREVIOUS_COMMIT = "709948b"
"""The walking stack before the CPU work of issue #12's "faster closed loop" (DAQP default, cached IS-MPC
references, monitor pre-check, plan reuse): shown for what that work changed."""

_WALK = r"""
import dataclasses, json, sys, time
from pydrake.systems.analysis import Simulator
from leglab.diagrams.humanoid_walking import HumanoidWalkingConfig, make_humanoid_walking
args = json.loads(sys.argv[1])
config = HumanoidWalkingConfig()
for key, value in args["changes"].items():
    parts, objs = key.split("."), [config]
    for p in parts[:-1]:
        objs.append(getattr(objs[-1], p))
    new = dataclasses.replace(objs[-1], **{parts[-1]: value})
    for obj, p in zip(reversed(objs[:-1]), reversed(parts[:-1])):
        new = dataclasses.replace(obj, **{p: new})
    config = new
kwargs = dict(log_period_sec=0.01, logged_outputs=tuple(args["log"])) if args["log"] else {}
h = make_humanoid_walking(config, **kwargs)
sim = Simulator(h.diagram)
h.set_initial_state(sim.get_mutable_context())
sim.Initialize()
c0, w0 = time.process_time(), time.perf_counter()
sim.AdvanceTo(args["sim_time"])
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
ctx = sim.get_context()
logs = {n: h.loggers[n].FindLog(ctx).data().ravel().tolist() for n in args["log"]}
print(json.dumps(dict(cpu=cpu, wall=wall, sim_time=ctx.get_time(), reason=h.termination_name(ctx),
                      state=h.output("plant_state", ctx).tolist(), logs=logs, period=config.id_qp.period_sec)))
"""

_FOOTSTEP = r"""
import json, sys, time
import numpy as np
from leglab.training.tasks.humanoid_footstep import make_env
steps = int(sys.argv[1])
env = make_env(plans=["forward"])
env.reset(seed=0)
zero = np.zeros(env.action_space.shape, np.float32)
n, c0 = 0, time.process_time()
while n < steps:
    _, _, term, trunc, _ = env.step(zero)
    n += 1
    if term or trunc:
        env.reset(seed=n)
print(json.dumps(dict(steps=n, cpu=time.process_time() - c0)))
"""


_ADAPTIVE_TICK = r"""
import json, sys
import numpy as np
from leglab.examples.bench_walking import run_adaptive_is_mpc
from leglab.systems.controllers.is_mpc import IsMpcConfig  # the import both trees have
config = IsMpcConfig(footsteps="adaptive")
if len(sys.argv) > 2:  # OSQP's scaling (this tree only)
    from leglab.systems.controllers.is_mpc_problem import OsqpSettings
    config = IsMpcConfig(footsteps="adaptive", osqp=OsqpSettings(scaling=int(sys.argv[2])))
r = run_adaptive_is_mpc(config, int(sys.argv[1]))
print(json.dumps(dict(tick=float(np.median(r["tick"])), tick_cpu=float(np.median(r["tick_cpu"])),
                      solve=float(np.median(r["solve"])), iterations=float(np.median(r["iterations"])))))
"""


@dataclass
class LoopVariant:
    """One closed-loop run of the bench: which code (None: this tree; else a commit) and which config changes."""

    name: str
    commit: str | None = None
    changes: dict = field(default_factory=dict)
    log: tuple[str, ...] = ()
    """Outputs logged every 10 ms (only on this tree; the solve times are cheap to log)."""


def closed_loop_variants(quick: bool) -> list[LoopVariant]:
    """The closed-loop variants (G1 default straight walk, 0.2 m/s)."""
    variants = [LoopVariant(f"old path ({BASELINE_COMMIT}: fixed footsteps, ID QP osqp)", BASELINE_COMMIT)]
    if not quick:
        variants.append(LoopVariant(f"before this work ({PREVIOUS_COMMIT}: ID QP daqp)", PREVIOUS_COMMIT))
    variants += [LoopVariant("new, ID QP osqp", None, {"id_qp.solver": "osqp"}),
                 LoopVariant("new, ID QP daqp (default)", None, {}),
                 LoopVariant("new, adaptive footsteps", None, {"mpc.footsteps": "adaptive"}, ("mpc_solve_time",)),
                 LoopVariant("new, adaptive footsteps, osqp.scaling 0", None,
                             {"mpc.footsteps": "adaptive", "mpc.osqp.scaling": 0}, ("mpc_solve_time",))]
    if not quick:
        variants.append(LoopVariant("new, adaptive footsteps + step timing", None,
                                    {"mpc.footsteps": "adaptive", "mpc.step_timing.enabled": True},
                                    ("mpc_solve_time",)))
    return variants


def _repo_root() -> str:
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def checkout(commit: str, into: str) -> str | None:
    """Extracts ``commit`` of this repository as ``into``/leglab (``git archive``); returns the folder to put on
    PYTHONPATH, or None (with the reason printed) when git or the commit is not there (e.g. an installed wheel)."""
    try:
        data = subprocess.run(["git", "-C", _repo_root(), "archive", "--format=tar", commit], check=True,
                              capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        print(f"bench walking: no old code path ({commit}): {e}", file=sys.stderr)
        return None
    target = os.path.join(into, commit)
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(os.path.join(target, "leglab"), filter="data")
    return target


def _python(script: str, args: list[str], path: str | None) -> dict:
    """Runs a script in a fresh interpreter (this tree, or the tree at ``path`` first on PYTHONPATH); its JSON."""
    env = dict(os.environ)
    if path is not None:
        env["PYTHONPATH"] = path + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    out = subprocess.run([sys.executable, "-c", script, *args], env=env, capture_output=True, text=True,
                         cwd=path or tempfile.gettempdir())
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip().splitlines()[-1] if out.stderr.strip() else f"exit {out.returncode}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _bench_closed_loop(quick: bool) -> list[BenchResult]:
    """The G1 walking diagram (default config: straight walk at 0.2 m/s), once per `closed_loop_variants` and
    repeat, the variants interleaved, each in a fresh interpreter: CPU time per 10 ms control period (process time
    of ``AdvanceTo`` alone, so the other jobs on the shared machine do not count; median over the repeats), wall
    real-time factor, and, with adaptive footsteps, the IS-MPC tick (wall time, from its ``solve_time`` output).
    The old code path is the tree of `BASELINE_COMMIT` in the same run. The final plant state of "new, ID QP osqp"
    is compared with the old path's bit for bit (the same controller)."""
    sim_time = 3.0 if quick else 8.0
    repeats = 1 if quick else 3
    variants = closed_loop_variants(quick)
    runs: dict[str, list[dict]] = {v.name: [] for v in variants}
    out: list[BenchResult] = []
    with tempfile.TemporaryDirectory(prefix="leglab_bench_walking_") as tmp:
        paths = {c: checkout(c, tmp) for c in {v.commit for v in variants if v.commit}}
        variants = [v for v in variants if v.commit is None or paths[v.commit] is not None]
        for _ in range(repeats):
            for v in variants:
                arg = json.dumps(dict(changes=v.changes, sim_time=sim_time, log=list(v.log)))
                runs[v.name].append(_python(_WALK, [arg], paths.get(v.commit)))
        footstep = _bench_footstep_cpu(quick, paths.get(BASELINE_COMMIT))
        adaptive = _bench_adaptive_tick(quick, paths.get(PREVIOUS_COMMIT))
    cpu = {name: float(np.median([r["cpu"] / (r["sim_time"] / r["period"]) for r in rs]))
           for name, rs in runs.items() if rs}
    base = variants[0].name if variants[0].commit == BASELINE_COMMIT else None
    for v in variants:
        rs = runs[v.name]
        r = rs[0]
        note = (f"{r['sim_time']:g} s walked ({r['reason']}), median of {len(rs)} interleaved runs, process CPU time "
                f"on a shared 2-core machine")
        if v.name == "new, ID QP osqp" and base:
            same = all(np.array_equal(a["state"], b["state"]) for a, b in zip(rs, runs[base]))
            note += f"; final plant state {'bit-identical to' if same else 'DIFFERS from'} the old path's"
        out.append(BenchResult(f"walking {v.name}: CPU per control period", 1e3 * cpu[v.name], "ms",
                               ratio=cpu[base] / cpu[v.name] if base else None,
                               baseline=f"walking {base}" if base else "", note=note))
        rtf = float(np.median([x["sim_time"] / x["wall"] for x in rs]))
        out.append(BenchResult(f"walking {v.name}: real-time factor (wall)", rtf, "x"))
        if "mpc_solve_time" in v.log:
            ticks = np.concatenate([np.asarray(x["logs"]["mpc_solve_time"]) for x in rs])
            ticks = ticks[ticks > 0]
            out.append(BenchResult(f"walking {v.name}: IS-MPC tick", 1e3 * float(np.median(ticks)), "ms",
                                   p95=1e3 * float(np.percentile(ticks, 95)),
                                   note=f"{ticks.size} ticks in closed loop, wall time (includes preemption)"))
    out += adaptive + footstep
    return out


def _bench_adaptive_tick(quick: bool, previous_path: str | None) -> list[BenchResult]:
    """The adaptive-footstep IS-MPC tick on the `run_adaptive_is_mpc` scenario (exact LIP, turning plan), this tree
    and the tree before this work, each in a fresh interpreter: median thread CPU time per tick."""
    ticks, repeats = (300, 1) if quick else (1500, 3)
    rows = [("new", None, []), ("new, osqp.scaling 0", None, ["0"])]
    if previous_path:
        rows.append((f"before this work ({PREVIOUS_COMMIT})", previous_path, []))
    runs: dict[str, list[dict]] = {label: [] for label, _, _ in rows}
    for _ in range(repeats):  # interleaved: the machine's load changes over minutes
        for label, path, extra in rows:
            runs[label].append(_python(_ADAPTIVE_TICK, [str(ticks)] + extra, path))
    res = {label: {k: float(np.median([r[k] for r in rs])) for k in rs[0]} for label, rs in runs.items()}
    out = []
    for label, r in res.items():
        prev = res.get(f"before this work ({PREVIOUS_COMMIT})") if label.startswith("new") else None
        out.append(BenchResult(f"IS-MPC adaptive footsteps {label}: tick (thread CPU)", 1e3 * r["tick_cpu"], "ms",
                               ratio=prev["tick_cpu"] / r["tick_cpu"] if prev else None,
                               baseline=f"IS-MPC adaptive footsteps before this work ({PREVIOUS_COMMIT})" if prev else "",
                               note=f"median of {ticks} ticks per run, median of {repeats} interleaved runs in fresh "
                                    f"interpreters; wall {1e3 * r['tick']:.3g} ms, OSQP "
                                    f"solve alone {1e3 * r['solve']:.3g} ms, {r['iterations']:.0f} iterations "
                                    f"(goal <= 0.5 ms)"))
    return out


def _bench_footstep_cpu(quick: bool, old_path: str | None) -> list[BenchResult]:
    """Footstep env (training/tasks/humanoid_footstep.py, plan "forward", zero actions; one agent step = 10
    control periods): agent steps per CPU second of one process, this tree and the old code path, interleaved
    repeats in fresh interpreters (median)."""
    steps, repeats = (10, 1) if quick else (40, 3)
    old_label = f"old path ({BASELINE_COMMIT})"
    trees = [("new", None)] + ([(old_label, old_path)] if old_path else [])
    rates: dict[str, list[float]] = {label: [] for label, _ in trees}
    errors: dict[str, str] = {}
    for _ in range(repeats):
        for label, path in trees:
            if label in errors:
                continue
            try:
                r = _python(_FOOTSTEP, [str(steps)], path)
            except RuntimeError as e:
                errors[label] = str(e)
                continue
            rates[label].append(r["steps"] / r["cpu"])
    out = []
    med = {label: float(np.median(v)) for label, v in rates.items() if v}
    for label, _ in trees:
        if label in errors:
            out.append(BenchResult(f"footstep env {label}: agent steps/s per core", float("nan"), "steps/s",
                                   note=f"not measured: {errors[label]}"))
            continue
        old = med.get(old_label) if label == "new" else None
        out.append(BenchResult(f"footstep env {label}: agent steps/s per core", med[label], "steps/s",
                               ratio=med[label] / old if old else None,
                               baseline=f"footstep env {old_label}" if old else "",
                               note=f"{steps} agent steps after a reset, process CPU time, median of "
                                    f"{len(rates[label])} interleaved runs (goal >= 40)"))
    return out


def bench(quick: bool) -> list[BenchResult]:
    """All walking benchmarks: IS-MPC solver variants, then the closed loop and the footstep env against the old
    code path."""
    return _bench_is_mpc(quick) + _bench_closed_loop(quick)


if __name__ == "__main__":
    from leglab.bench import format_results

    print(format_results(bench("--quick" in sys.argv)))
