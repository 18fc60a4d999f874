r"""External force observer from the robot's linear momentum: how hard something other than the ground pushes.

The total linear momentum of a robot changes only by the external forces on it: the ground's contact forces
f_c, gravity m g and whatever else acts (a push, a random force) f_ext,

    m vdot_com = f_c + m g + f_ext.

Over one step of a discrete plant (period h, samples k) the momentum change is the impulse of the step, so with the
contact force of the step that ends at sample k (measured by the feet's force sensors: here the plant's contact
results of that step)

    n_k = m (v_k - v_{k-1}) / h - f_c,k - m g            (N, W)

is the mean external force over the step, with no model of the robot beyond its mass. The estimate is that raw value
through a first-order filter of gain G (1/s, time constant 1/G; G h >= 1 takes the raw value): r_k = r_{k-1} +
min(1, G h) (n_k - r_{k-1}). This is the discrete momentum-based disturbance observer (De Luca and Mattone, ICRA
2005) for the centroidal linear momentum, the force counterpart of the IS-MPC report's energy observer
(`leglab.systems.estimators.energy_observer`), which sees only the external power and none of a force across the
CoM velocity.

Sampling: the update must run at the plant's period, and the ``contact_force`` it reads at sample k must be the force
of the step that ended at k: a discrete MultibodyPlant's contact results with sampled output ports (Drake's default,
``MultibodyPlantConfig.use_sampled_output_ports``). The first update only stores v; its estimate is 0.

Ports:
  inputs   com            6   [p_WCom, v_WCom], m, m/s, W
           contact_force  3   total contact force of the ground on the robot over the last plant step, N, W
  output   external_force 3   estimated external force (all but the ground and gravity), N, W
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from leglab.errors import check_range

_V, _R, _INIT = slice(0, 3), slice(3, 6), 6


class ExternalForceObserver(LeafSystem):
    """The centroidal-momentum external force observer (see the module docstring); state [v_prev, r, init]."""

    def __init__(self, mass_kg: float, period_sec: float, gain: float = 200.0,
                 gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)):
        """:param mass_kg: the robot's total mass, kg. :param period_sec: the plant's step, s. :param gain: G, 1/s
        (200: a 5 ms time constant). :param gravity: g in W, m/s^2."""
        super().__init__()
        check_range("mass_kg", mass_kg, 1e-6, 1e6)
        check_range("period_sec", period_sec, 1e-5, 1.0)
        check_range("gain", gain, 0.0, 1e9)
        self._m, self._h = float(mass_kg), float(period_sec)
        self._alpha = min(1.0, float(gain) * self._h)
        self._mg = self._m * np.asarray(gravity, float)
        self._com = self.DeclareVectorInputPort("com", 6)
        self._force = self.DeclareVectorInputPort("contact_force", 3)
        self._state = self.DeclareDiscreteState(7)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self._out = self.DeclareVectorOutputPort(
            "external_force", 3, lambda c, o: o.SetFromVector(c.get_discrete_state(self._state).get_value()[_R]),
            prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state) -> None:
        x = context.get_discrete_state(self._state).get_value()
        v = np.asarray(self._com.Eval(context))[3:6]
        f = np.asarray(self._force.Eval(context))
        new = np.empty(7)
        if x[_INIT] < 0.5:
            new[_R] = 0.0
        else:
            raw = self._m * (v - x[_V]) / self._h - f - self._mg
            new[_R] = x[_R] + self._alpha * (raw - x[_R])
        new[_V], new[_INIT] = v, 1.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)

    def get_com_input_port(self):
        return self._com

    def get_contact_force_input_port(self):
        return self._force

    def get_external_force_output_port(self):
        return self._out
