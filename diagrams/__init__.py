"""leglab.diagrams."""
