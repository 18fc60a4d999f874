"""`RecoverySequence`: what runs after a fall (the QRC 2024 Go2 paper, Sec. 5.2): the legs' torque is much reduced
and they are position-controlled toward a folded pose while external forces settle; then the stationary policy
tries to stand; if the robot is not upright within ``stand_timeout_sec`` the sequence starts over.

Modes (discrete state, updated every ``period_sec``):

    NORMAL  --fallen-->  RELAX (relax_sec)  -->  STAND  --upright held for upright_hold_sec-->  NORMAL
                           ^                       |
                           +----stand_timeout_sec--+   (retry; ``attempts`` counts the RELAX entries)

Reduced torque with the plant's implicit PD (tau = Kp (q_target - q) - Kd v): in RELAX the target is
q + torque_fraction (q_pose - q), i.e. an effective stiffness torque_fraction Kp toward q_pose. Upright: base tilt
below ``upright_tilt_deg``.

Ports:
  input  fallen          1       from FallDetector
  input  plant_state     nq + nv
  output mode            1       0 NORMAL, 1 RELAX, 2 STAND
  output joint_targets  12       the RELAX targets (rad, JOINTS order; meaningful in RELAX only)
  output attempts        1       RELAX entries so far
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.systems.quadruped.fall_detector import base_tilt

NORMAL, RELAX, STAND = 0, 1, 2
MODE_NAMES = ("normal", "relax", "stand")
FOLDED_POSE = [0.0, 1.2, -2.6] * 4
"""Hip, thigh, calf of each leg folded under the body (Go2's lying pose), rad."""


@dataclass
class RecoveryConfig:
    """The recovery sequence."""

    period_sec: float = 0.02
    """Update period, s."""
    relax_sec: float = 1.0
    """Time in the reduced-torque phase, s."""
    torque_fraction: float = 0.25
    """Effective stiffness in RELAX as a fraction of the plant's Kp."""
    folded_pose: list[float] = field(default_factory=lambda: list(FOLDED_POSE))
    """RELAX target pose, rad (JOINTS order)."""
    stand_timeout_sec: float = 5.0
    """Retry when not upright this long after RELAX, s."""
    upright_tilt_deg: float = 25.0
    """Upright below this tilt, deg."""
    upright_hold_sec: float = 1.0
    """... held this long to end the recovery, s."""

    def validate(self, check) -> None:
        check.range("period_sec", 0.001, 1.0)
        check.range("relax_sec", 0.0, 60.0)
        check.range("torque_fraction", 0.0, 1.0)
        check.range("folded_pose", -5.0, 5.0)
        check.range("stand_timeout_sec", 0.1, 600.0)
        check.range("upright_tilt_deg", 0.0, 90.0)
        check.range("upright_hold_sec", 0.0, 60.0)
        if len(self.folded_pose) != 12:
            check.fail("folded_pose", "needs 12 joint angles")


_MODE, _T, _UPRIGHT_T, _ATTEMPTS = 0, 1, 2, 3


class RecoverySequence(LeafSystem):
    """Relax, stand, retry (see the module docstring)."""

    def __init__(self, config: RecoveryConfig | None = None, *, nq: int, nv: int, q_indices):
        super().__init__()
        self.config = config or RecoveryConfig()
        self.nq = int(nq)
        self.q_indices = np.asarray(q_indices, int)
        self.q_pose = np.asarray(self.config.folded_pose, float)
        self._fallen = self.DeclareVectorInputPort("fallen", 1)
        self._state = self.DeclareVectorInputPort("plant_state", self.nq + int(nv))
        self._memory = self.DeclareDiscreteState(np.zeros(4))
        self.DeclarePeriodicDiscreteUpdateEvent(self.config.period_sec, 0.0, self._update)
        self._mode = self.DeclareVectorOutputPort("mode", 1, self._calc_mode, prerequisites_of_calc={self.xd_ticket()})
        self._targets = self.DeclareVectorOutputPort("joint_targets", 12, self._calc_targets)
        self._attempts = self.DeclareVectorOutputPort("attempts", 1, self._calc_attempts,
                                                      prerequisites_of_calc={self.xd_ticket()})

    def get_fallen_input_port(self):
        return self._fallen

    def get_plant_state_input_port(self):
        return self._state

    def get_mode_output_port(self):
        return self._mode

    def get_joint_targets_output_port(self):
        return self._targets

    def get_attempts_output_port(self):
        return self._attempts

    def _update(self, context, discrete_state) -> None:
        c = self.config
        m = context.get_discrete_state(self._memory).get_value().copy()
        mode = int(round(m[_MODE]))
        m[_T] += c.period_sec
        if mode == NORMAL:
            if self._fallen.Eval(context)[0] > 0.5:
                m[_MODE], m[_T], m[_ATTEMPTS] = RELAX, 0.0, m[_ATTEMPTS] + 1
        elif mode == RELAX:
            if m[_T] >= c.relax_sec - 1e-9:
                m[_MODE], m[_T], m[_UPRIGHT_T] = STAND, 0.0, 0.0
        else:  # STAND
            tilt = base_tilt(self._state.Eval(context)[0:4])
            m[_UPRIGHT_T] = m[_UPRIGHT_T] + c.period_sec if tilt < np.deg2rad(c.upright_tilt_deg) else 0.0
            if m[_UPRIGHT_T] >= c.upright_hold_sec - 1e-9:
                m[_MODE], m[_T] = NORMAL, 0.0
            elif m[_T] >= c.stand_timeout_sec - 1e-9:
                m[_MODE], m[_T], m[_ATTEMPTS] = RELAX, 0.0, m[_ATTEMPTS] + 1
        discrete_state.get_mutable_vector(self._memory).SetFromVector(m)

    def _calc_mode(self, context, output: BasicVector) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._memory).GetAtIndex(_MODE))

    def _calc_attempts(self, context, output: BasicVector) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._memory).GetAtIndex(_ATTEMPTS))

    def _calc_targets(self, context, output: BasicVector) -> None:
        q = self._state.Eval(context)[self.q_indices]
        output.SetFromVector(q + self.config.torque_fraction * (self.q_pose - q))
