"""`FallDetector`: the base tilted beyond ``tilt_limit_rad`` for at least ``hold_sec`` (the QRC 2024 Go2 paper:
60 deg from upright held for 1 s).

tilt = the angle between the base's z axis and the world's z axis, arccos(R_WB[2, 2]) (rad). Every
``period_sec`` the held time grows by the period while tilt > limit and drops to 0 otherwise (discrete state).

Ports:
  input  plant_state  nq + nv  the Go2 plant state (q starts with the base quaternion [qw, qx, qy, qz])
  output fallen       1        1.0 once the held time reaches hold_sec, else 0.0
  output tilt         1        rad
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


def base_tilt(quaternion_wxyz: np.ndarray) -> float:
    """Angle (rad) between the body z axis and the world z axis, for a quaternion [w, x, y, z] of any nonzero
    length (a plant state's quaternion drifts from unit length: see ``rotation_wb``)."""
    w, x, y, z = quaternion_wxyz
    r22 = 1.0 - 2.0 * (x * x + y * y) / (w * w + x * x + y * y + z * z)
    return float(np.arccos(np.clip(r22, -1.0, 1.0)))


def gravity_in_base(quaternion_wxyz: np.ndarray) -> np.ndarray:
    """The unit direction of gravity (world -z) in the base frame B, R_WB^T [0, 0, -1], for a quaternion [w, x, y, z]
    of any nonzero length."""
    w, x, y, z = quaternion_wxyz
    n = w * w + x * x + y * y + z * z
    return -np.array([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), n - 2.0 * (x * x + y * y)]) / n


class FallDetector(LeafSystem):
    """Tilt held beyond a limit (see the module docstring)."""

    def __init__(self, state_size: int, *, period_sec: float, tilt_limit_rad: float = np.deg2rad(60.0),
                 hold_sec: float = 1.0):
        super().__init__()
        self.period_sec = float(period_sec)
        self.tilt_limit_rad = float(tilt_limit_rad)
        self.hold_sec = float(hold_sec)
        self._input = self.DeclareVectorInputPort("plant_state", state_size)
        self._held = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period_sec, 0.0, self._update)
        self._fallen = self.DeclareVectorOutputPort("fallen", 1, self._calc_fallen)
        self._tilt = self.DeclareVectorOutputPort("tilt", 1, self._calc_tilt)

    def get_plant_state_input_port(self):
        return self._input

    def get_fallen_output_port(self):
        return self._fallen

    def get_tilt_output_port(self):
        return self._tilt

    def tilt(self, context) -> float:
        return base_tilt(self._input.Eval(context)[:4])

    def _update(self, context, discrete_state) -> None:
        held = context.get_discrete_state(self._held).GetAtIndex(0)
        held = held + self.period_sec if self.tilt(context) > self.tilt_limit_rad else 0.0
        discrete_state.get_mutable_vector(self._held).SetAtIndex(0, held)

    def _calc_fallen(self, context, output: BasicVector) -> None:
        held = context.get_discrete_state(self._held).GetAtIndex(0)
        output.SetAtIndex(0, 1.0 if held >= self.hold_sec - 1e-9 else 0.0)

    def _calc_tilt(self, context, output: BasicVector) -> None:
        output.SetAtIndex(0, self.tilt(context))
