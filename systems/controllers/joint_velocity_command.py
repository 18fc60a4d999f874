"""Joint velocity commands as in the RoboCup one-leg thesis, tracked by the plant's implicit joint PD.

The thesis's agent commands joint velocities (PyBullet's velocity control), normalized to [-1, 1] and
remapped with its formula 3.1, v = 0.5 (a + 1) (v_hi - v_lo) + v_lo, with v_lo, v_hi = -+ 10 % of each
joint's maximum velocity (0 maps to the middle of the range: zero velocity). Here the commanded velocity is
integrated into a joint position target, q_d <- clip(q_d + v dt, q_lo, q_hi), once per plant step; the
plant's implicit PD (SAP, ``JointActuator`` gains) tracks [q_d, v] with torques clamped to the effort limits,
so a zero command holds the joint where it is instead of letting it sag under gravity. Joints that are not
action joints hold their nominal angle.

Ports:
  input  ``action``         n_a        normalized velocity commands in [-1, 1] (action-joint order).
  output ``desired_state``  2 nu       [q_d (rad), v_d (rad/s)] for every actuator, in actuator order (the
                                       plant's ``desired_state`` input).
  output ``velocity_command`` n_a      the remapped commands [rad/s].
State: q_d (nu, rad), a discrete state updated every ``period_sec``.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


def remap_action(action: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The thesis's formula 3.1: [-1, 1] -> [low, high], 0 to the middle."""
    return 0.5 * (np.asarray(action, float) + 1.0) * (high - low) + low


class JointVelocityCommand(LeafSystem):
    """Integrates normalized joint velocity commands into PD targets (see the module docstring).

    :param action_actuators: actuator index (actuator order) of each action joint.
    :param velocity_limit: per action joint, the commanded velocity of |action| = 1 [rad/s].
    :param q_low, q_high: per actuator, the target limits [rad].
    :param q_nominal: per actuator, the initial target and the hold angle of non-action joints [rad].
    :param period_sec: integration period (the plant step) [s].
    """

    def __init__(self, action_actuators, velocity_limit, q_low, q_high, q_nominal, period_sec: float):
        super().__init__()
        self._act = np.asarray(action_actuators, int)
        self._v_max = np.asarray(velocity_limit, float)
        self._q_lo = np.asarray(q_low, float)
        self._q_hi = np.asarray(q_high, float)
        self._q_nom = np.asarray(q_nominal, float)
        self._dt = float(period_sec)
        self._nu = len(self._q_nom)
        n_a = len(self._act)
        if len(self._v_max) != n_a:
            raise ValueError("velocity_limit needs one entry per action joint")
        self._action_port = self.DeclareVectorInputPort("action", n_a)
        self._state = self.DeclareDiscreteState(BasicVector(self._q_nom.copy()))
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._integrate)
        self._desired_port = self.DeclareVectorOutputPort(
            "desired_state", 2 * self._nu, self._calc_desired,
            prerequisites_of_calc={self.xd_ticket(), self._action_port.ticket()})
        self._command_port = self.DeclareVectorOutputPort(
            "velocity_command", n_a, lambda c, o: o.SetFromVector(self._command(c)),
            prerequisites_of_calc={self._action_port.ticket()})

    def get_action_input_port(self):
        return self._action_port

    def get_desired_state_output_port(self):
        return self._desired_port

    def get_velocity_command_output_port(self):
        return self._command_port

    @property
    def action_actuators(self) -> np.ndarray:
        """Actuator index (actuator order) of each action joint."""
        return self._act.copy()

    @property
    def velocity_limit(self) -> np.ndarray:
        """Commanded velocity of |action| = 1, per action joint [rad/s]."""
        return self._v_max.copy()

    def targets(self, context) -> np.ndarray:
        """The position targets q_d (nu, actuator order) [rad] in this system's context."""
        return context.get_discrete_state(self._state).get_value().copy()

    def set_targets(self, context, q_d: np.ndarray) -> None:
        """Sets the position targets q_d (nu, actuator order) [rad] in this system's context."""
        context.get_mutable_discrete_state(self._state).SetFromVector(np.clip(q_d, self._q_lo, self._q_hi))

    def _command(self, context) -> np.ndarray:
        a = np.clip(self._action_port.Eval(context), -1.0, 1.0)
        return remap_action(a, -self._v_max, self._v_max)

    def _integrate(self, context, discrete_state) -> None:
        q_d = context.get_discrete_state(self._state).get_value().copy()
        q_d[self._act] += self._dt * self._command(context)
        discrete_state.get_mutable_vector(self._state).SetFromVector(np.clip(q_d, self._q_lo, self._q_hi))

    def _calc_desired(self, context, output) -> None:
        q_d = context.get_discrete_state(self._state).get_value()
        v_d = np.zeros(self._nu)
        v_cmd = self._command(context)
        # No velocity target into a joint limit the position target already sits at.
        at_lo = (q_d[self._act] <= self._q_lo[self._act]) & (v_cmd < 0)
        at_hi = (q_d[self._act] >= self._q_hi[self._act]) & (v_cmd > 0)
        v_d[self._act] = np.where(at_lo | at_hi, 0.0, v_cmd)
        output.SetFromVector(np.concatenate([q_d, v_d]))
