"""`EscapeStrategy`: randomized escape from a stuck state (the QRC 2024 Go2 paper, Sec. 6.3 and Appendix B).

While not escaping the navigation command passes through. When ``stuck`` rises, an escape starts: a random
command is drawn and held for ``hold_sec`` (the paper: 0.3 s); at the end of each hold the robot is re-evaluated:
if the filtered odometry speed exceeds ``escaped_speed_mps`` (and at least ``min_escape_sec`` has passed), the
escape ends and navigation resumes; else a new command is drawn. An escape also ends after ``max_escape_sec``.

Strategies (over vx, vy in m/s and wz in rad/s, limits [min, max] from the config):
  ``random_choice``   uniform over the 27 commands {min, 0, max}^3 (Eq. 5)
  ``random_uniform``  uniform in the box [vx_min, vx_max] x [vy_min, vy_max] x [wz_min, wz_max]

Randomness: the seed is a numeric parameter of the Context (``set_seed``) and draw k uses
``numpy.random.default_rng([seed, k])`` with the draw counter k in discrete state: no hidden generator, the same
seed and inputs give the same commands.

Ports:
  input  stuck               1  from StuckDetector (> 0.5: stuck)
  input  speed               1  filtered odometry speed, m/s
  input  navigation_command  3  [vx, vy, wz] of the path follower
  output command             3  the command to the locomotion (escape or navigation)
  output escaping            1  1.0 while an escape runs
  output escape_count        1  escapes started so far
"""

from __future__ import annotations

from dataclasses import dataclass, field

import itertools

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

STRATEGIES = ("random_choice", "random_uniform")


@dataclass
class EscapeConfig:
    """The escape strategy."""

    strategy: str = "random_choice"
    """random_choice (27 commands {min, 0, max}^3) or random_uniform (uniform in the limits)."""
    period_sec: float = 0.02
    """Update period, s."""
    hold_sec: float = 0.3
    """Each random command is held this long, s (the paper: 0.3)."""
    vx_limits_mps: list[float] = field(default_factory=lambda: [-0.4, 0.6])
    """[min, max] forward speed, m/s (the shipped low-speed policy tracks up to about 0.7 m/s)."""
    vy_limits_mps: list[float] = field(default_factory=lambda: [-0.4, 0.4])
    """[min, max] lateral speed, m/s."""
    wz_limits_radps: list[float] = field(default_factory=lambda: [-1.0, 1.0])
    """[min, max] yaw rate, rad/s."""
    escaped_speed_mps: float = 0.15
    """Escaped when the filtered odometry speed exceeds this at a re-evaluation, m/s."""
    min_escape_sec: float = 0.6
    """An escape lasts at least this long, s."""
    max_escape_sec: float = 10.0
    """... and at most this long, s."""

    def validate(self, check) -> None:
        check.choice("strategy", STRATEGIES)
        check.range("period_sec", 0.001, 1.0)
        check.range("hold_sec", 0.001, 60.0)
        check.range("vx_limits_mps", -5.0, 5.0)
        check.range("vy_limits_mps", -5.0, 5.0)
        check.range("wz_limits_radps", -10.0, 10.0)
        check.range("escaped_speed_mps", 0.0, 5.0)
        check.range("min_escape_sec", 0.0, 60.0)
        check.range("max_escape_sec", self.min_escape_sec, 600.0)
        for name in ("vx_limits_mps", "vy_limits_mps", "wz_limits_radps"):
            lo_hi = getattr(self, name)
            if len(lo_hi) != 2 or lo_hi[0] > lo_hi[1]:
                check.fail(name, "needs [min, max] with min <= max")


def choice_commands(config: EscapeConfig) -> np.ndarray:
    """The 27 commands {min, 0, max}^3 of random_choice (27 x 3)."""
    axes = [(lim[0], 0.0, lim[1]) for lim in (config.vx_limits_mps, config.vy_limits_mps, config.wz_limits_radps)]
    return np.array(list(itertools.product(*axes)), float)


