"""FootContactSensor: the normal contact force on each foot body, summed over its contact points.

Reads the plant's ``contact_results`` (point contact; with a discrete plant they are the forces of the last
step). For each point pair that involves a foot body, the normal force is |f_Bc_W . nhat_BA_W| (the force on
body B along the contact normal, which points from B into A). Forces between two foot bodies are not counted.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.systems.framework import LeafSystem


class FootContactSensor(LeafSystem):
    """Normal contact force on each of ``foot_bodies``.

    Ports:
        contact_results (input, abstract ContactResults): the plant's ``contact_results`` output.
        normal_force (output, n): normal force on each foot [N] (>= 0), in the order of ``foot_bodies``.
    """

    def __init__(self, plant: MultibodyPlant, foot_bodies: Sequence):
        super().__init__()
        self._foot_of = {int(body.index()): i for i, body in enumerate(foot_bodies)}
        n = len(foot_bodies)
        self._n = n
        self._contact_port = self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        self._force_port = self.DeclareVectorOutputPort("normal_force", n, self._calc_force)

    def get_contact_results_input_port(self):
        return self._contact_port

    def get_normal_force_output_port(self):
        return self._force_port

    def _calc_force(self, context, output) -> None:
        results = self._contact_port.Eval(context)
        force = np.zeros(self._n)
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            a, b = self._foot_of.get(int(info.bodyA_index())), self._foot_of.get(int(info.bodyB_index()))
            if (a is None) == (b is None):
                continue  # no foot, or foot on foot
            fn = abs(float(np.dot(info.contact_force(), info.point_pair().nhat_BA_W)))
            force[a if a is not None else b] += fn
        output.SetFromVector(force)
