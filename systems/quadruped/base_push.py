"""`BasePushSource`: force pushes on the Go2's base, their times and forces a Context parameter.

Up to ``slots`` pushes [t_start (s), duration (s), fx, fy, fz (N, world frame)] are kept in one numeric
parameter, so an evaluation draws new pushes per episode (``set_pushes``) in one built diagram. The force acts
at the base origin while t_start <= t < t_start + duration.

Ports:
  output spatial_forces  abstract list of ExternallyAppliedSpatialForce (to the plant's applied_spatial_force)
  output force           3  the force now, N (world frame)
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import BasicVector, LeafSystem

PUSH_FIELDS = 5


class BasePushSource(LeafSystem):
    """Scheduled pushes on one body (see the module docstring)."""

    def __init__(self, body_index, *, slots: int):
        super().__init__()
        self.body_index = body_index
        self.slots = int(slots)
        self._pushes = self.DeclareNumericParameter(BasicVector(np.zeros(PUSH_FIELDS * self.slots)))
        self._spatial = self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc_spatial)
        self._force = self.DeclareVectorOutputPort("force", 3, self._calc_force)

    def get_spatial_forces_output_port(self):
        return self._spatial

    def get_force_output_port(self):
        return self._force

    def set_pushes(self, context, pushes) -> None:
        """pushes: rows [t_start, duration, fx, fy, fz] (at most ``slots``; the rest are cleared)."""
        p = np.zeros((self.slots, PUSH_FIELDS))
        rows = np.asarray(pushes, float).reshape(-1, PUSH_FIELDS) if len(pushes) else np.zeros((0, PUSH_FIELDS))
        if len(rows) > self.slots:
            raise ValueError(f"{len(rows)} pushes; this source holds at most {self.slots}")
        p[:len(rows)] = rows
        context.get_mutable_numeric_parameter(0).SetFromVector(p.ravel())

    def force_at(self, context, t: float) -> np.ndarray:
        p = context.get_numeric_parameter(0).get_value().reshape(self.slots, PUSH_FIELDS)
        active = (p[:, 1] > 0) & (p[:, 0] <= t) & (t < p[:, 0] + p[:, 1])
        return p[active, 2:5].sum(axis=0) if active.any() else np.zeros(3)

    def _calc_spatial(self, context, output) -> None:
        f = ExternallyAppliedSpatialForce()
        f.body_index = self.body_index
        f.p_BoBq_B = np.zeros(3)
        f.F_Bq_W = SpatialForce(np.zeros(3), self.force_at(context, context.get_time()))
        output.set_value([f])

    def _calc_force(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.force_at(context, context.get_time()))
