"""TorsoUp: the z axis of a body in W from the plant state (the walking monitor's fall check)."""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem



class TorsoUp(LeafSystem):
    """z axis of a body in W from the plant state (for the fall check). Ports: plant_state -> torso_up (3)."""

    def __init__(self, plant, body):
        super().__init__()
        self._plant, self._body = plant, body
        self._ctx = plant.CreateDefaultContext()
        self._in = self.DeclareVectorInputPort("plant_state", plant.num_positions() + plant.num_velocities())
        self.DeclareVectorOutputPort("torso_up", 3, self._calc)

    def _calc(self, context, out) -> None:
        self._plant.SetPositionsAndVelocities(self._ctx, self._in.Eval(context))
        out.SetFromVector(self._plant.EvalBodyPoseInWorld(self._ctx, self._body).rotation().matrix()[:, 2])
