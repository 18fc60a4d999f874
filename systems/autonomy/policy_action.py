"""`PolicyAction`: a trained locomotion policy in the loop, at its agent period.

Every ``period_sec`` the policy function is called on the observation and its action (clipped to [-1, 1]) is
held in discrete state until the next update: the output is a state output port, so there is no algebraic loop
through the observation (whose previous-action entry then lags one agent step behind the env's, where the
observation's update samples the action just set).

The function (observation -> action) comes from the caller (e.g. ``leglab.training.sb3_runner.policy_fn`` of an
SB3 zip and its VecNormalize statistics): systems do not load models.

Ports:
  input  observation  N    the policy's observation (leglab.diagrams.go2 layout)
  output action       n_a  normalized action in [-1, 1]
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from pydrake.systems.framework import LeafSystem


class PolicyAction(LeafSystem):
    """Held policy action (see the module docstring)."""

    def __init__(self, policy: Callable, *, observation_size: int, action_size: int, period_sec: float = 0.02):
        super().__init__()
        self.policy = policy
        self._observation = self.DeclareVectorInputPort("observation", int(observation_size))
        self._action_state = self.DeclareDiscreteState(int(action_size))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period_sec), 0.0, self._update)
        self._action = self.DeclareStateOutputPort("action", self._action_state)

    def get_observation_input_port(self):
        return self._observation

    def get_action_output_port(self):
        return self._action

    def _update(self, context, discrete_state) -> None:
        obs = np.asarray(self._observation.Eval(context), np.float32)
        action = np.clip(np.asarray(self.policy(obs), float).reshape(-1), -1.0, 1.0)
        discrete_state.get_mutable_vector(self._action_state).SetFromVector(action)
