"""leglab.systems.policies."""
