"""leglab.systems.biped3."""
