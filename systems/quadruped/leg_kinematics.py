"""Kinematics of one Go2 leg: hip abduction q1 about x, thigh pitch q2 and calf pitch q3 about y.

Frames: B base; H a leg's hip frame (origin at the hip joint, axes of B, unrotated). A foot position p_HF
(m, expressed in B's axes) is that of the foot body origin (the sphere centre is 2 mm behind it).

    p_HF = R_x(q1) [x_s, s d, z_s],   x_s = -l1 sin q2 - l2 sin(q2 + q3),  z_s = -l1 cos q2 - l2 cos(q2 + q3)

with d = HIP_OFFSET, s = +1 (left legs) or -1 (right legs), l1 = THIGH_LENGTH, l2 = CALF_LENGTH (URDF values).
The inverse is closed-form with the knee bent backwards (q3 < 0), the Go2's configuration.
"""

from __future__ import annotations

import math

import numpy as np

from leglab.models.go2 import CALF_LENGTH, HIP_OFFSET, THIGH_LENGTH


def side_sign(leg: str) -> float:
    """+1 for a left leg ("FL", "RL"), -1 for a right leg."""
    return 1.0 if leg[1] == "L" else -1.0


def foot_position(q_leg, sign: float) -> np.ndarray:
    """p_HF (3, m) of joint angles q_leg = [q1, q2, q3] (rad); sign = side_sign(leg)."""
    q1, q2, q3 = float(q_leg[0]), float(q_leg[1]), float(q_leg[2])
    x = -THIGH_LENGTH * math.sin(q2) - CALF_LENGTH * math.sin(q2 + q3)
    z = -THIGH_LENGTH * math.cos(q2) - CALF_LENGTH * math.cos(q2 + q3)
    y = sign * HIP_OFFSET
    c, s = math.cos(q1), math.sin(q1)
    return np.array([x, c * y - s * z, s * y + c * z])


def leg_ik(p_HF, sign: float) -> np.ndarray:
    """Joint angles [q1, q2, q3] (rad) that put the foot at p_HF (3, m); unreachable targets are pulled in
    to 98 % of the full leg length and at least the offset distance."""
    x, y, z = float(p_HF[0]), float(p_HF[1]), float(p_HF[2])
    d = sign * HIP_OFFSET
    r2 = max(y * y + z * z, d * d + 1e-6)
    L = math.sqrt(r2 - d * d)  # leg length projected on the leg plane
    q1 = math.atan2(z, y) - math.atan2(-L, d)
    reach = 0.98 * (THIGH_LENGTH + CALF_LENGTH)
    D = math.hypot(x, L)
    if D > reach:
        x, L, D = x * reach / D, L * reach / D, reach
    cos_q3 = (D * D - THIGH_LENGTH**2 - CALF_LENGTH**2) / (2 * THIGH_LENGTH * CALF_LENGTH)
    q3 = -math.acos(min(max(cos_q3, -1.0), 1.0))
    q2 = math.atan2(-x, L) - math.atan2(CALF_LENGTH * math.sin(q3), THIGH_LENGTH + CALF_LENGTH * math.cos(q3))
    return np.array([math.atan2(math.sin(q1), math.cos(q1)), q2, q3])


def foot_jacobian(q_leg, sign: float) -> np.ndarray:
    """d p_HF / d q_leg (3x3, m/rad), closed form."""
    q1, q2, q3 = float(q_leg[0]), float(q_leg[1]), float(q_leg[2])
    s2, c2, s23, c23 = math.sin(q2), math.cos(q2), math.sin(q2 + q3), math.cos(q2 + q3)
    x = -THIGH_LENGTH * s2 - CALF_LENGTH * s23
    z = -THIGH_LENGTH * c2 - CALF_LENGTH * c23
    d = sign * HIP_OFFSET
    c1, s1 = math.cos(q1), math.sin(q1)
    dx2, dz2 = -THIGH_LENGTH * c2 - CALF_LENGTH * c23, THIGH_LENGTH * s2 + CALF_LENGTH * s23
    dx3, dz3 = -CALF_LENGTH * c23, CALF_LENGTH * s23
    del x
    return np.array([[0.0, dx2, dx3],
                     [-s1 * d - c1 * z, -s1 * dz2, -s1 * dz3],
                     [c1 * d - s1 * z, c1 * dz2, c1 * dz3]])
