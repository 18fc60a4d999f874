"""leglab.systems.planners."""
