"""Kinematics of one Go2 leg: hip abduction q1 about x, thigh pitch q2 and calf pitch q3 about y.

Frames: B base; H a leg's hip frame (origin at the hip joint, axes of B, unrotated). A foot position p_HF
(m, expressed in B's axes) is that of the foot body origin (the sphere centre is 2 mm behind it).

    p_HF = R_x(q1) [x_s, s d, z_s],   x_s = -l1 sin q2 - l2 sin(q2 + q3),  z_s = -l1 cos q2 - l2 cos(q2 + q3)

with d = HIP_OFFSET, s = +1 (left legs) or -1 (right legs), l1 = THIGH_LENGTH, l2 = CALF_LENGTH (URDF values).
The inverse is closed-form with the knee bent backwards (q3 < 0), the Go2's configuration.
"""

from __future__ import annotations

import numpy as np

from leglab.models.go2 import CALF_LENGTH, HIP_OFFSET, THIGH_LENGTH


def side_sign(leg: str) -> float:
    """+1 for a left leg ("FL", "RL"), -1 for a right leg."""
    return 1.0 if leg[1] == "L" else -1.0


def foot_position(q_leg: np.ndarray, sign: float) -> np.ndarray:
    """p_HF (3, m) of joint angles q_leg = [q1, q2, q3] (rad); sign = side_sign(leg)."""
    q1, q2, q3 = q_leg
    x = -THIGH_LENGTH * np.sin(q2) - CALF_LENGTH * np.sin(q2 + q3)
    z = -THIGH_LENGTH * np.cos(q2) - CALF_LENGTH * np.cos(q2 + q3)
    y = sign * HIP_OFFSET
    c, s = np.cos(q1), np.sin(q1)
    return np.array([x, c * y - s * z, s * y + c * z])


def leg_ik(p_HF: np.ndarray, sign: float) -> np.ndarray:
    """Joint angles [q1, q2, q3] (rad) that put the foot at p_HF (3, m); unreachable targets are pulled in
    to 98 % of the full leg length and at least the offset distance."""
    x, y, z = p_HF
    d = sign * HIP_OFFSET
    r2 = max(y * y + z * z, d * d + 1e-6)
    L = np.sqrt(r2 - d * d)  # leg length projected on the leg plane
    q1 = np.arctan2(z, y) - np.arctan2(-L, d)
    reach = 0.98 * (THIGH_LENGTH + CALF_LENGTH)
    D = np.hypot(x, L)
    if D > reach:
        x, L, D = x * reach / D, L * reach / D, reach
    cos_q3 = (D * D - THIGH_LENGTH**2 - CALF_LENGTH**2) / (2 * THIGH_LENGTH * CALF_LENGTH)
    q3 = -np.arccos(np.clip(cos_q3, -1.0, 1.0))
    q2 = np.arctan2(-x, L) - np.arctan2(CALF_LENGTH * np.sin(q3), THIGH_LENGTH + CALF_LENGTH * np.cos(q3))
    return np.array([np.arctan2(np.sin(q1), np.cos(q1)), q2, q3])


def foot_jacobian(q_leg: np.ndarray, sign: float, eps: float = 1e-6) -> np.ndarray:
    """d p_HF / d q_leg (3x3, m/rad), central differences of foot_position."""
    J = np.empty((3, 3))
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = eps
        J[:, j] = (foot_position(q_leg + dq, sign) - foot_position(q_leg - dq, sign)) / (2 * eps)
    return J
