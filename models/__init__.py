"""leglab.models."""
