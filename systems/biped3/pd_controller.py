"""VirtualConstraintPD: the virtual-constraint PD walking controller of the three-link biped study (eqs. 11-12).

Two outputs ("virtual constraints") are driven to zero by PD feedback:

* torso lean      ``y1 = q3 - alpha``;
* leg symmetry    ``y2 = q1 + q2 + h (1 - (q1 / a)^2)``: the swing leg mirrors the stance leg
  (``q2 = -q1``) plus a clearance bump of height ``h`` [rad] that vanishes at ``q1 = +-a``. The
  bump lifts the swing foot off the ground around mid-stance and places the heel strike at
  ``q1 = a`` (step length ``2 l sin a``): with straight legs, exact symmetry ``q2 = -q1`` would keep
  the swing foot on the ground all step long.

Torques (the study's eqs. 11-12, signs chosen so positive gains stabilize)::

    u2 = -(k2P y2 + k2D y2')                 acts on the swing leg (and -u2 on the torso)
    u1 =   k1P y1 + k1D y1' - c u2           the torso feels -(u1 + u2) = -(k1P y1 + k1D y1')
                                             when c = 1 (``decouple_torso``)

each saturated at +-``torque_limit`` (the study: U_max = 30 N m).

Ports:
  input   state  (6)  [rad, rad/s]  q1, q2, q3, q1', q2', q3'
  output  u      (2)  [N m]         u1 (torso/stance leg), u2 (torso/swing leg)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.config import Check, validate_config


@dataclass
class VirtualConstraintPDConfig:
    """Gains and gait shape of the virtual-constraint PD controller.

    Defaults: ``tune_pd(target_velocity=0.8)`` (CMA-ES, 73 walks of 20 steps, w1 = w2 = 1) from
    alpha 0.2, a 0.25, k1P 150, k2P 100, k2D 10; gives 0.80 m/s, 0.254 m steps, CoT 0.135.
    """

    alpha: float = 0.214
    """Torso lean target [rad] (positive = forward)."""
    step_angle: float = 0.270
    """Half inter-leg angle a at heel strike [rad] (step length 2 l sin a)."""
    clearance: float = 0.15
    """Clearance bump h of the swing leg at mid-stance [rad]."""
    k1p: float = 152.0
    """Torso lean stiffness k1P [N m/rad]."""
    k1d: float = 15.0
    """Torso lean damping k1D [N m s/rad]."""
    k2p: float = 74.0
    """Leg symmetry stiffness k2P [N m/rad]."""
    k2d: float = 15.7
    """Leg symmetry damping k2D [N m s/rad]."""
    decouple_torso: bool = True
    """Subtract u2 from u1 so that the torso sees a pure PD on y1."""
    torque_limit: float = 30.0
    """Saturation of each torque [N m] (the study: U_max = 30 N m)."""

    def validate(self, check: Check) -> None:
        check.range("alpha", -1.5, 1.5)
        check.range("step_angle", 0.02, 1.2)
        check.range("clearance", 0.0, 1.0)
        check.range("torque_limit", 0.0, 1e4)
        for name in ("k1p", "k1d", "k2p", "k2d"):
            check.range(name, 0.0, 1e6)


def virtual_constraint_torques(x, c: VirtualConstraintPDConfig) -> tuple[float, float]:
    """(u1, u2) [N m] for the state x = (q, q') (pure function, used by the system and the env)."""
    q1, q2, q3, d1, d2, d3 = (float(v) for v in x[:6])
    a, h = c.step_angle, c.clearance
    y1, dy1 = q3 - c.alpha, d3
    y2 = q1 + q2 + h * (1.0 - (q1 / a) ** 2)
    dy2 = d1 + d2 - 2.0 * h * q1 * d1 / (a * a)
    u2 = -(c.k2p * y2 + c.k2d * dy2)
    u1 = c.k1p * y1 + c.k1d * dy1 - (u2 if c.decouple_torso else 0.0)
    lim = c.torque_limit
    return min(max(u1, -lim), lim), min(max(u2, -lim), lim)


def virtual_constraint_outputs(x, c: VirtualConstraintPDConfig) -> np.ndarray:
    """(y1, y2, y1', y2') for logging and tests."""
    q1, q2, q3, d1, d2, d3 = (float(v) for v in x[:6])
    a, h = c.step_angle, c.clearance
    return np.array([q3 - c.alpha, q1 + q2 + h * (1.0 - (q1 / a) ** 2), d3, d1 + d2 - 2.0 * h * q1 * d1 / (a * a)])


class VirtualConstraintPD(LeafSystem):
    """Virtual-constraint PD controller; see the module docstring for the ports."""

    def __init__(self, config: VirtualConstraintPDConfig | None = None):
        super().__init__()
        self.config = config or VirtualConstraintPDConfig()
        validate_config(self.config)
        self._state_port = self.DeclareVectorInputPort("state", 6)
        self._u_port = self.DeclareVectorOutputPort("u", 2, self._calc_u)

    def get_state_input_port(self):
        return self._state_port

    def get_u_output_port(self):
        return self._u_port

    def _calc_u(self, context, output: BasicVector):
        output.SetFromVector(virtual_constraint_torques(self._state_port.Eval(context), self.config))
