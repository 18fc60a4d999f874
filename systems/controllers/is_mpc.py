"""IS-MPC: intrinsically stable MPC for humanoid gait generation (Scianca, Dimitrov, De Luca, Oriolo,
"MPC for Humanoid Gait Generation: Stability and Feasibility", IEEE T-RO 2020), as a Drake LeafSystem.

Model: the linear inverted pendulum of `leglab.systems.controllers.lip` on x and y, with the ZMP as a state
and the ZMP velocity as the input (dynamic extension), eta = sqrt(g / h), sampling ``dt``, horizon N.

Decision variables (per axis): the ZMP at the ends of the input blocks. The ZMP velocity is piecewise constant
over blocks (move blocking; ``move_blocks = []`` means one block per sample, i.e. the plain IS-MPC with N ZMP
velocities per axis), so the ZMP is piecewise linear and ``zdot_j = (Z_j - Z_{j-1}) / (b_j dt)``. Using the ZMP
knots rather than the velocities as variables is a change of variables of the same QP: it keeps every matrix
sparse (banded cost, 2x2-block ZMP constraints) and leaves one dense row per axis (the stability constraint).

QP (k = 1..N samples, j = 1..n_blocks)::

    min  sum_j w_u b_j zdot_j^2 + sum_k w_z |z_k - r_k|^2       (r_k: centre of the moving ZMP box)
    s.t. |R(theta_k)^T (z_k - r_k)| <= [a, b]                   (sole box rotated with the footstep; in
                                                                 double support it moves linearly)
         sum_i w_i zdot_i + tail + s = x_u(t_k) - z(t_k)         (stability constraint, x_u = c + cdot/eta,
                                                                 w_i = e^{-eta i dt} (1 - e^{-eta dt}) / eta)
         s = 0                                                  (slack, per axis: hard constraint)

If that QP is infeasible (e.g. a push or a footstep out of reach), the status says so; with
``on_infeasible = "soften"`` (default) the QP is solved once more with s free and a cost
``stability_slack_weight s^2``, and that best-effort plan (ZMP still in the boxes) is used; with "hold_zmp" the
ZMP velocity is zero. A failure is never an exception.

Footsteps (config ``footsteps``): "fixed" (the planner's; the QP above) or "adaptive" (`AdaptiveIsMpcProblem`,
Scianca et al., Humanoids 2016 / T-RO 2020): the xy positions of the next ``adaptation.max_footsteps`` footsteps
not landed yet are decision variables of the same QP, with their orientations fixed from the planner; each in a
kinematic box around its nominal placement in the previous footstep's frame, with a minimum lateral separation,
a cost on the deviation from the planner's footstep, and the ZMP boxes following the decision footsteps. The
chosen footsteps are kept in the Context (landed ones stay where they landed); the swing target is frozen in the
last ``adaptation.freeze_time`` of a single support. The ``footstep_plan`` output is the plan IS-MPC walks (the
swing-foot trajectory follows it, so the swing re-targets to the chosen footstep every tick).

Step timing (config ``step_timing``, Scianca et al., RA-L 2021): when the QP is infeasible in a single support,
the current single support is shortened by the first of ``step_timing.reductions`` that makes it feasible; the
whole rest of the timeline moves earlier by as much (``time_shift`` output; the walked plan carries it).

Tails: "truncated" (zdot = 0 after the horizon), "periodic" (the horizon's zdot repeats: the horizon sum is
divided by 1 - e^{-eta N dt}; the default, as in the authors' public code), "anticipative" (after the horizon the ZMP moves like the
plan's reference r, previewed for ``anticipative_tail_samples``).

The `MathematicalProgram` is built once. Each tick only the linear cost, the constraint bounds and (only when
the footstep orientation over the horizon changes) the ZMP-constraint coefficients are updated. Two solver
paths (config ``solver``):
  * "drake_osqp": Drake's `OsqpSolver` on the `MathematicalProgram` (OSQP is set up anew by every Solve;
    warm-started from the previous solution through the initial guess).
  * "osqp_persistent" (default): the program's matrices are extracted once (and checked against the program)
    into a persistent `osqp.OSQP` instance, updated in place with ``update(q=, l=, u=[, Ax=])`` and warm-started
    (primal and dual) from the previous solution kept in the Context.

MPC state (config ``state_feedback``): "closed_loop" (default, as the authors' code: the measured / estimated
CoM position and velocity are the initial state each tick; the initial ZMP is the previous command or the
``zmp_position`` input, config ``zmp_feedback``) or "open_loop" (classic IS-MPC: the controller integrates its own
LIP; the inputs are read only at initialization).

Frames: W world (z up); all ports are in W. Footsteps: sole frames S (see `leglab.systems.planners.footstep_plan`).

Ports:
  input  com_position              3        p_WCom, m (x, y used; z ignored)
  input  com_velocity              3        v_WCom, m/s
  input  zmp_position              3        p_WZmp, m (optional: needed only with zmp_feedback="input"; unconnected
                                            -> the CoM ground projection at initialization)
  input  footstep_plan             abstract `FootstepPlan` (from `FootstepPlanner`)
  output desired_com_position      3        m; z = h + footstep height (interpolated like the ZMP centre)
  output desired_com_velocity      3        m/s
  output desired_com_acceleration  3        m/s^2 (LIP: eta^2 (c - z); z component 0)
  output desired_zmp_position      3        m (z = footstep height)
  output desired_zmp_velocity      3        m/s (the MPC input held over the tick; z component 0)
  output solver_status             1        `MpcStatus` as float: 0 solved, 1 inaccurate, 2 max iterations,
                                            3 infeasible, 4 other failure
  output solve_time                1        wall time of the last MPC tick (update + solve), s
  output solver_iterations         1        OSQP iterations of the last solve
  output predicted_zmp             2N       [x_1..x_N, y_1..y_N] predicted ZMP over the horizon, m
  output footstep_plan             abstract `FootstepPlan` walked: chosen footsteps and adapted timing
  output chosen_footsteps          4F       [x, y, z, theta] of the decision footsteps, m, rad
  output time_shift                1        s the timeline moved earlier (step timing adaptation)

Timing: a periodic discrete update every ``dt`` (and an initialization event at Simulator.Initialize(), and a
forced update for tests) solves the QP from the inputs at t_k and stores the LIP state at t_k and the first
input. Outputs evaluate the LIP exactly at ``t - t_k + reference_lookahead`` (default dt: at t_k they give the
predicted state at t_{k+1}, like the authors' code); they depend on state and time only (no feedthrough).

Usage::

    mpc = builder.AddNamedSystem("is_mpc", IsMpc(IsMpcConfig(h=0.70)))
    builder.Connect(planner.get_footstep_plan_output_port(), mpc.get_footstep_plan_input_port())
    builder.Connect(estimator_com_position_port, mpc.get_com_position_input_port())
    builder.Connect(estimator_com_velocity_port, mpc.get_com_velocity_input_port())
    # mpc.get_desired_com_position_output_port() ... -> inverse-dynamics QP
    # status: mpc.get_solver_status_output_port() (MpcStatus), never an exception

Without a diagram (tests, benchmarks): `IsMpcProblem(config).solve(x0_x, x0_y, plan, t)`.

Repeatability: the warm start (previous primal/dual solution) lives in the Context and the OSQP instance is
rebuilt at every initialization event, so a Simulator re-initialized from the same Context repeats exactly.
The OSQP instance itself belongs to the system: do not advance several Contexts of one IsMpc concurrently.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from dataclasses import dataclass, field

import numpy as np
import osqp
import scipy.sparse as sp
from pydrake.common.value import AbstractValue
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolutionResult, SolverOptions
from pydrake.systems.framework import EventStatus, LeafSystem, ValueProducer

from leglab.config import Check, validate_config
from leglab.errors import UsageError
from leglab.systems.controllers.lip import GRAVITY, lip_discrete_matrices, lip_eta, stability_weights
from leglab.systems.planners.footstep_plan import LEFT, SINGLE_SUPPORT, FootstepPlan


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

    def validate(self, check: Check) -> None:
        check.range("eps_abs", 1e-12, 1.0)
        check.range("eps_rel", 1e-12, 1.0)
        check.range("rho", 1e-9, 1e6)
        check.range("max_iter", 1, 1_000_000)
        check.range("check_termination", 1, 1_000_000)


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

    def validate(self, check: Check) -> None:
        check.range("max_footsteps", 1, 20)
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


def _osqp_result(text: str, iters: int, x, y):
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
                         ("verbose", 0)):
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
                                   check_termination=int(o.check_termination), warm_starting=True)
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
            return _osqp_result(*self._osqp.solve())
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
        if status <= MpcStatus.MAX_ITERATIONS and np.all(np.isfinite(xs)):
            return status, int(details.iter), np.array(xs), np.zeros(self.num_constraints)
        return status, int(details.iter), None, None

    def shifted_warm_start(self, primal: np.ndarray, dual: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The previous solution moved one sample ahead (last value repeated); unchanged when blocking."""
        if self.blocked or not self.config.warm_start_shift:
            return primal, dual
        return _shifted_one_sample(primal, dual, self.nb, self.N)


