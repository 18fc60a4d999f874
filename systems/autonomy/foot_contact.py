"""`FootContact`: the binary contact state sigma_l of each foot (the Go2's foot force sensors, simulated): foot l is
in contact when the contact force on it exceeds ``threshold_n``.

Ports:
  input  contact_results  abstract ContactResults of the plant (point contact)
  output foot_contact     4  1.0 in contact, else 0.0, in leglab.models.go2.LEGS order
  output foot_force       4  contact force magnitude per foot, N
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import BasicVector, LeafSystem


class FootContact(LeafSystem):
    """Foot contact flags from the plant's contact results (see the module docstring)."""

    def __init__(self, foot_bodies, *, threshold_n: float = 10.0):
        super().__init__()
        self.foot_of_body = {int(b): i for i, b in enumerate(foot_bodies)}
        self.threshold_n = float(threshold_n)
        self._contacts = self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        self._flags = self.DeclareVectorOutputPort("foot_contact", 4, self._calc_flags)
        self._forces = self.DeclareVectorOutputPort("foot_force", 4, self._calc_forces)

    def get_contact_results_input_port(self):
        return self._contacts

    def get_foot_contact_output_port(self):
        return self._flags

    def get_foot_force_output_port(self):
        return self._forces

    def forces(self, context) -> np.ndarray:
        results = self._contacts.Eval(context)
        out = np.zeros(4)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            f = float(np.linalg.norm(info.contact_force()))
            for b in (int(info.bodyA_index()), int(info.bodyB_index())):
                if b in self.foot_of_body:
                    out[self.foot_of_body[b]] += f
        return out

    def _calc_forces(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.forces(context))

    def _calc_flags(self, context, output: BasicVector) -> None:
        output.SetFromVector((self.forces(context) > self.threshold_n).astype(float))
