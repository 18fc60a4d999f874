"""leglab.systems.controllers."""
