"""`ActionLatency`: the policy action seen by the robot ``delay_sec`` after the policy chose it.

The QRC 2024 Go2 paper randomizes the actuation latency in [15, 35] ms per episode. The policy acts every
``period_sec`` (its control period); this system samples the ``action`` input at those instants t_k into
discrete state [t_k, a_k, a_{k-1}, ..., a_{k-m}] and outputs, at time t, the action chosen at the last
instant t_j <= t - delay_sec:

    delayed_action(t) = a_j,   j = max{ i : t_i <= t - delay_sec }

(before any such sample: ``initial_value``, zeros by default). ``delay_sec`` is a numeric Context parameter,
so one diagram can take a new latency per episode (``set_delay``); up to ``max_delay_sec`` are kept. The
plant reads it at its own steps, so the effective delay is rounded up to the plant step.

Ports:
  input  action          n  any units
  output delayed_action  n  same units
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class ActionLatency(LeafSystem):
    """Per-episode delay of a vector sampled every ``period_sec`` (see the module docstring)."""

    def __init__(self, size: int, *, period_sec: float, max_delay_sec: float = 0.05):
        super().__init__()
        if size < 1 or not period_sec > 0 or max_delay_sec < 0:
            raise ValueError("ActionLatency needs size >= 1, period_sec > 0, max_delay_sec >= 0")
        self.size = int(size)
        self.period_sec = float(period_sec)
        self.max_delay_sec = float(max_delay_sec)
        self.depth = int(np.ceil(max_delay_sec / period_sec - 1e-9)) + 1  # samples kept
        self._input = self.DeclareVectorInputPort("action", self.size)
        # state: [t_last, a_k, a_{k-1}, ...]; t_last = -inf-like before the first sample
        init = np.concatenate([[-1e9], np.zeros(self.size * self.depth)])
        self._state = self.DeclareDiscreteState(init)
        self._delay = self.DeclareNumericParameter(BasicVector([0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(self.period_sec, 0.0, self._sample)
        self._output = self.DeclareVectorOutputPort("delayed_action", self.size, self._calc)

    def get_action_input_port(self):
        return self._input

    def get_delayed_action_output_port(self):
        return self._output

    def set_delay(self, context, delay_sec: float) -> None:
        """Sets the latency (s, 0 <= delay <= max_delay_sec) in this system's context."""
        if not 0.0 <= delay_sec <= self.max_delay_sec + 1e-12:
            raise ValueError(f"delay_sec={delay_sec!r} is out of range; allowed: [0, {self.max_delay_sec:g}]")
        context.get_mutable_numeric_parameter(self._delay).SetAtIndex(0, float(delay_sec))

    def delay(self, context) -> float:
        return float(context.get_numeric_parameter(self._delay).GetAtIndex(0))

    def set_initial_value(self, context, value) -> None:
        """Fills the buffer with ``value`` (what is applied before the first delayed sample)."""
        x = context.get_discrete_state(self._state).CopyToVector()
        x[1:] = np.tile(np.asarray(value, float).reshape(-1), self.depth)
        context.SetDiscreteState(self._state, x)

    def _sample(self, context, discrete_state) -> None:
        x = context.get_discrete_state(self._state).CopyToVector()
        new = np.empty_like(x)
        new[0] = context.get_time()
        new[1:1 + self.size] = self._input.Eval(context)
        new[1 + self.size:] = x[1:1 + self.size * (self.depth - 1)]
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)

    def _calc(self, context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._state).get_value()
        age = context.get_time() - x[0]  # time since the newest sample
        lag = self.delay(context)
        j = 0 if age >= lag - 1e-9 else int(np.ceil((lag - age) / self.period_sec - 1e-9))
        j = min(j, self.depth - 1)
        output.SetFromVector(x[1 + j * self.size:1 + (j + 1) * self.size])
