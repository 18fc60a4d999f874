"""The IS-MPC quadratic program with automatic footstep placement (``footsteps: adaptive``; Scianca et al.,
Humanoids 2016 and T-RO 2020) and the step timing adaptation's re-solves (RA-L 2021), without a diagram. See
`leglab.systems.controllers.is_mpc` for the formulation; `IsMpc` solves it every tick."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram

from leglab.config import validate_config
from leglab.errors import UsageError
from leglab.systems.controllers.is_mpc_problem import (IsMpcConfig, IsMpcProblem, MpcSolution, MpcStatus,
                                                      PersistentOsqp, osqp_result, program_matrices,
                                                      shifted_one_sample)
from leglab.systems.planners.footstep_plan import LEFT, SINGLE_SUPPORT, FootstepPlan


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
                                   check_termination=int(o.check_termination), scaling=int(o.scaling),
                                   warm_starting=True)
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
        return osqp_result(*self._osqp.solve())

    def shifted_warm_start(self, primal: np.ndarray, dual: np.ndarray, slot_shift: int = 0
                           ) -> tuple[np.ndarray, np.ndarray]:
        """The previous solution one sample ahead; the footstep slots move by ``slot_shift`` (a touchdown)."""
        if not self.config.warm_start_shift:
            return primal, dual
        N, nF = self.N, self.nF
        p, d = shifted_one_sample(primal, dual, N, N)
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
