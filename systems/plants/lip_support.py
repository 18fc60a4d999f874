"""Support geometry of a `FootstepPlan` for reduced-order walking models: feet poses, the support polygon, and the
nearest point of a convex polygon.

Timeline (see `leglab.systems.planners.footstep_plan`): at time t in step s,
  * initial double support (s = 0): both soles down on F_0 and F_1;
  * single support of step s: the support sole on F_s; the swing sole moves F_{s-1} -> F_{s+1};
  * double support after step s (and the final one): soles on F_s and F_{s+1}.
The support polygon is the sole box of F_s in single support and the convex hull of both sole boxes in double
support.

Frames: W world (z up); footsteps and feet poses are sole frames S, [x, y, z, yaw] in W (m, rad). Polygons are
(n, 2) arrays of ground-plane vertices, counter-clockwise, m.
"""

from __future__ import annotations

import math

import numpy as np

from leglab.systems.planners.footstep_plan import DOUBLE_SUPPORT, FootstepPlan, wrap_angle

_BOX = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])  # counter-clockwise


def sole_box(pose: np.ndarray, half_length: float, half_width: float) -> np.ndarray:
    """(4, 2) counter-clockwise corners of the sole rectangle of pose [x, y, (z,) yaw] (m, rad)."""
    c, s = math.cos(pose[-1]), math.sin(pose[-1])
    local = _BOX * (half_length, half_width)
    return np.column_stack([pose[0] + c * local[:, 0] - s * local[:, 1], pose[1] + s * local[:, 0] + c * local[:, 1]])


def convex_hull(points: np.ndarray) -> np.ndarray:
    """(n, 2) counter-clockwise convex hull of (m, 2) points (Andrew's monotone chain; collinear points dropped)."""
    pts = sorted(map(tuple, np.asarray(points, float)))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def nearest_in_polygon(p: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """The point of the convex polygon ((n, 2), counter-clockwise) nearest to p (2,): p itself when inside."""
    px, py = float(p[0]), float(p[1])
    verts = polygon.tolist()
    n = len(verts)
    edges = [(verts[i][0], verts[i][1], verts[(i + 1) % n][0] - verts[i][0], verts[(i + 1) % n][1] - verts[i][1])
             for i in range(n)]
    if all(ex * (py - ay) - ey * (px - ax) >= 0.0 for ax, ay, ex, ey in edges):
        return np.array([px, py])
    best, best_d2 = (px, py), math.inf
    for ax, ay, ex, ey in edges:
        L2 = ex * ex + ey * ey
        u = 0.0 if L2 <= 0.0 else min(max(((px - ax) * ex + (py - ay) * ey) / L2, 0.0), 1.0)
        qx, qy = ax + u * ex, ay + u * ey
        d2 = (px - qx) ** 2 + (py - qy) ** 2
        if d2 < best_d2:
            best, best_d2 = (qx, qy), d2
    return np.array(best)


def support_soles(plan: FootstepPlan, t: float) -> tuple[int, ...]:
    """Indices of the footsteps the soles stand on at time t (s): (F_s,) in single support, two in double."""
    info = plan.phase_at(t)
    s = info.step_index
    if s == 0:
        return (0, 1)
    if info.phase == DOUBLE_SUPPORT:
        return (s, min(s + 1, plan.num_footsteps - 1))
    return (s,)


def support_polygon(plan: FootstepPlan, t: float, half_length: float, half_width: float) -> np.ndarray:
    """(n, 2) counter-clockwise support polygon at time t (s): the support sole box in single support, the convex
    hull of both sole boxes in double support."""
    idx = support_soles(plan, t)
    F = plan.footsteps
    if len(idx) == 1:
        return sole_box(F[idx[0]], half_length, half_width)
    return convex_hull(np.vstack([sole_box(F[i], half_length, half_width) for i in idx]))


class SupportPolygons:
    """`support_polygon` with a memo of the polygons by the poses of the soles they are built from (a pure function
    of those values, so the memo does not depend on which plan object or context asks); bounded size."""

    def __init__(self, half_length: float, half_width: float, size: int = 64):
        self.half_length, self.half_width, self._size = float(half_length), float(half_width), int(size)
        self._memo: dict = {}

    def __call__(self, plan: FootstepPlan, t: float) -> np.ndarray:
        idx = support_soles(plan, t)
        F = plan.footsteps
        key = tuple(F[i, j] for i in idx for j in (0, 1, 3))
        poly = self._memo.get(key)
        if poly is None:
            if len(idx) == 1:
                poly = sole_box(F[idx[0]], self.half_length, self.half_width)
            else:
                poly = convex_hull(np.vstack([sole_box(F[i], self.half_length, self.half_width) for i in idx]))
            if len(self._memo) >= self._size:
                self._memo.clear()
            self._memo[key] = poly
        return poly


def feet_poses(plan: FootstepPlan, t: float, step_height: float = 0.0) -> np.ndarray:
    """(2, 4) [x, y, z, yaw] of the left (row 0) and right (row 1) sole in W at time t (s), on the plan's z = 0
    (add the ground height outside): landed feet on their footsteps; in single support the swing sole moves
    linearly from F_{s-1} to F_{s+1}, yaw the short way round, lifted by ``step_height`` sin(pi tau / T_ss) (m)."""
    info = plan.phase_at(t)
    F, feet = plan.footsteps, plan.feet
    s = info.step_index
    out = np.zeros((2, 4))
    if s == 0:
        out[int(feet[0])], out[int(feet[1])] = F[0], F[1]
        return out
    out[int(feet[s])] = F[s]
    if info.phase == DOUBLE_SUPPORT:
        j = min(s + 1, plan.num_footsteps - 1)
        out[int(feet[j])] = F[j]
        return out
    a, b = F[s - 1], F[min(s + 1, plan.num_footsteps - 1)]
    u = min(max(info.time_in_phase / plan.ss_duration, 0.0), 1.0) if plan.ss_duration > 0 else 1.0
    swing = a + u * (b - a)
    swing[3] = a[3] + u * float(wrap_angle(b[3] - a[3]))
    swing[2] += step_height * math.sin(math.pi * u)
    out[info.swing_foot] = swing
    return out
