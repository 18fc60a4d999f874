"""Whole-body inverse-dynamics QP for a floating-base robot with point-contact feet (the G1).

Each tick (a periodic discrete update) it solves, over x = [vdot (nv), tau (nu), f (3 per sole point)],

    min  w_com |J_com vdot + Jdot_com v - a_com*|^2 + w_foot sum_swing |J_S vdot + Jdot_S v - A_S*|^2
         + w_torso |J_T,w vdot + Jdot_T,w v - alpha_T*|^2 + w_post |vdot_j - a_j*|^2 + regularisation
    s.t. M vdot + C v - tau_g = B tau + sum_i J_i^T f_i            (floating-base dynamics, nv rows)
         J_S vdot + Jdot_S v = -K_stance V_S                       (each stance foot: no sole motion)
         |f_x|, |f_y| <= mu f_z,  0 <= f_z <= f_max                (stance points; swing points f = 0)
         |tau| <= effort limit

where the starred quantities are PD-corrected references: a_com* = a_d + Kp (p_d - p) + Kd (v_d - v),
and likewise for the swing sole pose and the torso orientation. Point forces >= 0 at the 4 sole corners
keep the centre of pressure inside each sole. J_com and Jdot_com v are rows 3:6 of the mass matrix
and of the bias term divided by the mass (valid for Drake's world-frame floating-base velocity).

Two solvers (config ``solver``): "daqp" (default), the dual active-set solver DAQP (PyPI ``daqp``, MIT) on the
dense problem, with the bound rows as simple bounds: about 3x faster here and at the exact optimum (torques within
3e-3 N m of a tightly converged OSQP on recorded QPs, where OSQP at its 1e-5 tolerance is off by up to 5 N m);
"osqp", a persistent ``osqp`` solver with a fixed sparsity pattern, each tick updating the matrices in place and
warm-starting (chosen over MathematicalProgram + Drake's OsqpSolver, which sets OSQP up anew on every Solve).
Contact-mode changes only change bounds and weights. Solver failure is reported on ``status`` and never raised;
on failure the last good torque is held (or, before any success, a joint PD to the standing posture).

Frames: W world, S sole frame of a foot (origin at the sole centre ``SOLE_CENTER_F``, axes of the foot
body), T torso body, Com centre of mass.

Ports:
  inputs
    plant_state        nq+nv     plant positions then velocities.
    com_desired        9         [p_WCom_d (m), v_WCom_d (m/s), a_WCom_d (m/s^2)], in W.
    left_foot_desired  18        [p_WS (m), rpy_WS (rad), v_WS (m/s), w_WS (rad/s), a_WS, alpha_WS], in W.
    right_foot_desired 18        same, right foot. Used only while that foot is in swing.
    contact_mode       2         [left in stance, right in stance], 1 or 0.
    torso_desired      3         rpy_WT desired (rad).
    Unconnected inputs default to: both feet in stance, torso level with yaw 0, CoM held at its
    position in ``q_nominal``, swing feet held where they are.
  outputs
    tau_command        nu        actuator torques (N*m), actuator order.
    status             1         STATUS_OK, STATUS_COM_UNACHIEVED (the commanded CoM acceleration was
                                 missed by more than ``com_residual_tolerance``: e.g. it needs pulling
                                 on the ground) or STATUS_SOLVER_FAILED (infeasible / not converged).
    solve_time         1         wall-clock time of the last QP solve (matrix update and solve), s.
    contact_forces     3*npts    solved sole-point forces f_i (N), in W, left foot points first.
    com_acceleration   3         the CoM acceleration the solution achieves, J_com vdot + Jdot_com v (m/s^2).
    generalized_acceleration nv  the solved vdot (rad/s^2, m/s^2; plant velocity order).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import daqp
import numpy as np
import osqp
import scipy.sparse as sp
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import EventStatus, LeafSystem

from leglab.config import Check, validate_config
from leglab.systems.estimators.walking_state_estimator import SharedPlantContext

STATUS_OK = 0
STATUS_COM_UNACHIEVED = 1
STATUS_SOLVER_FAILED = 2

QP_SOLVERS = ("daqp", "osqp")
"""Solvers of the inverse-dynamics QP (config ``solver``)."""
DAQP_INF = 1e30
"""DAQP's bound for "unbounded"."""
DAQP_EQUALITY = 5
"""DAQP constraint sense: equality (active and immutable)."""
DAQP_OPTIMAL = (1, 2)
"""DAQP exit flags of a solved problem (optimal, soft optimal)."""


