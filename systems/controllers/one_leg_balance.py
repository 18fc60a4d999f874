"""Model-based one-leg balance: references for the whole-body inverse-dynamics QP.

The RoboCup one-leg thesis learns to stand on one leg; this system does it by model, feeding
``InverseDynamicsQp`` (``systems/controllers/inverse_dynamics_qp.py``) a time schedule:

  t in [0, settle)                   both feet in stance, CoM held at its initial position
  t in [settle, settle + shift)      CoM (x, y) moves along a quintic to the support sole centre (+ offset)
  t in [.., .. + dwell)              CoM held over the support sole, both feet still in stance
  t >= lift_start                    the other foot is in swing: its sole centre rises along a quintic by
                                     ``lift_height_m`` in ``lift_sec`` (x, y, orientation held), then holds

The CoM height reference stays at its initial value; the torso reference is level with yaw 0. All
references are functions of time only (no state): pushes and model errors are the QP's PD terms' business.

Frames: W world (z up), S sole frames (origin at the sole centre ``SOLE_CENTER_F``, axes of the foot body),
Com centre of mass.

Ports (the ``InverseDynamicsQp`` input layouts):
  output ``com_desired``         9   [p_WCom_d (m), v_WCom_d (m/s), a_WCom_d (m/s^2)], in W.
  output ``left_foot_desired``   18  [p_WS, rpy_WS, v_WS, w_WS, a_WS, alpha_WS], in W.
  output ``right_foot_desired``  18  same, right foot.
  output ``contact_mode``        2   [left in stance, right in stance] (1 or 0).
  output ``torso_desired``       3   rpy_WT desired (rad).
  output ``phase``               1   0 settle, 1 shift, 2 dwell, 3 lift, 4 hold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import LeafSystem

from leglab.errors import check_choice, check_range

SIDES = ("left", "right")
PHASE_SETTLE, PHASE_SHIFT, PHASE_DWELL, PHASE_LIFT, PHASE_HOLD = range(5)


@dataclass
class OneLegBalanceConfig:
    """Schedule of the model-based one-leg balance (times in s, lengths in m)."""

    support_foot: str = "left"
    """The foot that stays on the ground: "left" or "right" (the other one is lifted)."""
    settle_sec: float = 0.5
    """Both feet down, CoM held, before the shift starts [s]."""
    shift_sec: float = 1.5
    """Duration of the CoM shift over the support sole [s]."""
    dwell_sec: float = 0.3
    """Pause with the CoM over the support sole before the other foot is lifted [s]."""
    lift_sec: float = 1.0
    """Duration of the lift [s]."""
    lift_height_m: float = 0.05
    """Height the lifted sole centre rises by [m] (the thesis's foot-height target: 5 cm)."""
    com_offset_x_m: float = 0.0
    """CoM target x relative to the support sole centre, along the sole's x axis [m]."""
    com_offset_y_m: float = 0.0
    """CoM target y relative to the support sole centre, towards the lifted foot when > 0 [m]."""

    def validate(self, check) -> None:
        check.choice("support_foot", SIDES)
        check.range("settle_sec", 0.0, 60.0)
        check.range("shift_sec", 0.05, 60.0)
        check.range("dwell_sec", 0.0, 60.0)
        check.range("lift_sec", 0.05, 60.0)
        check.range("lift_height_m", 0.0, 0.3)
        check.range("com_offset_x_m", -0.1, 0.1)
        check.range("com_offset_y_m", -0.05, 0.05)

    @property
    def lift_start_sec(self) -> float:
        """Time the other foot leaves the ground [s]."""
        return self.settle_sec + self.shift_sec + self.dwell_sec

    @property
    def hold_start_sec(self) -> float:
        """Time the lifted foot reaches its height [s]."""
        return self.lift_start_sec + self.lift_sec


def quintic(tau: float) -> tuple[float, float, float]:
    """(s, ds/dtau, d2s/dtau2) of the rest-to-rest quintic 10 tau^3 - 15 tau^4 + 6 tau^5, tau clipped to [0, 1]."""
    t = min(max(tau, 0.0), 1.0)
    return (t ** 3 * (10 - 15 * t + 6 * t ** 2), 30 * t ** 2 * (1 - t) ** 2, 60 * t * (1 - t) * (1 - 2 * t))


class OneLegBalanceController(LeafSystem):
    """Time-scheduled references for standing on one leg (see the module docstring).

    :param plant: the finalized plant (its nominal configuration gives the initial CoM and sole poses).
    :param foot_bodies: (left, right) foot bodies.
    :param sole_center_F: sole centre in the foot frame [m].
    :param q_nominal: the standing configuration the schedule starts from.
    """

    def __init__(self, plant: MultibodyPlant, foot_bodies, sole_center_F: np.ndarray, q_nominal: np.ndarray,
                 config: OneLegBalanceConfig | None = None):
        super().__init__()
        self._config = c = config or OneLegBalanceConfig()
        check_choice("support_foot", c.support_foot, SIDES)
        check_range("lift_height_m", c.lift_height_m, 0.0, 0.3)
        self._support = SIDES.index(c.support_foot)
        self._lift = 1 - self._support
        ctx = plant.CreateDefaultContext()
        plant.SetPositions(ctx, q_nominal)
        X_FS = RigidTransform(np.asarray(sole_center_F, float))
        self._X_WS0 = [plant.EvalBodyPoseInWorld(ctx, b) @ X_FS for b in foot_bodies]
        self._com0 = plant.CalcCenterOfMassPositionInWorld(ctx)
        X_sup = self._X_WS0[self._support]
        towards_lift = np.sign(self._X_WS0[self._lift].translation()[1] - X_sup.translation()[1]) or 1.0
        offset_S = np.array([c.com_offset_x_m, towards_lift * c.com_offset_y_m, 0.0])
        self._com_target = X_sup.translation() + X_sup.rotation().matrix() @ offset_S
        self._com_target[2] = self._com0[2]
        self._rpy0 = [RollPitchYaw(X.rotation()).vector() for X in self._X_WS0]
        deps = {self.time_ticket()}
        self._com_port = self.DeclareVectorOutputPort("com_desired", 9, self._calc_com, prerequisites_of_calc=deps)
        self._foot_ports = [
            self.DeclareVectorOutputPort(f"{side}_foot_desired", 18,
                                         lambda ctx_, out, i=i: self._calc_foot(ctx_, out, i),
                                         prerequisites_of_calc=deps)
            for i, side in enumerate(SIDES)]
        self._contact_port = self.DeclareVectorOutputPort("contact_mode", 2, self._calc_contact,
                                                          prerequisites_of_calc=deps)
        self._torso_port = self.DeclareVectorOutputPort(
            "torso_desired", 3, lambda ctx_, out: out.SetFromVector(np.zeros(3)), prerequisites_of_calc=deps)
        self._phase_port = self.DeclareVectorOutputPort(
            "phase", 1, lambda ctx_, out: out.SetAtIndex(0, float(self.phase_at(ctx_.get_time()))),
            prerequisites_of_calc=deps)

    @property
    def config(self) -> OneLegBalanceConfig:
        return self._config

    @property
    def support_index(self) -> int:
        """0 when the left foot supports, 1 for the right."""
        return self._support

    def get_com_desired_output_port(self):
        return self._com_port

    def get_foot_desired_output_port(self, i: int):
        return self._foot_ports[i]

    def get_contact_mode_output_port(self):
        return self._contact_port

    def get_torso_desired_output_port(self):
        return self._torso_port

    def get_phase_output_port(self):
        return self._phase_port

    def phase_at(self, t: float) -> int:
        c = self._config
        if t < c.settle_sec:
            return PHASE_SETTLE
        if t < c.settle_sec + c.shift_sec:
            return PHASE_SHIFT
        if t < c.lift_start_sec:
            return PHASE_DWELL
        if t < c.hold_start_sec:
            return PHASE_LIFT
        return PHASE_HOLD

    def lift_height_at(self, t: float) -> float:
        """Commanded rise of the lifted sole centre above its standing height at time t [m]."""
        c = self._config
        return c.lift_height_m * quintic((t - c.lift_start_sec) / c.lift_sec)[0]

    def _calc_com(self, context, output) -> None:
        c = self._config
        T = c.shift_sec
        s, ds, dds = quintic((context.get_time() - c.settle_sec) / T)
        d = self._com_target - self._com0
        output.SetFromVector(np.concatenate([self._com0 + s * d, ds / T * d, dds / T ** 2 * d]))

    def _calc_foot(self, context, output, i: int) -> None:
        c = self._config
        X = self._X_WS0[i]
        p = X.translation().copy()
        v = np.zeros(3)
        a = np.zeros(3)
        if i == self._lift:
            T = c.lift_sec
            s, ds, dds = quintic((context.get_time() - c.lift_start_sec) / T)
            h = c.lift_height_m
            p[2] += s * h
            v[2] = ds / T * h
            a[2] = dds / T ** 2 * h
        output.SetFromVector(np.concatenate([p, self._rpy0[i], v, np.zeros(3), a, np.zeros(3)]))

    def _calc_contact(self, context, output) -> None:
        mode = np.ones(2)
        if context.get_time() >= self._config.lift_start_sec:
            mode[self._lift] = 0.0
        output.SetFromVector(mode)


class ResidualTorque(LeafSystem):
    """A learned residual on top of the QP's torques: tau = tau_qp + scatter(a * limit) on the action joints.

    The QP commands joint torques (it has no joint position targets), so the residual policy's action, in
    [-1, 1] with 0 adding nothing, is added to the QP's torque of each action joint, scaled by ``limit``; the
    sum is clipped to the effort limits.

    :param action_actuators: actuator index (actuator order) of each action joint.
    :param limit: per action joint, the residual torque of |action| = 1 [N m].
    :param effort_limit: per actuator, the clip of the sum [N m].

    Ports:
      input  ``tau_qp``       nu    the QP's torques [N m], actuator order.
      input  ``action``       n_a   residual actions in [-1, 1] (clipped).
      output ``tau_command``  nu    tau_qp + residual, clipped [N m].
    """

    def __init__(self, action_actuators, limit, effort_limit):
        super().__init__()
        self._act = np.asarray(action_actuators, int)
        self._limit = np.asarray(limit, float)
        self._effort = np.asarray(effort_limit, float)
        if len(self._limit) != len(self._act):
            raise ValueError("limit needs one entry per action joint")
        nu = len(self._effort)
        self._tau_port = self.DeclareVectorInputPort("tau_qp", nu)
        self._action_port = self.DeclareVectorInputPort("action", len(self._act))
        self._out = self.DeclareVectorOutputPort("tau_command", nu, self._calc)

    def get_tau_qp_input_port(self):
        return self._tau_port

    def get_action_input_port(self):
        return self._action_port

    def get_tau_command_output_port(self):
        return self._out

    def _calc(self, context, output) -> None:
        tau = np.array(self._tau_port.Eval(context), float)
        tau[self._act] += np.clip(self._action_port.Eval(context), -1.0, 1.0) * self._limit
        output.SetFromVector(np.clip(tau, -self._effort, self._effort))
