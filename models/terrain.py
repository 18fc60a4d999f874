"""Ground for the plants: a (possibly sloped) plane with friction, unknown to the controllers; the height of the
terrain's top surface (the plane and upright boxes on it) at many points at once (``TerrainSurface``).

The ground is a Drake ``HalfSpace`` (collision) plus a large thin box (visual) on a massless body
``{name}`` welded to a ``FixedOffsetFrame`` ``{name}_frame`` of the world. The frame's pose is a
Context parameter, so one built diagram can be re-tilted per episode (``set_ground_pose``; contact and
visuals follow) without rebuilding. Its frame G has the pose

    X_WG = RigidTransform(RollPitchYaw(slope_x_rad, slope_y_rad, 0), [0, 0, height_m])

i.e. R_WG = R_z(0) R_y(slope_y_rad) R_x(slope_x_rad): the ground is first rotated about the world
x axis by ``slope_x_rad``, then about the world y axis by ``slope_y_rad``; its surface is the
plane z_G = 0 through [0, 0, height_m] with normal n = R_WG e_z. Signs (right-hand rule):
a positive ``slope_x_rad`` makes the ground rise along +y; a positive ``slope_y_rad`` makes it
fall along +x (downhill is the horizontal part of n). Model-based controllers keep assuming a
level ground with world z up: the slope is a disturbance (the IS-MPC report uses 3 deg and 1 deg).

Frames: W world, G ground (z_G is the surface normal).

Usage::

    from leglab.models.terrain import TerrainConfig, add_terrain, add_ground, ground_height
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.002)
    X_WG = add_ground(plant, slope_x_rad=np.deg2rad(1.0), slope_y_rad=np.deg2rad(3.0), friction=0.8)
    # or, from a run config field `terrain: TerrainConfig`:
    X_WG = add_terrain(plant, config.terrain)
    z = ground_height(0.5, 0.0, slope_x_rad=..., slope_y_rad=...)   # for placing a robot
    set_ground_pose(plant, plant_context, slope_x_rad=0.05)          # re-tilt one context
    X_WG = ground_pose_in_context(plant, plant_context)
    surface = TerrainSurface(boxes)                                  # TerrainBox-like boxes
    h = surface.heights(xy_W, X_WG)                                  # (N,) world z of the top surface, m
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from pydrake.geometry import Box, HalfSpace
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import CoulombFriction
from pydrake.multibody.tree import FixedOffsetFrame, SpatialInertia, default_model_instance

from leglab.errors import UsageError, check_range


class _NoDeformableHalfSpaceWarning(logging.Filter):
    """Drops SceneGraph's warning that a HalfSpace on a moving body cannot touch deformable bodies (printed
    at every context creation; leglab has no deformables and rigid contact is unaffected)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "half spaces are not currently supported for deformable contact" not in record.getMessage()


logging.getLogger("drake").addFilter(_NoDeformableHalfSpaceWarning())

GROUND_COLLISIONS = ("halfspace", "box")
"""Collision shapes of `add_ground`."""
GROUND_BOX_SIZE_M = 400.0
"""Side of the ``box`` ground's slab, m (a robot within 200 m of the origin stays on it)."""
GROUND_BOX_THICKNESS_M = 2.0
"""Thickness of the ``box`` ground's slab, m."""

#: slopes beyond this (rad) are rejected: the ground would be closer to a wall than a floor
MAX_SLOPE_RAD = np.deg2rad(60.0)


@dataclass
class TerrainConfig:
    """Ground plane."""

    slope_x_rad: float = 0.0
    """Rotation of the ground about the world x axis, in radians (> 0: rises along +y)."""
    slope_y_rad: float = 0.0
    """Rotation of the ground about the world y axis, in radians (> 0: falls along +x)."""
    friction: float = 1.0
    """Coulomb friction coefficient (static and dynamic), dimensionless, >= 0."""
    height_m: float = 0.0
    """Height of the surface at the world origin, in metres."""


def ground_pose(*, slope_x_rad: float = 0.0, slope_y_rad: float = 0.0, height_m: float = 0.0) -> RigidTransform:
    """X_WG of the ground frame (surface z_G = 0)."""
    return RigidTransform(RollPitchYaw(slope_x_rad, slope_y_rad, 0.0), [0.0, 0.0, height_m])


def ground_normal(*, slope_x_rad: float = 0.0, slope_y_rad: float = 0.0) -> np.ndarray:
    """Unit surface normal n_W (pointing up, out of the ground)."""
    return ground_pose(slope_x_rad=slope_x_rad, slope_y_rad=slope_y_rad).rotation().matrix()[:, 2].copy()


