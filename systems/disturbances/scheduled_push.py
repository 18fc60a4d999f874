"""Scheduled pushes: the one push source of leglab (humanoid, one-leg, cart-pole, biped, Go2).

Each push applies the constant world-frame force F_W (N) at the point p_BoBq_B (m) of its body
for t in [start_sec, start_sec + duration_sec). The schedule is a numeric *parameter* of the
Context (``slots`` rows), so one built diagram can draw new pushes per episode
(``set_pushes(context, pushes)`` in a reset hook) and Calc has no randomness. The outputs are
functions of time and that parameter only; on a discrete plant with step h the force acts on
exactly the steps whose time t_k satisfies start_sec <= t_k < start_sec + duration_sec (a 1e-9 s
tolerance absorbs rounding of t_k = k * h). Overlapping pushes are all applied. For a continuous
plant, end an ``AdvanceTo`` at the push's start and end (or bound the integrator's step) so that
the integrator cannot step over it.

Frames: W world, B the pushed body, Bo its origin, Bq the application point.

Usage::

    from leglab.systems.disturbances.scheduled_push import Push, ScheduledPushSource
    pushes = [Push(start_sec=1.0, body_name="pelvis", force_W=[60.0, 0.0, 0.0], duration_sec=0.1)]
    source = builder.AddNamedSystem("push", ScheduledPushSource(pushes, plant))
    builder.Connect(source.get_spatial_forces_output_port(),
                    plant.get_applied_spatial_force_input_port())
    # per episode (same bodies, up to `slots` pushes):
    source.set_pushes(source.GetMyMutableContextFromRoot(root_context), new_pushes)

A push list is YAML-loadable (``pushes: [{start_sec: 1.0, body_name: pelvis, force_W: [60, 0, 0],
duration_sec: 0.1}]``) as ``list[Push]`` in a config dataclass. Without a plant the source
has no bodies and only its ``force_W`` output is meaningful (e.g. for a model that takes a force
vector input, like the three-link biped's hip).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.errors import UsageError
from leglab.systems.disturbances._common import resolve_bodies

#: time tolerance (s) for the push interval, against rounding of sample times
TIME_TOLERANCE_SEC = 1e-9

# Columns of one row of the schedule parameter.
START, DURATION = 0, 1
FORCE = slice(2, 5)
POINT = slice(5, 8)
BODY = 8
ROW = 9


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


@dataclass
class StrongPushConfig:
    """The random strong-push protocol: a 0.1 s horizontal push about every ``period_sec`` s, magnitude uniform in
    [low_n, high_n] N, direction uniform in [0, 2 pi) (the push-battery issue's protocol for success rates)."""

    enabled: bool = False
    """Draw a new schedule per episode (envs) or per seed (studies)."""
    low_n: float = 20.0
    """Smallest magnitude, N."""
    high_n: float = 80.0
    """Largest magnitude, N."""
    period_sec: float = 2.0
    """One push per period, s."""
    first_sec: float = 2.5
    """Start of the first period, s (after the initial double support)."""
    jitter_sec: float = 0.8
    """Each push starts U(0, jitter_sec) into its period, s (a random gait phase)."""
    duration_sec: float = 0.1
    """Duration of each push, s."""
    body_name: str = "torso_link"
    """The pushed body (a model without bodies, e.g. the LIP, takes the force on its CoM)."""

    def validate(self, check) -> None:
        check.range("low_n", 0.0, 1e4)
        check.range("high_n", self.low_n, 1e4)
        check.range("period_sec", 0.05, 1e3)
        check.range("first_sec", 0.0, 1e3)
        check.range("jitter_sec", 0.0, self.period_sec)
        check.range("duration_sec", 1e-3, self.period_sec)

    def max_pushes(self, t_end: float) -> int:
        """An upper bound on the pushes of a schedule for a plan ending at t_end (s): the slots to reserve."""
        return max(0, math.ceil((t_end - self.first_sec) / self.period_sec) + 1)


def strong_push_schedule(t_end: float, rng: np.random.Generator, config: StrongPushConfig) -> list[Push]:
    """One draw of the strong-push protocol for a plan ending at ``t_end`` (s): pushes every ``period_sec`` from
    ``first_sec`` (+ U(0, jitter_sec)), for every period whose latest possible start (its start + jitter_sec) is
    more than 0.5 s before t_end."""
    c = config
    pushes, t = [], c.first_sec
    while t + c.jitter_sec < t_end - 0.5:
        start = t + float(rng.uniform(0.0, c.jitter_sec))
        mag, ang = float(rng.uniform(c.low_n, c.high_n)), float(rng.uniform(0.0, 2 * np.pi))
        pushes.append(Push(start_sec=start, body_name=c.body_name, force_W=[mag * math.cos(ang), mag * math.sin(ang),
                                                                            0.0], duration_sec=c.duration_sec))
        t += c.period_sec
    return pushes


class ScheduledPushSource(LeafSystem):
    """Applies a schedule of pushes (a Context parameter) at exact times.

    Ports:
        spatial_forces (output, abstract): list[ExternallyAppliedSpatialForce] of the pushes
            active at the context time (F_Bq_W in N, world frame; p_BoBq_B in m, body frame).
        force_W (output, 3): sum of the active forces, N, world frame.
    """

    def __init__(
        self,
        pushes: Sequence[Push] = (),
        plant=None,
        *,
        slots: int | None = None,
        body_names: Sequence[str] = (),
        model_instance=None,
    ):
        """
        :param pushes: the default schedule (copied; not kept by reference).
        :param plant: the MultibodyPlant, to look up body names (not kept); None: no bodies.
        :param slots: rows of the schedule parameter (default: len(pushes)); ``set_pushes`` takes up to this many.
        :param body_names: further bodies that later schedules may push (besides those of ``pushes``).
        :param model_instance: restricts the name lookup to one model instance.
        """
        super().__init__()
        pushes = list(pushes)
        self.slots = len(pushes) if slots is None else int(slots)
        if self.slots < len(pushes):
            raise UsageError(f"slots={slots!r} is not allowed; allowed: >= the {len(pushes)} default pushes")
        names = list(dict.fromkeys([p.body_name for p in pushes] + list(body_names)))
        if plant is not None:
            self._bodies = resolve_bodies(plant, names, model_instance)
            self._body_slot = {name: i for i, name in enumerate(names)}
        else:
            self._bodies = []
            self._body_slot = {}
        self._schedule = self.DeclareNumericParameter(BasicVector(self._rows(pushes).ravel()))
        tickets = {self.time_ticket(), self.all_parameters_ticket()}
        self._spatial_forces_port = self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc=tickets,
        )
        self._force_port = self.DeclareVectorOutputPort("force_W", 3, self._calc_force, prerequisites_of_calc=tickets)

    def get_spatial_forces_output_port(self):
        return self._spatial_forces_port

    def get_force_output_port(self):
        return self._force_port

    def set_pushes(self, context, pushes: Sequence[Push]) -> None:
        """Replaces the schedule in this system's context (at most ``slots`` pushes; unused rows are cleared)."""
        context.get_mutable_numeric_parameter(self._schedule).SetFromVector(self._rows(list(pushes)).ravel())

    def pushes(self, context) -> list[Push]:
        """The schedule in this system's context (rows with zero duration left out)."""
        names = {i: name for name, i in self._body_slot.items()}
        return [Push(start_sec=float(r[START]), body_name=names.get(int(r[BODY]), ""), force_W=r[FORCE].tolist(),
                     duration_sec=float(r[DURATION]), p_BoBq_B=r[POINT].tolist())
                for r in self._table(context) if r[DURATION] > 0]

    def _rows(self, pushes: list[Push]) -> np.ndarray:
        if len(pushes) > self.slots:
            raise UsageError(f"{len(pushes)} pushes given; allowed: at most slots={self.slots}")
        rows = np.zeros((max(self.slots, 1), ROW))
        for i, push in enumerate(pushes):
            if not (np.isfinite(push.start_sec) and np.isfinite(push.duration_sec) and push.duration_sec >= 0):
                raise UsageError(f"pushes[{i}]: start_sec={push.start_sec!r}, duration_sec={push.duration_sec!r}; "
                                 "allowed: finite, duration >= 0")
            if len(push.force_W) != 3 or len(push.p_BoBq_B) != 3:
                raise UsageError(f"pushes[{i}]: force_W and p_BoBq_B need 3 components each")
            if self._bodies and push.body_name not in self._body_slot:
                raise UsageError(f"pushes[{i}].body_name={push.body_name!r} is not allowed; "
                                 f"allowed: {', '.join(self._body_slot)} (the bodies this source was built for)")
            rows[i, START], rows[i, DURATION] = push.start_sec, push.duration_sec
            rows[i, FORCE], rows[i, POINT] = push.force_W, push.p_BoBq_B
            rows[i, BODY] = self._body_slot.get(push.body_name, 0)
        return rows

    def _table(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._schedule).value().reshape(-1, ROW)

    def _active_rows(self, context) -> np.ndarray:
        table, t, tol = self._table(context), context.get_time(), TIME_TOLERANCE_SEC
        start, end = table[:, START], table[:, START] + table[:, DURATION]
        return table[(table[:, DURATION] > 0) & (start - tol <= t) & (t < end - tol)]

    def _calc_spatial_forces(self, context, output) -> None:
        forces = []
        if self._bodies:
            for row in self._active_rows(context):
                force = ExternallyAppliedSpatialForce()
                force.body_index = self._bodies[int(row[BODY])]
                force.p_BoBq_B = row[POINT]
                force.F_Bq_W = SpatialForce(np.zeros(3), row[FORCE])
                forces.append(force)
        output.set_value(forces)

    def _calc_force(self, context, output) -> None:
        output.SetFromVector(self._active_rows(context)[:, FORCE].sum(axis=0))
