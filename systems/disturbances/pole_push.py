"""PolePushSource: pushes along W_x at a body origin, one per period, magnitudes in a Context parameter."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import BasicVector, LeafSystem


class PolePushSource(LeafSystem):
    """Scheduled horizontal pushes at a body point (minimal internal push source).

    Push k (k = 1, 2, ...) starts at t = k * period and lasts ``duration``; its force along W_x is
    the numeric parameter ``magnitudes[k - 1]`` [N] (set by the reset hook from a seeded
    generator, so Calc has no randomness).

    Ports:
      output ``spatial_forces``  abstract  list[ExternallyAppliedSpatialForce] (F_Bq_W at p_BoBq_B = 0)
    """

    def __init__(self, body_index, *, period_sec: float, duration_sec: float, max_pushes: int):
        super().__init__()
        self._body_index = body_index
        self._period = period_sec
        self._duration = duration_sec
        self._n = max_pushes
        self._param_index = self.DeclareNumericParameter(BasicVector(np.zeros(max(max_pushes, 1))))
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self.CalcForces)

    def set_magnitudes(self, context, magnitudes) -> None:
        """Sets the push forces [N] in this system's context."""
        values = np.zeros(max(self._n, 1))
        m = np.asarray(magnitudes, dtype=float)[: self._n]
        values[: len(m)] = m
        context.get_mutable_numeric_parameter(self._param_index).SetFromVector(values)

    def magnitudes(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._param_index).CopyToVector()[: self._n]

    def force_at(self, context) -> float:
        t = context.get_time()
        k = int(round(t / self._period))
        if k < 1 or k > self._n or not (-1e-9 <= t - k * self._period < self._duration - 1e-9):
            return 0.0
        return float(context.get_numeric_parameter(self._param_index).GetAtIndex(k - 1))

    def CalcForces(self, context, output):
        force = ExternallyAppliedSpatialForce()
        force.body_index = self._body_index
        force.p_BoBq_B = np.zeros(3)
        force.F_Bq_W = SpatialForce(np.zeros(3), np.array([self.force_at(context), 0.0, 0.0]))
        output.set_value([force])
