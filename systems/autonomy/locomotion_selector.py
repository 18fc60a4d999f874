"""`LocomotionSelector`: the joint targets of the policy in use, or of the recovery sequence.

    recovery mode RELAX  -> the recovery's reduced-torque targets
    recovery mode ROLL, RISE -> the recovery's roll-over and rise targets (full stiffness)
    recovery mode STAND  -> the stationary slot's targets (slot 0: the scripted stand or a stationary policy)
    otherwise            -> the targets of slot policy_index (0 stationary, 1 low speed, 2 high speed)

Which controller fills a slot is the diagram's choice (e.g. the trotting prior alone in the low- and high-speed
slots and a scripted stand or the trained stationary policy in the stationary one).

Ports:
  input  policy_index       1   from PolicySwitcher
  input  recovery_mode      1   from RecoverySequence
  input  recovery_targets  12   rad
  input  stationary_targets 12  rad
  input  low_speed_targets  12  rad
  input  high_speed_targets 12  rad
  output joint_targets     12   rad, to the plant's desired state
  output active_policy      1   the slot applied (0, 1, 2) or 3 during RELAX, ROLL and RISE
"""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.systems.autonomy.recovery_sequence import RELAX, RISE, ROLL, STAND

SLOT_NAMES = ("stationary", "low_speed", "high_speed")
RECOVERY_RELAX_SLOT = 3


class LocomotionSelector(LeafSystem):
    """Target selection by policy index and recovery mode (see the module docstring)."""

    def __init__(self):
        super().__init__()
        self._index = self.DeclareVectorInputPort("policy_index", 1)
        self._mode = self.DeclareVectorInputPort("recovery_mode", 1)
        self._recovery = self.DeclareVectorInputPort("recovery_targets", 12)
        self._slots = [self.DeclareVectorInputPort(f"{name}_targets", 12) for name in SLOT_NAMES]
        self._targets = self.DeclareVectorOutputPort("joint_targets", 12, self._calc_targets)
        self._active = self.DeclareVectorOutputPort("active_policy", 1, self._calc_active)

    def get_policy_index_input_port(self):
        return self._index

    def get_recovery_mode_input_port(self):
        return self._mode

    def get_recovery_targets_input_port(self):
        return self._recovery

    def get_slot_targets_input_port(self, slot: int):
        return self._slots[slot]

    def get_joint_targets_output_port(self):
        return self._targets

    def get_active_policy_output_port(self):
        return self._active

    def active(self, context) -> int:
        mode = int(round(self._mode.Eval(context)[0]))
        if mode in (RELAX, ROLL, RISE):
            return RECOVERY_RELAX_SLOT
        if mode == STAND:
            return 0
        return min(max(int(round(self._index.Eval(context)[0])), 0), 2)

    def _calc_targets(self, context, output: BasicVector) -> None:
        slot = self.active(context)
        port = self._recovery if slot == RECOVERY_RELAX_SLOT else self._slots[slot]
        output.SetFromVector(port.Eval(context))

    def _calc_active(self, context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(self.active(context)))
