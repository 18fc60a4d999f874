"""SensorNoiseConfig: Gaussian noise of each sensor of a legged robot's sensor suite.

Mock and Muknahallipatna 2023 add "Gaussian noise to each sensor" without giving values; the defaults are
ours, of the order of hobby-servo encoders, a consumer MEMS IMU and a force-sensing resistor.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class SensorNoiseConfig:
    """Standard deviation of the zero-mean Gaussian noise of each sensor (0 = exact)."""

    body_position_m: float = 0.005
    """Body position p_WB [m]."""
    body_quaternion: float = 0.005
    """Each quaternion component [-]."""
    actuator_position_rad: float = 0.005
    """Actuator (joint) angle [rad]."""
    actuator_velocity_rad_per_s: float = 0.05
    """Actuator (joint) rate [rad/s]."""
    actuator_load_Nm: float = 0.05
    """Actuator load: the net actuation torque, PD included [N m]."""
    foot_force_N: float = 0.1
    """Foot contact normal force [N]."""
    accelerometer_m_per_s2: float = 0.1
    """Each accelerometer axis [m/s^2]."""
    gyroscope_rad_per_s: float = 0.01
    """Each gyroscope axis [rad/s]."""

    def validate(self, check) -> None:
        for name in ("body_position_m", "body_quaternion", "actuator_position_rad", "actuator_velocity_rad_per_s",
                     "actuator_load_Nm", "foot_force_N", "accelerometer_m_per_s2", "gyroscope_rad_per_s"):
            check.range(name, 0.0, None)
