"""leglab.training."""
