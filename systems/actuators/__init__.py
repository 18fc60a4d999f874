"""leglab.systems.actuators: actuator-side effects added to a plant (joint friction)."""
