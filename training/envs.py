"""Gymnasium ids of leglab's environments (lazy string entry points: importing this is cheap).

    import gymnasium, leglab          # importing leglab registers the ids
    env = gymnasium.make("leglab/CartPole-v0", pushes=True)

In a fresh process that has not imported leglab (e.g. a spawn/forkserver worker running a
cloudpickled lambda), write ``gymnasium.make("leglab:leglab/CartPole-v0")``: gymnasium imports
``leglab`` first, which registers the ids. ``leglab.training.sb3_runner.EnvFactory`` does that.

Each entry point is a task module's ``make_env(**kwargs) -> DrakeEnv``; keyword arguments of
``gymnasium.make`` are passed through. Episodes end inside the env (``info["reason"]``), so no
``max_episode_steps`` is registered.
"""

from __future__ import annotations

import gymnasium

ENV_IDS = {
    "leglab/CartPole-v0": "leglab.training.tasks.cartpole:make_env",
    "leglab/HumanoidFootstep-v0": "leglab.training.tasks.humanoid_footstep:make_env",
    "leglab/HumanoidFootstepLip-v0": "leglab.training.tasks.humanoid_footstep_lip:make_env",
    "leglab/Biped3Link-v0": "leglab.training.tasks.biped3:make_env",
    "leglab/G1OneLeg-v0": "leglab.training.tasks.g1_one_leg:make_env",
    "leglab/AntSensors-v0": "leglab.training.tasks.ant_sensors:make_env",
    "leglab/Go2Velocity-v0": "leglab.training.tasks.go2:make_env",
}


ENV_IDS_BY_POLICY_FOLDER = {
    "cartpole": "leglab/CartPole-v0",
    "humanoid_footstep": "leglab/HumanoidFootstep-v0",
    "biped3": "leglab/Biped3Link-v0",
    "go2": "leglab/Go2Velocity-v0",
}
"""Shipped-policy folder (training/policies/<folder>/) -> the env id its policies were trained for."""


def register_envs() -> None:
    """Registers every id in ENV_IDS with gymnasium (idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, disable_env_checker=True)


register_envs()
