"""`WalkingMonitor`: decides when a walking episode ends, and why.

Checked every ``period_sec`` (a periodic discrete update); the first reason found is latched in the
Context's discrete state until the context is reset, so runs and the gym adapter read one stable value.

Reasons (``termination_reason`` output; names in ``REASON_NAMES``):
  NONE            0  still walking.
  FALL            1  CoM lower than ``min_com_height`` above the support sole, or the torso tilted more
                     than ``max_torso_tilt`` from the vertical.
  FEET_COLLISION  2  the two sole rectangles (projected on the ground, grown by ``feet_margin``) overlap
                     while both soles are lower than ``feet_collision_height`` above the lower one.
  MPC_FAILURE     3  the MPC status input is >= ``mpc_failure_status`` (IS-MPC: infeasible or failed) for
                     longer than ``mpc_failure_duration`` (default 0: the first failed solve).
  ID_INFEASIBLE   4  the inverse-dynamics status is STATUS_SOLVER_FAILED, or STATUS_COM_UNACHIEVED for
                     longer than ``id_unachieved_duration``.
  PLAN_FINISHED   5  the footstep plan is finished (plan_finished input > 0.5) and the robot stands: both
                     soles down (heights within ``stand_max_height_difference``) and the horizontal CoM speed
                     below ``stand_max_com_speed``.

Frames: W world (z up); S a sole frame (sole centre, foot yaw).

Ports:
  inputs
    com                 6   [p_WCom, v_WCom] (m, m/s), e.g. WalkingStateEstimator.com.
    feet_poses          8   [x, y, z, yaw] of left then right sole in W (m, rad).
    torso_up            3   z axis of the torso in W (unit vector), e.g. from the plant state.
    mpc_status          1   optional; MPC solver status code.
    id_status           1   optional; InverseDynamicsQp status.
    plan_finished       1   optional; 1 when the plan is done.
  outputs
    termination_reason  1   one of the codes above (latched).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from leglab.config import Check, validate_config
from leglab.systems.controllers.inverse_dynamics_qp import STATUS_COM_UNACHIEVED, STATUS_SOLVER_FAILED

NONE, FALL, FEET_COLLISION, MPC_FAILURE, ID_INFEASIBLE, PLAN_FINISHED, SIM_FAILURE = range(7)
REASON_NAMES = {NONE: "none", FALL: "fall", FEET_COLLISION: "feet_collision", MPC_FAILURE: "mpc_failure",
                ID_INFEASIBLE: "id_infeasible", PLAN_FINISHED: "plan_finished", SIM_FAILURE: "sim_failure"}
FAILURES = (FALL, FEET_COLLISION, MPC_FAILURE, ID_INFEASIBLE, SIM_FAILURE)


@dataclass
class WalkingMonitorConfig:
    """Failure thresholds."""

    period_sec: float = 0.01
    """How often the checks run, s."""
    min_com_height: float = 0.45
    """CoM height above the lower sole below which the robot has fallen, m (standing: ~0.70)."""
    max_torso_tilt: float = 0.7
    """Torso tilt from the vertical beyond which the robot has fallen, rad."""
    sole_half_length: float = 0.085
    """Half length of a sole rectangle, m."""
    sole_half_width: float = 0.0275
    """Half width of a sole rectangle, m."""
    sole_center_offset: float = 0.0
    """Offset of the rectangle centre from the sole frame origin along the sole x axis, m."""
    feet_margin: float = 0.005
    """Clearance below which the two sole rectangles count as colliding, m."""
    feet_collision_height: float = 0.04
    """Only soles closer than this in height can collide, m."""
    mpc_failure_status: float = 3.0
    """MPC status codes >= this are failures (IsMpc: 3 infeasible, 4 other failure; 1 inaccurate and
    2 max iterations are not)."""
    mpc_failure_duration: float = 0.0
    """How long the MPC status may stay >= mpc_failure_status before it counts as a failure, s (0: at once)."""
    id_unachieved_duration: float = 0.2
    """How long STATUS_COM_UNACHIEVED may persist before it counts as infeasible, s."""
    stop_when_plan_finished: bool = True
    """Report PLAN_FINISHED (ending the run) once the plan is done and the robot stands."""
    stand_max_com_speed: float = 0.1
    """Standing: horizontal CoM speed below this, m/s."""
    stand_max_height_difference: float = 0.03
    """Standing: the two soles' heights differ by less than this (both feet down; 0.03 leaves room for soles side
    by side across a 5 deg slope), m."""

    def validate(self, check: Check) -> None:
        check.range("period_sec", 1e-4, 1.0)
        check.range("feet_collision_height", 0.0, 1.0)
        check.range("feet_margin", -1.0, 1.0)
        check.range("mpc_failure_duration", 0.0, 100.0)
        check.range("mpc_failure_status", 0, 100)
        check.range("sole_center_offset", -1.0, 1.0)
        check.range("sole_half_length", 0.0, 1.0)
        check.range("sole_half_width", 0.0, 1.0)
        check.range("min_com_height", 0.0, 10.0)
        check.range("max_torso_tilt", 0.0, np.pi)
        check.range("id_unachieved_duration", 0.0)
        check.range("stand_max_com_speed", 0.0)
        check.range("stand_max_height_difference", 0.0)




def sole_corners(pose: np.ndarray, half_length: float, half_width: float, offset: float = 0.0) -> np.ndarray:
    """(4, 2) ground-plane corners of a sole rectangle with pose [x, y, z, yaw]."""
    c, s = np.cos(pose[3]), np.sin(pose[3])
    R = np.array([[c, -s], [s, c]])
    local = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [half_length, half_width] + [offset, 0.0]
    return pose[:2] + local @ R.T


def rectangle_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Separating-axis gap between convex polygons a, b ((n, 2) corners in order): > 0 apart, <= 0 overlapping.

    For rectangles it is the largest separation along the 4 edge normals (a lower bound on the distance).
    """
    gap = -np.inf
    for poly in (a, b):
        for i in range(len(poly)):
            edge = poly[(i + 1) % len(poly)] - poly[i]
            n = np.array([-edge[1], edge[0]]) / (np.linalg.norm(edge) + 1e-12)
            pa, pb = a @ n, b @ n
            gap = max(gap, pb.min() - pa.max(), pa.min() - pb.max())
    return float(gap)


