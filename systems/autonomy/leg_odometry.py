"""`LegOdometry`: the base velocity from the legs' kinematics (the QRC 2024 Go2 paper, Sec. 6.2, Eqs. 2-3).

A stance foot is taken to stand still on the ground, so for each leg l

    v_l = -J_l(q) qdot_l - omega_B x p_BF_l(q)                    (v_WB_B estimate from leg l, m/s)
    v_odom = sum_l sigma_l v_l / sum_l sigma_l                     (sigma_l = 1 for a foot in contact)

with p_BF_l = p_BH_l + fk_l(q) the foot position in B (``leglab.systems.quadruped.leg_kinematics``), J_l its
Jacobian d p_BF_l / d q_l, omega_B the base angular velocity in B (a gyroscope's reading). With no foot in
contact the estimate is zero. Only joint angles and velocities, the gyro, the gravity direction (the IMU) and the
contact flags are used: the base velocity of the plant state is never read.

Rolling feet (``foot_radius_m`` > 0, an addition to the paper's Eq. 2): the Go2's foot is a sphere whose centre
(the point fk_l tracks) is not still when the foot rolls, its contact point is. Rolling without slipping moves the
centre at omega_calf x (-r g_B) (g_B the unit gravity direction in B, omega_calf = omega_B + (qd_thigh + qd_calf)
about the leg's pitch axis R_x(q_hip) e_y), which is added to v_l. Without it the estimate of a trotting Go2 reads
about 15 % low (``foot_radius_m = 0`` gives Eq. 2 as printed).

Frames: W world, B base (x forward, y left, z up), H hip frame of a leg (axes of B), F foot.

Ports:
  input  plant_state     nq + nv   (reads the base quaternion and w_WB_W, the joint q and qdot only)
  input  foot_contact    4         sigma_l in LEGS order
  output base_velocity   3         v_odom = v_WB_B estimate, m/s
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.models.go2 import FOOT_RADIUS, LEGS, P_BH
from leglab.systems.quadruped.leg_kinematics import foot_jacobian, foot_position, side_sign
from leglab.systems.quadruped.observation import rotation_wb


def leg_velocities(q_joints, qd_joints, w_B, g_B=None, foot_radius_m: float = 0.0) -> np.ndarray:
    """v_l (4 x 3, m/s in B) of Eq. 2 for joint angles and velocities in JOINTS order and omega_B (rad/s); with
    g_B (unit gravity direction in B) and foot_radius_m > 0, plus the rolling-foot term (module docstring)."""
    out = np.empty((4, 3))
    w_B = np.asarray(w_B, float)
    for i, leg in enumerate(LEGS):
        s = side_sign(leg)
        q_l, qd_l = q_joints[3 * i:3 * i + 3], qd_joints[3 * i:3 * i + 3]
        p_BF = P_BH[leg] + foot_position(q_l, s)
        out[i] = -foot_jacobian(q_l, s) @ qd_l - np.cross(w_B, p_BF)
        if foot_radius_m > 0 and g_B is not None:
            pitch_axis = np.array([0.0, np.cos(q_l[0]), np.sin(q_l[0])])  # R_x(q_hip) e_y
            w_calf = w_B + (qd_l[1] + qd_l[2]) * pitch_axis
            out[i] += np.cross(w_calf, -foot_radius_m * np.asarray(g_B, float))
    return out


def odometry_velocity(v_legs: np.ndarray, contact) -> np.ndarray:
    """Eq. 3: the mean of v_l over the legs in contact (zero when none is)."""
    sigma = np.asarray(contact, float) > 0.5
    return v_legs[sigma].mean(axis=0) if sigma.any() else np.zeros(3)


class LegOdometry(LeafSystem):
    """Base velocity from leg kinematics (see the module docstring)."""

    def __init__(self, *, nq: int, nv: int, q_indices, v_indices, foot_radius_m: float = FOOT_RADIUS):
        super().__init__()
        self.foot_radius_m = float(foot_radius_m)
        self.nq = int(nq)
        self.q_indices = np.asarray(q_indices, int)
        self.v_indices = np.asarray(v_indices, int) + self.nq  # into the state vector
        self._state = self.DeclareVectorInputPort("plant_state", self.nq + int(nv))
        self._contact = self.DeclareVectorInputPort("foot_contact", 4)
        self._output = self.DeclareVectorOutputPort("base_velocity", 3, self._calc)

    def get_plant_state_input_port(self):
        return self._state

    def get_foot_contact_input_port(self):
        return self._contact

    def get_base_velocity_output_port(self):
        return self._output

    def _calc(self, context, output: BasicVector) -> None:
        x = self._state.Eval(context)
        R_WB = rotation_wb(x[0:4])
        w_B = R_WB.T @ x[self.nq:self.nq + 3]
        g_B = -R_WB[2, :]  # R_WB^T [0, 0, -1]
        v_legs = leg_velocities(x[self.q_indices], x[self.v_indices], w_B, g_B, self.foot_radius_m)
        output.SetFromVector(odometry_velocity(v_legs, self._contact.Eval(context)))
