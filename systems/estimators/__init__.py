"""leglab.systems.estimators."""
