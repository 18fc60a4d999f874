"""`SwingFootTrajectory`: desired sole poses, velocities and accelerations of both feet from a `FootstepPlan`.

In single support of step s the swing foot goes from footstep F_{s-1} to F_{s+1} in T_ss: x, y, z-offset and yaw
follow a quintic (zero velocity and acceleration at both ends; or a cubic, zero velocity only) and the height
above the straight line between the two soles is a bump of apex ``step_height`` at mid-swing (default
64 h tau^3 (1 - tau)^3: zero velocity and acceleration at lift-off and touchdown; or the authors' quartic
16 h tau^2 (1 - tau)^2, zero velocity only). The stance foot, and both feet in double support, stay at their
footsteps (zero velocity and acceleration). Timeline: see `leglab.systems.planners.footstep_plan`.

Frames: W world (z up); F a foot's sole frame (origin at the sole centre on the contact plane). Feet stay flat
(roll = pitch = 0). Velocities and accelerations are spatial, Drake order [angular; translational], of F in W,
expressed in W (V_WF_W, A_WF_W).

Ports:
  input  footstep_plan              abstract FootstepPlan
  output left_foot_pose             6  [x, y, z, roll, pitch, yaw] of X_WL (m, rad)
  output left_foot_velocity         6  V_WL_W [w; v] (rad/s, m/s)
  output left_foot_acceleration     6  A_WL_W [alpha; a] (rad/s^2, m/s^2)
  output left_foot_in_contact       1  1.0 while the left foot is a stance foot, else 0.0
  output X_WL                       abstract RigidTransform of the left sole
  output right_foot_pose / right_foot_velocity / right_foot_acceleration / right_foot_in_contact / X_WR: same.
  output foot_references            abstract {foot: (pose, velocity, acceleration, in_contact)}: all of the above
                                    in one read (WalkingReference takes it)

Usage::

    swing = builder.AddNamedSystem("swing", SwingFootTrajectory(SwingFootConfig(step_height=0.05)))
    builder.Connect(planner.get_footstep_plan_output_port(), swing.get_footstep_plan_input_port())
    swing.get_foot_pose_output_port(LEFT)  # -> inverse-dynamics QP
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem, ValueProducer

from leglab.config import Check, validate_config
from leglab.systems.planners.footstep_plan import DOUBLE_SUPPORT, LEFT, RIGHT, FootstepPlan, wrap_angle


@dataclass
class SwingFootConfig:
    """Swing-foot trajectory shape."""

    step_height: float = 0.05
    """Apex height of the swing above the line between the two soles, m."""
    horizontal_profile: str = "quintic"
    """Time law of x, y, yaw (and the sole-to-sole height change): "quintic" (zero end velocity and
    acceleration) or "cubic" (zero end velocity)."""
    height_profile: str = "sextic"
    """Bump: "sextic" 64 h tau^3 (1-tau)^3 (zero end velocity and acceleration) or "quartic"
    16 h tau^2 (1-tau)^2 (zero end velocity)."""

    def validate(self, check: Check) -> None:
        check.range("step_height", 0.0, 0.5)
        check.choice("horizontal_profile", ("quintic", "cubic"))
        check.choice("height_profile", ("sextic", "quartic"))




def _time_law(tau: float, kind: str) -> tuple[float, float, float]:
    """s(tau), s'(tau), s''(tau) with s(0) = 0, s(1) = 1."""
    if kind == "cubic":
        return 3 * tau**2 - 2 * tau**3, 6 * tau - 6 * tau**2, 6 - 12 * tau
    return (10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4,
            60 * tau - 180 * tau**2 + 120 * tau**3)


def _bump(tau: float, kind: str) -> tuple[float, float, float]:
    """b(tau), b'(tau), b''(tau) with b(0) = b(1) = 0 and b(1/2) = 1."""
    if kind == "quartic":  # 16 tau^2 (1 - tau)^2
        return (16 * tau**2 * (1 - tau) ** 2, 32 * tau * (1 - tau) * (1 - 2 * tau),
                32 * (1 - 6 * tau + 6 * tau**2))
    # 64 tau^3 (1 - tau)^3
    u = tau * (1 - tau)
    du = 1 - 2 * tau
    return 64 * u**3, 192 * u**2 * du, 64 * (6 * u * du**2 - 6 * u**2)


