"""leglab.systems.plants: reduced-order plants that stand in for a robot's MultibodyPlant (e.g. the LIP)."""
