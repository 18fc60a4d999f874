"""The one-leg task's normalized observation (the RoboCup one-leg thesis's formula 3.2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import LeafSystem

from leglab.models.g1 import SOLE_POINTS_F
from leglab.systems.controllers.one_leg_balance import PHASE_HOLD


@dataclass
class OneLegObservationConfig:
    """Ranges that map each observation to [-1, 1] (the thesis's formula 3.2; values outside are clipped)."""

    gyro_range_rad_s: float = 8.7
    """Angular velocity of +-1 [rad/s] (the Nao's gyro range, +-500 deg/s)."""
    accel_range_m_s2: float = 19.62
    """Specific force of +-1 [m/s^2] (the Nao's accelerometer range, +-2 g)."""
    velocity_range_fraction: float = 0.1
    """Joint velocity of +-1 as a fraction of each joint's maximum velocity (the command cap)."""
    force_range_N: float = 330.0
    """Sole sensor force of +1 (0 N maps to -1) [N] (about the robot's weight)."""

    def validate(self, check) -> None:
        for name in ("gyro_range_rad_s", "accel_range_m_s2", "velocity_range_fraction", "force_range_N"):
            check.range(name, 1e-6, 1e6)


def normalize(value: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The thesis's formula 3.2, 2 (value - low) / (high - low) - 1, clipped to [-1, 1]."""
    return np.clip(2.0 * (np.asarray(value, float) - low) / (high - low) - 1.0, -1.0, 1.0)


class OneLegObservation(LeafSystem):
    """Normalized observation: [gyro (3), accelerometer (3), action-joint angles, action-joint velocities,
    sole forces (8)], each in [-1, 1].

    Ports:
      input  ``angular_velocity``  3       gyroscope reading, w_WI_I [rad/s].
      input  ``specific_force``    3       accelerometer reading, in I [m/s^2] (+g when at rest).
      input  ``plant_state``       nq+nv   plant positions then velocities.
      input  ``sole_forces``       8       sole sensor forces [N].
      input  ``phase``             1       the QP schedule's phase (only ``with_phase``: the residual env).
      output ``observation``       14 + 2 n_a (+ 1 with the phase).
    """

    def __init__(self, plant: MultibodyPlant, q_index, v_index, q_low, q_high, v_range,
                 config: OneLegObservationConfig, *, with_phase: bool = False):
        super().__init__()
        self._iq = np.asarray(q_index, int)
        self._iv = np.asarray(v_index, int)
        self._q_lo, self._q_hi = np.asarray(q_low, float), np.asarray(q_high, float)
        self._v_range = np.asarray(v_range, float)
        self._c = config
        self._nq = plant.num_positions()
        self._gyro = self.DeclareVectorInputPort("angular_velocity", 3)
        self._accel = self.DeclareVectorInputPort("specific_force", 3)
        self._state = self.DeclareVectorInputPort("plant_state", plant.num_positions() + plant.num_velocities())
        self._forces = self.DeclareVectorInputPort("sole_forces", 2 * len(SOLE_POINTS_F))
        self._phase = self.DeclareVectorInputPort("phase", 1) if with_phase else None
        self._size = 6 + 2 * len(self._iq) + 2 * len(SOLE_POINTS_F) + int(with_phase)
        self.DeclareVectorOutputPort("observation", self._size, self._calc)

    @property
    def size(self) -> int:
        return self._size

    def _calc(self, context, output) -> None:
        c = self._c
        x = self._state.Eval(context)
        q, v = x[:self._nq], x[self._nq:]
        g, a = c.gyro_range_rad_s, c.accel_range_m_s2
        parts = [
            np.clip(self._gyro.Eval(context) / g, -1.0, 1.0),
            np.clip(self._accel.Eval(context) / a, -1.0, 1.0),
            normalize(q[self._iq], self._q_lo, self._q_hi),
            normalize(v[self._iv], -self._v_range, self._v_range),
            normalize(self._forces.Eval(context), 0.0, c.force_range_N),
        ]
        if self._phase is not None:  # the QP schedule's phase 0..4 (residual env)
            parts.append(normalize(self._phase.Eval(context), 0.0, float(PHASE_HOLD)))
        output.SetFromVector(np.concatenate(parts))
