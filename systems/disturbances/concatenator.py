"""Joins several lists of ExternallyAppliedSpatialForce into one (the plant has a single port).

Usage::

    from leglab.systems.disturbances.concatenator import SpatialForceConcatenator
    join = builder.AddNamedSystem("forces", SpatialForceConcatenator(2))
    builder.Connect(random_pushes.get_spatial_forces_output_port(), join.get_spatial_forces_input_port(0))
    builder.Connect(scheduled.get_spatial_forces_output_port(), join.get_spatial_forces_input_port(1))
    builder.Connect(join.get_spatial_forces_output_port(), plant.get_applied_spatial_force_input_port())

Unconnected inputs count as empty lists.
"""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

from leglab.errors import UsageError


class SpatialForceConcatenator(LeafSystem):
    """N abstract force-list inputs -> one list, in input order.

    Ports:
        spatial_forces_0 ... spatial_forces_{N-1} (input, abstract): list[ExternallyAppliedSpatialForce].
        spatial_forces (output, abstract): their concatenation.
    """

    def __init__(self, num_inputs: int):
        super().__init__()
        if int(num_inputs) != num_inputs or num_inputs < 1:
            raise UsageError(f"num_inputs={num_inputs!r} is not allowed; allowed: an integer >= 1")
        model = AbstractValue.Make([ExternallyAppliedSpatialForce()])
        self._inputs = [
            self.DeclareAbstractInputPort(f"spatial_forces_{i}", model) for i in range(int(num_inputs))
        ]
        self._output = self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
            prerequisites_of_calc={self.all_input_ports_ticket()},  # not recomputed at every plant step
        )

    def get_spatial_forces_input_port(self, i: int):
        return self._inputs[i]

    def get_spatial_forces_output_port(self):
        return self._output

    def _calc(self, context, output) -> None:
        forces = []
        for port in self._inputs:
            if port.HasValue(context):
                forces.extend(port.Eval(context))
        output.set_value(forces)
