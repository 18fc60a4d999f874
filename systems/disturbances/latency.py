"""Actuation / observation latency: a fixed delay of k sample periods.

This wraps Drake's ``pydrake.systems.primitives.DiscreteTimeDelay`` (a ring buffer in discrete
state, updated every ``period_sec``): for t in [t_n, t_n+1), t_n = n * period_sec,

    delayed_u(t) = u(t_{n-k})      (u sampled at the update instants; k = delay_steps)

and before k samples exist the output is the buffer's initial value (zeros unless you call
``set_delay_initial_value``; for delayed *measurements* of a floating base set it to the
initial state: a zero quaternion is not a rotation). k = 0 gives a plain sample-and-hold.

Ports (Drake's names):
    u (input, size): the signal to delay (any units).
    delayed_u (output, size): the delayed signal (same units).

Usage::

    from leglab.systems.disturbances.latency import make_delay, set_delay_initial_value
    delay = builder.AddNamedSystem("actuation_delay", make_delay(0.002, 5, plant.num_actuators()))
    builder.Connect(controller.get_output_port(), delay.get_input_port())
    builder.Connect(delay.get_output_port(), plant.get_actuation_input_port())
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.primitives import DiscreteTimeDelay

from leglab.errors import UsageError


def make_delay(
    period_sec: float,
    delay_steps: int,
    size: int | None = None,
    *,
    abstract_model_value: AbstractValue | None = None,
) -> DiscreteTimeDelay:
    """A DiscreteTimeDelay of `delay_steps` periods for a vector of `size` (or an abstract value).

    :param period_sec: sample period, in seconds (> 0).
    :param delay_steps: k, the delay in whole periods (>= 0); the latency is k * period_sec.
    :param size: vector size (give either size or abstract_model_value).
    :param abstract_model_value: model value for an abstract-valued signal (e.g. a force list).
    """
    if not period_sec > 0:
        raise UsageError(f"period_sec={period_sec!r} is not allowed; allowed: > 0")
    if isinstance(delay_steps, bool) or int(delay_steps) != delay_steps or delay_steps < 0:
        raise UsageError(f"delay_steps={delay_steps!r} is not allowed; allowed: an integer >= 0")
    if (size is None) == (abstract_model_value is None):
        raise UsageError("make_delay needs exactly one of size (vector signal) or abstract_model_value")
    if abstract_model_value is not None:
        return DiscreteTimeDelay(float(period_sec), int(delay_steps), abstract_model_value)
    if int(size) != size or size < 1:
        raise UsageError(f"size={size!r} is not allowed; allowed: an integer >= 1")
    return DiscreteTimeDelay(float(period_sec), int(delay_steps), int(size))


#: alias under the name used in the project brief
Delay = make_delay


def set_delay_initial_value(delay: DiscreteTimeDelay, context, value) -> None:
    """Fills the whole buffer of a vector DiscreteTimeDelay with `value` (in its own context)."""
    value = np.asarray(value, dtype=float).reshape(-1)
    n = delay.get_input_port().size()
    if value.size != n:
        raise UsageError(f"initial value has size {value.size}; allowed: {n}")
    buffer_size = context.get_discrete_state_vector().size()
    context.SetDiscreteState(np.tile(value, buffer_size // n))
