"""leglab.training.tasks."""
