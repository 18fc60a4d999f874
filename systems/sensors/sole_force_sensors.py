"""Sole force sensors: the normal force under each sole contact sphere, like the Nao's four FSRs per foot.

The RoboCup one-leg thesis reads four force-sensitive resistors under each Nao foot (its appendix 7.1 sums
the contact normal forces of the foot link in PyBullet). Here each sole sphere of a foot is one sensor: the
reading is the normal component (along the world z axis, positive when the ground pushes up) of the point
contact forces between that sphere and anything else, taken from the plant's ``ContactResults``.

Frames: W world (z up), F foot body.

Ports:
  input  ``contact_results``  abstract  the plant's ContactResults (point contacts).
  output ``sole_forces``      4 per foot  normal force at each sole sphere [N], feet in the order given,
                              spheres in the order of ``points_F`` (for the G1: heel left, heel right,
                              toe left, toe right of ``models.g1.SOLE_POINTS_F``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.systems.framework import LeafSystem

MATCH_TOLERANCE_M = 0.01
"""A collision geometry is the sensor of the sole point within this distance of its origin (m)."""


class SoleForceSensors(LeafSystem):
    """Normal contact force under each sole sphere of each foot (see the module docstring).

    :param plant: the finalized MultibodyPlant (registered with ``scene_graph``).
    :param scene_graph: its SceneGraph (to find each sphere's geometry id and pose in its body).
    :param foot_bodies: the foot bodies, in output order.
    :param points_F: (k, 3) sole points in the foot frame [m]; the sphere whose centre is nearest to a
        point (within ``MATCH_TOLERANCE_M`` horizontally) is that point's sensor.
    """

    def __init__(self, plant: MultibodyPlant, scene_graph, foot_bodies: Sequence, points_F: np.ndarray):
        super().__init__()
        points_F = np.asarray(points_F, float)
        self._k = len(points_F)
        self._n = self._k * len(foot_bodies)
        inspector = scene_graph.model_inspector()
        self._sensor_of_geometry: dict = {}
        for i, body in enumerate(foot_bodies):
            for gid in plant.GetCollisionGeometriesForBody(body):
                p_FG = inspector.GetPoseInFrame(gid).translation()
                d = np.linalg.norm(points_F[:, :2] - p_FG[:2], axis=1)
                j = int(np.argmin(d))
                if d[j] < MATCH_TOLERANCE_M:
                    self._sensor_of_geometry[gid] = i * self._k + j
        if len(self._sensor_of_geometry) != self._n:
            raise ValueError(f"SoleForceSensors: found {len(self._sensor_of_geometry)} sole spheres, "
                             f"expected {self._n}")
        self._contact_port = self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        self._forces_port = self.DeclareVectorOutputPort("sole_forces", self._n, self._calc)

    def get_contact_results_input_port(self):
        return self._contact_port

    def get_sole_forces_output_port(self):
        return self._forces_port

    @property
    def num_sensors_per_foot(self) -> int:
        return self._k

    def _calc(self, context, output) -> None:
        contact: ContactResults = self._contact_port.Eval(context)
        forces = np.zeros(self._n)
        for i in range(contact.num_point_pair_contacts()):
            info = contact.point_pair_contact_info(i)
            pair = info.point_pair()
            f_Bc_W = np.asarray(info.contact_force())  # on body B, at the contact point, in W
            for gid, sign in ((pair.id_A, -1.0), (pair.id_B, 1.0)):
                k = self._sensor_of_geometry.get(gid)
                if k is not None:
                    forces[k] += sign * f_Bc_W[2]
        output.SetFromVector(forces)
