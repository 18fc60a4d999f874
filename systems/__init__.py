"""leglab.systems."""
