"""MlpPolicy: a trained actor (SB3 DDPG/TD3 ``actor.mu``) evaluated in numpy as a Drake system.

The action is computed at each control period and held (zero-order hold), as in the gym env where
an agent step holds the action for one control period. Torque = ``torque_limit * action``.

Ports:
  input   observation  (6)  [rad, rad/s]  q, q'
  output  u            (2)  [N m]         torques (held between updates)
"""

from __future__ import annotations

import os
from typing import Callable

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.errors import UsageError


class MlpActor:
    """A ReLU MLP with tanh output, as numpy arrays: ``layers = [(W, b), ...]`` (W: out x in)."""

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]]):
        self.layers = [(np.asarray(W, dtype=np.float64), np.asarray(b, dtype=np.float64)) for W, b in layers]

    def __call__(self, obs) -> np.ndarray:
        h = np.asarray(obs, dtype=np.float64)
        for i, (W, b) in enumerate(self.layers):
            h = W @ h + b
            h = np.tanh(h) if i == len(self.layers) - 1 else np.maximum(h, 0.0)
        return h

    @classmethod
    def from_sb3(cls, model) -> "MlpActor":
        """From an SB3 DDPG/TD3 model (``model.actor.mu`` is Linear/ReLU/.../Linear/Tanh)."""
        import torch

        linears = [m for m in model.actor.mu if isinstance(m, torch.nn.Linear)]
        return cls([(m.weight.detach().cpu().numpy(), m.bias.detach().cpu().numpy()) for m in linears])

    @classmethod
    def load(cls, path: str) -> "MlpActor":
        """Loads an SB3 DDPG/TD3 checkpoint (.zip) on the CPU."""
        if not os.path.isfile(path):
            raise UsageError(f"--policy {path!r}: no such file")
        from stable_baselines3 import DDPG, TD3

        last = None
        for algo in (TD3, DDPG):
            try:
                return cls.from_sb3(algo.load(path, device="cpu"))
            except Exception as e:  # wrong algorithm class: try the next one
                last = e
        raise UsageError(f"--policy {path!r}: not an SB3 TD3/DDPG checkpoint ({last})")


class MlpPolicy(LeafSystem):
    """Sampled actor; see the module docstring for the ports."""

    def __init__(self, actor: Callable[[np.ndarray], np.ndarray], *, torque_limit: float = 30.0, period_sec: float = 0.01):
        super().__init__()
        self.actor = actor
        self.torque_limit = float(torque_limit)
        self._in = self.DeclareVectorInputPort("observation", 6)
        self._xd = self.DeclareDiscreteState(2)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=period_sec, offset_sec=0.0, update=self._update)
        self._out = self.DeclareVectorOutputPort("u", 2, self._calc, prerequisites_of_calc={self.xd_ticket()})

    def get_observation_input_port(self):
        return self._in

    def get_u_output_port(self):
        return self._out

    def _update(self, context, discrete_state):
        a = self.actor(self._in.Eval(context))
        discrete_state.get_mutable_vector(self._xd).SetFromVector(self.torque_limit * np.clip(a, -1.0, 1.0))

    def _calc(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._xd).get_value())
