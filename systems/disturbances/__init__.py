"""leglab.systems.disturbances: external forces, sensor noise and latency fed into a plant's diagram.

- ExternalForceSource (external_force_source): seeded random pushes, the IS-MPC report protocol.
- ScheduledPushSource, Push (scheduled_push): pushes at exact times, the schedule a Context parameter (every push in leglab).
- SpatialForceConcatenator (concatenator): several force lists -> one plant port.
- SensorNoise (sensor_noise): held Gaussian measurement noise.
- make_delay, set_delay_initial_value (latency): k-period delay (Drake's DiscreteTimeDelay).
"""

from leglab.systems.disturbances.concatenator import SpatialForceConcatenator
from leglab.systems.disturbances.external_force_source import ExternalForceConfig, ExternalForceSource
from leglab.systems.disturbances.latency import make_delay, set_delay_initial_value
from leglab.systems.disturbances.scheduled_push import Push, ScheduledPushSource
from leglab.systems.disturbances.sensor_noise import SensorNoise

__all__ = [
    "ExternalForceConfig",
    "ExternalForceSource",
    "Push",
    "ScheduledPushSource",
    "SensorNoise",
    "SpatialForceConcatenator",
    "make_delay",
    "set_delay_initial_value",
]
