"""Scheduled pushes: a fixed list of (start, body, force, duration, point) external forces.

Each push applies the constant world-frame force F_W (N) at the point p_BoBq_B (m) of its body
for t in [start_sec, start_sec + duration_sec). The output is a function of time only (no state,
no randomness); on a discrete plant with step h the force acts on exactly the steps whose time
t_k satisfies start_sec <= t_k < start_sec + duration_sec (a 1e-9 s tolerance absorbs rounding
of t_k = k * h). Overlapping pushes are all applied. For a continuous plant, bound the
integrator's step so that it cannot step over a push.

Frames: W world, B the pushed body, Bo its origin, Bq the application point.

Usage::

    from leglab.systems.disturbances.scheduled_push import Push, ScheduledPushSource
    pushes = [Push(start_sec=1.0, body_name="pelvis", force_W=[60.0, 0.0, 0.0], duration_sec=0.1)]
    source = builder.AddNamedSystem("push", ScheduledPushSource(pushes, plant))
    builder.Connect(source.get_spatial_forces_output_port(),
                    plant.get_applied_spatial_force_input_port())

A push list is YAML-loadable (``pushes: [{start_sec: 1.0, body_name: pelvis, force_W: [60, 0, 0],
duration_sec: 0.1}]``) as ``list[Push]`` in a config dataclass.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import LeafSystem

from leglab.errors import UsageError
from leglab.systems.disturbances._common import resolve_bodies

#: time tolerance (s) for the push interval, against rounding of sample times
TIME_TOLERANCE_SEC = 1e-9


@dataclass
class Push:
    """One scheduled push."""

    start_sec: float = 0.0
    """Start time, in seconds."""
    body_name: str = ""
    """Name of the pushed body in the plant."""
    force_W: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Force, in newtons, expressed in the world frame."""
    duration_sec: float = 0.1
    """How long the force is applied, in seconds."""
    p_BoBq_B: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Application point from the body origin, in metres, body frame."""


class ScheduledPushSource(LeafSystem):
    """Applies a list of pushes at exact times.

    Ports:
        spatial_forces (output, abstract): list[ExternallyAppliedSpatialForce] of the pushes
            active at the context time (F_Bq_W in N, world frame; p_BoBq_B in m, body frame).
        force_W (output, 3): sum of the active forces, N, world frame (for logging).
    """

    def __init__(
        self,
        pushes: Sequence[Push],
        plant=None,
        *,
        body_indices: Sequence[BodyIndex] | None = None,
        model_instance=None,
    ):
        """
        :param pushes: the schedule (copied; not kept by reference).
        :param plant: the MultibodyPlant, to look up ``Push.body_name`` (not kept).
        :param body_indices: one BodyIndex per push instead of names (then plant may be None).
        :param model_instance: restricts the name lookup to one model instance.
        """
        super().__init__()
        pushes = list(pushes)
        for i, push in enumerate(pushes):
            if not push.duration_sec >= 0:
                raise UsageError(f"pushes[{i}].duration_sec={push.duration_sec!r} is not allowed; allowed: >= 0")
            if len(push.force_W) != 3 or len(push.p_BoBq_B) != 3:
                raise UsageError(f"pushes[{i}]: force_W and p_BoBq_B need 3 components each")
        if body_indices is not None:
            if len(body_indices) != len(pushes):
                raise UsageError(f"body_indices has {len(body_indices)} entries; allowed: one per push ({len(pushes)})")
            bodies = [BodyIndex(int(b)) for b in body_indices]
        elif pushes:
            if plant is None:
                raise UsageError("ScheduledPushSource needs a plant to look up body names (or body_indices)")
            bodies = resolve_bodies(plant, [p.body_name for p in pushes], model_instance)
        else:
            bodies = []
        self._start = np.array([p.start_sec for p in pushes], dtype=float)
        self._end = self._start + np.array([p.duration_sec for p in pushes], dtype=float)
        self._bodies = bodies
        self._F_W = [np.asarray(p.force_W, dtype=float) for p in pushes]
        self._p_B = [np.asarray(p.p_BoBq_B, dtype=float) for p in pushes]

        self._spatial_forces_port = self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc={self.time_ticket()},
        )
        self._force_port = self.DeclareVectorOutputPort(
            "force_W", 3, self._calc_force, prerequisites_of_calc={self.time_ticket()}
        )

    def get_spatial_forces_output_port(self):
        return self._spatial_forces_port

    def get_force_output_port(self):
        return self._force_port

    def active(self, time: float) -> list[int]:
        """Indices of the pushes active at `time`."""
        tol = TIME_TOLERANCE_SEC
        return [i for i in range(len(self._bodies)) if self._start[i] - tol <= time < self._end[i] - tol]

    def _calc_spatial_forces(self, context, output) -> None:
        forces = []
        for i in self.active(context.get_time()):
            force = ExternallyAppliedSpatialForce()
            force.body_index = self._bodies[i]
            force.p_BoBq_B = self._p_B[i]
            force.F_Bq_W = SpatialForce(np.zeros(3), self._F_W[i])
            forces.append(force)
        output.set_value(forces)

    def _calc_force(self, context, output) -> None:
        total = np.zeros(3)
        for i in self.active(context.get_time()):
            total += self._F_W[i]
        output.SetFromVector(total)
