"""leglab.systems.disturbances."""
