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
  output chosen_first_index        1        index in the plan of chosen_footsteps' first entry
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

Without a diagram (tests, benchmarks): `IsMpcProblem(config).solve(x0_x, x0_y, plan, t)` (module
`is_mpc_problem`, with the config classes and the persistent OSQP path), `AdaptiveIsMpcProblem` (module
`adaptive_is_mpc_problem`).

Repeatability: the warm start (previous primal/dual solution) lives in the Context and the OSQP instance is
rebuilt at every initialization event, so a Simulator re-initialized from the same Context repeats exactly.
The OSQP instance itself belongs to the system: do not advance several Contexts of one IsMpc concurrently.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem, ValueProducer

from leglab.systems.controllers.adaptive_is_mpc_problem import AdaptiveIsMpcProblem
from leglab.systems.controllers.is_mpc_problem import IsMpcConfig, IsMpcProblem, MpcStatus
from leglab.systems.controllers.lip import lip_discrete_matrices
from leglab.systems.planners.footstep_plan import SINGLE_SUPPORT, FootstepPlan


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
      output chosen_first_index        1        index in the plan of chosen_footsteps' first entry (the first
                                       footstep not landed at the last tick)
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
        self._landed_from_plan = config.adaptation.landed_footsteps == "plan"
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
        self._out["chosen_first_index"] = self.DeclareVectorOutputPort(
            "chosen_first_index", 1, lambda c, out: out.SetAtIndex(0, float(self._chosen_first(c))),
            prerequisites_of_calc=pdeps)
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

    def get_chosen_first_index_output_port(self):
        return self._out["chosen_first_index"]

    def get_time_shift_output_port(self):
        return self._out["time_shift"]

    # ---- the plan IS-MPC walks ------------------------------------------------------------------------
    def _effective_plan(self, x: np.ndarray, plan: FootstepPlan) -> FootstepPlan:
        """The input plan with the stored time shift (no copy when there is none)."""
        shift = float(x[self._SHIFT])
        return plan.shifted(shift) if shift != 0.0 else plan

    def _chosen(self, x: np.ndarray, plan: FootstepPlan) -> np.ndarray:
        """(M, 4) footsteps: the plan's, with the stored window of chosen xy positions written over them (over the
        not yet landed ones only with ``adaptation.landed_footsteps = "plan"``)."""
        F = np.array(plan.footsteps, dtype=float)
        first = int(round(x[self._WF]))
        if first >= 0:
            window = x[self._W0:].reshape(-1, 2)
            skip = 2 if self._landed_from_plan else 0
            for i, j in enumerate(range(first - 2, first + self._nF)):
                if i >= skip and 0 <= j < F.shape[0]:
                    F[j, :2] = window[i]
        return F

    def chosen_plan(self, context) -> FootstepPlan:
        """The `FootstepPlan` IS-MPC walks at this context (see `get_footstep_plan_output_port`)."""
        x = self._x(context)
        plan = self._effective_plan(x, self._plan_port.Eval(context))
        if not self._adaptive:
            return plan
        return dataclasses.replace(plan, footsteps=self._chosen(x, plan))

    def _chosen_first(self, context, plan: FootstepPlan | None = None) -> int:
        """Index in the plan of ``chosen_footsteps``' first entry: the first footstep not landed at the last tick."""
        x = self._x(context)
        if x[_INIT] <= 0.5:
            return 1
        return (plan or self._effective_plan(x, self._plan_port.Eval(context))).first_unlanded(x[_TK])

    def _calc_chosen_footsteps(self, context, out) -> None:
        plan = self.chosen_plan(context)
        idx = np.minimum(self._chosen_first(context, plan) + np.arange(self._nF), plan.num_footsteps - 1)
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
