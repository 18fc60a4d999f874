"""`StuckDetector`: the robot is stuck when its leg-odometry speed stays below a threshold for ``hold_sec`` while a
motion is commanded (the QRC 2024 Go2 paper, Sec. 6.2: 2 s).

Every ``period_sec``: the horizontal odometry velocity (v_x, v_y) in B is low-passed by an exponential moving
average with time constant ``filter_sec`` and speed = |filtered (v_x, v_y)| (a trot makes the instantaneous
estimate swing within a gait cycle, and a robot trotting against an obstacle sways at 0.1-0.2 m/s: averaging the
vector, not its magnitude, cancels the sway);
held += period while filtered speed < speed_threshold_mps and |(vx, vy)| of the command > command_min_mps (or
|wz| > turn_min_radps), else held = 0; held is also reset while ``paused`` is set (an escape or a fall recovery
runs), so that detection starts over after each. stuck = held >= hold_sec.

Ports:
  input  base_velocity   3  v_WB_B from LegOdometry, m/s
  input  command         3  the navigation command [vx, vy, wz] (m/s, rad/s)
  input  paused          1  > 0.5 while an escape or a recovery runs
  output stuck           1  1.0 when stuck, else 0.0
  output speed           1  filtered odometry speed, m/s
"""

from __future__ import annotations

from dataclasses import dataclass

import math

from pydrake.systems.framework import BasicVector, LeafSystem


@dataclass
class StuckDetectorConfig:
    """Stuck detection."""

    period_sec: float = 0.02
    """Update period, s."""
    speed_threshold_mps: float = 0.15
    """Stuck below this filtered odometry speed, m/s."""
    hold_sec: float = 2.0
    """... held this long, s (the paper: 2)."""
    filter_sec: float = 0.3
    """Time constant of the speed filter, s (about one gait cycle)."""
    command_min_mps: float = 0.1
    """A motion is commanded above this translational command, m/s."""
    turn_min_radps: float = 10.0
    """... or above this yaw-rate command, rad/s (default: turning in place alone does not count)."""

    def validate(self, check) -> None:
        check.range("period_sec", 0.001, 1.0)
        check.range("speed_threshold_mps", 0.0, 5.0)
        check.range("hold_sec", 0.0, 60.0)
        check.range("filter_sec", 0.0, 10.0)
        check.range("command_min_mps", 0.0, 5.0)
        check.range("turn_min_radps", 0.0, 100.0)


class StuckDetector(LeafSystem):
    """Low odometry speed held while moving is commanded (see the module docstring)."""

    def __init__(self, config: StuckDetectorConfig | None = None):
        super().__init__()
        self.config = config or StuckDetectorConfig()
        c = self.config
        self._velocity = self.DeclareVectorInputPort("base_velocity", 3)
        self._command = self.DeclareVectorInputPort("command", 3)
        self._paused = self.DeclareVectorInputPort("paused", 1)
        self._state = self.DeclareDiscreteState([0.0, 0.0, 0.0])  # [filtered vx, vy (m/s), held (s)]
        self.DeclarePeriodicDiscreteUpdateEvent(c.period_sec, 0.0, self._update)
        self._stuck = self.DeclareVectorOutputPort("stuck", 1, self._calc_stuck,
                                                   prerequisites_of_calc={self.xd_ticket()})
        self._speed = self.DeclareVectorOutputPort("speed", 1, self._calc_speed,
                                                   prerequisites_of_calc={self.xd_ticket()})

    def get_base_velocity_input_port(self):
        return self._velocity

    def get_command_input_port(self):
        return self._command

    def get_paused_input_port(self):
        return self._paused

    def get_stuck_output_port(self):
        return self._stuck

    def get_speed_output_port(self):
        return self._speed

    def _update(self, context, discrete_state) -> None:
        c = self.config
        fx, fy, held = context.get_discrete_state(self._state).get_value()
        v = self._velocity.Eval(context)
        alpha = 1.0 if c.filter_sec <= 0 else min(c.period_sec / c.filter_sec, 1.0)
        fx, fy = (1 - alpha) * fx + alpha * float(v[0]), (1 - alpha) * fy + alpha * float(v[1])
        speed = math.hypot(fx, fy)
        cmd = self._command.Eval(context)
        moving = math.hypot(float(cmd[0]), float(cmd[1])) > c.command_min_mps or abs(float(cmd[2])) > c.turn_min_radps
        paused = self._paused.Eval(context)[0] > 0.5
        held = held + c.period_sec if (moving and speed < c.speed_threshold_mps and not paused) else 0.0
        discrete_state.get_mutable_vector(self._state).SetFromVector([fx, fy, held])

    def _calc_stuck(self, context, output: BasicVector) -> None:
        held = context.get_discrete_state(self._state).GetAtIndex(2)
        output.SetAtIndex(0, 1.0 if held >= self.config.hold_sec - 1e-9 else 0.0)

    def _calc_speed(self, context, output: BasicVector) -> None:
        fx, fy, _ = context.get_discrete_state(self._state).get_value()
        output.SetAtIndex(0, math.hypot(fx, fy))
