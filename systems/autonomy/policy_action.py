"""`PolicyAction`: a trained locomotion policy in the loop, at its agent period.

Every ``period_sec`` the policy function is called on the observation and its action (clipped to [-1, 1]) is
held in discrete state until the next update: the output is a state output port, so there is no algebraic loop
through the observation (whose previous-action entry then lags one agent step behind the env's, where the
observation's update samples the action just set).

With ``gated`` an ``enabled`` input decides at each update: above 0.5 the policy is called, otherwise the held action
stays and the policy is not called (a policy that acts only now and then, e.g. during the idle periods of
``leglab.diagrams.go2``, costs nothing the rest of the time).

The function (observation -> action) comes from the caller (e.g. ``leglab.training.sb3_runner.policy_fn`` of an
SB3 zip and its VecNormalize statistics): systems do not load models.

Ports:
  input  observation  N    the policy's observation (leglab.diagrams.go2 layout)
  input  enabled      1    call the policy (> 0.5) or hold (only with ``gated``)
  output action       n_a  normalized action in [-1, 1]
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from pydrake.systems.framework import LeafSystem


class PolicyAction(LeafSystem):
    """Held policy action (see the module docstring)."""

    def __init__(self, policy: Callable, *, observation_size: int, action_size: int, period_sec: float = 0.02,
                 gated: bool = False):
        super().__init__()
        self.policy = policy
        self._observation = self.DeclareVectorInputPort("observation", int(observation_size))
        self._enabled = self.DeclareVectorInputPort("enabled", 1) if gated else None
        self._action_state = self.DeclareDiscreteState(int(action_size))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period_sec), 0.0, self._update)
        self._action = self.DeclareStateOutputPort("action", self._action_state)

    def get_observation_input_port(self):
        return self._observation

    def get_action_output_port(self):
        return self._action

    def get_enabled_input_port(self):
        """The gate (only with ``gated``)."""
        return self._enabled

    def set_action(self, context, action) -> None:
        """Sets the held action (12 or n_a, normalized), e.g. zero before the policy takes over."""
        context.SetDiscreteState(self._action_state, np.asarray(action, float))

    def _update(self, context, discrete_state) -> None:
        if self._enabled is not None and self._enabled.Eval(context)[0] <= 0.5:
            return
        obs = np.asarray(self._observation.Eval(context), np.float32)
        action = np.clip(np.asarray(self.policy(obs), float).reshape(-1), -1.0, 1.0)
        discrete_state.get_mutable_vector(self._action_state).SetFromVector(action)
