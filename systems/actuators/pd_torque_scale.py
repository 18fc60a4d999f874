"""PdTorqueScale: scales the torque of the plant's implicit joint PD by a factor m (the Go2 paper's "torque
multiplier" randomization) through the desired state.

pydrake sets PD gains only in the model (``JointActuator.set_controller_gains``), not per Context, so a
per-episode gain cannot be drawn without rebuilding the diagram. Instead the desired state moves: with
q_d' = q + m (q_d - q) and v_d' = v + m (v_d - v), the PD of gains Kp, Kd gives
Kp (q_d' - q+) + Kd (v_d' - v+) = m [Kp (q_d - q) + Kd (v_d - v)] - [Kp (q+ - q) + Kd (v+ - v)],
where q+, v+ are the next step's state that SAP's implicit PD acts on. The unscaled PD is the same expression
with m = 1, so the scaled torque is m times it up to (1 - m) [Kp (q+ - q) + Kd (v+ - v)], the change over one
plant step (about 0.15 N m for |1 - m| = 0.05 at 10 rad/s with the Go2's Kp 28, Kd 0.7 and a 10 ms step). The
effort limit still clamps the result, as legged_gym clips the multiplied torque.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class PdTorqueScale(LeafSystem):
    """The desired state of n PD-controlled joints, moved so that their PD torque is scaled by m.

    Ports:
        desired_state (input, 2n): [q_d; v_d] of the joints (rad, rad/s).
        plant_state (input, nq + nv): the plant's state [q; v].
        scaled_desired_state (output, 2n): [q + m (q_d - q); v + m (v_d - v)].
    Parameter: scale (1): m (dimensionless, > 0; 1 gives the desired state back up to rounding).
    """

    def __init__(self, q_indices: Sequence[int], v_indices: Sequence[int], nq: int, nv: int, scale: float = 1.0):
        """
        :param q_indices: the joints' indices in the plant's positions.
        :param v_indices: the joints' indices in the plant's velocities.
        """
        super().__init__()
        if len(q_indices) != len(v_indices):
            raise ValueError(f"q_indices ({len(q_indices)}) and v_indices ({len(v_indices)}) differ in length")
        n = len(q_indices)
        self._select = np.concatenate([np.asarray(q_indices, int), nq + np.asarray(v_indices, int)])
        self._scale_index = self.DeclareNumericParameter(BasicVector([float(scale)]))
        self._desired_port = self.DeclareVectorInputPort("desired_state", 2 * n)
        self._state_port = self.DeclareVectorInputPort("plant_state", nq + nv)
        self._output_port = self.DeclareVectorOutputPort("scaled_desired_state", 2 * n, self._calc)

    def get_desired_state_input_port(self):
        return self._desired_port

    def get_plant_state_input_port(self):
        return self._state_port

    def get_scaled_desired_state_output_port(self):
        return self._output_port

    def set_scale(self, context, scale: float) -> None:
        """Sets m in ``context`` (this system's context)."""
        if not scale > 0:
            raise ValueError(f"scale={scale!r} must be > 0")
        context.get_mutable_numeric_parameter(self._scale_index).SetAtIndex(0, float(scale))

    def get_scale(self, context) -> float:
        return float(context.get_numeric_parameter(self._scale_index).GetAtIndex(0))

    def _calc(self, context, output) -> None:
        x = self._state_port.Eval(context)[self._select]
        desired = self._desired_port.Eval(context)
        output.SetFromVector(x + self.get_scale(context) * (desired - x))