class WalkingMonitor(LeafSystem):
    """Latches the first termination reason (see the module docstring)."""

    def __init__(self, config: WalkingMonitorConfig | None = None):
        super().__init__()
        self._config = config = config or WalkingMonitorConfig()
        validate_config(config)
        # sole centres farther apart than this cannot have overlapping rectangles (half diagonals plus the margin)
        self._reach = (2.0 * math.hypot(config.sole_half_length + abs(config.sole_center_offset), config.sole_half_width)
                       + config.feet_margin)
        self._com_port = self.DeclareVectorInputPort("com", 6)
        self._feet_port = self.DeclareVectorInputPort("feet_poses", 8)
        self._up_port = self.DeclareVectorInputPort("torso_up", 3)
        self._mpc_port = self.DeclareVectorInputPort("mpc_status", 1)
        self._id_port = self.DeclareVectorInputPort("id_status", 1)
        self._finished_port = self.DeclareVectorInputPort("plan_finished", 1)
        # state: [reason, time the ID has reported STATUS_COM_UNACHIEVED (s), time the MPC has failed (s)]
        self._state = self.DeclareDiscreteState(3)
        self.DeclarePeriodicDiscreteUpdateEvent(config.period_sec, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)
        self._reason_port = self.DeclareVectorOutputPort(
            "termination_reason", 1, lambda c, o: o.SetAtIndex(0, c.get_discrete_state(self._state).get_value()[0]),
            prerequisites_of_calc={self.discrete_state_ticket(self._state)})

    @property
    def config(self) -> WalkingMonitorConfig:
        return self._config

    def get_com_input_port(self):
        return self._com_port

    def get_feet_poses_input_port(self):
        return self._feet_port

    def get_torso_up_input_port(self):
        return self._up_port

    def get_mpc_status_input_port(self):
        return self._mpc_port

    def get_id_status_input_port(self):
        return self._id_port

    def get_plan_finished_input_port(self):
        return self._finished_port

    def get_termination_reason_output_port(self):
        return self._reason_port

    def reason(self, context) -> int:
        """The latched reason code in this system's context."""
        return int(context.get_discrete_state(self._state).get_value()[0])

    def check(self, context, unachieved_time: float, mpc_failed_time: float = 0.0) -> tuple[int, float, float]:
        """(reason, updated ID-unachieved time, updated MPC-failed time) from the inputs, without latching."""
        c = self._config
        com = self._com_port.Eval(context)
        feet = np.asarray(self._feet_port.Eval(context)).reshape(2, 4)
        up = np.asarray(self._up_port.Eval(context), float)
        if not (np.isfinite(com).all() and np.isfinite(feet).all() and np.isfinite(up).all()):
            return SIM_FAILURE, unachieved_time, mpc_failed_time  # a NaN/inf state: never a hang, never a "fall"
        # scalar checks on Python floats (a few numpy calls on 3-vectors cost more than the arithmetic)
        (xl, yl, zl, _), (xr, yr, zr, _) = feet.tolist()
        ux, uy, uz = up.tolist()
        low = min(zl, zr)
        tilt = math.acos(min(max(uz / (math.sqrt(ux * ux + uy * uy + uz * uz) + 1e-12), -1.0), 1.0))
        if float(com[2]) - low < c.min_com_height or tilt > c.max_torso_tilt:
            return FALL, unachieved_time, mpc_failed_time
        # the rectangles can only touch when the sole centres are closer than their half diagonals plus the margin
        if abs(zl - zr) < c.feet_collision_height and math.hypot(xl - xr, yl - yr) < self._reach:
            corners = [sole_corners(f, c.sole_half_length, c.sole_half_width, c.sole_center_offset) for f in feet]
            if rectangle_gap(*corners) < c.feet_margin:
                return FEET_COLLISION, unachieved_time, mpc_failed_time
        if self._mpc_port.HasValue(context):
            failed = self._mpc_port.Eval(context)[0] >= c.mpc_failure_status
            mpc_failed_time = mpc_failed_time + c.period_sec if failed else 0.0
            if failed and mpc_failed_time > c.mpc_failure_duration:
                return MPC_FAILURE, unachieved_time, mpc_failed_time
        if self._id_port.HasValue(context):
            status = int(round(float(self._id_port.Eval(context)[0])))
            if status == STATUS_SOLVER_FAILED:
                return ID_INFEASIBLE, unachieved_time, mpc_failed_time
            unachieved_time = unachieved_time + c.period_sec if status == STATUS_COM_UNACHIEVED else 0.0
            if unachieved_time > c.id_unachieved_duration:
                return ID_INFEASIBLE, unachieved_time, mpc_failed_time
        if (c.stop_when_plan_finished and self._finished_port.HasValue(context)
                and self._finished_port.Eval(context)[0] > 0.5 and self.stands(com, feet)):
            return PLAN_FINISHED, unachieved_time, mpc_failed_time
        return NONE, unachieved_time, mpc_failed_time

    def stands(self, com: np.ndarray, feet: np.ndarray) -> bool:
        """Both soles down (heights within ``stand_max_height_difference``) and the CoM nearly still (horizontal
        speed below ``stand_max_com_speed``), from com [p, v] (m, m/s) and feet (2, 4) [x, y, z, yaw]."""
        c = self._config
        return bool(abs(feet[0, 2] - feet[1, 2]) < c.stand_max_height_difference
                    and np.hypot(com[3], com[4]) < c.stand_max_com_speed)

    def _update(self, context, discrete_state) -> EventStatus:
        x = context.get_discrete_state(self._state).get_value().copy()
        if int(x[0]) == NONE:
            reason, x[1], x[2] = self.check(context, float(x[1]), float(x[2]))
            x[0] = reason
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)
        return EventStatus.Succeeded()
