r"""leglab/HumanoidFootstepLip-v0: the footstep-displacement env of ``leglab.training.tasks.humanoid_footstep`` on
the reduced-order LIP walking diagram (``diagrams/humanoid_lip_walking.py``), for fast pretraining.

The same env class (``HumanoidFootstepEnv``), config, observation and action spaces, reward, curriculum and
termination reasons as leglab/HumanoidFootstep-v0, with ``model = "lip"``: the G1 and its inverse-dynamics QP are
replaced by a 3D linear inverted pendulum driven by IS-MPC's ZMP command (``systems/plants/lip_plant.py``), so a
policy trained here loads on the G1 env. What differs in the physics (forces on the CoM only, the slope as an
in-plane gravity component, the fall as the CoM leaving the support polygon) is in that diagram's docstring.
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym

from leglab.training.tasks.humanoid_footstep import HumanoidFootstepEnvConfig
from leglab.training.tasks.humanoid_footstep import make_env as make_footstep_env

ENV_ID = "leglab/HumanoidFootstepLip-v0"


def make_env(config: HumanoidFootstepEnvConfig | None = None, *, meshcat=None, **overrides) -> gym.Env:
    """``leglab.training.tasks.humanoid_footstep.make_env`` with ``model = "lip"`` (``overrides`` replace
    HumanoidFootstepEnvConfig fields by name; a ``model`` override is not allowed)."""
    if "model" in overrides:
        raise TypeError("make_env: this env is the LIP model; use leglab/HumanoidFootstep-v0 with model=... instead")
    config = dataclasses.replace(config or HumanoidFootstepEnvConfig(), model="lip")
    return make_footstep_env(config, meshcat=meshcat, **overrides)
