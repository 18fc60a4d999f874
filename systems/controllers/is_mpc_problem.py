"""The IS-MPC quadratic program with the planner's footsteps (``footsteps: fixed``), its config and the persistent
OSQP path, without a diagram: `IsMpcProblem(config).solve(x0_x, x0_y, plan, t)`. The formulation, tails and
solver paths are described in `leglab.systems.controllers.is_mpc`, whose `IsMpc` system solves it every tick."""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field

import numpy as np
import osqp
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolutionResult, SolverOptions

from leglab.config import Check, validate_config
from leglab.systems.controllers.lip import GRAVITY, lip_eta, stability_weights
from leglab.systems.planners.footstep_plan import FootstepPlan


class MpcStatus(enum.IntEnum):
    """Outcome of one MPC solve (the ``solver_status`` output port)."""

    SOLVED = 0
    INACCURATE = 1
    MAX_ITERATIONS = 2
    INFEASIBLE = 3
    FAILURE = 4


@dataclass
class OsqpSettings:
    """OSQP settings used by both solver paths."""

    eps_abs: float = 1e-4
    """Absolute tolerance (m scale: ZMP positions)."""
    eps_rel: float = 1e-4
    """Relative tolerance, dimensionless."""
    max_iter: int = 1000
    """Iteration limit."""
    polishing: bool = False
    """Solution polishing (an extra KKT solve)."""
    adaptive_rho: bool = True
    """Adapt the ADMM step size rho."""
    rho: float = 0.1
    """Initial ADMM step size."""
    check_termination: int = 10
    """Check termination every this many iterations."""
    scaling: int = 10
    """Ruiz equilibration iterations (OSQP's default, 10; 0 = off). OSQP redoes them at every matrix update: with
    adaptive footsteps, whose matrices change every tick, that is about 0.17 of the 0.27 ms update (the numeric
    refactorization is the rest); `leglab bench walking` times the adaptive tick with 0."""

    def validate(self, check: Check) -> None:
        check.range("eps_abs", 1e-12, 1.0)
        check.range("eps_rel", 1e-12, 1.0)
        check.range("rho", 1e-9, 1e6)
        check.range("max_iter", 1, 1_000_000)
        check.range("check_termination", 1, 1_000_000)
        check.range("scaling", 0, 100)


@dataclass
class FootstepAdaptationConfig:
    """Automatic footstep placement (``footsteps: adaptive``): the positions of the next footsteps are decision
    variables of the IS-MPC QP (Scianca et al., Humanoids 2016 / T-RO 2020); orientations stay the planner's."""

    max_footsteps: int = 3
    """Decision footsteps: the first this many footsteps not landed yet (those inside a 1.5 s horizon)."""
    box_forward: float = 0.10
    """Half extent of the kinematic box along the previous sole's x axis, around the nominal placement, m."""
    box_lateral: float = 0.12
    """Half extent of the kinematic box along the previous sole's y axis, around the nominal placement, m."""
    min_lateral_separation: float = 0.12
    """Least distance of a footstep from the previous one along the previous sole's y axis (to its own side), m."""
    deviation: str = "relative"
    """Deviation cost: "relative" (each step, from wherever the previous footstep is, against the planner's step:
    after a push the walk goes on from where it is) or "absolute" (each footstep against the planner's position)."""
    weight_deviation: float = 1e4
    """Cost weight on the squared deviation of each decision footstep, m^-2. Measured on the G1 (straight walk,
    push at mid single support): 1e5 moves the footsteps only as far as the LIP needs, with no margin, and
    pushes the model recovers are then lost a step later (30 N right, 40 N left failed while 50 N passed);
    1e4 recovered all of them."""
    freeze_time: float = 0.15
    """The swing target is frozen for the last this many seconds of a single support, s."""
    landed_footsteps: str = "chosen"
    """Where a landed footstep is: "chosen", where this IS-MPC placed it (it walks its own footsteps); "plan", where
    its input plan has it (a shadow IS-MPC that walks nothing, beside a controller that walks the plan: the
    expert of footstep imitation, `leglab.systems.policies.expert_footstep_action`)."""

    def validate(self, check: Check) -> None:
        check.range("max_footsteps", 1, 20)
        check.choice("landed_footsteps", ("chosen", "plan"))
        check.range("box_forward", 0.0, 1.0)
        check.range("box_lateral", 0.0, 1.0)
        check.range("min_lateral_separation", 0.0, 1.0)
        check.range("weight_deviation", 0.0, None)
        check.choice("deviation", ("absolute", "relative"))
        check.range("freeze_time", 0.0, 10.0)


