"""`PathFollower`: walks a waypoint path with lateral artificial-potential-field obstacle avoidance (the QRC 2024
Go2 paper, Sec. 6.1, Eq. 1), at 10 Hz.

    v = v_tra + v_rep,   v_tra = (vx, 0, wz) from pure pursuit,   v_rep = (0, vy_rep, 0) from the range scan

Pure pursuit (instead of the paper's pre-trained path-following policy): the closest point of the path ahead of
the last one reached, a look-ahead point ``lookahead_m`` further along it, heading error e = angle to that point
minus the base yaw; wz = clip(yaw_gain e), vx = speed_mps max(cos e, 0) (zero when |e| > turn_in_place_rad).
Repulsion from each ray i (range r_i < influence_m, angle a_i in the scan frame), summed over the rays as an
integral over angle (d a / pi per ray):

    vy_rep = -repulsion_gain * sum_i (1 / r_i - 1 / influence_m) sin(a_i) (d a / pi),   clipped to +-vy_max_mps

Path following and avoidance act in separate dimensions (x / yaw against y), so they cannot cancel each other
(the paper's argument against local minima). The command is zero once the base is within goal_tolerance_m of
the last waypoint. The localization is the simulator's base pose (the paper: FAST-LIO2 lidar-inertial odometry).

Frames: W world; B base; the command is in B's heading frame.

Ports:
  input  plant_state  nq + nv  (reads the base position and quaternion)
  input  ranges       N        from RangeScan, m, at ``angles_rad``
  output command      3        [vx (m/s), vy (m/s), wz (rad/s)], held between updates
  output progress     1        arc length reached along the path, m
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from leglab.systems.autonomy.range_scan import base_pose_2d


@dataclass
class PathFollowerConfig:
    """Path following and obstacle avoidance."""

    period_sec: float = 0.1
    """Command update period, s (the paper: 10 Hz)."""
    speed_mps: float = 0.5
    """Forward speed on the path, m/s."""
    lookahead_m: float = 0.6
    """Pure-pursuit look-ahead along the path, m."""
    yaw_gain: float = 1.5
    """wz per rad of heading error, 1/s."""
    wz_max_radps: float = 1.0
    """Largest yaw-rate command, rad/s."""
    turn_in_place_rad: float = 1.0
    """Beyond this heading error the robot turns without walking forward, rad."""
    influence_m: float = 0.6
    """Obstacles closer than this repel, m."""
    repulsion_gain: float = 1.5
    """Repulsive gain, m^2/s (vy for 1/r - 1/r0 = 1 /m integrated over half the rays)."""
    vy_max_mps: float = 0.4
    """Largest lateral command, m/s."""
    goal_tolerance_m: float = 0.2
    """Stop within this of the last waypoint, m."""

    def validate(self, check) -> None:
        check.range("period_sec", 0.001, 10.0)
        check.range("speed_mps", 0.0, 5.0)
        check.range("lookahead_m", 0.01, 10.0)
        check.range("yaw_gain", 0.0, 100.0)
        check.range("wz_max_radps", 0.0, 10.0)
        check.range("turn_in_place_rad", 0.0, math.pi)
        check.range("influence_m", 0.01, 10.0)
        check.range("repulsion_gain", 0.0, 100.0)
        check.range("vy_max_mps", 0.0, 5.0)
        check.range("goal_tolerance_m", 0.0, 10.0)


def repulsive_vy(ranges, angles_rad, config: PathFollowerConfig) -> float:
    """vy_rep of the module docstring (m/s) for ranges (m) at scan angles (rad)."""
    r = np.asarray(ranges, float)
    a = np.asarray(angles_rad, float)
    da = (a[-1] - a[0]) / max(len(a) - 1, 1) if len(a) > 1 else math.pi
    near = r < config.influence_m
    push = (1.0 / np.maximum(r[near], 1e-3) - 1.0 / config.influence_m) * np.sin(a[near])
    vy = -config.repulsion_gain * float(np.sum(push)) * da / math.pi
    return float(np.clip(vy, -config.vy_max_mps, config.vy_max_mps))


class PathFollower(LeafSystem):
    """Pure pursuit along waypoints plus lateral repulsion (see the module docstring)."""

    def __init__(self, waypoints_m, config: PathFollowerConfig | None = None, *, nq: int, nv: int, angles_rad):
        super().__init__()
        self.config = config or PathFollowerConfig()
        self.waypoints = np.asarray(waypoints_m, float).reshape(-1, 2)
        if len(self.waypoints) < 2:
            raise ValueError("PathFollower needs at least two waypoints")
        seg = np.diff(self.waypoints, axis=0)
        self._seg_len = np.linalg.norm(seg, axis=1)
        self._cum = np.r_[0.0, np.cumsum(self._seg_len)]
        self.angles_rad = np.asarray(angles_rad, float)
        self.nq = int(nq)
        self._state = self.DeclareVectorInputPort("plant_state", self.nq + int(nv))
        self._ranges = self.DeclareVectorInputPort("ranges", len(self.angles_rad))
        self._memory = self.DeclareDiscreteState(np.zeros(4))  # [vx, vy, wz, progress (m)]
        self.DeclarePeriodicDiscreteUpdateEvent(self.config.period_sec, 0.0, self._update)
        self._command = self.DeclareVectorOutputPort("command", 3, self._calc_command,
                                                     prerequisites_of_calc={self.xd_ticket()})
        self._progress = self.DeclareVectorOutputPort("progress", 1, self._calc_progress,
                                                      prerequisites_of_calc={self.xd_ticket()})

    def get_plant_state_input_port(self):
        return self._state

    def get_ranges_input_port(self):
        return self._ranges

    def get_command_output_port(self):
        return self._command

    def get_progress_output_port(self):
        return self._progress

    @property
    def length_m(self) -> float:
        return float(self._cum[-1])

    def point_at(self, s: float) -> np.ndarray:
        """The path point at arc length s (m), clamped to the ends."""
        s = min(max(s, 0.0), self.length_m)
        i = min(int(np.searchsorted(self._cum, s, side="right")) - 1, len(self._seg_len) - 1)
        u = (s - self._cum[i]) / max(self._seg_len[i], 1e-9)
        return self.waypoints[i] + u * (self.waypoints[i + 1] - self.waypoints[i])

    def project(self, p, s_min: float = 0.0) -> float:
        """Arc length of the closest path point to p (2, m) not behind s_min - 1 m."""
        best, best_s = math.inf, s_min
        for i in range(len(self._seg_len)):
            a, b = self.waypoints[i], self.waypoints[i + 1]
            u = float(np.clip(np.dot(p - a, b - a) / max(self._seg_len[i] ** 2, 1e-12), 0.0, 1.0))
            s = self._cum[i] + u * self._seg_len[i]
            d = float(np.linalg.norm(a + u * (b - a) - p))
            if s >= s_min - 1.0 and d < best:
                best, best_s = d, s
        return best_s

    def command(self, x: float, y: float, yaw: float, ranges, s_prev: float = 0.0) -> tuple[np.ndarray, float]:
        """([vx, vy, wz], progress) for the pose (m, m, rad) and the scan."""
        c = self.config
        p = np.array([x, y])
        s = max(self.project(p, s_prev), s_prev)
        if np.linalg.norm(self.waypoints[-1] - p) < c.goal_tolerance_m:
            return np.zeros(3), self.length_m
        target = self.point_at(s + c.lookahead_m)
        e = math.atan2(target[1] - y, target[0] - x) - yaw
        e = math.atan2(math.sin(e), math.cos(e))
        wz = float(np.clip(c.yaw_gain * e, -c.wz_max_radps, c.wz_max_radps))
        vx = 0.0 if abs(e) > c.turn_in_place_rad else c.speed_mps * max(math.cos(e), 0.0)
        vy = repulsive_vy(ranges, self.angles_rad, c)
        return np.array([vx, vy, wz]), s

    def _update(self, context, discrete_state) -> None:
        s_prev = context.get_discrete_state(self._memory).GetAtIndex(3)
        cmd, s = self.command(*base_pose_2d(self._state.Eval(context), self.nq), self._ranges.Eval(context), s_prev)
        discrete_state.get_mutable_vector(self._memory).SetFromVector(np.r_[cmd, s])

    def _calc_command(self, context, output) -> None:
        output.SetFromVector(context.get_discrete_state(self._memory).get_value()[:3])

    def _calc_progress(self, context, output) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._memory).GetAtIndex(3))
