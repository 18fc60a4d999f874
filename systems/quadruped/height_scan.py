"""`HeightScan`: the terrain heights on a grid around the base, a privileged critic input (legged_gym's
``measure_heights``), computed from the terrain description (``leglab.models.terrain.TerrainSurface``).

Grid: the points (x_i, y_j) of the base's heading frame H (origin at the base origin, z_H = z_W, x_H the horizontal
direction of x_B: yaw = atan2(R_WB[1, 0], R_WB[0, 0])), x_i from x_range_m[0] up to x_range_m[1] in steps of
spacing_m, y_j likewise; x-major (entry i n_y + j). The default, 0.1 m over x in [-0.5, 0.5] and y in [-0.3, 0.3],
is 11 x 7 = 77 points, enough to reach one stair tread or obstacle cell (0.3 m) ahead of and beside the feet
(legged_gym: 17 x 11 points, 0.1 m over [-0.8, 0.8] x [-0.5, 0.5]).

Each entry (legged_gym's encoding, dimensionless): clip(z_WB - offset_m - h(p_W), -1, 1) * scale, z_WB the base
origin's height in W (m), h(p_W) the world z of the terrain's top surface at the point's world xy (m). A standing
Go2 (z_WB = 0.32 m) on flat ground at z = 0 reads (0.32 - 0.3) * 5 = 0.1 everywhere.

The output has direct feedthrough from the body poses, so it is computed once per observation (50 Hz): 20 to 60 us
(flat to the ~700 boxes of the obstacles terrain, the surface query 6 to 45 us of it) on a busy 2-core machine.

Ports:
  input  body_poses  abstract list of RigidTransform (the plant's body_poses: the base and the ground plane's body)
  output heights     N
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.config import Check
from leglab.models.terrain import TerrainSurface

MAX_POINTS = 4096
"""Largest grid a config may ask for."""


def _axis(bounds: list[float], spacing: float) -> np.ndarray:
    n = int(np.floor((bounds[1] - bounds[0]) / spacing + 1e-9)) + 1
    return bounds[0] + spacing * np.arange(n)


@dataclass
class HeightScanConfig:
    """Terrain heights around the base in the critic's observation (see ``leglab.systems.quadruped.height_scan``)."""

    enabled: bool = False
    """Append the heights to the privileged part of the observation (off: the observation of the shipped
    policies)."""
    spacing_m: float = 0.1
    """Distance between neighbouring points along x_H and y_H, m."""
    x_range_m: list[float] = field(default_factory=lambda: [-0.5, 0.5])
    """First and last point along x_H (forward), m."""
    y_range_m: list[float] = field(default_factory=lambda: [-0.3, 0.3])
    """First and last point along y_H (left), m."""
    offset_m: float = 0.3
    """Nominal height of the base above the terrain subtracted before clipping, m (about the Go2's standing base
    height, 0.32 m; legged_gym: 0.5)."""
    scale: float = 5.0
    """Factor after clipping, 1/m (legged_gym's height_measurements scale)."""

    def validate(self, check: Check) -> None:
        check.range("spacing_m", 0.01, 2.0)
        check.interval("x_range_m", -5.0, 5.0)
        check.interval("y_range_m", -5.0, 5.0)
        check.range("offset_m", -2.0, 2.0)
        check.range("scale", 1e-3, 100.0)
        if len(self.points_H()) > MAX_POINTS:
            check.fail("spacing_m", f"gives {len(self.points_H())} points over x_range_m and y_range_m; at most "
                                    f"{MAX_POINTS}")

    def points_H(self) -> np.ndarray:
        """The grid points in H, (N, 2) m, x-major."""
        x, y = np.meshgrid(_axis(self.x_range_m, self.spacing_m), _axis(self.y_range_m, self.spacing_m),
                           indexing="ij")
        return np.column_stack([x.ravel(), y.ravel()])


class HeightScan(LeafSystem):
    """Encoded terrain heights at the grid points around the base (see the module docstring)."""

    def __init__(self, config: HeightScanConfig, surface: TerrainSurface, *, base_body: int, ground_body: int,
                 poses_model: AbstractValue):
        """``base_body`` / ``ground_body``: body indices of the floating base and of the ground plane's body (its pose
        is X_WG); ``poses_model``: the plant's body_poses port's model value (``port.Allocate()``)."""
        super().__init__()
        self.config = config
        self.surface = surface
        self.points_H = config.points_H()
        self.base_body, self.ground_body = int(base_body), int(ground_body)
        self._poses = self.DeclareAbstractInputPort("body_poses", poses_model)
        self._heights = self.DeclareVectorOutputPort("heights", len(self.points_H), self._calc)

    @property
    def size(self) -> int:
        return len(self.points_H)

    def get_body_poses_input_port(self):
        return self._poses

    def get_heights_output_port(self):
        return self._heights

    def points_W(self, X_WB) -> np.ndarray:
        """The grid points' world xy for the base pose X_WB, (N, 2) m."""
        R = X_WB.rotation().matrix()
        yaw = math.atan2(R[1, 0], R[0, 0])  # 0 when x_B is vertical
        c, s = math.cos(yaw), math.sin(yaw)
        return self.points_H @ np.array([[c, s], [-s, c]]) + X_WB.translation()[:2]

    def terrain_heights(self, poses) -> np.ndarray:
        """World z of the terrain under each grid point, (N,) m, from the plant's body poses."""
        return self.surface.heights(self.points_W(poses[self.base_body]), poses[self.ground_body])

    def _calc(self, context, output: BasicVector) -> None:
        poses = self._poses.Eval(context)
        z = poses[self.base_body].translation()[2]
        c = self.config
        output.SetFromVector(np.clip(z - c.offset_m - self.terrain_heights(poses), -1.0, 1.0) * c.scale)
