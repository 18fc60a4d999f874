"""`StandController`: a model-based stationary "policy" for when no trained stationary policy is configured: it
rights the robot from its side and then holds the nominal standing pose under the plant's PD.

With g_B = R_WB^T [0, 0, -1] (the gravity direction in B, the IMU's projected gravity): while the tilt exceeds
``righting_tilt_deg`` the legs take a righting pose (all four hips abducted toward the side that is down,
g_B[1] < 0: the right side, by ``righting_hip_rad``, thighs and calves at ``righting_thigh_rad`` /
``righting_calf_rad``), which rolls the body over the downside legs; below it the targets are the nominal pose.
Upside down (g_B[2] > 0.5) the same righting pose is used, toward the side gravity leans to.

Frames: W world, B base.

Ports:
  input  plant_state    nq + nv
  output joint_targets  12       rad, JOINTS order
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.systems.quadruped.fall_detector import base_tilt
from leglab.systems.quadruped.observation import rotation_wb


@dataclass
class StandControllerConfig:
    """The scripted stationary controller."""

    righting_tilt_deg: float = 50.0
    """Righting pose above this tilt, deg."""
    righting_hip_rad: float = 1.0
    """Hip abduction of the righting pose toward the downside, rad (limit 1.047)."""
    righting_thigh_rad: float = 0.3
    """Thigh angle of the righting pose, rad."""
    righting_calf_rad: float = -1.0
    """Calf angle of the righting pose, rad."""

    def validate(self, check) -> None:
        check.range("righting_tilt_deg", 0.0, 180.0)
        check.range("righting_hip_rad", -1.05, 1.05)
        check.range("righting_thigh_rad", -1.5, 3.4)
        check.range("righting_calf_rad", -2.7, -0.84)


class StandController(LeafSystem):
    """Righting then nominal stance (see the module docstring)."""

    def __init__(self, config: StandControllerConfig | None = None, *, nq: int, nv: int, q_nominal):
        super().__init__()
        self.config = config or StandControllerConfig()
        self.nq = int(nq)
        self.q_nominal = np.asarray(q_nominal, float)
        self._state = self.DeclareVectorInputPort("plant_state", self.nq + int(nv))
        self._targets = self.DeclareVectorOutputPort("joint_targets", 12, self._calc)

    def get_plant_state_input_port(self):
        return self._state

    def get_joint_targets_output_port(self):
        return self._targets

    def targets(self, quaternion_wxyz) -> np.ndarray:
        c = self.config
        if base_tilt(quaternion_wxyz) < np.deg2rad(c.righting_tilt_deg):
            return self.q_nominal.copy()
        g_B = rotation_wb(np.asarray(quaternion_wxyz, float)).T @ np.array([0.0, 0.0, -1.0])
        toward = -1.0 if g_B[1] < 0 else 1.0  # right side down: hips to -y
        return np.array([toward * c.righting_hip_rad, c.righting_thigh_rad, c.righting_calf_rad] * 4)

    def _calc(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.targets(self._state.Eval(context)[0:4]))
