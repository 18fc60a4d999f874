"""leglab.examples."""