def draw_command(config: EscapeConfig, seed: int, k: int) -> np.ndarray:
    """Draw k of the strategy for ``seed`` (a pure function of its arguments)."""
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, int(k)])
    if config.strategy == "random_choice":
        table = choice_commands(config)
        return table[int(rng.integers(len(table)))].copy()
    lo = np.array([config.vx_limits_mps[0], config.vy_limits_mps[0], config.wz_limits_radps[0]])
    hi = np.array([config.vx_limits_mps[1], config.vy_limits_mps[1], config.wz_limits_radps[1]])
    return rng.uniform(lo, hi)


# discrete state layout
_ACTIVE, _HOLD_T, _ESCAPE_T, _DRAWS, _COUNT, _CMD = 0, 1, 2, 3, 4, slice(5, 8)


class EscapeStrategy(LeafSystem):
    """Random escape commands while stuck (see the module docstring)."""

    def __init__(self, config: EscapeConfig | None = None, *, seed: int = 0):
        super().__init__()
        self.config = config or EscapeConfig()
        if self.config.strategy not in STRATEGIES:
            raise ValueError(f"strategy={self.config.strategy!r}; allowed: {', '.join(STRATEGIES)}")
        self._stuck = self.DeclareVectorInputPort("stuck", 1)
        self._speed = self.DeclareVectorInputPort("speed", 1)
        self._navigation = self.DeclareVectorInputPort("navigation_command", 3)
        self._seed = self.DeclareNumericParameter(BasicVector([float(seed)]))
        self._state = self.DeclareDiscreteState(np.zeros(8))
        self.DeclarePeriodicDiscreteUpdateEvent(self.config.period_sec, 0.0, self._update)
        self._command = self.DeclareVectorOutputPort("command", 3, self._calc_command)
        self._escaping = self.DeclareVectorOutputPort("escaping", 1, self._calc_escaping,
                                                      prerequisites_of_calc={self.xd_ticket()})
        self._count = self.DeclareVectorOutputPort("escape_count", 1, self._calc_count,
                                                   prerequisites_of_calc={self.xd_ticket()})

    def get_stuck_input_port(self):
        return self._stuck

    def get_speed_input_port(self):
        return self._speed

    def get_navigation_command_input_port(self):
        return self._navigation

    def get_command_output_port(self):
        return self._command

    def get_escaping_output_port(self):
        return self._escaping

    def get_escape_count_output_port(self):
        return self._count

    def set_seed(self, context, seed: int) -> None:
        """Sets the seed of the draws in this system's context."""
        context.get_mutable_numeric_parameter(0).SetAtIndex(0, float(seed))

    def seed(self, context) -> int:
        return int(context.get_numeric_parameter(0).GetAtIndex(0))

    def _draw(self, context, s: np.ndarray) -> None:
        s[_CMD] = draw_command(self.config, self.seed(context), int(s[_DRAWS]))
        s[_DRAWS] += 1
        s[_HOLD_T] = 0.0

    def _update(self, context, discrete_state) -> None:
        c = self.config
        s = context.get_discrete_state(self._state).get_value().copy()
        if s[_ACTIVE] < 0.5:
            if self._stuck.Eval(context)[0] > 0.5:
                s[_ACTIVE], s[_ESCAPE_T] = 1.0, 0.0
                s[_COUNT] += 1
                self._draw(context, s)
        else:
            s[_HOLD_T] += c.period_sec
            s[_ESCAPE_T] += c.period_sec
            if s[_HOLD_T] >= c.hold_sec - 1e-9:  # re-evaluate at the end of each hold
                escaped = self._speed.Eval(context)[0] > c.escaped_speed_mps and s[_ESCAPE_T] >= c.min_escape_sec - 1e-9
                if escaped or s[_ESCAPE_T] >= c.max_escape_sec - 1e-9:
                    s[_ACTIVE], s[_HOLD_T] = 0.0, 0.0
                    s[_CMD] = 0.0
                else:
                    self._draw(context, s)
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)

    def _calc_command(self, context, output: BasicVector) -> None:
        s = context.get_discrete_state(self._state).get_value()
        output.SetFromVector(s[_CMD] if s[_ACTIVE] > 0.5 else self._navigation.Eval(context))

    def _calc_escaping(self, context, output: BasicVector) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._state).GetAtIndex(_ACTIVE))

    def _calc_count(self, context, output: BasicVector) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._state).GetAtIndex(_COUNT))
