"""Gaussian measurement noise, sampled once per sample period and held (zero-order hold).

noisy_signal(t) = signal(t) + w_k for t in [t_k, t_k+1), w_k ~ N(0, diag(sigma^2)), drawn in the
periodic discrete update at t_k = k * period_sec from ``np.random.default_rng([seed, salt, k])``.
The seed is a Context parameter (``set_seed`` / ``reset``). Use sigma = 0 for coordinates that
must stay exact (e.g. the quaternion of a floating base: noise would de-normalize it).

Usage::

    from leglab.systems.disturbances.sensor_noise import SensorNoise
    sigma = np.r_[np.zeros(7), 0.001 * np.ones(nq - 7), 0.01 * np.ones(nv)]
    noise = builder.AddNamedSystem("state_noise", SensorNoise(sigma, period_sec=0.01, seed=3))
    builder.Connect(plant.get_state_output_port(), noise.get_signal_input_port())
    builder.Connect(noise.get_noisy_signal_output_port(), controller.get_state_input_port())
    # in a DrakeEnv reset_handler(simulator, root_context, rng):
    noise.reset(noise.GetMyMutableContextFromRoot(root_context), rng)
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.errors import UsageError
from leglab.systems.disturbances._common import SeedParameter, check_seed, period_index, seed_from, step_rng

_SALT = 0x5E5015E


class SensorNoise(SeedParameter, LeafSystem):
    """Adds seeded, held Gaussian noise with per-coordinate standard deviation.

    Ports:
        signal (input, n): the measured vector (any units).
        noisy_signal (output, n): signal + held noise sample (same units).
        noise (output, n): the held noise sample alone (for logging).

    State: discrete, the noise sample w_k (n). Parameter: seed (one double holding an integer).
    """

    def __init__(self, sigma: "Sequence[float] | np.ndarray", *, period_sec: float = 0.01, seed: int = 0):
        """
        :param sigma: standard deviation of each coordinate, in the signal's units (>= 0).
        :param period_sec: sample period, in seconds.
        :param seed: default seed (a Context parameter).
        """
        super().__init__()
        sigma = np.atleast_1d(np.asarray(sigma, dtype=float))
        if sigma.ndim != 1 or sigma.size == 0:
            raise UsageError(f"sigma has shape {sigma.shape}; allowed: a non-empty vector")
        if np.any(~np.isfinite(sigma)) or np.any(sigma < 0):
            bad = sigma[~(np.isfinite(sigma) & (sigma >= 0))][0]
            raise UsageError(f"sigma contains {bad!r}; allowed: finite values >= 0")
        if not period_sec > 0:
            raise UsageError(f"period_sec={period_sec!r} is not allowed; allowed: > 0")
        self._sigma = sigma.copy()
        self._period = float(period_sec)
        n = sigma.size
        self._seed_index = self.DeclareNumericParameter(BasicVector([float(check_seed(seed))]))
        self._state_index = self.DeclareDiscreteState(n)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self._signal_port = self.DeclareVectorInputPort("signal", n)
        self._noisy_port = self.DeclareVectorOutputPort("noisy_signal", n, self._calc_noisy)
        self._noise_port = self.DeclareVectorOutputPort(
            "noise", n, self._calc_noise, prerequisites_of_calc={self.xd_ticket()}
        )

    def get_signal_input_port(self):
        return self._signal_port

    def get_noisy_signal_output_port(self):
        return self._noisy_port

    def get_noise_output_port(self):
        return self._noise_port

    def sigma(self) -> np.ndarray:
        return self._sigma.copy()

    def reset(self, context, rng_or_seed: "int | np.random.Generator") -> None:
        """Gym reset hook: reseeds and zeros the held sample."""
        self.set_seed(context, seed_from(rng_or_seed))
        context.SetDiscreteState(self._state_index, np.zeros(self._sigma.size))

    def _update(self, context, discrete_state) -> None:
        k = period_index(context.get_time(), self._period)
        rng = step_rng(self.get_seed(context), _SALT, k)
        w = self._sigma * rng.standard_normal(self._sigma.size)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(w)

    def _calc_noisy(self, context, output) -> None:
        w = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector(self._signal_port.Eval(context) + w)

    def _calc_noise(self, context, output) -> None:
        output.SetFromVector(context.get_discrete_state(self._state_index).get_value())