@dataclass
class StepTimingConfig:
    """Feasibility-driven step timing adaptation (Scianca et al., RA-L 2021): when the QP is infeasible in a
    single support, the current single support is shortened by the first of ``reductions`` that makes it
    feasible (the rest of the timeline moves earlier by as much)."""

    enabled: bool = False
    """Try shorter durations of the current step when the QP turns infeasible."""
    reductions: list[float] = field(default_factory=lambda: [0.05, 0.1, 0.15, 0.2, 0.25, 0.3])
    """Candidate shortenings of the current single support, in the order tried, s."""
    min_remaining: float = 0.05
    """Least single-support time left after a shortening, s."""

    def validate(self, check: Check) -> None:
        check.range("reductions", 1e-4, 10.0)
        check.range("min_remaining", 0.0, 10.0)


@dataclass
class IsMpcConfig:
    """IS-MPC parameters (SI units)."""

    h: float = 0.70
    """CoM height above the ZMP plane, m (generic default, the IS-MPC authors' HRP-4 value; a robot's walking config
    sets its own: the G1's is ``G1_COM_HEIGHT`` = 0.66 in diagrams/humanoid_walking.py)."""
    g: float = GRAVITY
    """Gravity, m/s^2."""
    dt: float = 0.01
    """Sampling period (and update period of the system), s."""
    horizon: int = 150
    """Prediction horizon N, samples (N dt = 1.5 s)."""
    zmp_half_length: float = 0.05
    """Half length of the ZMP box along the sole x axis, m (G1 sole half length 0.085)."""
    zmp_half_width: float = 0.025
    """Half width of the ZMP box along the sole y axis, m (G1 sole half width 0.0275)."""
    tail: str = "periodic"
    """Stability-constraint tail: "truncated", "periodic" or "anticipative"."""
    anticipative_tail_samples: int = 300
    """Samples of the plan's ZMP reference previewed after the horizon by the anticipative tail."""
    weight_zmp_velocity: float = 1.0
    """Cost weight on the ZMP velocity squared, (m/s)^-2."""
    weight_zmp_tracking: float = 100.0
    """Cost weight on the ZMP distance to the box centre squared, m^-2."""
    move_blocks: list[int] = field(default_factory=list)
    """Input block lengths (samples, summing to horizon); [] = one block per sample (no blocking)."""
    solver: str = "osqp_persistent"
    """"osqp_persistent" (persistent osqp.OSQP, in-place updates) or "drake_osqp" (Drake's OsqpSolver)."""
    osqp: OsqpSettings = field(default_factory=OsqpSettings)
    """OSQP settings."""
    warm_start_shift: bool = True
    """Warm start with the previous solution shifted by one sample (no blocking only)."""
    on_infeasible: str = "soften"
    """When the QP is infeasible: "soften" (solve again with the stability constraint relaxed by a slack of
    weight stability_slack_weight and use that plan; the status still says infeasible) or "hold_zmp"
    (command zero ZMP velocity)."""
    stability_slack_weight: float = 1e6
    """Cost weight on the stability-constraint slack squared when softened, m^-2."""
    state_feedback: str = "closed_loop"
    """"closed_loop" (measured CoM each tick, as the authors) or "open_loop" (own LIP integration)."""
    zmp_feedback: str = "previous_command"
    """Initial ZMP in closed loop: "previous_command" or "input" (the zmp_position port)."""
    reference_lookahead: float = 0.01
    """Outputs are the LIP state at (t - t_k + this), s."""
    footsteps: str = "fixed"
    """"fixed" (the planner's footsteps) or "adaptive" (the next footsteps' positions are QP decision variables;
    needs solver osqp_persistent and no move blocking)."""
    adaptation: FootstepAdaptationConfig = field(default_factory=FootstepAdaptationConfig)
    """Kinematic box, separation, cost and freeze of the adaptive footsteps."""
    step_timing: StepTimingConfig = field(default_factory=StepTimingConfig)
    """Step timing adaptation on infeasibility."""

    def validate(self, check: Check) -> None:
        check.range("reference_lookahead", 0.0, 1.0)
        check.range("h", 0.05, 5.0)
        check.range("g", 0.1, 100.0)
        check.range("dt", 1e-4, 0.5)
        check.range("horizon", 2, 2000)
        check.range("zmp_half_length", 0.0, 1.0)
        check.range("zmp_half_width", 0.0, 1.0)
        check.choice("tail", ("truncated", "periodic", "anticipative"))
        check.range("anticipative_tail_samples", 0, 100000)
        check.range("weight_zmp_velocity", 1e-9, None)
        check.range("weight_zmp_tracking", 0.0, None)
        check.choice("solver", ("osqp_persistent", "drake_osqp"))
        check.choice("state_feedback", ("closed_loop", "open_loop"))
        check.choice("on_infeasible", ("soften", "hold_zmp"))
        check.range("stability_slack_weight", 1e-6, None)
        check.choice("zmp_feedback", ("previous_command", "input"))
        check.choice("footsteps", ("fixed", "adaptive"))
        if self.footsteps == "adaptive" and (self.solver != "osqp_persistent" or self.move_blocks):
            check.fail("footsteps", f"needs solver=osqp_persistent and no move_blocks (solver={self.solver!r}, "
                                    f"move_blocks={self.move_blocks!r}); allowed: fixed, or adaptive with those")
        if self.move_blocks:
            if any(int(b) != b or b < 1 for b in self.move_blocks) or sum(self.move_blocks) != self.horizon:
                check.fail("move_blocks", f"expected positive integers summing to horizon={self.horizon}")