def ground_height(
    x: float, y: float, *, slope_x_rad: float = 0.0, slope_y_rad: float = 0.0, height_m: float = 0.0
) -> float:
    """World z (m) of the ground surface above the world point (x, y)."""
    X_WG = ground_pose(slope_x_rad=slope_x_rad, slope_y_rad=slope_y_rad, height_m=height_m)
    return float(plane_heights(np.array([[x, y]], float), X_WG)[0])


def plane_heights(xy_W: np.ndarray, X_WG: RigidTransform) -> np.ndarray:
    """World z (m) of the plane z_G = 0 of the frame G (pose X_WG, not vertical) above each world point (x, y):
    the rows of ``xy_W`` (N x 2, m). Returns (N,)."""
    R, p = X_WG.rotation().matrix(), X_WG.translation()
    n = R[:, 2]
    return p[2] - ((xy_W[:, 0] - p[0]) * n[0] + (xy_W[:, 1] - p[1]) * n[1]) / n[2]


class TerrainSurface:
    """World z of a terrain's top surface: the ground plane (pose X_WG, which may change per context) and upright
    boxes welded to the world (yaw only, like ``leglab.models.go2.TerrainBox``: ``center_m``, ``size_m``,
    ``yaw_rad`` in W), the highest of them where they overlap; a box's top is flat at center z + size z / 2.

    Vectorized: a query tests only the boxes whose bounding rectangle in W meets that of its points (found through
    the boxes sorted by centre x), so a grid around the robot costs about the same among the ~800 obstacle boxes
    as among a few stair steps (tens of microseconds)."""

    def __init__(self, boxes: Sequence = ()):
        rows = np.array([[b.center_m[0], b.center_m[1], b.center_m[2] + 0.5 * b.size_m[2], 0.5 * b.size_m[0],
                          0.5 * b.size_m[1], b.yaw_rad] for b in boxes], float).reshape(-1, 6)
        rows = rows[np.argsort(rows[:, 0], kind="stable")]
        # sorted by centre x: centres (M, 2) and tops (M,) in W, m
        self.center_xy, self.top_z = rows[:, 0:2], rows[:, 2]
        half, c, s = rows[:, 3:5], np.cos(rows[:, 5]), np.sin(rows[:, 5])
        # box coordinates in units of the half sides, u = D_b R_b^T (p_W - c_b) (|u| <= 1 over the box):
        # rows [c, s] / half_x and [-s, c] / half_y of D_b R_b^T (M, 2, 2), and D_b R_b^T c_b (M, 2)
        self._to_box = np.stack([np.column_stack([c, s]) / half[:, :1], np.column_stack([-s, c]) / half[:, 1:]],
                                axis=1)
        self._box_offset = np.einsum("bij,bj->bi", self._to_box, self.center_xy)
        # half sides of each box's bounding rectangle in W (M, 2), m
        self._extent = np.column_stack([np.abs(c) * half[:, 0] + np.abs(s) * half[:, 1],
                                        np.abs(s) * half[:, 0] + np.abs(c) * half[:, 1]])
        self._reach_x = float(self._extent[:, 0].max()) if len(rows) else 0.0

    def heights(self, xy_W: np.ndarray, X_WG: RigidTransform) -> np.ndarray:
        """World z (m) of the top surface above each row (x, y) of ``xy_W`` (N x 2, m in W), with the ground plane
        at X_WG (``ground_pose_in_context``); a point on a box's edge counts as over it. Returns (N,)."""
        xy = np.asarray(xy_W, float).reshape(-1, 2)
        z = plane_heights(xy, X_WG)
        if len(self.top_z) == 0:
            return z
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        i0, i1 = np.searchsorted(self.center_xy[:, 0], (lo[0] - self._reach_x, hi[0] + self._reach_x))
        meets = np.abs(self.center_xy[i0:i1] - 0.5 * (lo + hi)) <= self._extent[i0:i1] + 0.5 * (hi - lo)
        near = i0 + np.flatnonzero(meets[:, 0] & meets[:, 1])
        if len(near) == 0:
            return z
        u = np.abs(xy @ self._to_box[near].reshape(-1, 2).T - self._box_offset[near].ravel())  # (N, 2 k)
        over = np.maximum(u[:, 0::2], u[:, 1::2]) <= 1.0
        return np.maximum(z, np.where(over, self.top_z[near], -np.inf).max(axis=1))


