"""Biped3Walker: the hybrid three-link planar biped (the three-link biped study) as a Drake LeafSystem.

Continuous swing phase ``M(q) q'' + C q' + G = B u + J_Hip^T F_Hip_W`` (closed forms in
``leglab.models.biped3``), heel strike detected by a witness function on the swing-foot height and
applied as an unrestricted update (plastic impact + relabelling + stance-foot move), in the style of
Drake's ``CompassGait`` / ``RimlessWheel`` (``DoGetWitnessFunctions`` returning a
``kPositiveThenNonPositive`` witness that carries an ``UnrestrictedUpdateEvent``).

Scuffing: with straight legs the swing foot touches the ground near mid-stance (the legs are
parallel). As in Grizzle's work, a crossing while the swing foot is less than
``min_step_length_m`` ahead of the stance foot is ignored (the event handler leaves the state
unchanged), so only a heel strike in front of the stance foot switches the legs. The impact guard
is the set {z_Sw <= 0, x_Sw - x_St >= min_step_length_m}; a second witness on the step length
catches a swing foot that enters it from below the ground (after a scuff) instead of from above.

Frames: W world (x forward, z up), St stance foot, Hip, Sw swing foot.

Ports:
  inputs
    u          (2)  [N m]   torques u1 (torso/stance leg), u2 (torso/swing leg); unconnected = 0
    F_Hip_W    (2)  [N]     external force on the hip, world x and z; unconnected = 0
  outputs
    state      (6)  [rad, rad/s]  q1, q2, q3, q1', q2', q3'
    hybrid_state (8)               q, q', x_St_W [m], step count
    p_WHip     (2)  [m]     hip position in W
    v_WHip     (2)  [m/s]   hip velocity in W
    p_WSw      (2)  [m]     swing-foot position in W
    p_WSt      (2)  [m]     stance-foot position in W (z = 0)
    step_count (1)  [-]     number of heel strikes so far (impact event counter)
    energy     (3)  [J]     kinetic, potential, total
    impact     (5)  last impact: time [s], KE before [J], KE after [J], lost fraction [-], step length [m]
    post_impact_state (6)  [rad, rad/s]  (q+, q'+) right after the last heel strike
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import (BasicVector, LeafSystem, UnrestrictedUpdateEvent,
                                       WitnessFunctionDirection)

from leglab.config import Check, validate_config
from leglab.errors import NON_FINITE_MESSAGE, SimulationFailure
from leglab.models.biped3 import Biped3Params, forward_dynamics, impact_map, kinetic_energy, potential_energy

# Discrete ("hybrid") state layout.
X_ST, STEPS, T_IMPACT, KE_MINUS, KE_PLUS, STEP_LENGTH = range(6)
POST_IMPACT = slice(6, 12)  # (q+, q'+) of the last heel strike
N_HYBRID = 12


@dataclass
class Biped3WalkerConfig:
    """Hybrid model settings."""

    biped: Biped3Params = field(default_factory=Biped3Params)
    """Masses [kg], lengths [m], gravity [m/s^2]."""
    min_step_length_m: float = 0.05
    """A swing-foot ground crossing counts as a heel strike only this far ahead of the stance foot [m]."""
    initial_q: list[float] = field(default_factory=lambda: [-0.2572, 0.2572, 0.2492])
    """Default q1, q2, q3 [rad]: the post-impact fixed point (Poincare section) of the default PD gait."""
    initial_dq: list[float] = field(default_factory=lambda: [0.9149, -0.6658, 3.5824])
    """Default q1', q2', q3' [rad/s] at that fixed point (found by walking 60 steps with the PD)."""


    def validate(self, check: Check) -> None:
        check.range("min_step_length_m", 0.0, 2 * self.biped.l1)
        check.range("initial_q", -math.pi, math.pi)
        check.range("initial_dq", -100.0, 100.0)
        for name in ("initial_q", "initial_dq"):
            if len(getattr(self, name)) != 3:
                check.fail(name, f"needs 3 entries (q1, q2, q3), got {len(getattr(self, name))}")