class AdaptiveIsMpcProblem:
    """IS-MPC with automatic footstep placement (``footsteps: adaptive``; Scianca et al., Humanoids 2016 and
    T-RO 2020): the xy positions of the next ``F = adaptation.max_footsteps`` footsteps not landed yet are
    decision variables of the same QP as the ZMP; their orientations are the planner's, so it stays a QP.

    Variables: ``[Zx (N), Zy (N), slack_x, slack_y, Fx (F), Fy (F)]`` (no move blocking: Z_k = z_k). The ZMP-box
    centre is linear in the footsteps, ``r_k = r_fix,k + B_k F`` (`FootstepPlan.zmp_reference_weights`), so::

        min  sum_k w_u zdot_k^2 + w_z |z_k - r_fix,k - B_k F|^2 + w_f sum_j |F_j - F_j^plan|^2   (+ slack cost)
        s.t. |R(theta_k)^T (z_k - r_fix,k - B_k F)| <= [a, b]        (ZMP boxes follow the decision footsteps)
             R(theta_{j-1})^T (F_j - F_{j-1}) in nominal +- box, |y| >= min_lateral_separation (own side)
             stability constraint and slack exactly as `IsMpcProblem`

    F_{j-1} is the previous decision footstep, or the last landed one (fixed) for the first. Slots past the plan's
    last footstep are pinned to 0 and touch nothing. In the last ``freeze_time`` of a single support the swing
    target (the first slot) is pinned to its last chosen value. Rows in the persistent OSQP instance:
    ``[zmp (2N), kinematic (2F), stability (2), slack (2)]``; the sparsity pattern is fixed (the footstep
    columns of the ZMP rows are dense), values and bounds are updated in place every tick and warm-started.
    """

    def __init__(self, config: IsMpcConfig | None = None):
        self.config = config = config or IsMpcConfig(footsteps="adaptive")
        validate_config(config)
        if config.footsteps != "adaptive":
            raise UsageError(f"AdaptiveIsMpcProblem needs is_mpc.footsteps=adaptive, got {config.footsteps!r}")
        # constants of the fixed-footstep QP (Hessian of the ZMP knots, z0 terms, stability row, tails)
        self.base = base = IsMpcProblem(dataclasses.replace(config, footsteps="fixed", solver="drake_osqp"))
        self.eta, self.N, self.blocks, self.nb, self.blocked = base.eta, base.N, base.blocks, base.nb, False
        N = self.N
        self.nF = nF = int(config.adaptation.max_footsteps)
        self.num_vars = 2 * N + 2 + 2 * nF
        self.num_constraints = 2 * N + 2 * nF + 4
        self._iz, self._isl, self._ifx, self._ify = 0, 2 * N, 2 * N + 2, 2 * N + 2 + nF
        self._window: _SlotWindow | None = None
        self._build_patterns()
        self._build_program()
        self._setup_osqp()

    # ---- building -----------------------------------------------------------------------------------
    def _build_patterns(self) -> None:
        N, nF = self.N, self.nF
        k, j = np.arange(N), np.arange(nF)
        Zx, Zy, Fx, Fy = k, N + k, self._ifx + j, self._ify + j
        kk, jj = np.repeat(k, nF), np.tile(j, N)
        r_kin = 2 * N + 2 * j
        r_st = 2 * N + 2 * nF
        rows = [2 * k, 2 * k, 2 * k + 1, 2 * k + 1,                                            # zmp on Z
                2 * kk, 2 * kk, 2 * kk + 1, 2 * kk + 1,                                        # zmp on F
                r_kin, r_kin, r_kin + 1, r_kin + 1,                                            # kinematic, own
                r_kin[1:], r_kin[1:], r_kin[1:] + 1, r_kin[1:] + 1,                            # kinematic, previous
                np.zeros(N, int) + r_st, np.zeros(N, int) + r_st + 1, [r_st, r_st + 1],        # stability
                [r_st + 2, r_st + 3]]                                                           # slack bounds
        cols = [Zx, Zy, Zx, Zy, self._ifx + jj, self._ify + jj, self._ifx + jj, self._ify + jj,
                Fx, Fy, Fx, Fy, Fx[:-1], Fy[:-1], Fx[:-1], Fy[:-1], Zx, Zy, [self._isl, self._isl + 1],
                [self._isl, self._isl + 1]]
        rows, cols = np.concatenate(rows).astype(int), np.concatenate(cols).astype(int)
        perm, self._A_indices, self._A_indptr = _csc_order(rows, cols, (self.num_constraints, self.num_vars))
        self._A_shape = (self.num_constraints, self.num_vars)
        stab = self.base.stab_row
        self._A_const = np.concatenate([stab, stab, [1.0, 1.0], [1.0, 1.0]])
        # the entries above, in that order, are [c, s, -s, c, -cB, -sB, sB, -cB, kinematic and constant rows]: each
        # is +-1 times an entry of [c, s, cB, sB, kinematic and constant rows] (`_A_values`)
        nB, n_kin = N * nF, 4 * nF + 4 * (nF - 1) + 2 * N + 4
        seg = np.cumsum([0, N, N, nB, nB])  # starts of c, s, cB, sB, kinematic in the source
        src, sign = [], []
        for start, n, sg in ((seg[0], N, 1), (seg[1], N, 1), (seg[1], N, -1), (seg[0], N, 1), (seg[2], nB, -1),
                             (seg[3], nB, -1), (seg[3], nB, 1), (seg[2], nB, -1), (seg[4], n_kin, 1)):
            src.append(start + np.arange(n))
            sign.append(np.full(n, float(sg)))
        self._A_src, self._A_sign = np.concatenate(src)[perm], np.concatenate(sign)[perm]
        # Hessian (upper triangle): Z-Z band (constant), Z-F (dense), F-F (upper), slack (constant)
        H1 = sp.triu(sp.csc_matrix(self.base.H1)).tocoo()
        self._H1_vals = H1.data
        ju, iu = np.triu_indices(nF)[1], np.triu_indices(nF)[0]
        prow = [H1.row, N + H1.row, np.repeat(k, nF), N + np.repeat(k, nF), self._ifx + iu, self._ify + iu,
                [self._isl, self._isl + 1]]
        pcol = [H1.col, N + H1.col, self._ifx + jj, self._ify + jj, self._ifx + ju, self._ify + ju,
                [self._isl, self._isl + 1]]
        prow, pcol = np.concatenate(prow).astype(int), np.concatenate(pcol).astype(int)
        perm, self._P_indices, self._P_indptr = _csc_order(prow, pcol, (self.num_vars, self.num_vars))
        slack_P = 2.0 * self.config.stability_slack_weight
        # the entries above are [H1, H1, ZF, ZF, FF upper, FF upper, slack]: entries of [ZF, FF (F x F, row major),
        # H1, slack] (`_P_values`)
        nH, nZF, nFF = self._H1_vals.size, N * nF, nF * nF
        ff = nZF + iu * nF + ju
        src = np.concatenate([nZF + nFF + np.arange(nH), nZF + nFF + np.arange(nH), np.arange(nZF), np.arange(nZF),
                              ff, ff, nZF + nFF + nH + np.arange(2)])
        self._P_src = src[perm]
        self._P_const = np.concatenate([self._H1_vals, [slack_P, slack_P]])
        self._half = np.tile([self.config.zmp_half_length, self.config.zmp_half_width], N)
        self._sample_times = self.config.dt * np.arange(1, N + 1)  # s after the tick of samples 1..N
        wf = self.config.adaptation.weight_deviation
        self._wf_eye = 2.0 * wf * np.eye(nF)  # the absolute deviation cost's Hessian

    def _A_values(self, c, s, B, kin) -> np.ndarray:
        """Constraint values in pattern order (c, s: box angles (N,); B (N, F); kin: `_kinematic_A_values`)."""
        cB, sB = (c[:, None] * B).ravel(), (s[:, None] * B).ravel()
        vals = np.concatenate([c, s, cB, sB, kin])[self._A_src]
        vals *= self._A_sign
        return vals

    def _kinematic_A_values(self, cp, sp_, prev) -> np.ndarray:
        """The kinematic and constant rows' part of `_A_values` (cp, sp_: previous-sole angles (F,); prev (F,): 1
        where the previous footstep of a slot is the previous slot)."""
        pc, ps = cp[1:] * prev[1:], sp_[1:] * prev[1:]
        return np.concatenate([cp, sp_, -sp_, cp, -pc, -ps, ps, -pc, self._A_const])

    def _P_values(self, B, wf_L) -> np.ndarray:
        """Hessian values in pattern order (B (N, F); wf_L (F, F): the deviation cost's Hessian, 2 w_f L)."""
        wz = self.config.weight_zmp_tracking
        ZF = (-2.0 * wz * B).ravel()
        FF = 2.0 * wz * (B.T @ B) + wf_L
        return np.concatenate([ZF, FF.ravel(), self._P_const])[self._P_src]

    def _build_program(self) -> None:
        """The QP as a `MathematicalProgram` (its matrices are checked against the persistent OSQP set-up)."""
        N, nF = self.N, self.nF
        prog = MathematicalProgram()
        Z = prog.NewContinuousVariables(2 * N, "zmp")
        slack = prog.NewContinuousVariables(2, "stability_slack")
        F = prog.NewContinuousVariables(2 * nF, "footstep_xy")
        x = np.concatenate([Z, slack, F])
        self._B0 = np.zeros((N, nF))
        self._B0[: N // 2, 0] = 1.0
        self._B0[N // 2:, min(1, nF - 1)] = 1.0
        self._c0, self._s0 = np.ones(N), np.zeros(N)
        self._kin0 = self._kinematic_A_values(np.ones(nF), np.zeros(nF), np.ones(nF))
        P = sp.csc_matrix((self._P_values(self._B0, self._wf_eye), self._P_indices, self._P_indptr),
                          shape=(self.num_vars,) * 2)
        prog.AddQuadraticCost((P + P.T - sp.diags(P.diagonal())).toarray(), np.zeros(self.num_vars), x,
                              is_convex=True)
        self.linear_cost = prog.AddLinearCost(np.zeros(self.num_vars), 0.0, x)
        A = sp.csc_matrix((self._A_values(self._c0, self._s0, self._B0, self._kin0), self._A_indices,
                           self._A_indptr), shape=self._A_shape).toarray()
        n_in = 2 * N + 2 * nF
        self.inequalities = prog.AddLinearConstraint(A[:n_in], -np.ones(n_in), np.ones(n_in), x)
        self.inequalities.evaluator().set_description("zmp_in_box_and_kinematic_box")
        self.stability_constraint = prog.AddLinearEqualityConstraint(A[n_in:n_in + 2], np.zeros(2), x)
        self.slack_bounds = prog.AddBoundingBoxConstraint(0.0, 0.0, slack)
        self.prog = prog

    def _setup_osqp(self) -> None:
        P_prog, _, A_prog, _, _ = program_matrices(self.prog)
        P = sp.csc_matrix((self._P_values(self._B0, self._wf_eye), self._P_indices, self._P_indptr),
                          shape=(self.num_vars,) * 2)
        A = sp.csc_matrix((self._A_values(self._c0, self._s0, self._B0, self._kin0), self._A_indices,
                           self._A_indptr), shape=self._A_shape)
        if not (np.allclose(sp.triu(P_prog).toarray(), P.toarray()) and np.allclose(A_prog.toarray(), A.toarray())):
            raise RuntimeError("AdaptiveIsMpcProblem: extracted program matrices differ from the OSQP setup")
        m = self.num_constraints
        self._osqp_setup_args = (P, np.zeros(self.num_vars), A, np.concatenate([-np.ones(m - 2), np.zeros(2)]),
                                 np.concatenate([np.ones(m - 2), np.zeros(2)]))
        o = self.config.osqp
        self._osqp_settings = dict(verbose=False, eps_abs=o.eps_abs, eps_rel=o.eps_rel, max_iter=int(o.max_iter),
                                   polishing=bool(o.polishing), adaptive_rho=bool(o.adaptive_rho), rho=o.rho,
                                   check_termination=int(o.check_termination), warm_starting=True)
        self._osqp = PersistentOsqp(*(a.copy() for a in self._osqp_setup_args), **self._osqp_settings)

    def reset_solver(self) -> None:
        """A fresh OSQP instance (see `IsMpcProblem.reset_solver`)."""
        self._osqp = PersistentOsqp(*(a.copy() for a in self._osqp_setup_args), **self._osqp_settings)

    # ---- one tick -----------------------------------------------------------------------------------
    def slots(self, plan: FootstepPlan, t: float) -> np.ndarray:
        """(F,) footstep indices of the decision slots at time t (the first F not landed; may pass the plan's end)."""
        return plan.first_unlanded(t) + np.arange(self.nF)

    def _slot_window(self, plan: FootstepPlan, first: int) -> _SlotWindow:
        """The `_SlotWindow` of ``plan`` with ``first`` the first unlanded footstep (cached: the last one is kept
        while the plan object and ``first`` stay the same; plans are immutable)."""
        w = self._window
        if w is not None and w.plan is plan and w.first == first:
            return w
        ad, nF = self.config.adaptation, self.nF
        M = plan.num_footsteps
        nominal = np.asarray(plan.footsteps, float)
        slots = first + np.arange(nF)
        valid = slots < M
        vi = np.nonzero(valid)[0]  # the valid slots (a prefix: slot indices increase)
        js = slots[vi]
        step = nominal[js, :2] - nominal[js - 1, :2]        # the planner's steps into the valid slots
        nom = np.zeros((nF, 2))
        if ad.deviation == "relative":
            # w_f |F_i - F_{i-1} - (F_i^plan - F_{i-1}^plan)|^2: the planner's step from wherever the previous
            # footstep is (F_{-1}: the last landed one, added each tick); a rotation keeps the norm, so x and y stay
            # uncoupled. Slots past the plan's end: identity rows (they are pinned to 0 by their kinematic rows).
            Dm = np.eye(nF)
            nom[vi] = step
            later = vi[1:]
            Dm[later, later - 1] = -1.0
            wf_L = 2.0 * ad.weight_deviation * (Dm.T @ Dm)
        else:
            Dm, wf_L = None, self._wf_eye
            nom[vi] = nominal[js, :2]
        # kinematic boxes in the previous footstep's frame: R(theta_prev)^T (F_j - F_{j-1}) in nominal +- box,
        # with the lateral bound keeping the minimum separation on the footstep's own side
        th_prev = np.where(valid, nominal[np.minimum(slots - 1, M - 1), 3], 0.0)
        cp, spv = np.cos(th_prev), np.sin(th_prev)
        prev = np.ones(nF)
        prev[0] = 0.0
        prev[~valid] = 0.0
        cv, sv = cp[vi], spv[vi]
        rel_x = cv * step[:, 0] + sv * step[:, 1]
        rel_y = -sv * step[:, 0] + cv * step[:, 1]
        lo_x, hi_x = rel_x - ad.box_forward, rel_x + ad.box_forward
        lo_y, hi_y = rel_y - ad.box_lateral, rel_y + ad.box_lateral
        left = np.asarray(plan.feet)[js] == LEFT
        sep = ad.min_lateral_separation
        lo_y = np.where(left, np.maximum(lo_y, sep), lo_y)
        hi_y = np.where(left, np.maximum(hi_y, lo_y), np.minimum(hi_y, -sep))
        lo_y = np.where(left, lo_y, np.minimum(lo_y, hi_y))
        # bounds [zmp (2N, per tick), kinematic, stability (per tick), slack]
        rx = 2 * self.N + 2 * vi  # the x rows of the valid slots' kinematic boxes
        lo, hi = np.zeros(self.num_constraints), np.zeros(self.num_constraints)
        lo[rx], lo[rx + 1], hi[rx], hi[rx + 1] = lo_x, lo_y, hi_x, hi_y
        self._window = w = _SlotWindow(plan, first, M, nominal, slots, valid, js, nom, Dm, wf_L,
                                       (float(cp[0]), float(spv[0])), lo, hi, self._kinematic_A_values(cp, spv, prev))
        return w

    def tick_data(self, x0x: np.ndarray, x0y: np.ndarray, plan: FootstepPlan, t: float, chosen: np.ndarray):
        """QP data of the tick: dict with q, l, u, Ax, Px and the pieces needed to read the solution."""
        cfg, ad, N, nF = self.config, self.config.adaptation, self.N, self.nF
        info = plan.phase_at(t)
        first = info.first_unlanded
        w = self._slot_window(plan, first)
        nv = w.js.size  # the valid slots are footsteps first .. first + nv - 1
        current = np.array(chosen, float) if chosen is not None else w.nominal.copy()
        # B: weights of the decision slots in the ZMP-box centres; r_all: the centres with the current choice
        Bv, r_all, theta = plan.zmp_reference_slots(t + self._sample_times, w.js, current)
        if nv == nF:
            B = Bv.copy()  # C order
        else:
            B = np.zeros((N, nF))
            B[:, :nv] = Bv
        cur_slots = np.zeros((nF, 2))
        cur_slots[:nv] = current[first:first + nv, :2]
        # the part that does not move with the decision slots
        r_fix = np.subtract(r_all[:, :2], B @ cur_slots, order="C")
        c, s = np.cos(theta), np.sin(theta)
        wz, wf = cfg.weight_zmp_tracking, ad.weight_deviation
        if w.Dm is not None:  # relative deviation: the first slot's step is from the last landed footstep
            nom = w.nom.copy()
            if nv:
                nom[0] += current[first - 1, :2]
            nom = w.Dm.T @ nom
        else:
            nom = w.nom
        # q = [q_z0 z0 - 2 w_z r_fix (x, y), 0, 0, 2 w_z B^T r_fix - 2 w_f nom (x, y)]
        q = np.empty(self.num_vars)
        np.subtract(np.multiply.outer((x0x[2], x0y[2]), self.base.q_z0), 2.0 * wz * r_fix.T,
                    out=q[:2 * N].reshape(2, N))
        q[2 * N:2 * N + 2] = 0.0
        wB = 2.0 * wz * B.T
        qF = q[self._ifx:].reshape(2, nF)
        qF[0], qF[1] = wB @ r_fix[:, 0], wB @ r_fix[:, 1]
        qF -= 2.0 * wf * nom.T
        # ZMP boxes: centre R(theta)^T r_fix +- half size; bounds [zmp, kinematic, stability, slack]
        cr, sr = c[:, None] * r_fix, s[:, None] * r_fix
        centre = np.empty((N, 2))
        np.add(cr[:, 0], sr[:, 1], out=centre[:, 0])
        np.subtract(cr[:, 1], sr[:, 0], out=centre[:, 1])
        centre = centre.ravel()
        l, u = w.lo.copy(), w.hi.copy()
        np.subtract(centre, self._half, out=l[:2 * N])
        np.add(centre, self._half, out=u[:2 * N])
        k = 2 * N  # the first slot's kinematic rows
        if nv:  # the first slot's box is around the last landed footstep (fixed): its offset moves to the bounds
            cp0, sp0 = w.cs0
            fx, fy = current[first - 1, :2].tolist() if 0 < first <= w.M else (0.0, 0.0)
            off_x = cp0 * fx + sp0 * fy
            off_y = -sp0 * fx + cp0 * fy
            l[k] += off_x
            u[k] += off_x
            l[k + 1] += off_y
            u[k + 1] += off_y
            if (info.phase == SINGLE_SUPPORT and info.step_index > 0
                    and info.remaining_swing_time < ad.freeze_time):
                fx, fy = current[first, :2].tolist()
                l[k] = u[k] = cp0 * fx + sp0 * fy
                l[k + 1] = u[k + 1] = -sp0 * fx + cp0 * fy
        m = self.num_constraints
        l[m - 4], l[m - 3] = u[m - 4], u[m - 3] = _stability_rhs(self.base, x0x, x0y, plan, t, current)
        Ax = self._A_values(c, s, B, w.kin_A)
        Px = self._P_values(B, w.wf_L)
        r_out = np.empty((N, 4))
        r_out[:, :3], r_out[:, 3] = r_all, theta
        return dict(q=q, l=l, u=u, Ax=Ax, Px=Px, B=B, r_fix=r_fix, slots=w.slots, valid=w.valid, current=current,
                    r=r_out)

    def solve(self, x0x: np.ndarray, x0y: np.ndarray, plan: FootstepPlan, t: float,
              warm_primal: np.ndarray | None = None, warm_dual: np.ndarray | None = None,
              chosen: np.ndarray | None = None, soften: bool | None = None) -> MpcSolution:
        """As `IsMpcProblem.solve`; ``chosen`` (M, 4) holds the footsteps chosen so far (landed ones are kept; the
        first slot's entry is the value frozen at the end of a swing); None = the plan's."""
        t0 = time.perf_counter()
        x0x, x0y = np.asarray(x0x, float), np.asarray(x0y, float)
        d = self.tick_data(x0x, x0y, plan, t, chosen)
        self._l, self._u = d["l"], d["u"]
        self._osqp.update(q=d["q"], l=d["l"], u=d["u"], Px=d["Px"], Ax=d["Ax"])
        if warm_primal is not None and warm_dual is not None:
            self._osqp.warm_start(x=warm_primal, y=warm_dual)
        else:
            self._osqp.warm_start(x=np.zeros(self.num_vars), y=np.zeros(self.num_constraints))
        t1 = time.perf_counter()
        status, iters, x, y = self._solve_once()
        t2 = time.perf_counter()
        if status >= MpcStatus.INFEASIBLE and (self.config.on_infeasible == "soften" if soften is None else soften):
            lo, up = self._l.copy(), self._u.copy()
            m = self.num_constraints
            lo[m - 2:], up[m - 2:] = -np.inf, np.inf
            self._osqp.update(l=lo, u=up)
            _, more, x, y = self._solve_once()
            self._osqp.update(l=self._l, u=self._u)
            iters += more
            t2 = time.perf_counter()
        N, dt = self.N, self.config.dt
        footsteps, r = d["current"], d["r"]  # this tick's own arrays
        if x is None:
            zdot = np.zeros(2)
            pred = np.tile([x0x[2], x0y[2]], (N, 1))
            x = np.zeros(self.num_vars)
            x[:N], x[N:2 * N] = x0x[2], x0y[2]
            sl = d["slots"][d["valid"]]
            x[self._ifx:self._ifx + sl.size], x[self._ify:self._ify + sl.size] = footsteps[sl, 0], footsteps[sl, 1]
            y = np.zeros(self.num_constraints)
        else:
            zdot = np.array([(x.item(0) - x0x.item(2)) / dt, (x.item(N) - x0y.item(2)) / dt])
            pred = x[:2 * N].reshape(2, N).T.copy()
            first, nv = self._window.first, self._window.js.size  # tick_data's slots
            footsteps[first:first + nv, :2] = x[self._ifx:].reshape(2, self.nF)[:, :nv].T
            r_fix, B = d["r_fix"], d["B"]
            np.add(r_fix[:, 0], B @ x[self._ifx:self._ify], out=r[:, 0])
            np.add(r_fix[:, 1], B @ x[self._ify:], out=r[:, 1])
        t3 = time.perf_counter()
        return MpcSolution(status, zdot, pred, r, iters, t2 - t1, t3 - t0, x, y, footsteps)

    def _solve_once(self):
        return _osqp_result(*self._osqp.solve())

    def shifted_warm_start(self, primal: np.ndarray, dual: np.ndarray, slot_shift: int = 0
                           ) -> tuple[np.ndarray, np.ndarray]:
        """The previous solution one sample ahead; the footstep slots move by ``slot_shift`` (a touchdown)."""
        if not self.config.warm_start_shift:
            return primal, dual
        N, nF = self.N, self.nF
        p, d = _shifted_one_sample(primal, dual, N, N)
        if slot_shift > 0:
            for base in (self._ifx, self._ify):
                f = primal[base:base + nF]
                p[base:base + nF] = np.concatenate([f[slot_shift:], np.repeat(f[-1:], min(slot_shift, nF))])[:nF]
            d[2 * N:2 * N + 2 * nF] = 0.0
        return p, d


@dataclass
class _SlotWindow:
    """What `AdaptiveIsMpcProblem.tick_data` needs of a plan and its first unlanded footstep (it changes at a
    touchdown): the decision slots, the planner's footsteps and the parts of the QP they fix."""

    plan: FootstepPlan
    first: int
    """Index of the first unlanded footstep (the first slot)."""
    M: int
    nominal: np.ndarray
    """(M, 4) the plan's footsteps."""
    slots: np.ndarray
    """(F,) footstep indices of the slots (may pass the plan's end)."""
    valid: np.ndarray
    """(F,) slots inside the plan (a prefix)."""
    js: np.ndarray
    """Footstep indices of the valid slots."""
    nom: np.ndarray
    """(F, 2) deviation targets, m: absolute, the planner's positions; relative, its steps (the last landed
    footstep is still to be added to the first), to be multiplied by Dm^T."""
    Dm: np.ndarray | None
    """(F, F) relative deviation: the step differences (None: absolute)."""
    wf_L: np.ndarray
    """(F, F) Hessian of the deviation cost per axis, 2 w_f L."""
    cs0: tuple[float, float]
    """cos and sin of the yaw of the footstep before the first slot (0 rad past the plan's end)."""
    lo: np.ndarray
    """(num_constraints,) lower bounds: the kinematic rows (without the first slot's offset), 0 elsewhere, m."""
    hi: np.ndarray
    """(num_constraints,) upper bounds, as ``lo``."""
    kin_A: np.ndarray
    """`AdaptiveIsMpcProblem._kinematic_A_values` of the slots."""


def _shifted_one_sample(primal: np.ndarray, dual: np.ndarray, n: int, N: int) -> tuple[np.ndarray, np.ndarray]:
    """A warm start one sample ahead: the x and y input blocks (``n`` values each, first in ``primal``) move by one
    with the last repeated, and the 2N ZMP-box duals by one sample (two rows)."""
    p = primal.copy()  # the last values stay
    p[:2 * n].reshape(2, n)[:, :-1] = primal[:2 * n].reshape(2, n)[:, 1:]
    d = dual.copy()
    d[: 2 * N - 2] = dual[2: 2 * N]
    return p, d


def _stability_rhs(base: IsMpcProblem, x0x, x0y, plan, t, current) -> list[float]:
    """Right-hand side [x, y] of the two stability rows (as `IsMpcProblem.tick_data`; the anticipative tail
    previews the plan with the current footstep choice)."""
    cfg, N = base.config, base.N
    beq = [0.0, 0.0]
    ref = None
    if cfg.tail == "anticipative":
        A_full, _ = plan.zmp_reference_weights(t + cfg.dt * np.arange(1, N + cfg.anticipative_tail_samples + 1))
        ref = A_full @ current[:, :3]
    for a, x0 in enumerate((x0x, x0y)):
        c0, v0, z0 = x0.tolist()  # Python floats: the same double arithmetic, without numpy's scalar overhead
        rhs = c0 + v0 / base.eta - z0
        if cfg.tail == "periodic":
            rhs *= 1.0 - base.rho_tail
        elif cfg.tail == "anticipative":
            rr = ref[N - 1:, a]
            rhs -= float(base.tail_w[: len(rr) - 1] @ np.diff(rr)) if len(rr) > 1 else 0.0
        beq[a] = rhs - base.stab_z0 * z0
    return beq


def _csc_order(rows: np.ndarray, cols: np.ndarray, shape) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(perm, indices, indptr) of a fixed COO pattern in CSC order: ``values[perm]`` is the CSC data array."""
    tags = np.arange(1, rows.size + 1, dtype=float)
    T = sp.csc_matrix((tags, (rows, cols)), shape=shape)
    if T.nnz != rows.size:
        raise RuntimeError("duplicate entries in a QP sparsity pattern")
    return T.data.astype(int) - 1, T.indices.copy(), T.indptr.copy()


# discrete-state layout of IsMpc
_LIP, _U, _TK, _STATUS, _TIME, _ITERS, _INIT = slice(0, 6), slice(6, 8), 8, 9, 10, 11, 12
_HEAD = 13


class IsMpc(LeafSystem):
    """IS-MPC gait generator (see the module docstring for the formulation, timing and options).

    Ports:
      input  com_position              3        p_WCom, m
      input  com_velocity              3        v_WCom, m/s
      input  zmp_position              3        p_WZmp, m (optional)
      input  footstep_plan             abstract FootstepPlan
      output desired_com_position      3        m, W
      output desired_com_velocity      3        m/s, W
      output desired_com_acceleration  3        m/s^2, W
      output desired_zmp_position      3        m, W
      output desired_zmp_velocity      3        m/s, W
      output solver_status             1        MpcStatus (0 solved .. 4 failure)
      output solve_time                1        s (wall time of the last tick)
      output solver_iterations         1        -
      output predicted_zmp             2N       m, W ([x_1..x_N, y_1..y_N])
      output footstep_plan             abstract FootstepPlan: the input plan with the footsteps IS-MPC chose
                                       (adaptive) and its timeline moved by the step timing adaptation
      output chosen_footsteps          4F       [x, y, z, theta] of the F decision footsteps (the first F not
                                       landed; the last footstep repeated past the plan's end), m, rad, W
      output time_shift                1        s the timeline has moved earlier (step timing adaptation)
    """

    def __init__(self, config: IsMpcConfig | None = None):
        super().__init__()
        self._config = config = config or IsMpcConfig()
        self._adaptive = config.footsteps == "adaptive"
        self._problem = AdaptiveIsMpcProblem(config) if self._adaptive else IsMpcProblem(config)
        self.eta = self._problem.eta
        self._Ad, self._Bd = lip_discrete_matrices(self.eta, config.dt)
        N = config.horizon
        n, m = self._problem.num_vars, self._problem.num_constraints
        self._n, self._m = n, m
        # state: [lip x (c, cdot, z) | lip y | zdot_x, zdot_y | t_k | status | tick time | iterations | initialized |
        #         ground z | primal (n) | dual (m) | predicted zmp (2N)]
        self._GZ = _HEAD
        self._P0 = _HEAD + 1
        self._D0 = self._P0 + n
        self._Z0 = self._D0 + m
        # then [time shift | first footstep of the window (-1: none yet) | xy of footsteps first-2 .. first+F-1]
        self._nF = nF = int(config.adaptation.max_footsteps)
        self._SHIFT = self._Z0 + 2 * N
        self._WF = self._SHIFT + 1
        self._W0 = self._WF + 1
        size = self._W0 + 2 * (nF + 2)
        x0 = np.zeros(size)
        x0[_STATUS] = float(MpcStatus.FAILURE)
        x0[self._WF] = -1.0
        self._state = self.DeclareDiscreteState(x0)
        self._com_p_port = self.DeclareVectorInputPort("com_position", 3)
        self._com_v_port = self.DeclareVectorInputPort("com_velocity", 3)
        self._zmp_port = self.DeclareVectorInputPort("zmp_position", 3)
        self._plan_port = self.DeclareAbstractInputPort("footstep_plan", AbstractValue.Make(FootstepPlan()))
        self.DeclarePeriodicDiscreteUpdateEvent(config.dt, config.dt, self._periodic_update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclareForcedDiscreteUpdateEvent(self._periodic_update)
        deps = {self.discrete_state_ticket(self._state), self.time_ticket()}
        sdeps = {self.discrete_state_ticket(self._state)}
        # the five reference outputs read one cache entry (the LIP closed form evaluated once per state and time)
        self._reference_cache = self.DeclareCacheEntry(
            "reference", ValueProducer(allocate=lambda: AbstractValue.Make(tuple()),
                                       calc=lambda c, value: value.set_value(self.reference(c))),
            prerequisites_of_calc=deps)
        rdeps = {self._reference_cache.ticket()}
        self._out = {}
        for i, name in enumerate(("desired_com_position", "desired_com_velocity", "desired_com_acceleration",
                                  "desired_zmp_position", "desired_zmp_velocity")):
            self._out[name] = self.DeclareVectorOutputPort(
                name, 3, lambda c, out, i=i: out.SetFromVector(self._reference_cache.Eval(c)[i]),
                prerequisites_of_calc=rdeps)
        for name, idx in (("solver_status", _STATUS), ("solve_time", _TIME), ("solver_iterations", _ITERS)):
            self._out[name] = self.DeclareVectorOutputPort(
                name, 1, lambda c, out, idx=idx: out.SetAtIndex(0, self._x(c)[idx]), prerequisites_of_calc=sdeps)
        self._out["predicted_zmp"] = self.DeclareVectorOutputPort(
            "predicted_zmp", 2 * N, lambda c, out: out.SetFromVector(self._x(c)[self._Z0:self._Z0 + 2 * N]),
            prerequisites_of_calc=sdeps)
        pdeps = {self.discrete_state_ticket(self._state), self._plan_port.ticket()}
        self._out["footstep_plan"] = self.DeclareAbstractOutputPort(
            "footstep_plan", lambda: AbstractValue.Make(FootstepPlan()),
            lambda c, value: value.set_value(self.chosen_plan(c)), prerequisites_of_calc=pdeps)
        self._out["chosen_footsteps"] = self.DeclareVectorOutputPort(
            "chosen_footsteps", 4 * nF, self._calc_chosen_footsteps, prerequisites_of_calc=pdeps)
        self._out["time_shift"] = self.DeclareVectorOutputPort(
            "time_shift", 1, lambda c, out: out.SetAtIndex(0, self._x(c)[self._SHIFT]), prerequisites_of_calc=sdeps)

    # ---- accessors ----------------------------------------------------------------------------------
    @property
    def config(self) -> IsMpcConfig:
        return self._config

    @property
    def problem(self) -> IsMpcProblem:
        return self._problem

    def get_com_position_input_port(self):
        return self._com_p_port

    def get_com_velocity_input_port(self):
        return self._com_v_port

    def get_zmp_position_input_port(self):
        return self._zmp_port

    def get_footstep_plan_input_port(self):
        return self._plan_port

    def get_desired_com_position_output_port(self):
        return self._out["desired_com_position"]

    def get_desired_com_velocity_output_port(self):
        return self._out["desired_com_velocity"]

    def get_desired_com_acceleration_output_port(self):
        return self._out["desired_com_acceleration"]

    def get_desired_zmp_position_output_port(self):
        return self._out["desired_zmp_position"]

    def get_desired_zmp_velocity_output_port(self):
        return self._out["desired_zmp_velocity"]

    def get_solver_status_output_port(self):
        return self._out["solver_status"]

    def get_solve_time_output_port(self):
        return self._out["solve_time"]

    def get_solver_iterations_output_port(self):
        return self._out["solver_iterations"]

    def get_predicted_zmp_output_port(self):
        return self._out["predicted_zmp"]

    def get_footstep_plan_output_port(self):
        """The plan IS-MPC walks: chosen footsteps (adaptive) and adapted timing; the input plan otherwise."""
        return self._out["footstep_plan"]

    def get_chosen_footsteps_output_port(self):
        return self._out["chosen_footsteps"]

    def get_time_shift_output_port(self):
        return self._out["time_shift"]

    # ---- the plan IS-MPC walks ------------------------------------------------------------------------
    def _effective_plan(self, x: np.ndarray, plan: FootstepPlan) -> FootstepPlan:
        """The input plan with the stored time shift (no copy when there is none)."""
        shift = float(x[self._SHIFT])
        return plan.shifted(shift) if shift != 0.0 else plan

    def _chosen(self, x: np.ndarray, plan: FootstepPlan) -> np.ndarray:
        """(M, 4) footsteps: the plan's, with the stored window of chosen xy positions written over them."""
        F = np.array(plan.footsteps, dtype=float)
        first = int(round(x[self._WF]))
        if first >= 0:
            window = x[self._W0:].reshape(-1, 2)
            for i, j in enumerate(range(first - 2, first + self._nF)):
                if 0 <= j < F.shape[0]:
                    F[j, :2] = window[i]
        return F

    def chosen_plan(self, context) -> FootstepPlan:
        """The `FootstepPlan` IS-MPC walks at this context (see `get_footstep_plan_output_port`)."""
        x = self._x(context)
        plan = self._effective_plan(x, self._plan_port.Eval(context))
        if not self._adaptive:
            return plan
        return dataclasses.replace(plan, footsteps=self._chosen(x, plan))

    def _calc_chosen_footsteps(self, context, out) -> None:
        plan = self.chosen_plan(context)
        M = plan.num_footsteps
        first = plan.first_unlanded(self._x(context)[_TK]) if self._x(context)[_INIT] > 0.5 else 1
        idx = np.minimum(first + np.arange(self._nF), M - 1)
        out.SetFromVector(np.asarray(plan.footsteps)[idx].ravel())

    # ---- state helpers ------------------------------------------------------------------------------
    def _x(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()

    def lip_state(self, context) -> np.ndarray:
        """(2, 3) LIP state [c, cdot, z] for x and y at the last tick t_k."""
        return self._x(context)[_LIP].reshape(2, 3)

    def reference(self, context) -> tuple[np.ndarray, ...]:
        """(p, v, a, zmp, zmp velocity) of the CoM/ZMP reference at the context time (3-vectors, W)."""
        x = self._x(context)
        cfg = self._config
        tau = max(0.0, context.get_time() - x[_TK] + cfg.reference_lookahead)
        (cx, vx, zx, cy, vy, zy, ux, uy), gz = x[:8].tolist(), float(x[self._GZ])
        # `lip_closed_form` for both axes on Python floats (cosh and sinh evaluated by numpy, once, as there)
        eta, t = self.eta, np.asarray(tau, dtype=float)
        ch, sh = float(np.cosh(eta * t)), float(np.sinh(eta * t))
        tau = float(t)
        out = []
        for c0, v0, z0, zdot in ((cx, vx, zx, ux), (cy, vy, zy, uy)):
            e0, de0 = c0 - z0, v0 - zdot  # e = c - z obeys e'' = eta^2 e
            z = z0 + zdot * tau
            out.append((z + e0 * ch + de0 / eta * sh, zdot + e0 * eta * sh + de0 * ch, z))
        (px, pvx, pzx), (py, pvy, pzy) = out
        e2 = eta**2
        return (np.array([px, py, cfg.h + gz]), np.array([pvx, pvy, 0.0]),
                np.array([e2 * (px - pzx), e2 * (py - pzy), 0.0]), np.array([pzx, pzy, gz]), np.array([ux, uy, 0.0]))

    # ---- events -------------------------------------------------------------------------------------
    def _initialize(self, context, discrete_state) -> EventStatus:
        return self._tick(context, discrete_state, initializing=True)

    def _periodic_update(self, context, discrete_state) -> EventStatus:
        return self._tick(context, discrete_state, initializing=False)

    def _tick(self, context, discrete_state, initializing: bool) -> EventStatus:
        x = self._x(context).copy()
        cfg = self._config
        t = context.get_time()
        first = initializing or x[_INIT] < 0.5
        plan = self._plan_port.Eval(context)
        if first or cfg.state_feedback == "closed_loop":
            p = np.asarray(self._com_p_port.Eval(context))
            v = np.asarray(self._com_v_port.Eval(context))
            if first:
                zmp = np.asarray(self._zmp_port.Eval(context))[:2] if self._zmp_port.HasValue(context) else p[:2]
            elif cfg.zmp_feedback == "input":
                zmp = np.asarray(self._zmp_port.Eval(context))[:2]
            else:
                zmp = self._propagate(x)[:, 2]
            x0 = np.array([[p[0], v[0], zmp[0]], [p[1], v[1], zmp[1]]])
        else:
            x0 = self._propagate(x)
        primal, dual = x[self._P0:self._D0], x[self._D0:self._Z0]
        if first:
            x[self._SHIFT], x[self._WF] = 0.0, -1.0
        timing = cfg.step_timing.enabled
        if timing or self._adaptive:
            plan = self._effective_plan(x, plan)
        chosen = None
        if self._adaptive:
            chosen = self._chosen(x, plan)
            slot_first = plan.first_unlanded(t)
        if first:
            self._problem.reset_solver()
            warm = (None, None)
        elif self._adaptive:
            warm = self._problem.shifted_warm_start(primal, dual, max(0, slot_first - int(round(x[self._WF]))))
        else:
            warm = self._problem.shifted_warm_start(primal, dual)
        sol = self._problem.solve(x0[0], x0[1], plan, t, *warm, chosen=chosen)
        if timing and sol.status >= MpcStatus.INFEASIBLE:
            sol, plan = self._adapt_timing(x, x0, plan, t, warm, chosen, sol)
        if self._adaptive:
            x[self._WF] = slot_first
            window = np.zeros((self._nF + 2, 2))
            for i, j in enumerate(range(slot_first - 2, slot_first + self._nF)):
                window[i] = sol.footsteps[min(max(j, 0), plan.num_footsteps - 1), :2]
            x[self._W0:] = window.ravel()
        x[_LIP] = x0.ravel()
        x[_U] = sol.zmp_velocity
        x[_TK] = t
        x[_STATUS] = float(sol.status)
        x[_TIME] = sol.tick_time
        x[_ITERS] = sol.iterations
        x[_INIT] = 1.0
        x[self._GZ] = plan.zmp_reference_height(t)
        x[self._P0:self._D0] = sol.primal
        x[self._D0:self._Z0] = sol.dual
        x[self._Z0:self._Z0 + 2 * self._config.horizon] = sol.predicted_zmp.T.ravel()
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)
        return EventStatus.Succeeded()

    def _adapt_timing(self, x, x0, plan, t, warm, chosen, sol):
        """Step timing adaptation: the first shortening of the current single support that makes the QP feasible
        (stored as a shift of the whole timeline), or the infeasible solution and plan unchanged."""
        cfg = self._config.step_timing
        info = plan.phase_at(t)
        if info.phase != SINGLE_SUPPORT or info.step_index < 1:
            return sol, plan
        iters = sol.iterations
        for reduction in cfg.reductions:
            if info.remaining_swing_time - reduction < cfg.min_remaining:
                break
            trial = plan.shifted(reduction)
            s2 = self._problem.solve(x0[0], x0[1], trial, t, *warm, chosen=chosen, soften=False)
            iters += s2.iterations
            if s2.status < MpcStatus.INFEASIBLE:
                x[self._SHIFT] += reduction
                s2.iterations = iters
                return s2, trial
        return sol, plan

    def _propagate(self, x: np.ndarray) -> np.ndarray:
        """LIP state (2, 3) one sample after the stored one under the stored input."""
        lip = x[_LIP].reshape(2, 3)
        zd = x[_U]
        return np.stack([self._Ad @ lip[a] + self._Bd * zd[a] for a in range(2)])
