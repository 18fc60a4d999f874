"""`CommandSchedule`: velocity commands that change every ``period_sec`` (legged_gym resamples every 10 s).

The commands are a numeric Context parameter [c_0, c_1, ..., c_{K-1}] (3 each: vx, vy in m/s, wz in rad/s),
so a reset can draw new ones without rebuilding the diagram; at time t the output is c_j, j = floor(t / period)
(the last one after K periods).

Ports:
  output command  3  [vx, vy, wz] (m/s, m/s, rad/s), in the base's heading frame
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class CommandSchedule(LeafSystem):
    """Piecewise-constant commands from a Context parameter (see the module docstring)."""

    def __init__(self, *, period_sec: float, count: int):
        super().__init__()
        if not period_sec > 0 or count < 1:
            raise ValueError("CommandSchedule needs period_sec > 0 and count >= 1")
        self.period_sec = float(period_sec)
        self.count = int(count)
        self._commands = self.DeclareNumericParameter(BasicVector(np.zeros(3 * self.count)))
        self._output = self.DeclareVectorOutputPort("command", 3, self._calc)

    def get_command_output_port(self):
        return self._output

    def set_commands(self, context, commands) -> None:
        """Sets the K x 3 commands (a single [vx, vy, wz] is held for the whole episode)."""
        c = np.asarray(commands, float).reshape(-1, 3)
        full = np.tile(c[-1], (self.count, 1))
        full[:min(len(c), self.count)] = c[:self.count]
        context.get_mutable_numeric_parameter(0).SetFromVector(full.ravel())

    def commands(self, context) -> np.ndarray:
        return context.get_numeric_parameter(0).CopyToVector().reshape(self.count, 3)

    def command_at(self, context, t: float) -> np.ndarray:
        j = min(int(np.floor(t / self.period_sec + 1e-9)), self.count - 1)
        return context.get_numeric_parameter(0).get_value()[3 * j:3 * j + 3].copy()

    def _calc(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.command_at(context, context.get_time()))
