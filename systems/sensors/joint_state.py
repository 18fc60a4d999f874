"""JointStateSensor: positions and velocities of single-dof joints (actuator encoders and their rate)."""

from __future__ import annotations

from typing import Sequence

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import LeafSystem


class JointStateSensor(LeafSystem):
    """Picks the positions and velocities of ``joints`` (one dof each) out of the plant state.

    Ports:
        state (input, nq + nv): the plant's state output [q; v].
        position (output, n): joint angles [rad], in the order of ``joints``.
        velocity (output, n): joint rates [rad/s].
    """

    def __init__(self, plant: MultibodyPlant, joints: Sequence):
        super().__init__()
        nq, nv = plant.num_positions(), plant.num_velocities()
        for joint in joints:
            if joint.num_positions() != 1 or joint.num_velocities() != 1:
                raise ValueError(f"joint {joint.name()!r} has {joint.num_positions()} positions; allowed: 1")
        self._q_index = np.array([j.position_start() for j in joints], dtype=int)
        self._v_index = nq + np.array([j.velocity_start() for j in joints], dtype=int)
        n = len(self._q_index)
        self._state_port = self.DeclareVectorInputPort("state", nq + nv)
        self._position_port = self.DeclareVectorOutputPort("position", n, self._calc_position)
        self._velocity_port = self.DeclareVectorOutputPort("velocity", n, self._calc_velocity)

    def get_state_input_port(self):
        return self._state_port

    def get_position_output_port(self):
        return self._position_port

    def get_velocity_output_port(self):
        return self._velocity_port

    def _calc_position(self, context, output) -> None:
        output.SetFromVector(self._state_port.Eval(context)[self._q_index])

    def _calc_velocity(self, context, output) -> None:
        output.SetFromVector(self._state_port.Eval(context)[self._v_index])
