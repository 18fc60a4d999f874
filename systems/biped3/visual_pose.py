"""Biped3VisualPose: maps the hybrid walker state to positions of a visualization-only plant.

The visualization plant (``make_biped3_visual_plant``) roots the robot at the hip (prismatic x, z,
revolute torso pitch) and hangs two physically distinct legs "leg_a" and "leg_b" from the torso, so
the colours stay with the legs while the model relabels stance and swing at each impact (leg_a is
the stance leg after an even number of steps).

Ports:
  input   hybrid_state (8)  q (3) [rad], q' (3) [rad/s], x_St_W [m], step count
  output  positions    (5)  visualization plant positions
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.geometry import Box, Cylinder, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import PrismaticJoint, RevoluteJoint, SpatialInertia
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.models.biped3 import Biped3Params


def make_biped3_visual_plant(params: Biped3Params, scene_graph):
    """Adds a visualization-only MultibodyPlant with geometry to ``scene_graph``; returns (plant, index).

    ``index`` maps names "x", "z", "torso", "leg_a", "leg_b" to position indices.
    """
    plant = MultibodyPlant(0.0)
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    y = [0.0, 1.0, 0.0]
    zero = SpatialInertia.Zero()
    cx = plant.AddRigidBody("x_carriage", zero)
    cz = plant.AddRigidBody("z_carriage", zero)
    torso = plant.AddRigidBody("torso", zero)
    leg_a = plant.AddRigidBody("leg_a", zero)
    leg_b = plant.AddRigidBody("leg_b", zero)
    plant.AddJoint(PrismaticJoint("x", plant.world_frame(), cx.body_frame(), [1.0, 0.0, 0.0]))
    plant.AddJoint(PrismaticJoint("z", cx.body_frame(), cz.body_frame(), [0.0, 0.0, 1.0]))
    plant.AddJoint(RevoluteJoint("torso", cz.body_frame(), torso.body_frame(), y))
    plant.AddJoint(RevoluteJoint("leg_a", torso.body_frame(), leg_a.body_frame(), y))
    plant.AddJoint(RevoluteJoint("leg_b", torso.body_frame(), leg_b.body_frame(), y))
    r = 0.02
    plant.RegisterVisualGeometry(torso, RigidTransform([0, 0, params.l3 / 2]), Cylinder(r, params.l3), "torso_link",
                                 np.array([0.3, 0.3, 0.8, 1.0]))
    plant.RegisterVisualGeometry(torso, RigidTransform([0, 0, params.l3 / 2]), Sphere(0.06), "m3",
                                 np.array([0.1, 0.1, 0.5, 1.0]))
    plant.RegisterVisualGeometry(torso, RigidTransform(), Sphere(0.035), "hip", np.array([0.2, 0.2, 0.2, 1.0]))
    for body, rgba, length in ((leg_a, [0.85, 0.3, 0.2, 1.0], params.l1), (leg_b, [0.2, 0.7, 0.3, 1.0], params.l2)):
        plant.RegisterVisualGeometry(body, RigidTransform([0, 0.03 if body is leg_a else -0.03, -length / 2]),
                                     Cylinder(r, length), body.name() + "_link", np.array(rgba))
        plant.RegisterVisualGeometry(body, RigidTransform([0, 0.03 if body is leg_a else -0.03, -length / 2]),
                                     Sphere(0.045), body.name() + "_mass", np.array(rgba))
    plant.RegisterVisualGeometry(plant.world_body(), RigidTransform([50.0, 0.0, -0.01]), Box(120.0, 0.6, 0.02),
                                 "ground", np.array([0.75, 0.75, 0.7, 1.0]))
    plant.Finalize()
    index = {name: plant.GetJointByName(name).position_start() for name in ("x", "z", "torso", "leg_a", "leg_b")}
    return plant, index


class Biped3VisualPose(LeafSystem):
    """Hybrid walker state -> visualization plant positions; see the module docstring."""

    def __init__(self, params: Biped3Params, index: dict[str, int]):
        super().__init__()
        self.params = params
        self.index = dict(index)
        self._in = self.DeclareVectorInputPort("hybrid_state", 8)
        self._out = self.DeclareVectorOutputPort("positions", 5, self._calc)

    def get_hybrid_state_input_port(self):
        return self._in

    def get_positions_output_port(self):
        return self._out

    def _calc(self, context, output: BasicVector):
        x = self._in.Eval(context)
        q1, q2, q3, x_st, steps = x[0], x[1], x[2], x[6], int(round(x[7]))
        stance_is_a = steps % 2 == 0
        qa, qb = (q1, q2) if stance_is_a else (q2, q1)
        out = np.zeros(5)
        out[self.index["x"]] = x_st + self.params.l1 * math.sin(q1)
        out[self.index["z"]] = self.params.l1 * math.cos(q1)
        out[self.index["torso"]] = q3
        out[self.index["leg_a"]] = qa - q3
        out[self.index["leg_b"]] = qb - q3
        output.SetFromVector(out)
