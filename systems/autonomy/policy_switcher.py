"""`PolicySwitcher`: which locomotion policy runs, from the command's magnitude, with hysteresis (the QRC 2024 Go2
paper, Sec. 5.2: stationary, low-speed and high-speed policies switched on the translational velocity command at
50 Hz).

With s = |(vx, vy)| (m/s) and |wz| (rad/s) of the command, every ``period_sec``:

    stationary -> low     when s > stand_exit_mps or |wz| > turn_exit_radps
    low -> stationary     when s < stand_enter_mps and |wz| < turn_enter_radps
    low -> high           when s > high_enter_mps
    high -> low           when s < high_exit_mps    (the high-speed policy cannot track below about 0.3 m/s)
    stationary -> high    when s > high_enter_mps (through low in the same tick)

enter < exit for the stationary band and exit < enter for the high band give the hysteresis. The index is held in
discrete state (a state output port).

Ports:
  input  command       3  [vx (m/s), vy (m/s), wz (rad/s)] in B's heading frame
  output policy_index  1  0 stationary, 1 low speed, 2 high speed
"""

from __future__ import annotations

from dataclasses import dataclass

import math

from pydrake.systems.framework import LeafSystem

STATIONARY, LOW_SPEED, HIGH_SPEED = 0, 1, 2
POLICY_NAMES = ("stationary", "low_speed", "high_speed")


@dataclass
class PolicySwitcherConfig:
    """Thresholds of the switch (stand_enter < stand_exit <= high_exit < high_enter)."""

    period_sec: float = 0.02
    """Switching period, s (the paper: 50 Hz)."""
    stand_enter_mps: float = 0.05
    """Below this translational command (and the turn threshold) the stationary policy takes over, m/s."""
    stand_exit_mps: float = 0.12
    """Above this the stationary policy hands over to the low-speed one, m/s."""
    turn_enter_radps: float = 0.1
    """Below this yaw-rate command (and stand_enter_mps) -> stationary, rad/s."""
    turn_exit_radps: float = 0.2
    """Above this yaw-rate command the stationary policy hands over, rad/s."""
    high_enter_mps: float = 0.8
    """Above this the high-speed policy takes over, m/s (the low-speed one tracks up to about 0.7 m/s)."""
    high_exit_mps: float = 0.6
    """Below this the low-speed policy takes over again, m/s (the high-speed one cannot track below ~0.3)."""

    def validate(self, check) -> None:
        check.range("period_sec", 0.001, 1.0)
        check.range("stand_enter_mps", 0.0, 5.0)
        check.range("stand_exit_mps", self.stand_enter_mps, 5.0)
        check.range("turn_enter_radps", 0.0, 10.0)
        check.range("turn_exit_radps", self.turn_enter_radps, 10.0)
        check.range("high_exit_mps", self.stand_exit_mps, 10.0)
        check.range("high_enter_mps", self.high_exit_mps, 10.0)


def next_policy(index: int, command, c: PolicySwitcherConfig) -> int:
    """The policy index after one switching tick from ``index`` under ``command`` [vx, vy, wz]."""
    s = math.hypot(float(command[0]), float(command[1]))
    w = abs(float(command[2]))
    if index == STATIONARY and (s > c.stand_exit_mps or w > c.turn_exit_radps):
        index = LOW_SPEED
    if index == LOW_SPEED:
        if s > c.high_enter_mps:
            return HIGH_SPEED
        if s < c.stand_enter_mps and w < c.turn_enter_radps:
            return STATIONARY
    if index == HIGH_SPEED and s < c.high_exit_mps:
        return LOW_SPEED if not (s < c.stand_enter_mps and w < c.turn_enter_radps) else STATIONARY
    return index


class PolicySwitcher(LeafSystem):
    """Stationary / low / high by command magnitude with hysteresis (see the module docstring)."""

    def __init__(self, config: PolicySwitcherConfig | None = None, *, initial: int = STATIONARY):
        super().__init__()
        self.config = config or PolicySwitcherConfig()
        self._command = self.DeclareVectorInputPort("command", 3)
        self._index = self.DeclareDiscreteState([float(initial)])
        self.DeclarePeriodicDiscreteUpdateEvent(self.config.period_sec, 0.0, self._update)
        self._output = self.DeclareStateOutputPort("policy_index", self._index)

    def get_command_input_port(self):
        return self._command

    def get_policy_index_output_port(self):
        return self._output

    def _update(self, context, discrete_state) -> None:
        index = int(round(context.get_discrete_state(self._index).GetAtIndex(0)))
        new = next_policy(index, self._command.Eval(context), self.config)
        discrete_state.get_mutable_vector(self._index).SetAtIndex(0, float(new))
