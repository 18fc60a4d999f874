"""Reward LeafSystems of the tasks (an output port ``reward``)."""
