"""`RangeScan`: a simulated planar range scan (a 2D lidar at the base), by ray casts against the course's obstacles.

Rays leave the base origin in the horizontal plane at the angles ``angles_rad`` from the base's heading (yaw);
each returns the distance to the nearest obstacle rectangle it hits, or ``max_range_m``. The obstacles are the
course boxes tall enough to block the robot (``leglab.models.course.obstacle_rectangles``: rows [cx, cy, half_x,
half_y, yaw]); casting analytically against them (a slab test per ray and rectangle, vectorized) costs tens of
microseconds, far less than a Drake depth camera rendered on the CPU.

Frames: W world; B base; the scan frame is B's heading (yaw only), angle 0 along x_B, positive to the left.

Ports:
  input  plant_state  nq + nv  (reads the base position and quaternion)
  output ranges       N        m, one per angle of ``angles_rad``
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


def base_pose_2d(x: np.ndarray, nq: int) -> tuple[float, float, float]:
    """(x, y, yaw) of the base (m, m, rad) from a plant state with q = [qw, qx, qy, qz, x, y, z, ...]."""
    w, qx, qy, qz = x[0:4]
    n2 = w * w + qx * qx + qy * qy + qz * qz  # the state's quaternion drifts from unit length (see rotation_wb)
    yaw = math.atan2(2.0 * (w * qz + qx * qy), n2 - 2.0 * (qy * qy + qz * qz))
    return float(x[4]), float(x[5]), yaw


def cast_rays(origin_xy, directions: np.ndarray, rectangles: np.ndarray, max_range: float) -> np.ndarray:
    """Distance along each unit direction (N x 2) from origin_xy to the first rectangle (M x 5) hit, capped."""
    n = len(directions)
    if len(rectangles) == 0:
        return np.full(n, max_range)
    c, s = np.cos(rectangles[:, 4]), np.sin(rectangles[:, 4])
    ox = origin_xy[0] - rectangles[:, 0]
    oy = origin_xy[1] - rectangles[:, 1]
    # origin and directions in each rectangle's frame: (M,) and (N, M)
    lx, ly = c * ox + s * oy, -s * ox + c * oy
    dx = directions[:, :1] * c + directions[:, 1:] * s
    dy = -directions[:, :1] * s + directions[:, 1:] * c
    with np.errstate(divide="ignore", invalid="ignore"):
        tx1, tx2 = (-rectangles[:, 2] - lx) / dx, (rectangles[:, 2] - lx) / dx
        ty1, ty2 = (-rectangles[:, 3] - ly) / dy, (rectangles[:, 3] - ly) / dy
    # a ray parallel to a slab: inside it the slab is (-inf, inf), outside it is empty (both bounds +inf)
    par_x, par_y = np.abs(dx) < 1e-12, np.abs(dy) < 1e-12
    in_x, in_y = np.abs(lx) <= rectangles[:, 2], np.abs(ly) <= rectangles[:, 3]
    tx1 = np.where(par_x, np.where(in_x, -np.inf, np.inf), tx1)
    tx2 = np.where(par_x, np.inf, tx2)
    ty1 = np.where(par_y, np.where(in_y, -np.inf, np.inf), ty1)
    ty2 = np.where(par_y, np.inf, ty2)
    t_near = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
    t_far = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
    hit = (t_far >= np.maximum(t_near, 0.0))
    t = np.where(hit, np.maximum(t_near, 0.0), np.inf)
    return np.minimum(t.min(axis=1), max_range)


class RangeScan(LeafSystem):
    """Planar ray casts from the base against obstacle rectangles (see the module docstring)."""

    def __init__(self, rectangles: np.ndarray, *, nq: int, nv: int, angles_rad, max_range_m: float = 2.0):
        super().__init__()
        self.rectangles = np.asarray(rectangles, float).reshape(-1, 5)
        self.angles_rad = np.asarray(angles_rad, float)
        self.max_range_m = float(max_range_m)
        self.nq = int(nq)
        self._state = self.DeclareVectorInputPort("plant_state", self.nq + int(nv))
        self._ranges = self.DeclareVectorOutputPort("ranges", len(self.angles_rad), self._calc)

    def get_plant_state_input_port(self):
        return self._state

    def get_ranges_output_port(self):
        return self._ranges

    def scan(self, x: float, y: float, yaw: float) -> np.ndarray:
        """Ranges (m) from the pose (x, y, yaw) in W."""
        a = self.angles_rad + yaw
        return cast_rays((x, y), np.stack([np.cos(a), np.sin(a)], axis=1), self.rectangles, self.max_range_m)

    def _calc(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.scan(*base_pose_2d(self._state.Eval(context), self.nq)))