def geometric_blocks(horizon: int, first: int = 10, growth: float = 1.25, max_block: int = 10) -> list[int]:
    """Move blocks that start at 1 sample for `first` blocks and then grow geometrically (capped)."""
    blocks, b = [], 1.0
    while sum(blocks) < horizon:
        size = 1 if len(blocks) < first else int(min(max_block, round(b)))
        if len(blocks) >= first:
            b *= growth
        blocks.append(min(size, horizon - sum(blocks)))
    return blocks


@dataclass
class MpcSolution:
    """Result of one `IsMpcProblem.solve`."""

    status: MpcStatus
    zmp_velocity: np.ndarray
    """(2,) first ZMP velocity [x, y], m/s (0 when the solve failed)."""
    predicted_zmp: np.ndarray
    """(N, 2) predicted ZMP at samples 1..N, m."""
    zmp_reference: np.ndarray
    """(N, 4) centre [x, y, z, theta] of the ZMP box at samples 1..N."""
    iterations: int
    solve_time: float
    """Wall time of the solver call alone, s."""
    tick_time: float
    """Wall time of update + solve, s."""
    primal: np.ndarray
    dual: np.ndarray
    footsteps: np.ndarray | None = None
    """(M, 4) footsteps after this tick (adaptive: landed ones as given, the decision ones as solved; fixed: the
    plan's), W, m and rad."""


def osqp_result(text: str, iters: int, x, y):
    """(status, iterations, primal or None, dual or None) from one OSQP solve."""
    status = _osqp_status(text)
    if status <= MpcStatus.MAX_ITERATIONS and x is not None and np.isfinite(x).all():
        return status, iters, np.array(x), np.array(y)
    return status, iters, None, None


def _osqp_status(text: str) -> MpcStatus:
    text = text.lower()
    if text == "solved":
        return MpcStatus.SOLVED
    if text == "solved inaccurate":
        return MpcStatus.INACCURATE
    if "maximum iterations" in text:
        return MpcStatus.MAX_ITERATIONS
    if "infeasible" in text:
        return MpcStatus.INFEASIBLE
    return MpcStatus.FAILURE


OSQP_INFTY = 1e30
"""OSQP's infinity (``osqp.OSQP().constant("OSQP_INFTY")``): bounds beyond it are clipped to it, as its wrapper does."""


class PersistentOsqp:
    """A persistent `osqp.OSQP` instance driven through its extension object, with the same arithmetic as the
    package's wrapper (bounds clipped at `OSQP_INFTY`): the wrapper's ``update``/``solve`` spend about 40 us per tick
    on a constant lookup, a derivative cache and a results namespace. Falls back to the wrapper when the extension
    object is not there (another osqp version)."""

    def __init__(self, P, q, A, l, u, **settings):
        self.solver = osqp.OSQP()
        self.solver.setup(P, q, A, l, u, **settings)
        self._raw = getattr(self.solver, "_solver", None)
        if self._raw is not None and not all(hasattr(self._raw, k) for k in ("update_data_vec", "update_data_mat",
                                                                                 "warm_start", "solve", "info")):
            self._raw = None

    def update(self, q=None, l=None, u=None, Px=None, Ax=None) -> None:
        """New q, l, u (any may be None) and, optionally, new values of P's and A's fixed patterns."""
        if self._raw is None:
            kwargs = {k: v for k, v in (("q", q), ("l", l), ("u", u), ("Px", Px), ("Ax", Ax)) if v is not None}
            self.solver.update(**kwargs)
            return
        if l is not None:
            l = np.maximum(l, -OSQP_INFTY)
        if u is not None:
            u = np.minimum(u, OSQP_INFTY)
        if q is not None or l is not None or u is not None:
            self._raw.update_data_vec(q=q, l=l, u=u)
        if Px is not None or Ax is not None:
            self._raw.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)

    def warm_start(self, x, y) -> None:
        (self._raw or self.solver).warm_start(x, y)

    def solve(self) -> tuple[str, int, np.ndarray, np.ndarray]:
        """(status text, iterations, x, y) of one solve (x, y fresh arrays)."""
        if self._raw is None:
            res = self.solver.solve(raise_error=False)
            return res.info.status, int(res.info.iter), res.x, res.y
        self._raw.solve()
        info, solution = self._raw.info, self._raw.solution
        return info.status, int(info.iter), solution.x, solution.y


