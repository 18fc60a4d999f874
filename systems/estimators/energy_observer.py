r"""Energy observer of the linear inverted pendulum (LIP): a residual that reacts to external power.

Derivation (IS-MPC report, "Energy Observer Derivation", corrected)
--------------------------------------------------------------
LIP with constant CoM height h, eta = sqrt(g / h), horizontal CoM p = [x_c, y_c], ZMP p_z, and
an unmodelled horizontal force f on a robot of mass m:

    pddot = eta^2 (p - p_z) + f / m.

Take the kinetic-energy-like quantity (units m^2: kinetic energy divided by m eta^2)

    E = 1 / (2 eta^2) * pdot^T pdot,
    Edot = (1 / eta^2) pdot^T pddot = pdot^T (p - p_z) + pdot^T f / (m eta^2).

The first term is the power the LIP model explains; the second is the external power
P_ext = pdot^T f, scaled by 1 / (m eta^2). The residual (a first-order filter, gain G in 1/s)

    r(t) = G ( E(t) - E(0) - \int_0^t ( pdot^T (p - p_z) + r ) dtau ),
    rdot = G ( n - r ),   n = Edot - pdot^T (p - p_z) = pdot^T f / (m eta^2),

so r(s) = G / (G + s) n(s): r tracks the (scaled) external power with time constant 1/G, is
exactly zero on an undisturbed LIP and needs no acceleration measurement.

On the slide's g-term: with the 3D pendulum pddot_3 = eta^2 (p_3 - p_z3) - g e_z, the energy
derivative is pdot_3^T (p_3 - p_z3) - (g / eta^2) zdot_c, i.e. the potential-energy term carries
the *vertical velocity* zdot_c; the slide's "(g / eta^2) y_c" is dimensionally wrong (m^2, where
the other terms are m^2/s). Since g / eta^2 = h, the 3D power is pdot_3^T (p_3 - p_vrp) with
p_vrp = p_z3 + h e_z (the virtual repellent point), which vanishes on a constant-height LIP
(zdot_c = 0). So the horizontal form above is the model; ``include_vertical=True`` adds the
vertical channel through the VRP for robots whose CoM height varies.

Discretization (period T, samples t_k = k T)
--------------------------------------------
The model power is integrated exactly for a reference point c held over the interval:
\int pdot^T (p - c) dt = [|p - c|^2 / 2] from t_{k-1} to t_k, with c the mean of the ZMP
samples at both ends (default; exact to O(T^3) for a continuous, piecewise-linear ZMP such as
IS-MPC's) or the ZMP sampled at t_k (``zmp_hold=True``: exact for a ZMP held constant over the
interval that ends at t_k). The r-integral uses the trapezoid rule (Tustin; stable for any G).
A ZMP that jumps (foot change) breaks either rule, so the observer restarts (E(0) := E(t_k),
integrals and r := 0) when the ``support_foot`` input changes value, or on ``reset(context)``.

Frames: W world (z up); all inputs in W. Units: r in m^2/s (multiply by m eta^2 for watts).

Usage::

    from leglab.systems.estimators.energy_observer import EnergyObserver, EnergyObserverConfig
    observer = builder.AddNamedSystem("energy_observer", EnergyObserver(
        EnergyObserverConfig(com_height_m=0.68, gain=20.0, threshold=0.01)))
    # (port names of the other systems below are illustrative)
    builder.Connect(estimator.GetOutputPort("p_WCom"), observer.get_com_position_input_port())
    builder.Connect(estimator.GetOutputPort("v_WCom"), observer.get_com_velocity_input_port())
    builder.Connect(mpc.GetOutputPort("zmp"), observer.get_zmp_input_port())
    builder.Connect(planner.GetOutputPort("support_foot"), observer.get_support_foot_input_port())
    # then e.g. leglab.systems.policies.residual_gate.ResidualGate's "gate" input
    #   <- observer.get_disturbance_detected_output_port()
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from leglab.errors import UsageError, check_range

# discrete state layout
_INIT, _EREF, _I, _S, _R, _SUPPORT, _UNTIL = 0, 1, 2, 3, 4, 5, 6
_P = slice(7, 10)  # previous CoM position (3; unused entries zero)
_C = slice(10, 13)  # previous reference point (ZMP or VRP)
_STATE_SIZE = 13


@dataclass
class EnergyObserverConfig:
    """Energy observer of the LIP."""

    com_height_m: float = 0.7
    """LIP CoM height h above the ZMP, in metres (eta = sqrt(g / h))."""
    gravity: float = 9.81
    """Gravity magnitude g, in m/s^2."""
    gain: float = 20.0
    """Observer gain G, in 1/s (residual time constant 1/G)."""
    threshold: float = 0.01
    """Detection threshold on |r|, in m^2/s."""
    hold_sec: float = 0.0
    """Keep disturbance_detected on this long after |r| falls below the threshold, in seconds."""
    period_sec: float = 0.01
    """Update period, in seconds."""
    zmp_hold: bool = False
    """True: the ZMP sample at t_k is held over (t_{k-1}, t_k]; False: linear between samples."""
    include_vertical: bool = False
    """Also use the vertical channel (3D inputs; reference point = VRP = ZMP + h e_z)."""


class EnergyObserver(LeafSystem):
    """LIP energy residual r and threshold detection (see the module docstring for the math).

    Ports:
        com_position (input, d): p_WCom, m, world frame (d = input_dim: 3, or 2 = [x, y]).
        com_velocity (input, d): v_WCom, m/s, world frame.
        zmp (input, d): ZMP (measured or commanded), m, world frame (z = ground height; only
            used with include_vertical).
        support_foot (input, 1, optional): any id of the support foot / phase; a change of
            value restarts the observer. Leave unconnected for no automatic restarts.
        residual (output, 1): r, m^2/s.
        disturbance_detected (output, 1): 1.0 when |r| > threshold (or within hold_sec of it),
            else 0.0.
        energy (output, 1): E = |v|^2 / (2 eta^2) of the current com_velocity input, m^2.

    State: discrete (13), updated every period_sec; the first update after construction,
    ``reset`` or a support change initializes E(0).
    """

    def __init__(self, config: EnergyObserverConfig | None = None, *, input_dim: int = 3):
        super().__init__()
        config = config or EnergyObserverConfig()
        if not config.com_height_m > 0:
            raise UsageError(f"com_height_m={config.com_height_m!r} is not allowed; allowed: > 0")
        if not config.gravity > 0:
            raise UsageError(f"gravity={config.gravity!r} is not allowed; allowed: > 0")
        check_range("gain", config.gain, 0.0)
        check_range("threshold", config.threshold, 0.0)
        check_range("hold_sec", config.hold_sec, 0.0)
        if not config.period_sec > 0:
            raise UsageError(f"period_sec={config.period_sec!r} is not allowed; allowed: > 0")
        if input_dim not in (2, 3):
            raise UsageError(f"input_dim={input_dim!r} is not allowed; allowed: 2, 3")
        if config.include_vertical and input_dim != 3:
            raise UsageError("include_vertical=True needs input_dim=3")
        self._config = config
        self._dim = input_dim
        self._eta2 = config.gravity / config.com_height_m
        # coordinates used: horizontal, or all three with the VRP offset
        self._used = 3 if config.include_vertical else 2
        self._offset = np.array([0.0, 0.0, config.com_height_m])[: self._used] if config.include_vertical else np.zeros(2)

        self._p_port = self.DeclareVectorInputPort("com_position", input_dim)
        self._v_port = self.DeclareVectorInputPort("com_velocity", input_dim)
        self._zmp_port = self.DeclareVectorInputPort("zmp", input_dim)
        self._support_port = self.DeclareVectorInputPort("support_foot", 1)
        self._state_index = self.DeclareDiscreteState(np.zeros(_STATE_SIZE))
        self.DeclarePeriodicDiscreteUpdateEvent(config.period_sec, 0.0, self._update)
        xd = {self.xd_ticket()}
        self._residual_port = self.DeclareVectorOutputPort("residual", 1, self._calc_residual, prerequisites_of_calc=xd)
        self._detected_port = self.DeclareVectorOutputPort(
            "disturbance_detected", 1, self._calc_detected, prerequisites_of_calc={self.xd_ticket(), self.time_ticket()}
        )
        self._energy_port = self.DeclareVectorOutputPort(
            "energy", 1, self._calc_energy, prerequisites_of_calc={self.all_input_ports_ticket()}
        )

    # ---- accessors -------------------------------------------------------------------------
    def get_com_position_input_port(self):
        return self._p_port

    def get_com_velocity_input_port(self):
        return self._v_port

    def get_zmp_input_port(self):
        return self._zmp_port

    def get_support_foot_input_port(self):
        return self._support_port

    def get_residual_output_port(self):
        return self._residual_port

    def get_disturbance_detected_output_port(self):
        return self._detected_port

    def get_energy_output_port(self):
        return self._energy_port

    def eta(self) -> float:
        return float(np.sqrt(self._eta2))

    def reset(self, context) -> None:
        """Restarts the observer at its next update (E(0) := E there; r := 0)."""
        context.SetDiscreteState(self._state_index, np.zeros(_STATE_SIZE))

    # ---- update ----------------------------------------------------------------------------
    def _inputs(self, context):
        u = self._used
        p = np.asarray(self._p_port.Eval(context))[:u]
        v = np.asarray(self._v_port.Eval(context))[:u]
        c = np.asarray(self._zmp_port.Eval(context))[:u] + self._offset
        return p, v, c

    def _update(self, context, discrete_state) -> None:
        config = self._config
        x = context.get_discrete_state(self._state_index).get_value()
        new = x.copy()
        u = self._used
        p, v, c = self._inputs(context)
        E = float(v @ v) / (2.0 * self._eta2)
        support = float(self._support_port.Eval(context)[0]) if self._support_port.HasValue(context) else 0.0
        t = context.get_time()
        if x[_INIT] == 0.0 or support != x[_SUPPORT]:
            new[:] = 0.0
            new[_INIT] = 1.0
            new[_EREF] = E
            new[_SUPPORT] = support
            new[_UNTIL] = x[_UNTIL]  # a restart does not cut a running detection hold
        else:
            T = config.period_sec
            G = config.gain
            c_prev = x[_C][:u]
            p_prev = x[_P][:u]
            ref = c if config.zmp_hold else 0.5 * (c + c_prev)
            # exact \int pdot^T (p - ref) dt over the period for a constant ref
            integral = x[_I] + 0.5 * (float((p - ref) @ (p - ref)) - float((p_prev - ref) @ (p_prev - ref)))
            r_prev = x[_R]
            r = G * (E - x[_EREF] - integral - x[_S] - 0.5 * T * r_prev) / (1.0 + 0.5 * G * T)
            new[_I] = integral
            new[_S] = x[_S] + 0.5 * T * (r_prev + r)
            new[_R] = r
            if abs(r) > config.threshold:
                new[_UNTIL] = t + config.hold_sec
        new[_P] = 0.0
        new[_C] = 0.0
        new[7 : 7 + u] = p
        new[10 : 10 + u] = c
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(new)

    # ---- outputs ---------------------------------------------------------------------------
    def _calc_residual(self, context, output) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._state_index).get_value()[_R])

    def _calc_detected(self, context, output) -> None:
        x = context.get_discrete_state(self._state_index).get_value()
        detected = abs(x[_R]) > self._config.threshold or (
            self._config.hold_sec > 0 and context.get_time() < x[_UNTIL]
        )
        output.SetAtIndex(0, 1.0 if detected else 0.0)

    def _calc_energy(self, context, output) -> None:
        v = np.asarray(self._v_port.Eval(context))[: self._used]
        output.SetAtIndex(0, float(v @ v) / (2.0 * self._eta2))