def add_ground(
    plant,
    *,
    slope_x_rad: float = 0.0,
    slope_y_rad: float = 0.0,
    friction: float = 1.0,
    height_m: float = 0.0,
    name: str = "ground",
    visual_size_m: float = 30.0,
    visual_color=(0.55, 0.55, 0.5, 1.0),
    collision: str = "halfspace",
) -> RigidTransform:
    """Registers the ground on the world body of `plant` (before Finalize); returns X_WG.

    :param plant: a MultibodyPlant registered with a SceneGraph.
    :param slope_x_rad: rotation about world x, radians (|.| <= 60 deg).
    :param slope_y_rad: rotation about world y, radians (|.| <= 60 deg).
    :param friction: Coulomb coefficient (static = dynamic), >= 0.
    :param height_m: surface height at the world origin, m.
    :param name: geometry name prefix (collision "{name}", visual "{name}_visual").
    :param visual_size_m: side of the square visual slab, m (the collision plane is infinite).
    :param collision: ``halfspace`` (infinite), or ``box``: a GROUND_BOX_SIZE_M square slab GROUND_BOX_THICKNESS_M
        thick with its top face on the surface, for a ground that is re-tilted while it runs. The body of either is
        dynamic geometry for SceneGraph (its frame pose is a parameter), and a HalfSpace there, whose bounding box
        is infinite, made Drake 1.58's broad phase segfault (in ProximityEngine::UpdateWorldPoses) after some tens
        of re-tilted Go2 episodes.
    """
    _check_slopes(slope_x_rad, slope_y_rad)
    check_range("friction", friction, 0.0)
    if collision not in GROUND_COLLISIONS:
        raise UsageError(f"add_ground: collision {collision!r}; allowed: {', '.join(GROUND_COLLISIONS)}")
    if plant.is_finalized():
        raise UsageError("add_ground: the plant is already finalized; add the ground before plant.Finalize()")
    if not plant.geometry_source_is_registered():
        raise UsageError("add_ground: the plant has no SceneGraph (use AddMultibodyPlantSceneGraph)")
    X_WG = ground_pose(slope_x_rad=slope_x_rad, slope_y_rad=slope_y_rad, height_m=height_m)
    frame = plant.AddFrame(FixedOffsetFrame(f"{name}_frame", plant.world_frame(), X_WG))
    body = plant.AddRigidBody(name, default_model_instance(), SpatialInertia.Zero())
    plant.WeldFrames(frame, body.body_frame())
    shape, X_GC = HalfSpace(), RigidTransform()
    if collision == "box":
        shape = Box(GROUND_BOX_SIZE_M, GROUND_BOX_SIZE_M, GROUND_BOX_THICKNESS_M)
        X_GC = RigidTransform([0.0, 0.0, -GROUND_BOX_THICKNESS_M / 2])
    plant.RegisterCollisionGeometry(body, X_GC, shape, name, CoulombFriction(friction, friction))
    thickness = 0.02
    X_GV = RigidTransform([0.0, 0.0, -thickness / 2])
    plant.RegisterVisualGeometry(
        body, X_GV, Box(visual_size_m, visual_size_m, thickness), f"{name}_visual",
        np.asarray(visual_color, dtype=float),
    )
    return X_WG


def set_ground_pose(
    plant, plant_context, *, slope_x_rad: float = 0.0, slope_y_rad: float = 0.0, height_m: float = 0.0,
    name: str = "ground",
) -> RigidTransform:
    """Tilts the ground of ``add_ground(plant, name=name)`` in ``plant_context`` only; returns the new X_WG.

    The slopes are as in ``add_ground`` (radians, |.| <= 60 deg); other contexts keep their pose.
    """
    _check_slopes(slope_x_rad, slope_y_rad)
    X_WG = ground_pose(slope_x_rad=slope_x_rad, slope_y_rad=slope_y_rad, height_m=height_m)
    _ground_frame(plant, name).SetPoseInParentFrame(plant_context, X_WG)
    return X_WG


def ground_pose_in_context(plant, plant_context, *, name: str = "ground") -> RigidTransform:
    """X_WG of the ground ``name`` in ``plant_context``."""
    return _ground_frame(plant, name).GetPoseInParentFrame(plant_context)


def _check_slopes(slope_x_rad: float, slope_y_rad: float) -> None:
    limit = float(MAX_SLOPE_RAD)
    check_range("slope_x_rad", slope_x_rad, -limit, limit)
    check_range("slope_y_rad", slope_y_rad, -limit, limit)


def _ground_frame(plant, name: str):
    if not plant.HasFrameNamed(f"{name}_frame"):
        raise UsageError(f"no ground {name!r} in this plant (add_ground(plant, name={name!r}) registers one)")
    return plant.GetFrameByName(f"{name}_frame")


def add_terrain(plant, config: TerrainConfig, *, name: str = "ground") -> RigidTransform:
    """add_ground from a TerrainConfig; returns X_WG."""
    return add_ground(
        plant,
        slope_x_rad=config.slope_x_rad,
        slope_y_rad=config.slope_y_rad,
        friction=config.friction,
        height_m=config.height_m,
        name=name,
    )