def program_matrices(prog: MathematicalProgram) -> tuple[sp.csc_matrix, np.ndarray, sp.csc_matrix, np.ndarray,
                                                           np.ndarray]:
    """(P, q, A, l, u) of a QP `MathematicalProgram` with quadratic/linear costs and linear constraints,
    in OSQP form (1/2 x'Px + q'x, l <= Ax <= u; P full symmetric). Rows follow the order: linear constraints,
    linear equality constraints, bounding boxes (each in binding order)."""
    n = prog.num_vars()
    P = sp.csc_matrix((n, n))
    q = np.zeros(n)
    for b in prog.quadratic_costs():
        idx = prog.FindDecisionVariableIndices(b.variables())
        S = sp.csc_matrix((np.ones(len(idx)), (idx, np.arange(len(idx)))), shape=(n, len(idx)))
        P = P + S @ sp.csc_matrix(b.evaluator().Q()) @ S.T
        q[idx] += b.evaluator().b()
    for b in prog.linear_costs():
        idx = prog.FindDecisionVariableIndices(b.variables())
        q[idx] += b.evaluator().a()
    blocks, lows, ups = [], [], []
    for bindings in (prog.linear_constraints(), prog.linear_equality_constraints(), prog.bounding_box_constraints()):
        for b in bindings:
            idx = prog.FindDecisionVariableIndices(b.variables())
            e = b.evaluator()
            Ab = sp.csc_matrix(e.GetDenseA()) if not hasattr(e, "get_sparse_A") else sp.csc_matrix(e.get_sparse_A())
            S = sp.csc_matrix((np.ones(len(idx)), (np.arange(len(idx)), idx)), shape=(len(idx), n))
            blocks.append(Ab @ S)
            lows.append(e.lower_bound())
            ups.append(e.upper_bound())
    A = sp.vstack(blocks, format="csc") if blocks else sp.csc_matrix((0, n))
    return sp.csc_matrix(P), q, A, np.concatenate(lows) if lows else np.zeros(0), np.concatenate(ups) if ups else \
        np.zeros(0)


