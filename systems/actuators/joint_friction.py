"""JointFriction: Coulomb friction ("friction loss") on single-dof joints, as applied generalized forces.

MultibodyPlant has viscous joint damping but no Coulomb joint friction. This system computes
tau_i = -F_c,i tanh(v_i / v_s) for each listed joint and writes it into a generalized-force vector of the
plant's size (for ``applied_generalized_force``). It is explicit (from the state of the last step): with a
small F_c against the joints' armature that is well behaved. F_c is a Context parameter, so domain
randomization changes it per episode without rebuilding the diagram.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem


class JointFriction(LeafSystem):
    """Smoothed Coulomb friction on ``joints``.

    Ports:
        state (input, nq + nv): the plant's state [q; v].
        generalized_force (output, nv): tau [N m] at the joints' velocity indices, 0 elsewhere.
    Parameter: friction_Nm (n): F_c of each joint [N m].
    """

    def __init__(self, plant: MultibodyPlant, joints: Sequence, friction_Nm: float = 0.0,
                 smoothing_rad_per_s: float = 0.05):
        """
        :param friction_Nm: default F_c of every joint [N m] (>= 0).
        :param smoothing_rad_per_s: v_s of the tanh [rad/s] (> 0).
        """
        super().__init__()
        if not friction_Nm >= 0 or not smoothing_rad_per_s > 0:
            raise ValueError(f"friction_Nm={friction_Nm!r} (>= 0), smoothing_rad_per_s={smoothing_rad_per_s!r} (> 0)")
        nq, nv = plant.num_positions(), plant.num_velocities()
        self._nv = nv
        self._v_index = np.array([j.velocity_start() for j in joints], dtype=int)
        self._v_state = nq + self._v_index
        self._smoothing = float(smoothing_rad_per_s)
        self._friction_index = self.DeclareNumericParameter(BasicVector(friction_Nm * np.ones(len(joints))))
        self._state_port = self.DeclareVectorInputPort("state", nq + nv)
        self._force_port = self.DeclareVectorOutputPort("generalized_force", nv, self._calc_force)

    def get_state_input_port(self):
        return self._state_port

    def get_generalized_force_output_port(self):
        return self._force_port

    def set_friction(self, context, friction_Nm: np.ndarray) -> None:
        """Sets F_c of each joint [N m] in ``context`` (this system's context)."""
        context.get_mutable_numeric_parameter(self._friction_index).SetFromVector(np.asarray(friction_Nm, float))

    def get_friction(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._friction_index).get_value().copy()

    def _calc_force(self, context, output) -> None:
        v = self._state_port.Eval(context)[self._v_state]
        tau = np.zeros(self._nv)
        tau[self._v_index] = -self.get_friction(context) * np.tanh(v / self._smoothing)
        output.SetFromVector(tau)
