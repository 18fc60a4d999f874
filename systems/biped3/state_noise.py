"""StateNoise: zero-mean Gaussian noise on each coordinate of the measured state (the three-link biped study, 2.3.2).

The sample is held for ``period_sec`` and lives in discrete state, updated by a periodic event:
sample k is ``sigma * N(0, 1)`` drawn from ``np.random.default_rng([seed, k])``, so the sequence is
a pure function of (seed, k) and a Context replays it exactly (no generator state outside the
Context, nothing random in Calc).

Ports:
  input   state        (n)  measured signal (e.g. q [rad], q' [rad/s])
  output  noisy_state  (n)  state + held noise sample
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class StateNoise(LeafSystem):
    """Held Gaussian measurement noise; see the module docstring."""

    def __init__(self, sigma, *, period_sec: float = 0.01, seed: int = 0):
        super().__init__()
        self.sigma = np.asarray(sigma, dtype=float).reshape(-1)
        if np.any(self.sigma < 0) or not period_sec > 0:
            raise ValueError(f"sigma must be >= 0 and period_sec > 0 (sigma={self.sigma}, period_sec={period_sec})")
        n = self.sigma.size
        self._n = n
        self.seed = int(seed)
        # discrete state: [sample (n), counter k]
        self._xd = self.DeclareDiscreteState(n + 1)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=period_sec, offset_sec=0.0, update=self._update)
        self._in = self.DeclareVectorInputPort("state", n)
        self._out = self.DeclareVectorOutputPort("noisy_state", n, self._calc)

    def get_state_input_port(self):
        return self._in

    def get_noisy_state_output_port(self):
        return self._out

    def sample(self, k: int) -> np.ndarray:
        """The k-th noise sample (deterministic in seed and k)."""
        if not np.any(self.sigma):
            return np.zeros(self._n)
        return self.sigma * np.random.default_rng([self.seed, int(k)]).standard_normal(self._n)

    def _update(self, context, discrete_state):
        xd = context.get_discrete_state(self._xd).get_value()
        k = int(xd[-1])
        discrete_state.get_mutable_vector(self._xd).SetFromVector(np.concatenate([self.sample(k), [k + 1]]))

    def _calc(self, context, output: BasicVector):
        xd = context.get_discrete_state(self._xd).get_value()
        output.SetFromVector(self._in.Eval(context) + xd[:-1])