class IsMpcProblem:
    """The IS-MPC QP, built once; `solve` updates it for one tick and solves it (no Drake System involved)."""

    def __init__(self, config: IsMpcConfig | None = None):
        self.config = config = config or IsMpcConfig()
        validate_config(config)
        self.eta = lip_eta(config.h, config.g)
        self.N = N = int(config.horizon)
        dt = config.dt
        blocks = np.array(config.move_blocks if config.move_blocks else [1] * N, dtype=int)
        self.blocks = blocks
        self.nb = nb = len(blocks)
        self.blocked = nb != N
        knots = np.concatenate([[0], np.cumsum(blocks)])  # sample index of knot j (knot 0 = current ZMP)
        self.knots = knots
        # interpolation z_k = W[k-1] Z + w0[k-1] z0 for samples k = 1..N
        W = np.zeros((N, nb))
        w0 = np.zeros(N)
        for j in range(1, nb + 1):
            for k in range(knots[j - 1] + 1, knots[j] + 1):
                alpha = (k - knots[j - 1]) / blocks[j - 1]
                W[k - 1, j - 1] = alpha
                if j == 1:
                    w0[k - 1] = 1.0 - alpha
                else:
                    W[k - 1, j - 2] = 1.0 - alpha
        self.W, self.w0 = W, w0
        # block velocities u = D Z + d0 z0
        D = np.zeros((nb, nb))
        d0 = np.zeros(nb)
        for j in range(nb):
            D[j, j] = 1.0 / (blocks[j] * dt)
            if j == 0:
                d0[j] = -1.0 / (blocks[j] * dt)
            else:
                D[j, j - 1] = -1.0 / (blocks[j] * dt)
        self.D, self.d0 = D, d0
        wu, wz = config.weight_zmp_velocity, config.weight_zmp_tracking
        Bw = np.diag(blocks.astype(float))
        H1 = 2.0 * (wu * D.T @ Bw @ D + wz * W.T @ W)  # per-axis Hessian (banded)
        self.H1 = H1
        self.q_z0 = 2.0 * (wu * D.T @ Bw @ d0 + wz * W.T @ w0)  # q = q_z0 z0 + q_r @ r
        self.q_r = sp.csr_matrix(-2.0 * wz * W.T)
        # without blocking W = I: q_r @ r is the elementwise -2 w_z r (+ 0.0, as the sparse product's sum starts at 0)
        self._q_r_diag = None if self.blocked else np.full(N, -2.0 * wz)
        self._W_sparse = sp.csr_matrix(W)
        # stability row: horizon sum = S^T (D Z + d0 z0)
        w = stability_weights(self.eta, dt, N)
        S = np.array([w[knots[j]:knots[j + 1]].sum() for j in range(nb)])
        self.stab_row = S @ D
        self.stab_z0 = float(S @ d0)
        self.rho_tail = float(np.exp(-self.eta * N * dt))
        nt = int(config.anticipative_tail_samples)
        self.tail_w = stability_weights(self.eta, dt, N + nt)[N:] / dt  # weights of r_{i+1} - r_i, i = N..
        # ZMP constraint pattern: rows 2(k-1) (sole x) and 2(k-1)+1 (sole y); columns Zx (0..nb-1), Zy (nb..)
        rows, cols, wvals, trig = [], [], [], []
        for k in range(N):
            nz = np.nonzero(W[k])[0]
            for j in nz:
                for r, (tx, ty) in ((2 * k, (0, 1)), (2 * k + 1, (2, 0))):  # 0 cos, 1 sin, 2 -sin
                    rows += [r, r]
                    cols += [j, nb + j]
                    wvals += [W[k, j], W[k, j]]
                    trig += [tx, ty]
        tags = np.arange(1, len(rows) + 1, dtype=float)
        nv = 2 * nb + 2  # [Zx, Zy, slack_x, slack_y]
        self.num_vars = nv
        Atag = sp.csc_matrix((tags, (rows, cols)), shape=(2 * N, nv))
        perm = Atag.data.astype(int) - 1  # csc data order -> entry index
        self._A_pattern = Atag
        self._A_w = np.array(wvals)[perm]
        self._A_trig = np.array(trig)[perm]
        self._A_row = np.array(rows)[perm] // 2  # sample index (0-based) of each entry
        self._half = np.tile([config.zmp_half_length, config.zmp_half_width], N)
        n_ref = N + (nt if config.tail == "anticipative" else 0)
        self._sample_times = dt * np.arange(1, n_ref + 1)  # s after the tick of the reference samples 1..n_ref
        self._theta = None
        self._build_program()
        self._osqp = None
        if config.solver == "osqp_persistent":
            self._setup_osqp()
        else:
            self._drake_solver = OsqpSolver()
            self._drake_options = SolverOptions()
            sid = OsqpSolver.id()
            o = config.osqp
            for k, v in (("eps_abs", o.eps_abs), ("eps_rel", o.eps_rel), ("rho", o.rho)):
                self._drake_options.SetOption(sid, k, float(v))
            for k, v in (("max_iter", o.max_iter), ("polishing", int(o.polishing)),
                         ("adaptive_rho", int(o.adaptive_rho)), ("check_termination", o.check_termination),
                         ("scaling", o.scaling), ("verbose", 0)):
                self._drake_options.SetOption(sid, k, int(v))
        self.num_constraints = 2 * N + 4  # zmp (2N), stability (2), slack bounds (2)

    # ---- building -----------------------------------------------------------------------------------
    def _zmp_A_data(self, theta: np.ndarray) -> np.ndarray:
        """Values (in the csc data order of the pattern) of the ZMP-constraint matrix for box angles theta."""
        c, s = np.cos(theta), np.sin(theta)
        table = np.empty((3, theta.size))
        table[0], table[1], table[2] = c, s, -s
        return self._A_w * table[self._A_trig, self._A_row]

    def _zmp_A(self, theta: np.ndarray) -> sp.csc_matrix:
        A = self._A_pattern.copy()
        A.data = self._zmp_A_data(theta)
        return A

    def _build_program(self) -> None:
        nb, N = self.nb, self.N
        prog = MathematicalProgram()
        self.Zx = prog.NewContinuousVariables(nb, "zmp_x")
        self.Zy = prog.NewContinuousVariables(nb, "zmp_y")
        self.slack = prog.NewContinuousVariables(2, "stability_slack")
        Z = np.concatenate([self.Zx, self.Zy, self.slack])
        nv = self.num_vars
        H = np.zeros((nv, nv))
        H[:nb, :nb] = H[nb:2 * nb, nb:2 * nb] = self.H1
        H[2 * nb, 2 * nb] = H[2 * nb + 1, 2 * nb + 1] = 2.0 * self.config.stability_slack_weight
        self.hessian = H
        prog.AddQuadraticCost(H, np.zeros(nv), Z, is_convex=True)
        self.linear_cost = prog.AddLinearCost(np.zeros(nv), 0.0, Z)
        A0 = self._zmp_A(np.zeros(N))
        self.zmp_constraint = prog.AddLinearConstraint(A0, -np.ones(2 * N), np.ones(2 * N), Z)
        self.zmp_constraint.evaluator().set_description("zmp_in_sole_box")
        self._theta = np.zeros(N)
        Aeq = np.zeros((2, nv))
        Aeq[0, :nb] = self.stab_row
        Aeq[1, nb:2 * nb] = self.stab_row
        Aeq[0, 2 * nb] = Aeq[1, 2 * nb + 1] = 1.0
        self.stab_A = Aeq
        self.stability_constraint = prog.AddLinearEqualityConstraint(Aeq, np.zeros(2), Z)
        self.stability_constraint.evaluator().set_description("stability")
        # the slack is fixed at 0 (hard stability constraint) unless a solve is softened
        self.slack_bounds = prog.AddBoundingBoxConstraint(0.0, 0.0, self.slack)
        self.prog = prog

    def _setup_osqp(self) -> None:
        P_prog, q_prog, A_prog, l_prog, u_prog = program_matrices(self.prog)
        # the persistent instance keeps our own sparsity pattern (explicit zeros stay structural so that the
        # coefficients can change in place); check that it is the program's QP
        P = sp.triu(sp.csc_matrix(self.hessian), format="csc")
        # full pattern with tags (never zero, so no entry is dropped): data index -> source value index
        nz, nb = self._A_pattern.nnz, self.nb
        zmp_tags = sp.csc_matrix((np.arange(1, nz + 1, dtype=float), self._A_pattern.indices,
                                  self._A_pattern.indptr), shape=self._A_pattern.shape)
        nv = self.num_vars
        srow = np.concatenate([np.repeat([0, 1], nb), [0, 1], [2, 3]])
        scol = np.concatenate([np.arange(nb), nb + np.arange(nb), [2 * nb, 2 * nb + 1], [2 * nb, 2 * nb + 1]])
        self._stab_vals = np.concatenate([self.stab_A[srow[:-2], scol[:-2]], [1.0, 1.0]])
        stab_tags = sp.csc_matrix((nz + 1 + np.arange(srow.size, dtype=float), (srow, scol)), shape=(4, nv))
        T = sp.vstack([zmp_tags, stab_tags], format="csc")
        self._A_src = T.data.astype(int) - 1
        self._A_indices, self._A_indptr = T.indices.copy(), T.indptr.copy()
        A = sp.csc_matrix((self._full_A_data(self._zmp_A_data(self._theta)),
                           self._A_indices, self._A_indptr), shape=T.shape)
        o = self.config.osqp
        if not (np.allclose(P_prog.toarray(), self.hessian) and np.allclose(A_prog.toarray(), A.toarray())):
            raise RuntimeError("IsMpcProblem: extracted program matrices differ from the OSQP setup")
        self._osqp_setup_args = (P, q_prog, A, np.concatenate([-np.ones(2 * self.N), np.zeros(4)]),
                                 np.concatenate([np.ones(2 * self.N), np.zeros(4)]))
        self._osqp_settings = dict(verbose=False, eps_abs=o.eps_abs, eps_rel=o.eps_rel, max_iter=int(o.max_iter),
                                   polishing=bool(o.polishing), adaptive_rho=bool(o.adaptive_rho), rho=o.rho,
                                   check_termination=int(o.check_termination), scaling=int(o.scaling),
                                   warm_starting=True)
        self._osqp_theta0 = self._theta.copy()
        self._osqp = PersistentOsqp(*self._setup_copies(), **self._osqp_settings)

    def _full_A_data(self, zmp_data: np.ndarray) -> np.ndarray:
        return np.concatenate([zmp_data, self._stab_vals])[self._A_src]

    # ---- one tick -----------------------------------------------------------------------------------
    def tick_data(self, x0x: np.ndarray, x0y: np.ndarray, plan: FootstepPlan, t: float):
        """(q, l, u, theta, ref): the QP data of the tick at time t (s) from LIP states x0 = [c, cdot, z]."""
        cfg, N = self.config, self.N
        ref = plan.zmp_reference(t + self._sample_times)
        r = ref[:N]
        z0x, z0y = x0x[2], x0y[2]
        if self._q_r_diag is None:
            qr_x, qr_y = self.q_r @ r[:, 0], self.q_r @ r[:, 1]
        else:
            qr_x, qr_y = self._q_r_diag * r[:, 0] + 0.0, self._q_r_diag * r[:, 1] + 0.0
        q = np.concatenate([self.q_z0 * z0x + qr_x, self.q_z0 * z0y + qr_y, [0.0, 0.0]])
        theta = r[:, 3]
        c, s = np.cos(theta), np.sin(theta)
        # box centre in sole coordinates, minus the z0 part of z_k
        cx = c * r[:, 0] + s * r[:, 1] - self.w0 * (c * z0x + s * z0y)
        cy = -s * r[:, 0] + c * r[:, 1] - self.w0 * (-s * z0x + c * z0y)
        center = np.empty(2 * N)
        center[0::2], center[1::2] = cx, cy
        l_zmp, u_zmp = center - self._half, center + self._half
        beq = np.empty(2)
        for a, x0 in enumerate((x0x, x0y)):
            xu = x0[0] + x0[1] / self.eta
            rhs = xu - x0[2]
            if cfg.tail == "periodic":
                rhs *= 1.0 - self.rho_tail
            elif cfg.tail == "anticipative":
                rr = np.concatenate([r[-1:, a], ref[N:, a]])
                rhs -= float(self.tail_w[: len(rr) - 1] @ np.diff(rr)) if len(rr) > 1 else 0.0
            beq[a] = rhs - self.stab_z0 * x0[2]
        return q, l_zmp, u_zmp, beq, theta, r

    def solve(self, x0x: np.ndarray, x0y: np.ndarray, plan: FootstepPlan, t: float,
              warm_primal: np.ndarray | None = None, warm_dual: np.ndarray | None = None,
              chosen: np.ndarray | None = None, soften: bool | None = None) -> MpcSolution:
        """Updates the QP for LIP states x0x, x0y = [c, cdot, z] (m, m/s, m) at time t (s) and solves it.

        ``chosen`` is ignored (fixed footsteps); ``soften`` overrides ``on_infeasible == "soften"`` for this solve.
        """
        t0 = time.perf_counter()
        q, l_zmp, u_zmp, beq, theta, r = self.tick_data(np.asarray(x0x, float), np.asarray(x0y, float), plan, t)
        theta_changed = not np.array_equal(theta, self._theta)
        if theta_changed:
            self._theta = theta.copy()
        if self._osqp is not None:
            kwargs = dict(q=q, l=np.concatenate([l_zmp, beq, [0.0, 0.0]]), u=np.concatenate([u_zmp, beq, [0.0, 0.0]]))
            if theta_changed:
                kwargs["Ax"] = self._full_A_data(self._zmp_A_data(theta))
            self._last_l, self._last_u = kwargs["l"], kwargs["u"]
            self._osqp.update(**kwargs)
            if warm_primal is not None and warm_dual is not None:
                self._osqp.warm_start(x=warm_primal, y=warm_dual)
            else:
                self._osqp.warm_start(x=np.zeros(self.num_vars), y=np.zeros(self.num_constraints))
        else:
            self.linear_cost.evaluator().UpdateCoefficients(q, 0.0)
            if theta_changed:
                self.zmp_constraint.evaluator().UpdateCoefficients(self._zmp_A(theta), l_zmp, u_zmp)
            else:
                self.zmp_constraint.evaluator().set_bounds(l_zmp, u_zmp)
            self.stability_constraint.evaluator().UpdateCoefficients(self.stab_A, beq)
        t1 = time.perf_counter()
        status, iters, x, y = self._solve_once(warm_primal)
        t2 = time.perf_counter()
        if status >= MpcStatus.INFEASIBLE and (self.config.on_infeasible == "soften" if soften is None else soften):
            # best effort: the same QP with the stability constraint relaxed by the (heavily weighted) slack
            self._set_slack_free(True)
            _, more, x, y = self._solve_once(None)
            self._set_slack_free(False)
            iters += more
            t2 = time.perf_counter()
        nb, dt = self.nb, self.config.dt
        if x is None:
            zdot = np.zeros(2)
            pred = np.tile([x0x[2], x0y[2]], (self.N, 1))
            x = np.concatenate([np.full(nb, x0x[2]), np.full(nb, x0y[2]), [0.0, 0.0]])
            y = np.zeros(self.num_constraints)
        else:
            zdot = np.array([(x[0] - x0x[2]) / (self.blocks[0] * dt), (x[nb] - x0y[2]) / (self.blocks[0] * dt)])
            pred = np.empty((self.N, 2))
            if self.blocked:
                pred[:, 0] = self._W_sparse @ x[:nb] + self.w0 * x0x[2]
                pred[:, 1] = self._W_sparse @ x[nb:2 * nb] + self.w0 * x0y[2]
            else:
                pred[:, 0], pred[:, 1] = x[:nb], x[nb:2 * nb]
        t3 = time.perf_counter()
        return MpcSolution(status, zdot, pred, r, iters, t2 - t1, t3 - t0, x, y, plan.footsteps)

    def _setup_copies(self):
        # the osqp package keeps the matrices it is given and writes later updates into them: pass copies
        return tuple(a.copy() for a in self._osqp_setup_args)

    def reset_solver(self) -> None:
        """Forgets solver-internal history (OSQP's adapted rho and its stored iterate), so that a sequence of
        solves started after a reset repeats exactly (the IsMpc system calls it at initialization)."""
        if self._osqp is not None:
            self._osqp = PersistentOsqp(*self._setup_copies(), **self._osqp_settings)
            self._theta = self._osqp_theta0.copy()

    def _set_slack_free(self, free: bool) -> None:
        big = np.full(2, np.inf if free else 0.0)
        if self._osqp is not None:
            n = 2 * self.N + 2
            m = self.num_constraints
            # l/u of the whole constraint vector: keep the current zmp and stability rows
            lo, up = self._osqp_bounds()
            lo[n:m], up[n:m] = -big, big
            self._osqp.update(l=lo, u=up)
        else:
            self.slack_bounds.evaluator().set_bounds(-big, big)

    def _osqp_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self._last_l.copy(), self._last_u.copy()

    def _solve_once(self, warm_primal):
        """(status, iterations, primal or None, dual or None) of one solve of the current QP."""
        if self._osqp is not None:
            return osqp_result(*self._osqp.solve())
        guess = warm_primal if warm_primal is not None else np.zeros(self.num_vars)
        result = self._drake_solver.Solve(self.prog, guess, self._drake_options)
        details = result.get_solver_details()
        sr = result.get_solution_result()
        if sr == SolutionResult.kSolutionFound:
            status = MpcStatus.INACCURATE if details.status_val == 2 else MpcStatus.SOLVED
        elif sr == SolutionResult.kIterationLimit:
            status = MpcStatus.MAX_ITERATIONS
        elif sr in (SolutionResult.kInfeasibleConstraints, SolutionResult.kInfeasibleOrUnbounded,
                    SolutionResult.kDualInfeasible, SolutionResult.kUnbounded):
            status = MpcStatus.INFEASIBLE
        else:
            status = MpcStatus.FAILURE
        xs = result.get_x_val()
        if status <= MpcStatus.MAX_ITERATIONS and np.isfinite(xs).all():
            return status, int(details.iter), np.array(xs), np.zeros(self.num_constraints)
        return status, int(details.iter), None, None

    def shifted_warm_start(self, primal: np.ndarray, dual: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The previous solution moved one sample ahead (last value repeated); unchanged when blocking."""
        if self.blocked or not self.config.warm_start_shift:
            return primal, dual
        return shifted_one_sample(primal, dual, self.nb, self.N)


def shifted_one_sample(primal: np.ndarray, dual: np.ndarray, n: int, N: int) -> tuple[np.ndarray, np.ndarray]:
    """A warm start one sample ahead: the x and y input blocks (``n`` values each, first in ``primal``) move by one
    with the last repeated, and the 2N ZMP-box duals by one sample (two rows)."""
    p = primal.copy()  # the last values stay
    p[:2 * n].reshape(2, n)[:, :-1] = primal[:2 * n].reshape(2, n)[:, 1:]
    d = dual.copy()
    d[: 2 * N - 2] = dual[2: 2 * N]
    return p, d
