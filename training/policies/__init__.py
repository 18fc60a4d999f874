"""leglab.training.policies: custom SB3 policies (hybrid Gaussian-Bernoulli) and the shipped trained ones."""

import os

SHIPPED_DIR = os.path.dirname(os.path.abspath(__file__))
"""Folder of the shipped trained policies, one sub-folder per task."""


def shipped_policy_dir(task: str) -> str:
    """Folder of a task's shipped policies (e.g. "cartpole")."""
    return os.path.join(SHIPPED_DIR, task)