def solve_daqp(P: np.ndarray, g: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray,
               num_bounds: int) -> np.ndarray | None:
    """Solves min 1/2 x'Px + g'x s.t. l <= [x_bounds; A x] <= u with DAQP, where the last ``num_bounds`` rows of
    (A, l, u) are the identity on x (simple bounds). P full symmetric (dense). Returns x, or None on failure."""
    n = P.shape[0]
    general = A.shape[0] - num_bounds
    if num_bounds != n:
        raise ValueError("solve_daqp: the bound rows must cover every variable")
    lo = np.concatenate([l[general:], l[:general]])
    up = np.concatenate([u[general:], u[:general]])
    lo = np.maximum(lo, -DAQP_INF)
    up = np.minimum(up, DAQP_INF)
    sense = np.where(lo == up, DAQP_EQUALITY, 0).astype(np.int32)
    x, _, flag, _ = daqp.solve(P, g, np.ascontiguousarray(A[:general]), up, lo, sense)
    if flag in DAQP_OPTIMAL and np.isfinite(x).all():
        return np.asarray(x)
    return None


@dataclass
class InverseDynamicsQpConfig:
    """Weights, gains and limits of the whole-body QP."""

    period_sec: float = 0.01
    """Control period, s (the QP runs as a periodic discrete update; 100 Hz as the report's sampling time)."""
    friction: float = 0.6
    """Friction coefficient used in the pyramid (below the true ground value), dimensionless."""
    max_normal_force: float = 1000.0
    """Upper bound on each sole-point normal force, N."""
    w_com: float = 10.0
    """Weight of the CoM acceleration task, 1/(m/s^2)^2."""
    w_foot: float = 10.0
    """Weight of the swing-sole spatial acceleration task."""
    w_torso: float = 2.0
    """Weight of the torso angular acceleration task."""
    w_posture: float = 0.001
    """Weight of the joint posture task."""
    w_regularization: float = 1e-6
    """Weight on |vdot|^2, |tau|^2 and |f|^2 (keeps the QP strictly convex)."""
    com_kp: float = 60.0
    """CoM position gain, 1/s^2."""
    com_kd: float = 16.0
    """CoM velocity gain, 1/s."""
    foot_kp: float = 600.0
    """Swing sole pose gain, 1/s^2."""
    foot_kd: float = 50.0
    """Swing sole velocity gain, 1/s."""
    stance_kd: float = 0.0
    """Damping on stance-sole velocity in the no-motion equality, 1/s."""
    torso_kp: float = 200.0
    """Torso orientation gain, 1/s^2."""
    torso_kd: float = 28.0
    """Torso angular velocity gain, 1/s."""
    posture_kp: float = 40.0
    """Joint posture gain, 1/s^2."""
    posture_kd: float = 12.0
    """Joint posture velocity gain, 1/s."""
    com_residual_tolerance: float = 0.5
    """|achieved - commanded| CoM acceleration above which status is STATUS_COM_UNACHIEVED, m/s^2."""
    fallback_kp: float = 300.0
    """Joint PD stiffness used before the first successful solve, N*m/rad."""
    fallback_kd: float = 10.0
    """Joint PD damping used before the first successful solve, N*m*s/rad."""
    osqp_eps: float = 1e-5
    """OSQP absolute and relative tolerance."""
    osqp_max_iter: int = 4000
    """OSQP iteration limit."""
    solver: str = "daqp"
    """QP solver: "daqp" (dual active-set, dense; default, the faster where the solutions agree) or "osqp"
    (persistent ADMM with in-place updates and warm start)."""

    def validate(self, check: Check) -> None:
        check.range("com_residual_tolerance", 0.0, 1e3)
        check.range("fallback_kp", 0.0, 1e6)
        check.range("fallback_kd", 0.0, 1e5)
        check.range("stance_kd", 0.0, 1e5)
        check.range("max_normal_force", 0.0, 1e6)
        check.range("osqp_eps", 1e-12, 1.0)
        check.range("osqp_max_iter", 1, 1_000_000)
        check.range("period_sec", 1e-4, 0.1)
        check.range("friction", 0.01, 3.0)
        for name in ("w_com", "w_foot", "w_torso", "w_posture", "com_kp", "com_kd", "foot_kp", "foot_kd",
                     "torso_kp", "torso_kd", "posture_kp", "posture_kd"):
            check.range(name, 0.0)
        check.range("w_regularization", 1e-12)
        check.choice("solver", QP_SOLVERS)




