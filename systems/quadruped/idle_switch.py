"""`IdleSwitch`: the joint targets of the policy in training, or of another controller during an idle period.

The QRC 2024 Go2 paper (Sec. 5.1.4) trains the low-speed policy with idle periods: before some episodes the robot
is moved for up to 2 s by the trained stationary policy, so that the walking policy learns to start from the
states that policy leaves. The switch is a numeric parameter of the Context (``set_active``), so a reset of the
Context to its defaults turns the idle period off.

Ports:
  input  policy_targets  12  joint targets of the policy in training, rad
  input  idle_targets    12  joint targets of the idle controller, rad
  output joint_targets   12  idle_targets while active, else policy_targets, rad
  output idle_active     1   1 while active, else 0
"""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, LeafSystem, NumericParameterIndex


class IdleSwitch(LeafSystem):
    """Policy or idle-controller joint targets (see the module docstring)."""

    def __init__(self, size: int = 12):
        super().__init__()
        self._policy = self.DeclareVectorInputPort("policy_targets", int(size))
        self._idle = self.DeclareVectorInputPort("idle_targets", int(size))
        self._active = self.DeclareNumericParameter(BasicVector([0.0]))
        active = self.numeric_parameter_ticket(NumericParameterIndex(self._active))
        self._targets = self.DeclareVectorOutputPort("joint_targets", int(size), self._calc_targets,
                                                     prerequisites_of_calc={self.all_input_ports_ticket(), active})
        self._flag = self.DeclareVectorOutputPort("idle_active", 1, self._calc_flag, prerequisites_of_calc={active})

    def get_policy_targets_input_port(self):
        return self._policy

    def get_idle_targets_input_port(self):
        return self._idle

    def get_joint_targets_output_port(self):
        return self._targets

    def get_idle_active_output_port(self):
        return self._flag

    def set_active(self, context, active: bool) -> None:
        context.get_mutable_numeric_parameter(self._active).SetAtIndex(0, 1.0 if active else 0.0)

    def is_active(self, context) -> bool:
        return context.get_numeric_parameter(self._active).GetAtIndex(0) > 0.5

    def _calc_targets(self, context, output) -> None:
        port = self._idle if self.is_active(context) else self._policy
        output.SetFromVector(port.Eval(context))

    def _calc_flag(self, context, output) -> None:
        output.SetAtIndex(0, 1.0 if self.is_active(context) else 0.0)
