"""TorsoUp: the z axis of a body in W from the plant state (the walking monitor's fall check)."""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem

from leglab.systems.estimators.walking_state_estimator import SharedPlantContext


class TorsoUp(LeafSystem):
    """z axis of a body in W from the plant state (for the fall check). Ports: plant_state -> torso_up (3).

    ``plant_context``: a scratch plant Context shared with other systems of the diagram (its own when None)."""

    def __init__(self, plant, body, plant_context: SharedPlantContext | None = None):
        super().__init__()
        self._plant, self._body = plant, body
        self._kin = plant_context or SharedPlantContext(plant)
        self._in = self.DeclareVectorInputPort("plant_state", plant.num_positions() + plant.num_velocities())
        self.DeclareVectorOutputPort("torso_up", 3, self._calc, prerequisites_of_calc={self._in.ticket()})

    def _calc(self, context, out) -> None:
        ctx = self._kin.at(self._in.Eval(context))
        out.SetFromVector(self._plant.EvalBodyPoseInWorld(ctx, self._body).rotation().matrix()[:, 2])
