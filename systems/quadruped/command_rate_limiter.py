"""`CommandRateLimiter`: the velocity command a locomotion policy and its prior follow, rate limited.

A blind robot does not know the floor's friction, and a trot that sets off at the commanded speed at once slips
on a low-friction floor: a stance foot pushes the base at most mu g (1.7 m/s^2 at mu = 0.175, the low end of the
QRC 2024 Go2 paper's range). The limiter moves its output towards the command input by at most
``max_rate * period_sec`` per update on each axis (a joystick's command filter); the output is discrete state,
set with ``set_command`` (zero at rest after a reset or an idle period).

Ports:
  input  command  3  [vx (m/s), vy (m/s), wz (rad/s)], the command as given
  output command  3  the same, rate limited (a state output port)
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem


class CommandRateLimiter(LeafSystem):
    """Per-axis rate limit of a 3-vector command (see the module docstring)."""

    def __init__(self, max_rate, *, period_sec: float):
        """:param max_rate: [vx (m/s^2), vy (m/s^2), wz (rad/s^2)], each > 0.
        :param period_sec: update period, s."""
        super().__init__()
        rate = np.asarray(max_rate, float)
        if rate.shape != (3,) or not np.all(rate > 0) or not period_sec > 0:
            raise ValueError(f"CommandRateLimiter needs 3 rates > 0 (got {max_rate!r}) and period_sec > 0")
        self.max_rate = rate
        self.period_sec = float(period_sec)
        self._max_step = rate * self.period_sec
        self._input = self.DeclareVectorInputPort("command", 3)
        self._state = self.DeclareDiscreteState(3)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period_sec, 0.0, self._update)
        self._output = self.DeclareStateOutputPort("command", self._state)

    def get_command_input_port(self):
        return self._input

    def get_command_output_port(self):
        return self._output

    def set_command(self, context, command=(0.0, 0.0, 0.0)) -> None:
        """Sets the limited command (the output) now, e.g. zero when the robot is at rest."""
        context.get_mutable_discrete_state(self._state).SetFromVector(np.asarray(command, float))

    def _update(self, context, discrete_state) -> None:
        now = context.get_discrete_state(self._state).get_value()
        step = np.clip(self._input.Eval(context) - now, -self._max_step, self._max_step)
        discrete_state.get_mutable_vector(self._state).SetFromVector(now + step)
