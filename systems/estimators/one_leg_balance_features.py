"""What the one-leg balance task measures: foot heights, sole contacts, CoM over the support polygon, tilt.

The quantities of the RoboCup one-leg thesis's reward and failure checks (its section 3.5.3), from the
plant state and the sole force sensors:

  lift_foot_height      height of the lifted foot's sole centre above the ground plane z = 0 [m]
  support_foot_height   height of the support foot's sole centre above z = 0 [m] (the thesis fails an
                        episode when it rises more than 2 cm above its start, 0 on flat ground)
  support_contacts      number of the support foot's sole sensors reading more than ``contact_threshold_N``
  lift_contacts         the same for the lifted foot
  com_in_support        1 when the CoM's ground projection lies in the shrunken support polygon, else 0
  com_distance          horizontal distance of the CoM from the support polygon's centre [m]
  torso_cos_tilt        cosine of the angle between the torso z axis and the world z axis [-]

The support polygon is the rectangle spanned by the support foot's sole sensor points in its foot frame
(x from heel to toe, y +- the smaller half width), scaled by ``support_shrink`` about the centroid of the
points (the thesis shrinks its polygon, so that the CoM is rewarded only well inside the foot).

Frames: W world (z up), F foot body, T torso; Com centre of mass.

Ports:
  input  ``plant_state``   nq+nv   plant positions then velocities.
  input  ``sole_forces``   2k      sole sensor normal forces [N], left foot first (``SoleForceSensors``).
  output ``features``      7       the quantities above, in ``FEATURE_NAMES`` order.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import LeafSystem

FEATURE_NAMES = ("lift_foot_height", "support_foot_height", "support_contacts", "lift_contacts",
                 "com_in_support", "com_distance", "torso_cos_tilt")
"""Order of the ``features`` output."""
FEATURE = {name: i for i, name in enumerate(FEATURE_NAMES)}
"""Index of each feature by name."""

LEFT, RIGHT = 0, 1


def support_rectangle(points_F: np.ndarray, shrink: float) -> tuple[np.ndarray, np.ndarray]:
    """(centre xy, half extents xy) of the shrunken support rectangle in the foot frame [m]."""
    pts = np.asarray(points_F, float)[:, :2]
    centre = pts.mean(axis=0)
    half = np.array([0.5 * (pts[:, 0].max() - pts[:, 0].min()), np.abs(pts[:, 1] - centre[1]).min()])
    return centre, shrink * half


def com_support_features(p_FCom_xy: np.ndarray, centre: np.ndarray, half: np.ndarray) -> tuple[float, float]:
    """(1.0 if the CoM projection is inside the rectangle else 0.0, its distance from the centre [m])."""
    d = np.asarray(p_FCom_xy, float) - centre
    inside = float(np.all(np.abs(d) <= half))
    return inside, float(np.linalg.norm(d))


class OneLegBalanceFeatures(LeafSystem):
    """The one-leg balance quantities (see the module docstring).

    :param plant: the finalized plant; a scratch context lives in this object (one simulator at a time).
    :param foot_bodies: (left, right) foot bodies.
    :param points_F: (k, 3) sole sensor points in the foot frame [m] (bottom of each sphere).
    :param sole_center_F: sole centre in the foot frame [m].
    :param torso_body: the body whose z axis is the torso's.
    :param support_foot: LEFT (0) or RIGHT (1): the foot that stays on the ground.
    :param support_shrink: scale of the support rectangle about its centre, in (0, 1].
    :param contact_threshold_N: a sensor counts as in contact above this force [N].
    """

    def __init__(self, plant: MultibodyPlant, foot_bodies, points_F: np.ndarray, sole_center_F: np.ndarray,
                 torso_body, *, support_foot: int = LEFT, support_shrink: float = 0.5,
                 contact_threshold_N: float = 1.0):
        super().__init__()
        if support_foot not in (LEFT, RIGHT):
            raise ValueError(f"support_foot={support_foot!r}; allowed: 0 (left), 1 (right)")
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._feet = list(foot_bodies)
        self._support = support_foot
        self._lift = 1 - support_foot
        self._torso = torso_body
        self._k = len(points_F)
        self._sole_center_F = np.asarray(sole_center_F, float)
        self._centre, self._half = support_rectangle(points_F, support_shrink)
        self._threshold = float(contact_threshold_N)
        self._state_port = self.DeclareVectorInputPort("plant_state", plant.num_positions() + plant.num_velocities())
        self._forces_port = self.DeclareVectorInputPort("sole_forces", self._k * len(self._feet))
        self._features_port = self.DeclareVectorOutputPort("features", len(FEATURE_NAMES), self._calc)

    def get_state_input_port(self):
        return self._state_port

    def get_sole_forces_input_port(self):
        return self._forces_port

    def get_features_output_port(self):
        return self._features_port

    @property
    def support_foot(self) -> int:
        return self._support

    def _calc(self, context, output) -> None:
        plant, ctx = self._plant, self._ctx
        plant.SetPositionsAndVelocities(ctx, self._state_port.Eval(context))
        forces = np.asarray(self._forces_port.Eval(context))
        X_WS = plant.EvalBodyPoseInWorld(ctx, self._feet[self._support])
        X_WL = plant.EvalBodyPoseInWorld(ctx, self._feet[self._lift])
        p_WCom = plant.CalcCenterOfMassPositionInWorld(ctx)
        # CoM projected on the ground, expressed in the support foot frame (flat foot: its xy plane).
        p_FCom = X_WS.inverse() @ np.array([p_WCom[0], p_WCom[1], (X_WS @ self._sole_center_F)[2]])
        inside, dist = com_support_features(p_FCom[:2], self._centre, self._half)
        R_WT = plant.EvalBodyPoseInWorld(ctx, self._torso).rotation().matrix()
        f = np.zeros(len(FEATURE_NAMES))
        f[FEATURE["lift_foot_height"]] = (X_WL @ self._sole_center_F)[2]
        f[FEATURE["support_foot_height"]] = (X_WS @ self._sole_center_F)[2]
        s, l = self._support * self._k, self._lift * self._k
        f[FEATURE["support_contacts"]] = float(np.sum(forces[s:s + self._k] > self._threshold))
        f[FEATURE["lift_contacts"]] = float(np.sum(forces[l:l + self._k] > self._threshold))
        f[FEATURE["com_in_support"]] = inside
        f[FEATURE["com_distance"]] = dist
        f[FEATURE["torso_cos_tilt"]] = R_WT[2, 2]
        output.SetFromVector(f)
