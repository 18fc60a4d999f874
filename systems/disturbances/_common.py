"""Helpers shared by the disturbance systems (body lookup, seeded per-period random streams).

Randomness protocol (used by ExternalForceSource and SensorNoise): the seed is a numeric
*parameter* of the Context (Drake's RandomSource pattern) and every periodic update at
t_k = k * period draws its numbers from ``np.random.default_rng([seed, salt, k])``. The samples
are stored in discrete state, so Calc methods are deterministic functions of the Context, and
the sequence for a given seed does not depend on how the simulation is advanced, on cloned
contexts or on which other systems draw numbers.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from pydrake.multibody.tree import BodyIndex

from leglab.errors import UsageError

#: largest seed accepted (seeds live in a double-valued parameter; 2**53 is exact there)
MAX_SEED = 2**53 - 1


def check_seed(seed: int) -> int:
    """Returns seed as int, or raises UsageError when it is not an integer in [0, 2**53)."""
    if isinstance(seed, bool) or not float(seed).is_integer() or not 0 <= int(seed) <= MAX_SEED:
        raise UsageError(f"seed={seed!r} is not allowed; allowed: an integer in [0, {MAX_SEED}]")
    return int(seed)


def seed_from(rng_or_seed: "int | np.random.Generator") -> int:
    """A seed: the int itself, or one drawn from a np.random.Generator (for gym reset hooks)."""
    if isinstance(rng_or_seed, np.random.Generator):
        return int(rng_or_seed.integers(0, 2**31 - 1))
    return check_seed(rng_or_seed)


def step_rng(seed: float, salt: int, k: int) -> np.random.Generator:
    """The generator of period k for this seed; `salt` separates system kinds."""
    return np.random.default_rng([int(seed), int(salt), int(k)])


def period_index(time: float, period_sec: float) -> int:
    """k such that time = k * period_sec (periodic events fire on this grid)."""
    return int(round(time / period_sec))


def resolve_bodies(plant, body_names: Sequence[str], model_instance=None) -> list[BodyIndex]:
    """BodyIndex of each name (optionally within one model instance); UsageError naming an unknown one.

    A name that exists in several model instances must be disambiguated with `model_instance`.
    """
    indices: list[BodyIndex] = []
    for name in body_names:
        if model_instance is not None:
            if not plant.HasBodyNamed(name, model_instance):
                raise UsageError(
                    f"body_name={name!r} is not a body of model instance "
                    f"{plant.GetModelInstanceName(model_instance)!r}; allowed: {', '.join(_body_names(plant, model_instance))}"
                )
            indices.append(plant.GetBodyByName(name, model_instance).index())
            continue
        matches = [
            plant.get_body(BodyIndex(i)).index()
            for i in range(plant.num_bodies())
            if plant.get_body(BodyIndex(i)).name() == name
        ]
        if not matches:
            raise UsageError(f"body_name={name!r} is not a body of the plant; allowed: {', '.join(_body_names(plant))}")
        if len(matches) > 1:
            raise UsageError(f"body_name={name!r} is ambiguous ({len(matches)} model instances); pass model_instance")
        indices.append(matches[0])
    return indices


def _body_names(plant, model_instance=None) -> list[str]:
    names = []
    for i in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        if model_instance is None or body.model_instance() == model_instance:
            names.append(body.name())
    return names


class SeedParameter:
    """Mixin for a LeafSystem whose seed is the numeric parameter ``self._seed_index``."""

    def set_seed(self, context, seed: int) -> None:
        """Sets the seed parameter of this system's context (the held sample is kept)."""
        context.get_mutable_numeric_parameter(self._seed_index).SetAtIndex(0, float(check_seed(seed)))

    def get_seed(self, context) -> int:
        return int(context.get_numeric_parameter(self._seed_index).GetAtIndex(0))
