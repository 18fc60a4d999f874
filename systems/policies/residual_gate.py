"""Residual gate: pass the agent's action only while a disturbance is detected.

Seed 000 ("Energy Observer"): the learned agent should act only when something perturbs the
LIP model. This system zeros (or sets to a neutral value) the agent's action unless its
``gate`` input is on, e.g. the EnergyObserver's ``disturbance_detected`` output:

    gated_action = action     if gate > 0.5
                   neutral    otherwise (zeros by default)

Stateless and direct-feedthrough; pair it with EnergyObserverConfig.hold_sec to keep the agent
on for a while after the residual falls below its threshold.

Usage::

    from leglab.systems.policies.residual_gate import ResidualGate
    gate = builder.AddNamedSystem("residual_gate", ResidualGate(3))
    builder.Connect(agent.get_output_port(), gate.get_action_input_port())
    builder.Connect(observer.get_disturbance_detected_output_port(), gate.get_gate_input_port())
    builder.Connect(gate.get_gated_action_output_port(), planner.GetInputPort("footstep_displacement"))

For a gymnasium env, ``gate_action(action, detected)`` does the same on numpy arrays.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from pydrake.systems.framework import LeafSystem

from leglab.errors import UsageError


def gate_action(action, detected: float | bool, neutral=None) -> np.ndarray:
    """action if detected (> 0.5) else neutral (zeros)."""
    action = np.asarray(action, dtype=float)
    if float(detected) > 0.5:
        return action.copy()
    return np.zeros_like(action) if neutral is None else np.asarray(neutral, dtype=float).copy()


class ResidualGate(LeafSystem):
    """Zeros an action vector unless the gate input is on.

    Ports:
        action (input, n): the agent's action (any units).
        gate (input, 1): 1.0 = pass, 0.0 = block (threshold 0.5), e.g. disturbance_detected.
        gated_action (output, n): action or the neutral value (same units).
    """

    def __init__(self, size: int, *, neutral: Sequence[float] | None = None):
        super().__init__()
        if int(size) != size or size < 1:
            raise UsageError(f"size={size!r} is not allowed; allowed: an integer >= 1")
        self._neutral = np.zeros(int(size)) if neutral is None else np.asarray(neutral, dtype=float).reshape(-1)
        if self._neutral.size != size:
            raise UsageError(f"neutral has {self._neutral.size} entries; allowed: {size}")
        self._action_port = self.DeclareVectorInputPort("action", int(size))
        self._gate_port = self.DeclareVectorInputPort("gate", 1)
        self._output_port = self.DeclareVectorOutputPort("gated_action", int(size), self._calc)

    def get_action_input_port(self):
        return self._action_port

    def get_gate_input_port(self):
        return self._gate_port

    def get_gated_action_output_port(self):
        return self._output_port

    def _calc(self, context, output) -> None:
        gate = self._gate_port.Eval(context)[0]
        output.SetFromVector(gate_action(self._action_port.Eval(context), gate, self._neutral))