def foot_references(plan: FootstepPlan, t: float, config: SwingFootConfig) -> dict[int, tuple]:
    """{foot: (pose6, velocity6, acceleration6, in_contact)} at time t (s); see the module docstring."""
    F = plan.footsteps
    info = plan.phase_at(t)
    s = info.step_index
    zero = np.zeros(6)
    out: dict[int, tuple] = {}

    def still(pose4):
        return (np.array([pose4[0], pose4[1], pose4[2], 0.0, 0.0, pose4[3]]), zero.copy(), zero.copy(), True)

    if s == 0:
        out[int(plan.feet[0])], out[int(plan.feet[1])] = still(F[0]), still(F[1])
        return out
    if info.phase == DOUBLE_SUPPORT or s + 1 >= plan.num_footsteps:
        out[int(plan.feet[s])] = still(F[s])
        nxt = min(s + 1, plan.num_footsteps - 1)
        out[int(plan.feet[nxt])] = still(F[nxt])
        if len(out) == 1:  # degenerate plan
            out[1 - int(plan.feet[s])] = still(F[s - 1])
        return out
    out[int(plan.feet[s])] = still(F[s])
    a, b = F[s - 1], F[s + 1]
    T = plan.ss_duration
    tau = float(np.clip(info.time_in_phase / T, 0.0, 1.0))
    sv, sd, sdd = _time_law(tau, config.horizontal_profile)
    bv, bd, bdd = _bump(tau, config.height_profile)
    delta = np.array([b[0] - a[0], b[1] - a[1], b[2] - a[2], float(wrap_angle(b[3] - a[3]))])
    p = np.array([a[0], a[1], a[2], a[3]]) + delta * sv
    v = delta * sd / T
    acc = delta * sdd / T**2
    h = config.step_height
    p[2] += h * bv
    v[2] += h * bd / T
    acc[2] += h * bdd / T**2
    pose = np.array([p[0], p[1], p[2], 0.0, 0.0, float(wrap_angle(p[3]))])
    vel = np.array([0.0, 0.0, v[3], v[0], v[1], v[2]])
    accel = np.array([0.0, 0.0, acc[3], acc[0], acc[1], acc[2]])
    out[info.swing_foot] = (pose, vel, accel, False)
    return out


class SwingFootTrajectory(LeafSystem):
    """Desired left/right sole motion from the footstep plan (see the module docstring).

    Ports:
      input  footstep_plan            abstract FootstepPlan
      output left_foot_pose           6  [x, y, z, roll, pitch, yaw], m, rad, W
      output left_foot_velocity       6  V_WL_W [w; v]
      output left_foot_acceleration   6  A_WL_W [alpha; a]
      output left_foot_in_contact     1  0/1
      output X_WL                     abstract RigidTransform
      output right_foot_*, X_WR       same for the right foot
      output foot_references          abstract {foot: (pose, velocity, acceleration, in_contact)}
    """

    def __init__(self, config: SwingFootConfig | None = None):
        super().__init__()
        self._config = config or SwingFootConfig()
        validate_config(self._config)
        self._plan_port = self.DeclareAbstractInputPort("footstep_plan", AbstractValue.Make(FootstepPlan()))
        # The law is evaluated once per (plan, time) in a cache entry that every output reads.
        self._cache = self.DeclareCacheEntry(
            "references", ValueProducer(allocate=lambda: AbstractValue.Make(dict()),
                                        calc=lambda c, value: value.set_value(self._calc_refs(c))),
            prerequisites_of_calc={self._plan_port.ticket(), self.time_ticket()})
        deps = {self._cache.ticket()}
        self._ports: dict[tuple[int, str], object] = {}
        for foot, side, letter in ((LEFT, "left", "L"), (RIGHT, "right", "R")):
            for i, kind in enumerate(("pose", "velocity", "acceleration")):
                self._ports[(foot, kind)] = self.DeclareVectorOutputPort(
                    f"{side}_foot_{kind}", 6,
                    lambda c, out, foot=foot, i=i: out.SetFromVector(self._refs(c)[foot][i]),
                    prerequisites_of_calc=deps)
            self._ports[(foot, "in_contact")] = self.DeclareVectorOutputPort(
                f"{side}_foot_in_contact", 1,
                lambda c, out, foot=foot: out.SetAtIndex(0, float(self._refs(c)[foot][3])),
                prerequisites_of_calc=deps)
            self._ports[(foot, "X")] = self.DeclareAbstractOutputPort(
                f"X_W{letter}", lambda: AbstractValue.Make(RigidTransform()),
                lambda c, value, foot=foot: value.set_value(self._transform(c, foot)),
                prerequisites_of_calc=deps)
        # all of the above in one value (one port read instead of eight; do not modify the arrays)
        self._refs_port = self.DeclareAbstractOutputPort(
            "foot_references", lambda: AbstractValue.Make(dict()),
            lambda c, value: value.set_value(self._refs(c)), prerequisites_of_calc=deps)

    @property
    def config(self) -> SwingFootConfig:
        return self._config

    def get_footstep_plan_input_port(self):
        return self._plan_port

    def get_foot_pose_output_port(self, foot: int):
        """foot: LEFT (0) or RIGHT (1)."""
        return self._ports[(foot, "pose")]

    def get_foot_velocity_output_port(self, foot: int):
        return self._ports[(foot, "velocity")]

    def get_foot_acceleration_output_port(self, foot: int):
        return self._ports[(foot, "acceleration")]

    def get_foot_in_contact_output_port(self, foot: int):
        return self._ports[(foot, "in_contact")]

    def get_foot_transform_output_port(self, foot: int):
        return self._ports[(foot, "X")]

    def get_foot_references_output_port(self):
        """Abstract {foot: (pose (6), velocity (6), acceleration (6), in_contact (bool))}: the values of the vector
        outputs in one read (the arrays are the cached ones: copy before modifying)."""
        return self._refs_port

    def _calc_refs(self, context) -> dict:
        return foot_references(self._plan_port.Eval(context), context.get_time(), self._config)

    def _refs(self, context) -> dict:
        return self._cache.Eval(context)

    def _transform(self, context, foot: int) -> RigidTransform:
        pose = self._refs(context)[foot][0]
        return RigidTransform(RotationMatrix.MakeZRotation(pose[5]), pose[:3])
