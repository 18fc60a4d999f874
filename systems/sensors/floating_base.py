"""FloatingBaseSensor: position and orientation of one body from the plant's body poses.

Frames: W world, B the measured body (origin and axes of its body frame).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody
from pydrake.systems.framework import LeafSystem


class FloatingBaseSensor(LeafSystem):
    """Measures p_WB and the quaternion of R_WB.

    Ports:
        body_poses (input, abstract list of RigidTransform): the plant's ``body_poses`` output.
        position (output, 3): p_WBo_W [m].
        quaternion (output, 4): [qw, qx, qy, qz] of R_WB, sign chosen with qw >= 0 (q and -q are one
            orientation; the canonical sign keeps the reward's |q_target - q| continuous near upright).
    """

    def __init__(self, plant: MultibodyPlant, body: RigidBody):
        super().__init__()
        self._body_index = int(body.index())
        self._poses_port = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._position_port = self.DeclareVectorOutputPort("position", 3, self._calc_position)
        self._quaternion_port = self.DeclareVectorOutputPort("quaternion", 4, self._calc_quaternion)

    def get_body_poses_input_port(self):
        return self._poses_port

    def get_position_output_port(self):
        return self._position_port

    def get_quaternion_output_port(self):
        return self._quaternion_port

    def _pose(self, context) -> RigidTransform:
        return self._poses_port.Eval(context)[self._body_index]

    def _calc_position(self, context, output) -> None:
        output.SetFromVector(self._pose(context).translation())

    def _calc_quaternion(self, context, output) -> None:
        output.SetFromVector(canonical_quaternion(self._pose(context).rotation().ToQuaternion().wxyz()))


def canonical_quaternion(wxyz: np.ndarray) -> np.ndarray:
    """The quaternion with qw >= 0 (the same rotation as -wxyz)."""
    wxyz = np.asarray(wxyz, dtype=float)
    return -wxyz if wxyz[0] < 0 else wxyz.copy()
