r"""`FootstepDisplacement`: the footstep agent's normalized action -> offsets of the upcoming footsteps.

The IS-MPC report ("Different approaches to footstep displacement"). The agent's action ``a`` in [-1, 1] is scaled
to a displacement Delta = [a_0 max_dx, a_1 max_dy, a_2 max_dtheta] (m, m, rad, world frame W) and spread
over the next K footsteps (index i = 1..K; i = 1 is the next footstep not landed yet) with weights w_i:

    approach 1   w = [1, 0, 0, ...]          only the next footstep
    approach 2   w = [1, 1, 1, ...]          the whole plan
    approach 3   w_i = xi^(i-1)              next footstep fully, later ones geometrically scaled
                 (xi fixed, default 0.9; or learned: ``learn_xi`` adds a 4th action component
                  a_3 in [-1, 1] -> xi in [xi_min, xi_max])

    target_i = sat(D_i + w_i Delta_t),   FS'_{t+i} = FS_{t+i} + S_i

D (K x 3, discrete state) holds the displacement already committed by earlier footsteps: the action is
the *live* displacement. The offsets sent to the planner, S (K x 3, discrete state, updated every
``update_period``), follow the target at a bounded rate (``max_rate_xy``, ``max_rate_theta``), and the swing
target stops moving ``freeze_before_touchdown_sec`` before its touchdown: the swing-foot reference is a
function of the plan, so a jump of the target is a jump of the reference, which the inverse-dynamics QP
cannot follow (measured: 2 cm random target jumps every 0.1 s end the walk at the first step). At every
touchdown the offsets in force are made permanent: the one of the footstep just landed is frozen by the
FootstepPlanner (``commit = "touchdown"``), the others shift one slot down into D. A tail vector (the offset of the first
footstep beyond the window, which for geometric weights scales by xi per index) keeps approach 2 a
whole-plan shift and approach 3 a geometric one beyond the K-footstep window (exact for a fixed xi).
With approach 1, D stays zero.

Saturations (on the target; the rate limit moves S towards a saturated target, so S satisfies them too
whenever its path does, and the collision limits, convex in the stance frame, always hold):
  * |xy offset of the next footstep| <= ``max_next_offset`` (0.2 m, the IS-MPC report), |theta| <= ``max_next_dtheta``;
    later footsteps: |xy| <= ``max_later_offset``, |theta| <= ``max_next_dtheta``;
  * no feet collision: the next footstep, expressed in the frame of the sole it will be placed beside
    (the measured sole of the foot of footstep i = 0, i.e. the stance foot when it lands), keeps its lateral
    coordinate on its own side with |y| >= min(``min_lateral_separation``, nominal |y|) and
    |y| <= ``max_lateral_separation``, |x| <= ``max_forward_reach``, and its yaw within
    ``max_relative_yaw`` of that sole.

Frames: W world (z up); S the stance sole of the upcoming footstep (measured; origin at the sole centre,
yaw of the foot).

Ports:
  inputs
    action                 3 (4 with learn_xi)  normalized action in [-1, 1] (clipped).
    feet_poses             8     [x, y, z, yaw] of the left then right sole in W (m, rad), measured; sampled
                                 every update_period into the state (the offsets use the last sample).
  outputs
    footstep_displacements 3K    S: [dx, dy, dtheta] for the next K footsteps, m, m, rad, W (FootstepPlanner
                                 input; state, so one update_period behind the action).
    xi                     1     scaling factor in use, -.
    next_offset            3     total offset of the next footstep from its nominal (saturated), m, m, rad, W.
    next_delta             3     part of next_offset commanded by the current action (next_offset - D_1), W.
    next_index             1     index of the footstep next_offset belongs to (the first not landed at the last
                                 update; the next update, after a touchdown, moves the offsets to the one after it).

Usage::

    disp = builder.AddNamedSystem("displacement", FootstepDisplacement(
        FootstepDisplacementConfig(approach=3), planner.nominal_plan, num_displaced=6))
    builder.Connect(disp.get_footstep_displacements_output_port(), walking_footstep_displacements_input)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from leglab.config import Check, validate_config
from leglab.errors import UsageError
from leglab.systems.planners.footstep_plan import DOUBLE_SUPPORT, LEFT, FootstepPlan, wrap_angle


@dataclass
class FootstepDisplacementConfig:
    """How actions become footstep offsets (see the module docstring)."""

    approach: int = 3
    """1: next footstep only; 2: whole plan; 3: next footstep + geometric scaling xi^(i-1)."""
    xi: float = 0.9
    """Scaling factor of approach 3 (when not learned), -."""
    learn_xi: bool = False
    """Approach 3 with xi as a 4th action component."""
    xi_min: float = 0.0
    """Smallest learned xi, -."""
    xi_max: float = 1.0
    """Largest learned xi, -."""
    max_dx: float = 0.2
    """Action scale of dx (a_0 = 1 -> max_dx), m."""
    max_dy: float = 0.2
    """Action scale of dy, m."""
    max_dtheta: float = 0.3
    """Action scale of dtheta, rad."""
    max_next_offset: float = 0.2
    """Saturation of the total xy offset of the next footstep from its nominal, m (IS-MPC report: 0.2)."""
    max_later_offset: float = 0.3
    """Saturation of the xy offset of later footsteps, m."""
    max_next_dtheta: float = 0.3
    """Saturation of the yaw offset of every footstep, rad."""
    min_lateral_separation: float = 0.14
    """Smallest lateral distance of the next footstep from the sole it lands beside, m (sole width 0.055 m)."""
    max_lateral_separation: float = 0.45
    """Largest lateral distance, m."""
    max_forward_reach: float = 0.4
    """Largest |x| of the next footstep in the frame of the sole it lands beside, m."""
    max_relative_yaw: float = 0.6
    """Largest |yaw| of the next footstep relative to that sole, rad."""
    max_rate_xy: float = 0.3
    """Largest rate of change of a sent xy offset, m/s (a jump of the swing target is a jump of the swing-foot
    reference: the inverse dynamics then fails)."""
    max_rate_theta: float = 1.0
    """Largest rate of change of a sent yaw offset, rad/s."""
    freeze_before_touchdown_sec: float = 0.15
    """The swing target stops moving this long before its touchdown, s."""
    update_period: float = 0.01
    """Period of the offset update and touchdown check (= the planner's update_period), s."""

    def validate(self, check: Check) -> None:
        check.choice("approach", (1, 2, 3))
        check.range("xi", 0.0, 1.0)
        check.range("xi_min", 0.0, 1.0)
        check.range("xi_max", self.xi_min, 1.0)
        if self.learn_xi and self.approach != 3:
            check.fail("learn_xi", f"needs approach 3 (got approach {self.approach})")
        for name in ("max_dx", "max_dy", "max_dtheta", "max_next_offset", "max_later_offset", "max_next_dtheta",
                     "min_lateral_separation", "max_forward_reach", "max_relative_yaw"):
            check.range(name, 0.0, 2.0)
        check.range("max_lateral_separation", self.min_lateral_separation, 2.0)
        check.range("update_period", 1e-4, 1.0)
        check.range("max_rate_xy", 1e-6, 1e6)
        check.range("max_rate_theta", 1e-6, 1e6)
        check.range("freeze_before_touchdown_sec", 0.0, 10.0)

    @property
    def action_size(self) -> int:
        return 4 if self.learn_xi else 3


def weights(approach: int, xi: float, K: int) -> np.ndarray:
    """(K,) weights w_i, i = 1..K."""
    if approach == 1:
        w = np.zeros(K)
        w[0] = 1.0
        return w
    if approach == 2:
        return np.ones(K)
    return float(xi) ** np.arange(K)


def _clip_norm(v: np.ndarray, r: float) -> np.ndarray:
    n = math.hypot(v[0], v[1])
    return v if n <= r or n == 0.0 else v * (r / n)


def _clamp(x: float, lo: float, hi: float) -> float:
    """float(np.clip(x, lo, hi)) for a scalar, without the ufunc's overhead."""
    return float(min(max(x, lo), hi))


def saturate_next(offset: np.ndarray, nominal: np.ndarray, stance_pose: np.ndarray, swing_is_left: bool,
                  c: FootstepDisplacementConfig) -> np.ndarray:
    """Saturated [dx, dy, dtheta] (W) of the next footstep.

    :param offset: requested offset from the nominal footstep, W.
    :param nominal: nominal footstep [x, y, z, theta], W.
    :param stance_pose: [x, y, z, yaw] of the sole it will land beside, W.
    :param swing_is_left: the next footstep belongs to the left foot (it must stay at +y of the stance sole).
    """
    o = np.array(offset, dtype=float)
    o[:2] = _clip_norm(o[:2], c.max_next_offset)
    o[2] = _clamp(o[2], -c.max_next_dtheta, c.max_next_dtheta)
    cs, sn = np.cos(stance_pose[3]), np.sin(stance_pose[3])
    R = np.array([[cs, -sn], [sn, cs]])  # R_WS (2D)
    side = 1.0 if swing_is_left else -1.0
    p_nom_S = R.T @ (np.asarray(nominal[:2], float) - stance_pose[:2])
    p_S = R.T @ (np.asarray(nominal[:2], float) + o[:2] - stance_pose[:2])
    lat_min = min(c.min_lateral_separation, max(side * p_nom_S[1], 0.0))
    y_side = _clamp(side * p_S[1], lat_min, c.max_lateral_separation)
    p_S = np.array([_clamp(p_S[0], -c.max_forward_reach, c.max_forward_reach), side * y_side])
    o[:2] = R @ p_S + stance_pose[:2] - np.asarray(nominal[:2], float)
    rel = float(wrap_angle(nominal[3] + o[2] - stance_pose[3]))
    rel_nom = float(wrap_angle(nominal[3] - stance_pose[3]))
    lim = max(c.max_relative_yaw, abs(rel_nom))
    o[2] += _clamp(rel, -lim, lim) - rel
    return o


class FootstepDisplacement(LeafSystem):
    """Scales, spreads, saturates and rate-limits the agent's action into footstep offsets (module docstring)."""

    def __init__(self, config: FootstepDisplacementConfig | None, nominal_plan: FootstepPlan, num_displaced: int = 6):
        super().__init__()
        self._c = c = config or FootstepDisplacementConfig()
        validate_config(c)
        if int(num_displaced) < 1:
            raise UsageError(f"num_displaced={num_displaced!r} is not allowed; allowed: >= 1")
        self._K = K = int(num_displaced)
        self._plan = nominal_plan.with_footsteps(nominal_plan.footsteps)
        self._F = np.array(self._plan.footsteps, dtype=float)
        self._M = self._F.shape[0]
        # state: D committed (K x 3), S sent (K x 3), tail (3), sampled feet poses (8: left, right), [base index]
        self._iD, self._iS = slice(0, 3 * K), slice(3 * K, 6 * K)
        self._iT, self._iF = slice(6 * K, 6 * K + 3), slice(6 * K + 3, 6 * K + 11)
        x0 = np.zeros(6 * K + 12)
        feet0 = np.zeros(8)
        for i in range(2):  # the plan's initial soles until the first sample
            f = int(self._plan.feet[i])
            feet0[4 * f: 4 * f + 4] = self._F[i]
        x0[self._iF] = feet0
        x0[-1] = self._plan.first_unlanded(self._plan.t_start)
        self._state = self.DeclareDiscreteState(x0)
        self._action_port = self.DeclareVectorInputPort("action", c.action_size)
        self._feet_port = self.DeclareVectorInputPort("feet_poses", 8)
        self.DeclarePeriodicDiscreteUpdateEvent(c.update_period, 0.0, self._update)
        # Outputs are state (no direct feedthrough): the sent offsets follow the action at a bounded rate,
        # and the walking diagram conservatively reports its displacement input as feedthrough to feet_poses.
        deps = {self.discrete_state_ticket(self._state)}
        self._out_port = self.DeclareVectorOutputPort(
            "footstep_displacements", 3 * K, lambda ctx, o: o.SetFromVector(self._x(ctx)[self._iS]),
            prerequisites_of_calc=deps)
        self._xi_port = self.DeclareVectorOutputPort(
            "xi", 1, lambda ctx, o: o.SetAtIndex(0, self.xi(ctx)), prerequisites_of_calc={self._action_port.ticket()})
        self._next_port = self.DeclareVectorOutputPort(
            "next_offset", 3, lambda ctx, o: o.SetFromVector(self._x(ctx)[self._iS][:3]), prerequisites_of_calc=deps)
        self._delta_port = self.DeclareVectorOutputPort(
            "next_delta", 3, lambda ctx, o: o.SetFromVector(self._x(ctx)[self._iS][:3] - self._x(ctx)[self._iD][:3]),
            prerequisites_of_calc=deps)
        self._index_port = self.DeclareVectorOutputPort(
            "next_index", 1, lambda ctx, o: o.SetAtIndex(0, self._x(ctx)[-1]), prerequisites_of_calc=deps)

    # ---- accessors ------------------------------------------------------------------------------
    @property
    def config(self) -> FootstepDisplacementConfig:
        return self._c

    @property
    def num_displaced(self) -> int:
        return self._K

    def get_action_input_port(self):
        return self._action_port

    def get_feet_poses_input_port(self):
        return self._feet_port

    def get_footstep_displacements_output_port(self):
        return self._out_port

    def get_xi_output_port(self):
        return self._xi_port

    def get_next_offset_output_port(self):
        return self._next_port

    def get_next_delta_output_port(self):
        return self._delta_port

    def get_next_index_output_port(self):
        """The index of the footstep that ``next_offset`` belongs to (the first not landed at the last update)."""
        return self._index_port

    # ---- math -----------------------------------------------------------------------------------
    def _action(self, context) -> np.ndarray:
        return np.clip(np.asarray(self._action_port.Eval(context), dtype=float), -1.0, 1.0)

    def xi(self, context) -> float:
        c = self._c
        if c.approach == 1:
            return 0.0
        if c.approach == 2:
            return 1.0
        if c.learn_xi:
            return float(c.xi_min + 0.5 * (self._action(context)[3] + 1.0) * (c.xi_max - c.xi_min))
        return float(c.xi)

    def delta(self, context) -> np.ndarray:
        """Delta (3): the scaled action, m, m, rad, W."""
        a = self._action(context)
        return np.array([a[0] * self._c.max_dx, a[1] * self._c.max_dy, a[2] * self._c.max_dtheta])

    def _x(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()

    def base_index(self, context) -> int:
        return int(round(self._x(context)[-1]))

    def target_offsets(self, D: np.ndarray, base: int, feet: np.ndarray, delta: np.ndarray, xi: float) -> np.ndarray:
        """(K, 3) saturated offsets D + w Delta for F_base .. F_base+K-1 (zero beyond the plan)."""
        c, K = self._c, self._K
        O = D + weights(c.approach, xi, K)[:, None] * delta[None, :]
        later = O[1:]  # footsteps after the next: |offset_xy| <= max_later_offset, |dtheta| <= max_next_dtheta
        n = np.hypot(later[:, 0], later[:, 1])
        over = n > c.max_later_offset
        if over.any():
            later[over, :2] *= (c.max_later_offset / n[over])[:, None]
        np.clip(later[:, 2], -c.max_next_dtheta, c.max_next_dtheta, out=later[:, 2])
        if base < self._M:
            stance_foot = int(self._plan.feet[base - 1])
            swing_is_left = int(self._plan.feet[base]) == LEFT
            O[0] = saturate_next(O[0], self._F[base], feet.reshape(2, 4)[stance_foot], swing_is_left, c)
        O[np.arange(base, base + K) >= self._M] = 0.0
        return O

    def _update(self, context, discrete_state) -> None:
        c, K = self._c, self._K
        x = self._x(context).copy()
        D, S = x[self._iD].reshape(K, 3), x[self._iS].reshape(K, 3)
        tail = x[self._iT]
        old = int(round(x[-1]))
        t = context.get_time()
        new = self._plan.first_unlanded(t)
        xi = self.xi(context)
        delta = self.delta(context)
        if new > old:
            # touchdown: the planner freezes S[0] (the offset it was sent); the rest shifts down and is kept
            w_tail = 0.0 if c.approach == 1 else xi ** K
            for _ in range(new - old):
                entering = tail + w_tail * delta
                S = np.vstack([S[1:], entering[None, :]])
                tail = (0.0 if c.approach == 1 else xi) * entering
                w_tail = 0.0  # a jump of several footsteps commits the action once
            D = S.copy()
        target = self.target_offsets(D, new, x[self._iF], delta, xi)
        step = np.array([c.max_rate_xy, c.max_rate_xy, c.max_rate_theta]) * c.update_period
        S_new = S + np.clip(target - S, -step, step)
        info = self._plan.phase_at(t)
        if info.phase != DOUBLE_SUPPORT and info.remaining_swing_time < c.freeze_before_touchdown_sec:
            S_new[0] = S[0]  # the swing target is frozen just before touchdown
        S_new[np.arange(new, new + K) >= self._M] = 0.0
        x[self._iD], x[self._iS], x[self._iT] = D.ravel(), S_new.ravel(), tail
        x[self._iF] = np.asarray(self._feet_port.Eval(context), dtype=float)
        x[-1] = new
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)
