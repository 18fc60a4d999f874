"""`StandController`: a model-based stationary "policy" for when no trained stationary policy is configured: it
rights the robot from its side or back, then holds the nominal standing pose under the plant's PD.

With g_B = R_WB^T [0, 0, -1] (the gravity direction in B, the IMU's projected gravity) and the tilt
arccos(-g_B[2]):

  targets = w q_righting + (1 - w) q_nominal, with the weight w (discrete state, every ``period_sec``) rising to 1
  while tilt > righting_tilt_deg and falling to 0 otherwise, each at 1 / ramp_sec per second: the side pose leaves
  the robot on its feet with the body rolled (hips splayed), and unsplaying them slowly levels it. q_righting:
  on a side (|g_B[1]| >= g_B[2])           side pose: legs on the downside (the side g_B[1] points to) at
                                           ``down_leg``, the others at ``up_leg`` ([hip, thigh, calf], rad; the
                                           hip angle is positive toward the downside, mirrored per side)
  on the back (g_B[2] > |g_B[1]|)          back pose: the same with ``back_down_leg`` / ``back_up_leg``; the
                                           downside is the side g_B[1] leans to (left when level)

A hip angle q1 > 0 swings a Go2 foot toward +y of B for either side (leg_kinematics), so "toward the downside"
is q1 = -hip when the right side is down. The poses were found by a small random search in this simulation
(10 ms SAP, Kp 28, Kd 0.7) over dropped fallen poses; see the README's Go2 course section.

Frames: W world, B base.

Ports:
  input  plant_state    nq + nv
  output joint_targets  12       rad, JOINTS order
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.models.go2 import LEGS
from leglab.systems.quadruped.fall_detector import base_tilt
from leglab.systems.quadruped.observation import rotation_wb


@dataclass
class StandControllerConfig:
    """The scripted stationary controller (leg poses [hip, thigh, calf] in rad)."""

    righting_tilt_deg: float = 40.0
    """Side and back poses above this tilt, deg."""
    ramp_sec: float = 1.0
    """Time for the weight of the righting pose to go from 0 to 1 or back, s."""
    period_sec: float = 0.02
    """Update period of the weight, s."""
    down_leg: list[float] = field(default_factory=lambda: [-1.0, 0.0, -0.9])
    """Downside legs on a side."""
    up_leg: list[float] = field(default_factory=lambda: [-1.0, 0.0, -0.9])
    """Upside legs on a side."""
    back_down_leg: list[float] = field(default_factory=lambda: [1.0, 0.0, -1.0])
    """Downside legs on the back."""
    back_up_leg: list[float] = field(default_factory=lambda: [-1.0, 0.0, -1.0])
    """Upside legs on the back."""

    def validate(self, check) -> None:
        check.range("righting_tilt_deg", 0.0, 180.0)
        check.range("ramp_sec", 0.0, 60.0)
        check.range("period_sec", 0.001, 1.0)
        for name in ("down_leg", "up_leg", "back_down_leg", "back_up_leg"):
            check.range(name, -3.0, 4.5)
            if len(getattr(self, name)) != 3:
                check.fail(name, "needs [hip, thigh, calf]")


def righting_targets(g_B, config: StandControllerConfig) -> np.ndarray:
    """The side or back pose (12, rad) for the gravity direction g_B (unit, in B)."""
    back = g_B[2] > abs(g_B[1])
    down_sign = -1.0 if g_B[1] < 0 else 1.0  # +1: the left side (+y) is down
    if back:
        down, up = config.back_down_leg, config.back_up_leg
    else:
        down, up = config.down_leg, config.up_leg
    q = np.empty(12)
    for i, leg in enumerate(LEGS):
        is_down = (leg[1] == "L") == (down_sign > 0)
        hip, thigh, calf = down if is_down else up
        q[3 * i:3 * i + 3] = [down_sign * hip, thigh, calf]
    return q


class StandController(LeafSystem):
    """Righting then nominal stance (see the module docstring)."""

    def __init__(self, config: StandControllerConfig | None = None, *, nq: int, nv: int, q_nominal):
        super().__init__()
        self.config = config or StandControllerConfig()
        self.nq = int(nq)
        self.q_nominal = np.asarray(q_nominal, float)
        self._state = self.DeclareVectorInputPort("plant_state", self.nq + int(nv))
        self._weight = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(self.config.period_sec, 0.0, self._update)
        self._targets = self.DeclareVectorOutputPort("joint_targets", 12, self._calc)

    def get_plant_state_input_port(self):
        return self._state

    def get_joint_targets_output_port(self):
        return self._targets

    def targets(self, quaternion_wxyz, weight: float) -> np.ndarray:
        """Joint targets (12, rad) for the base orientation [w, x, y, z] and the righting weight."""
        if weight <= 0.0:
            return self.q_nominal.copy()
        g_B = rotation_wb(np.asarray(quaternion_wxyz, float)).T @ np.array([0.0, 0.0, -1.0])
        return weight * righting_targets(g_B, self.config) + (1.0 - weight) * self.q_nominal

    def _update(self, context, discrete_state) -> None:
        c = self.config
        w = context.get_discrete_state(self._weight).GetAtIndex(0)
        up = base_tilt(self._state.Eval(context)[0:4]) > np.deg2rad(c.righting_tilt_deg)
        step = c.period_sec / c.ramp_sec if c.ramp_sec > 0 else 1.0
        discrete_state.get_mutable_vector(self._weight).SetAtIndex(0, min(max(w + (step if up else -step), 0.0), 1.0))

    def _calc(self, context, output: BasicVector) -> None:
        w = context.get_discrete_state(self._weight).GetAtIndex(0)
        output.SetFromVector(self.targets(self._state.Eval(context)[0:4], w))
