"""StiffnessOffset: an explicit change of a position servo's stiffness, for domain randomization.

pydrake (1.58) sets the gains of SAP's implicit PD only in the plant model (``JointActuator.set_controller_gains``
without a Context), so they cannot change per episode. This system adds tau_i = dk_i (q_d,i - q_i) for the
listed joints as an applied generalized force: the servo then acts with stiffness kp + dk_i. dk is a Context
parameter (default 0). It is explicit (from the state of the last step): stable for |dk| small against
kp and the joints' armature (|dk| = 20 N m/rad on 1 kg m^2 at 5 ms steps).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem


class StiffnessOffset(LeafSystem):
    """tau = dk (q_d - q) on ``joints``.

    Ports:
        state (input, nq + nv): the plant's state [q; v].
        desired_state (input, 2 n): the servos' [q_d; v_d] (the plant's desired-state input).
        generalized_force (output, nv): tau [N m] at the joints' velocity indices, 0 elsewhere.
    Parameter: stiffness_offset_Nm_per_rad (n): dk of each joint [N m/rad].
    """

    def __init__(self, plant: MultibodyPlant, joints: Sequence):
        super().__init__()
        nq, nv = plant.num_positions(), plant.num_velocities()
        n = len(joints)
        self._nv = nv
        self._q_index = np.array([j.position_start() for j in joints], dtype=int)
        self._v_index = np.array([j.velocity_start() for j in joints], dtype=int)
        self._n = n
        self._dk_index = self.DeclareNumericParameter(BasicVector(np.zeros(n)))
        self._state_port = self.DeclareVectorInputPort("state", nq + nv)
        self._desired_port = self.DeclareVectorInputPort("desired_state", 2 * n)
        self._force_port = self.DeclareVectorOutputPort("generalized_force", nv, self._calc_force)

    def get_state_input_port(self):
        return self._state_port

    def get_desired_state_input_port(self):
        return self._desired_port

    def get_generalized_force_output_port(self):
        return self._force_port

    def set_offset(self, context, dk_Nm_per_rad: np.ndarray) -> None:
        """Sets dk of each joint [N m/rad] in ``context`` (this system's context)."""
        context.get_mutable_numeric_parameter(self._dk_index).SetFromVector(np.asarray(dk_Nm_per_rad, float))

    def get_offset(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._dk_index).get_value().copy()

    def _calc_force(self, context, output) -> None:
        q = self._state_port.Eval(context)[self._q_index]
        q_d = self._desired_port.Eval(context)[:self._n]
        tau = np.zeros(self._nv)
        tau[self._v_index] = self.get_offset(context) * (q_d - q)
        output.SetFromVector(tau)