class Biped3Walker(LeafSystem):
    """Hybrid three-link biped; see the module docstring for the ports."""

    def __init__(self, config: Biped3WalkerConfig | None = None):
        super().__init__()
        self.config = config or Biped3WalkerConfig()
        validate_config(self.config)
        self.params = self.config.biped
        self._min_step = float(self.config.min_step_length_m)
        self.DeclareContinuousState(3, 3, 0)
        x0 = np.zeros(N_HYBRID)
        self._hybrid_index = self.DeclareDiscreteState(x0)
        self._u_port = self.DeclareVectorInputPort("u", 2)
        self._force_port = self.DeclareVectorInputPort("F_Hip_W", 2)
        deps = {self.all_state_ticket()}  # outputs depend on the state only (no feedthrough)
        self._state_port = self.DeclareVectorOutputPort("state", 6, self._calc_state, prerequisites_of_calc=deps)
        self._hybrid_port = self.DeclareVectorOutputPort("hybrid_state", 8, self._calc_hybrid, prerequisites_of_calc=deps)
        self._hip_port = self.DeclareVectorOutputPort("p_WHip", 2, self._calc_hip, prerequisites_of_calc=deps)
        self._vhip_port = self.DeclareVectorOutputPort("v_WHip", 2, self._calc_vhip, prerequisites_of_calc=deps)
        self._swf_port = self.DeclareVectorOutputPort("p_WSw", 2, self._calc_swf, prerequisites_of_calc=deps)
        self._st_port = self.DeclareVectorOutputPort("p_WSt", 2, self._calc_st, prerequisites_of_calc=deps)
        self._steps_port = self.DeclareVectorOutputPort("step_count", 1, self._calc_steps, prerequisites_of_calc=deps)
        self._energy_port = self.DeclareVectorOutputPort("energy", 3, self._calc_energy, prerequisites_of_calc=deps)
        self._impact_port = self.DeclareVectorOutputPort("impact", 5, self._calc_impact, prerequisites_of_calc=deps)
        self._post_port = self.DeclareVectorOutputPort("post_impact_state", 6, self._calc_post, prerequisites_of_calc=deps)
        self._heel_strike = self.MakeWitnessFunction(
            "heel_strike", WitnessFunctionDirection.kPositiveThenNonPositive, self._swing_foot_height,
            UnrestrictedUpdateEvent(self._on_heel_strike))
        self._foot_ahead = self.MakeWitnessFunction(
            "swing_foot_ahead", WitnessFunctionDirection.kPositiveThenNonPositive, self._step_shortfall,
            UnrestrictedUpdateEvent(self._on_heel_strike))

    # --- accessors ------------------------------------------------------------------------------
    def get_u_input_port(self):
        return self._u_port

    def get_force_input_port(self):
        return self._force_port

    def get_state_output_port(self):
        return self._state_port

    def get_hybrid_state_output_port(self):
        return self._hybrid_port

    def get_step_count_output_port(self):
        return self._steps_port

    def set_state(self, context, q, dq, x_St_W: float = 0.0, steps: int = 0) -> None:
        """Sets q, q' and the hybrid state (stance-foot x, step counter; impact record cleared)."""
        context.SetContinuousState(np.concatenate([np.asarray(q, float), np.asarray(dq, float)]))
        hybrid = np.zeros(N_HYBRID)
        hybrid[X_ST], hybrid[STEPS], hybrid[T_IMPACT] = x_St_W, steps, context.get_time()
        context.SetDiscreteState(self._hybrid_index, hybrid)

    def SetDefaultState(self, context, state):  # noqa: N802 (Drake override)
        super().SetDefaultState(context, state)
        x = np.concatenate([self.config.initial_q, self.config.initial_dq])
        state.get_mutable_continuous_state().SetFromVector(x)

    # --- dynamics -------------------------------------------------------------------------------
    def _inputs(self, context):
        u = self._u_port.Eval(context) if self._u_port.HasValue(context) else (0.0, 0.0)
        f = self._force_port.Eval(context) if self._force_port.HasValue(context) else (0.0, 0.0)
        return u, f

    def DoCalcTimeDerivatives(self, context, derivatives):  # noqa: N802 (Drake override)
        x = context.get_continuous_state_vector().CopyToVector()
        u, f = self._inputs(context)
        ddq = forward_dynamics(x[:3], x[3:], u, self.params, f)
        if not (np.isfinite(x).all() and np.isfinite(ddq).all()):
            # an error-controlled integrator would shrink its step forever on NaN: stop the simulation instead
            raise SimulationFailure(NON_FINITE_MESSAGE)
        derivatives.get_mutable_vector().SetFromVector(np.array([x[3], x[4], x[5], ddq[0], ddq[1], ddq[2]]))

    def DoGetWitnessFunctions(self, context):  # noqa: N802 (Drake override)
        return [self._heel_strike, self._foot_ahead]

    def _swing_foot_height(self, context) -> float:
        x = context.get_continuous_state_vector()
        return self.params.l1 * math.cos(x[0]) - self.params.l2 * math.cos(x[1])

    def _step_shortfall(self, context) -> float:
        x = context.get_continuous_state_vector()
        return self._min_step - (self.params.l1 * math.sin(x[0]) - self.params.l2 * math.sin(x[1]))

    def _on_heel_strike(self, context, event, state):
        x = context.get_continuous_state_vector().CopyToVector()
        q, dq = x[:3], x[3:]
        p = self.params
        step = p.l1 * math.sin(q[0]) - p.l2 * math.sin(q[1])
        height = p.l1 * math.cos(q[0]) - p.l2 * math.cos(q[1])
        if step < self._min_step - 1e-9 or height > 1e-6:
            return  # scuffing near mid-stance, or foot ahead but in the air: ignored (state unchanged)
        result = impact_map(q, dq, p)
        state.get_mutable_continuous_state().SetFromVector(np.concatenate([result.q_plus, result.dq_plus]))
        hybrid = context.get_discrete_state(self._hybrid_index).CopyToVector()
        hybrid[X_ST] += result.step_length
        hybrid[STEPS] += 1
        hybrid[T_IMPACT] = context.get_time()
        hybrid[KE_MINUS], hybrid[KE_PLUS] = result.ke_minus, result.ke_plus
        hybrid[STEP_LENGTH] = result.step_length
        hybrid[POST_IMPACT] = np.concatenate([result.q_plus, result.dq_plus])
        state.get_mutable_discrete_state(self._hybrid_index).SetFromVector(hybrid)

    # --- outputs --------------------------------------------------------------------------------
    def _x(self, context) -> np.ndarray:
        return context.get_continuous_state_vector().CopyToVector()

    def _h(self, context) -> np.ndarray:
        return context.get_discrete_state(self._hybrid_index).get_value()

    def _calc_state(self, context, output: BasicVector):
        output.SetFromVector(self._x(context))

    def _calc_hybrid(self, context, output: BasicVector):
        h = self._h(context)
        output.SetFromVector(np.concatenate([self._x(context), [h[X_ST], h[STEPS]]]))

    def _calc_hip(self, context, output: BasicVector):
        x, p = self._x(context), self.params
        output.SetFromVector([self._h(context)[X_ST] + p.l1 * math.sin(x[0]), p.l1 * math.cos(x[0])])

    def _calc_vhip(self, context, output: BasicVector):
        x, p = self._x(context), self.params
        output.SetFromVector([p.l1 * math.cos(x[0]) * x[3], -p.l1 * math.sin(x[0]) * x[3]])

    def _calc_swf(self, context, output: BasicVector):
        x, p = self._x(context), self.params
        output.SetFromVector([self._h(context)[X_ST] + p.l1 * math.sin(x[0]) - p.l2 * math.sin(x[1]),
                              p.l1 * math.cos(x[0]) - p.l2 * math.cos(x[1])])

    def _calc_st(self, context, output: BasicVector):
        output.SetFromVector([self._h(context)[X_ST], 0.0])

    def _calc_steps(self, context, output: BasicVector):
        output.SetFromVector([self._h(context)[STEPS]])

    def _calc_energy(self, context, output: BasicVector):
        x = self._x(context)
        ke, pe = kinetic_energy(x[:3], x[3:], self.params), potential_energy(x[:3], self.params)
        output.SetFromVector([ke, pe, ke + pe])

    def _calc_post(self, context, output: BasicVector):
        output.SetFromVector(self._h(context)[POST_IMPACT])

    def _calc_impact(self, context, output: BasicVector):
        h = self._h(context)
        frac = (h[KE_MINUS] - h[KE_PLUS]) / h[KE_MINUS] if h[KE_MINUS] > 0 else 0.0
        output.SetFromVector([h[T_IMPACT], h[KE_MINUS], h[KE_PLUS], frac, h[STEP_LENGTH]])