@dataclass
class ContactFoot:
    """A foot: its body, its sole points and sole-centre offset in the body frame."""

    body: object
    points_B: np.ndarray
    """(k, 3) sole contact points in the body frame, m."""
    sole_center_B: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Sole frame origin in the body frame, m."""


def rotation_error(R_target: RotationMatrix, R: RotationMatrix) -> np.ndarray:
    """Axis-angle vector (in W) of R_target R^T: angular velocity direction that brings R to R_target."""
    aa = R_target.multiply(R.inverse()).ToAngleAxis()
    return aa.axis() * aa.angle()


class InverseDynamicsQp(LeafSystem):
    """Whole-body inverse-dynamics QP (see module docstring for the problem and the ports).

    The osqp solver and a scratch plant context live in the system object: use one instance with
    one simulation context at a time (one diagram per simulator, as everywhere in leglab).
    """

    def __init__(self, plant: MultibodyPlant, feet: list[ContactFoot], torso_body, q_nominal: np.ndarray,
                 config: InverseDynamicsQpConfig | None = None, plant_context: SharedPlantContext | None = None):
        """:param plant_context: a scratch plant Context shared with other systems of the diagram that read the same
            plant state (its own when None)."""
        super().__init__()
        self._config = config = config or InverseDynamicsQpConfig()
        validate_config(config)
        self._plant = plant
        self._kin = plant_context or SharedPlantContext(plant)
        self._ctx = plant.CreateDefaultContext()  # for set-up queries (mass, nominal CoM) only
        self._feet = feet
        self._X_BS = [_translation(f.sole_center_B) for f in feet]
        self._foot_frames = [f.body.body_frame() for f in feet]
        self._points_T = [np.ascontiguousarray(np.asarray(f.points_B, float).T) for f in feet]
        self._torso_frame = torso_body.body_frame()
        self._zero3 = np.zeros(3)
        self._torso = torso_body
        self._nq, self._nv, self._nu = plant.num_positions(), plant.num_velocities(), plant.num_actuators()
        self._B = plant.MakeActuationMatrix()
        self._mass = plant.CalcTotalMass(self._ctx)
        self._q_nominal = np.asarray(q_nominal, float).copy()
        self._tau_max = np.array([plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices()])
        self._iq_act = np.array([plant.get_joint_actuator(i).joint().position_start() for i in plant.GetJointActuatorIndices()])
        self._iv_act = np.array([plant.get_joint_actuator(i).joint().velocity_start() for i in plant.GetJointActuatorIndices()])
        self._npts = [len(f.points_B) for f in feet]
        self._nf = 3 * sum(self._npts)
        self._nx = self._nv + self._nu + self._nf
        self._world = plant.world_frame()
        plant.SetPositions(self._ctx, self._q_nominal)
        self._com_nominal = plant.CalcCenterOfMassPositionInWorld(self._ctx)

        # Ports.
        self._state_port = self.DeclareVectorInputPort("plant_state", self._nq + self._nv)
        self._com_port = self.DeclareVectorInputPort("com_desired", 9)
        self._foot_ports = [self.DeclareVectorInputPort(f"{s}_foot_desired", 18) for s in ("left", "right")][:len(feet)]
        self._contact_port = self.DeclareVectorInputPort("contact_mode", len(feet))
        self._torso_port = self.DeclareVectorInputPort("torso_desired", 3)
        n_state = self._nu + 2 + self._nf + 3 + self._nv + 1
        self._state_index = self.DeclareDiscreteState(n_state)
        self.DeclarePeriodicDiscreteUpdateEvent(config.period_sec, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self._s_tau = slice(0, self._nu)
        self._s_status = self._nu
        self._s_time = self._nu + 1
        self._s_f = slice(self._nu + 2, self._nu + 2 + self._nf)
        self._s_acom = slice(self._nu + 2 + self._nf, self._nu + 5 + self._nf)
        self._s_vdot = slice(self._nu + 5 + self._nf, n_state - 1)
        self._s_good = n_state - 1  # 1 after the first successful solve
        self._tau_port = self.DeclareVectorOutputPort(
            "tau_command", self._nu, lambda c, o: o.SetFromVector(c.get_discrete_state(0).value()[self._s_tau]),
            prerequisites_of_calc={self.xd_ticket()})
        self._status_port = self.DeclareVectorOutputPort(
            "status", 1, lambda c, o: o.SetAtIndex(0, c.get_discrete_state(0).value()[self._s_status]),
            prerequisites_of_calc={self.xd_ticket()})
        self._time_port = self.DeclareVectorOutputPort(
            "solve_time", 1, lambda c, o: o.SetAtIndex(0, c.get_discrete_state(0).value()[self._s_time]),
            prerequisites_of_calc={self.xd_ticket()})
        self._forces_port = self.DeclareVectorOutputPort(
            "contact_forces", self._nf, lambda c, o: o.SetFromVector(c.get_discrete_state(0).value()[self._s_f]),
            prerequisites_of_calc={self.xd_ticket()})
        self._acom_port = self.DeclareVectorOutputPort(
            "com_acceleration", 3, lambda c, o: o.SetFromVector(c.get_discrete_state(0).value()[self._s_acom]),
            prerequisites_of_calc={self.xd_ticket()})
        self._vdot_port = self.DeclareVectorOutputPort(
            "generalized_acceleration", self._nv,
            lambda c, o: o.SetFromVector(c.get_discrete_state(0).value()[self._s_vdot]),
            prerequisites_of_calc={self.xd_ticket()})
        self._setup_solver()
        self.recorded_qps: list | None = None
        """Set to a list to record (P, g, A, l, u) of every QP solved (tests, benchmarks)."""

    # ----- accessors
    def get_state_input_port(self):
        return self._state_port

    def get_com_desired_input_port(self):
        return self._com_port

    def get_foot_desired_input_port(self, i: int):
        return self._foot_ports[i]

    def get_contact_mode_input_port(self):
        return self._contact_port

    def get_torso_desired_input_port(self):
        return self._torso_port

    def get_tau_output_port(self):
        return self._tau_port

    def get_status_output_port(self):
        return self._status_port

    def get_solve_time_output_port(self):
        return self._time_port

    def get_contact_forces_output_port(self):
        return self._forces_port

    def get_com_acceleration_output_port(self):
        return self._acom_port

    def get_generalized_acceleration_output_port(self):
        return self._vdot_port

    @property
    def config(self) -> InverseDynamicsQpConfig:
        return self._config

    # ----- QP structure
    def _setup_solver(self) -> None:
        nv, nu, nf, nx = self._nv, self._nu, self._nf, self._nx
        nfeet = len(self._feet)
        npts = sum(self._npts)
        # Constraint rows: dynamics (nv), stance feet (6 each), friction (4 per point), bounds (nx).
        self._r_dyn = slice(0, nv)
        self._r_stance = slice(nv, nv + 6 * nfeet)
        r0 = nv + 6 * nfeet
        self._r_fric = slice(r0, r0 + 4 * npts)
        r1 = r0 + 4 * npts
        self._r_box = slice(r1, r1 + nx)
        self._m = r1 + nx
        mask = np.zeros((self._m, nx), bool)
        mask[self._r_dyn, :] = True  # M, B, J^T are dense enough
        mask[self._r_stance, :nv] = True
        fric = np.zeros((4 * npts, nf))
        for i in range(npts):
            fx, fy, fz = 3 * i, 3 * i + 1, 3 * i + 2
            for k, (j, sgn) in enumerate(((fx, 1), (fx, -1), (fy, 1), (fy, -1))):
                fric[4 * i + k, j] = sgn
                fric[4 * i + k, fz] = -1  # scaled by mu below
        self._fric_block = fric
        mask[self._r_fric, nv + nu:] = fric != 0
        mask[self._r_box, :] = np.eye(nx, dtype=bool)
        self._A_mask = mask
        cols, rows = np.nonzero(mask.T)
        self._A_rows, self._A_cols = rows, cols
        self._A = np.zeros((self._m, nx))
        self._A[self._r_fric, nv + nu:] = fric * np.where(fric < 0, self._config.friction, 1.0)
        self._A[self._r_box, :] = np.eye(nx)
        P_mask = np.triu(np.ones((nx, nx), bool))
        P_mask[nv:, :] = np.eye(nx, dtype=bool)[nv:, :]  # only vdot block is dense
        P_mask &= np.triu(np.ones((nx, nx), bool))
        pc, pr = np.nonzero(P_mask.T)
        self._P_rows, self._P_cols = pr, pc
        self._P = np.eye(nx)
        self._l = np.zeros(self._m)
        self._u = np.zeros(self._m)
        self._l[self._r_fric] = -np.inf
        self._solver = osqp.OSQP()
        P0 = sp.csc_matrix((self._P[pr, pc] + 0.0, (pr, pc)), shape=(nx, nx))
        A0 = sp.csc_matrix((self._A[rows, cols] + 0.0, (rows, cols)), shape=(self._m, nx))
        self._l[self._r_box] = -1.0
        self._u[self._r_box] = 1.0
        c = self._config
        self._solver.setup(P0, np.zeros(nx), A0, self._l, self._u, verbose=False, warm_starting=True,
                           polishing=False, eps_abs=c.osqp_eps, eps_rel=c.osqp_eps, max_iter=c.osqp_max_iter,
                           adaptive_rho=True, adaptive_rho_interval=25, check_termination=10)
        self._P_template = P0
        self._A_template = A0
        # Work arrays of the tick, set after OSQP's set-up (whose scaling depends on the initial values): the
        # constant parts of the cost (regularisation of tau and f) and of A (-B in the dynamics rows).
        self._P = np.zeros((nx, nx))
        self._P[np.arange(nv, nx), np.arange(nv, nx)] = self._config.w_regularization
        self._g = np.zeros(nx)
        self._A[self._r_dyn, nv:nv + nu] = -self._B
        # the vdot cost block and its diagonal as a view (the posture and regularisation terms add to it in place)
        self._Pv = np.zeros((nv, nv))
        self._gv = np.zeros(nv)
        self._Pv_diag = self._Pv.reshape(-1)[::nv + 1]
        self._iq_sel, self._iv_sel = _as_slice(self._iq_act), _as_slice(self._iv_act)
        self._box_cache = {}
        # The in-place updates send values in (column, row) order: the CSC order of these patterns.
        if P0.nnz != len(pr) or A0.nnz != len(rows):
            raise RuntimeError("InverseDynamicsQp: sparsity pattern lost explicit entries")

    def _initialize(self, context, discrete_state) -> EventStatus:
        """Simulator.Initialize (e.g. a gym reset): a fresh solver, so that no warm start or adapted rho
        carries over from the previous episode and a seeded episode repeats exactly."""
        self._setup_solver()
        discrete_state.get_mutable_vector(0).SetFromVector(context.get_discrete_state(0).value())
        return EventStatus.Succeeded()

    # ----- the tick
    def _inputs(self, context):
        """(x, q, v, stance mask, torso rpy) from the input ports (defaults for the unconnected ones)."""
        x = self._state_port.Eval(context)
        q, v = x[:self._nq], x[self._nq:]
        contact = (self._contact_port.Eval(context) if self._contact_port.HasValue(context)
                   else np.ones(len(self._feet)))
        torso = self._torso_port.Eval(context) if self._torso_port.HasValue(context) else np.zeros(3)
        return x, q, v, np.asarray(contact) > 0.5, torso

    def _box_bounds(self, stance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(l, u) of the bound rows [vdot; tau; f] for a contact mode (one pair per mode, built on first use):
        stance points have 0 <= f_z <= max_normal_force and free tangential forces (the friction rows bound them),
        swing points f = 0."""
        key = tuple(np.asarray(stance, bool).tolist())
        cached = self._box_cache.get(key)
        if cached is None:
            nv, nf, c = self._nv, self._nf, self._config
            f_lo, f_hi = np.zeros(nf), np.zeros(nf)
            col = 0
            for i, foot in enumerate(self._feet):
                k = 3 * len(foot.points_B)
                if key[i]:
                    f_hi[col:col + k] = np.inf
                    f_lo[col:col + k] = -np.inf
                    f_lo[col + 2:col + k:3] = 0.0
                    f_hi[col + 2:col + k:3] = c.max_normal_force
                col += k
            cached = self._box_cache[key] = (np.concatenate([np.full(nv, -1e4), -self._tau_max, f_lo]),
                                             np.concatenate([np.full(nv, 1e4), self._tau_max, f_hi]))
        return cached

    def _update(self, context, discrete_state) -> None:
        c = self._config
        x, q, v, stance, rpy_torso = self._inputs(context)
        if not np.isfinite(x).all():
            self._fail(discrete_state, np.nan_to_num(q), np.nan_to_num(v), 0.0)
            return
        plant, W = self._plant, self._world
        ctx = self._kin.at(x)
        nv, nu = self._nv, self._nu
        M = plant.CalcMassMatrix(ctx)
        Cv = plant.CalcBiasTerm(ctx)
        tau_g = plant.CalcGravityGeneralizedForces(ctx)
        m = self._mass
        J_com = M[3:6, :] / m
        Jdv_com = Cv[3:6] / m
        p_com = plant.CalcCenterOfMassPositionInWorld(ctx)
        v_com = J_com @ v
        if self._com_port.HasValue(context):
            com_d = self._com_port.Eval(context)
        else:
            com_d = np.concatenate([self._com_nominal, np.zeros(6)])
        a_com_cmd = com_d[6:9] + c.com_kp * (com_d[0:3] - p_com) + c.com_kd * (com_d[3:6] - v_com)

        # Cost on vdot (the only dense block; tau and f carry the regularisation alone, constant in self._P).
        Pv, gv = self._Pv, self._gv
        Pv.fill(0.0)
        gv.fill(0.0)

        def add_task(J, target, w):  # w |J vdot - target|^2
            Pv[:] += w * (J.T @ J)
            gv[:] += -w * (J.T @ target)

        add_task(J_com, a_com_cmd - Jdv_com, c.w_com)

        A = self._A  # persistent: the -B block, the friction rows and the bound rows are constant
        r_dyn = self._r_dyn
        A[r_dyn, :nv] = M
        l, u = self._l, self._u
        l[r_dyn] = u[r_dyn] = tau_g - Cv
        col = nv + nu
        r_st = self._r_stance.start
        kV = JacobianWrtVariable.kV
        for i, (foot, frame, points_F) in enumerate(zip(self._feet, self._foot_frames, self._points_T)):
            k = points_F.shape[1] * 3
            A[r_dyn, col:col + k] = -plant.CalcJacobianTranslationalVelocity(ctx, kV, frame, points_F, W, W).T
            J_S = plant.CalcJacobianSpatialVelocity(ctx, kV, frame, foot.sole_center_B, W, W)
            Jdv_S = plant.CalcBiasSpatialAcceleration(ctx, kV, frame, foot.sole_center_B, W, W).get_coeffs()
            V_S = J_S @ v
            rows = slice(r_st + 6 * i, r_st + 6 * i + 6)
            A[rows, :nv] = J_S
            if stance[i]:
                l[rows] = u[rows] = -Jdv_S - c.stance_kd * V_S
            else:
                l[rows] = -np.inf
                u[rows] = np.inf
                X_WS = plant.CalcRelativeTransform(ctx, W, frame) @ self._X_BS[i]
                if self._foot_ports[i].HasValue(context):
                    d = self._foot_ports[i].Eval(context)
                else:
                    d = np.concatenate([X_WS.translation(), RollPitchYaw(X_WS.rotation()).vector(), np.zeros(12)])
                R_d = RotationMatrix(RollPitchYaw(d[3:6]))
                a_lin = d[12:15] + c.foot_kp * (d[0:3] - X_WS.translation()) + c.foot_kd * (d[6:9] - V_S[3:6])
                a_ang = d[15:18] + c.foot_kp * rotation_error(R_d, X_WS.rotation()) + c.foot_kd * (d[9:12] - V_S[0:3])
                add_task(J_S, np.concatenate([a_ang, a_lin]) - Jdv_S, c.w_foot)
            col += k
        # Torso orientation.
        torso = self._torso_frame
        J_T = plant.CalcJacobianSpatialVelocity(ctx, kV, torso, self._zero3, W, W)[:3]
        Jdv_T = plant.CalcBiasSpatialAcceleration(ctx, kV, torso, self._zero3, W, W).get_coeffs()[:3]
        R_WT = plant.EvalBodyPoseInWorld(ctx, self._torso).rotation()
        alpha = c.torso_kp * rotation_error(RotationMatrix(RollPitchYaw(rpy_torso)), R_WT) - c.torso_kd * (J_T @ v)
        add_task(J_T, alpha - Jdv_T, c.w_torso)
        # Posture (actuated joints), then the regularisation on the vdot diagonal.
        iq, iv = self._iq_sel, self._iv_sel
        a_post = c.posture_kp * (self._q_nominal[iq] - q[iq]) - c.posture_kd * v[iv]
        diag = self._Pv_diag
        diag[iv] += c.w_posture
        gv[iv] += -c.w_posture * a_post
        diag += c.w_regularization
        P, g = self._P, self._g
        P[:nv, :nv] = Pv
        g[:nv] = gv
        # Bounds.
        box = self._r_box
        l[box], u[box] = self._box_bounds(stance)

        xd = discrete_state.get_mutable_vector(0).get_mutable_value()
        if self.recorded_qps is not None:
            self.recorded_qps.append((P.copy(), g.copy(), A.copy(), l.copy(), u.copy()))
        t0 = time.perf_counter()
        sol = self._solve(P, g, A, l, u)
        xd[self._s_time] = time.perf_counter() - t0
        if sol is not None:
            xd[self._s_tau] = sol[nv:nv + nu]
            xd[self._s_f] = sol[nv + nu:]
            a_com = J_com @ sol[:nv] + Jdv_com
            xd[self._s_acom] = a_com
            xd[self._s_vdot] = sol[:nv]
            d_com = a_com - a_com_cmd
            miss = math.sqrt(d_com.dot(d_com)) > c.com_residual_tolerance  # np.linalg.norm, without its overhead
            xd[self._s_status] = STATUS_COM_UNACHIEVED if miss else STATUS_OK
            xd[self._s_good] = 1.0
        else:
            self._fail(discrete_state, q, v, xd[self._s_time])

    def _solve(self, P, g, A, l, u) -> np.ndarray | None:
        """x of the QP min 1/2 x'Px + g'x, l <= A x <= u (P full symmetric, A dense with the bound rows last), with
        the configured solver; None on failure."""
        if not np.isfinite(P.sum() + A.sum() + g.sum()):  # any NaN or inf entry (A has no infinite bounds)
            return None
        if self._config.solver == "daqp":
            return solve_daqp(P, g, A, l, u, self._nx)
        self._solver.update(Px=P[self._P_rows, self._P_cols], Ax=A[self._A_rows, self._A_cols], q=g, l=l, u=u)
        result = self._solver.solve(raise_error=False)
        if result.info.status_val in (1, 2) and np.isfinite(result.x).all():  # solved (inaccurate)
            return result.x
        return None

    def _fail(self, discrete_state, q, v, solve_time) -> None:
        """Solver failure: hold the last good torque, or a joint PD to q_nominal before any success."""
        c = self._config
        xd = discrete_state.get_mutable_vector(0).get_mutable_value()
        xd[self._s_status] = STATUS_SOLVER_FAILED
        xd[self._s_time] = solve_time
        if xd[self._s_good] < 0.5:
            tau = c.fallback_kp * (self._q_nominal[self._iq_act] - q[self._iq_act]) - c.fallback_kd * v[self._iv_act]
            xd[self._s_tau] = np.clip(np.nan_to_num(tau), -self._tau_max, self._tau_max)


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """The same selection as a slice when the indices are consecutive (a view instead of a fancy-index copy)."""
    if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
        return slice(int(index[0]), int(index[0]) + index.size)
    return index


def _translation(p):
    return RigidTransform(np.asarray(p, float))
