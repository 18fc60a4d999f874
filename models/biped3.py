"""Three-link planar biped (the three-link biped study): closed-form dynamics, impact map and a MultibodyPlant twin.

Model: two legs and a torso meeting at the hip, three point masses (m1 at the middle of the stance
leg, m2 at the middle of the swing leg, m3 at the middle of the torso), point feet, walking in the
sagittal x-z plane of the world frame W (x forward, z up, gravity -z). Coordinates (absolute angles
from the vertical, positive = rotation from +z towards +x, i.e. about +y in Drake):

* q1: stance leg, angle of the vector stance foot -> hip;
* q2: swing leg, angle of the vector swing foot -> hip;
* q3: torso, angle of the vector hip -> torso top (q3 > 0 leans forward).

With the stance foot St at the origin: p_StHip = l1 (sin q1, cos q1),
p_StSwingFoot = p_StHip - l2 (sin q2, cos q2), p_StM3 = p_StHip + l3/2 (sin q3, cos q3).

Swing dynamics (Lagrange, derived once with sympy; the closed forms below are checked against a
MultibodyPlant of the same model in tests/test_biped3_model.py)::

    M(q) q'' + C(q, q') q' + G(q) = B u + J_Hip(q)^T F_Hip_W,    B = [[1, 0], [0, 1], [-1, -1]]

u1 acts between torso and stance leg, u2 between torso and swing leg [N m]; F_Hip_W is an external
force on the hip [N] (pushes, the study's 2.3.1).

Impact (heel strike): perfectly plastic, impulsive, at the swing foot (Grizzle / Westervelt): in
extended coordinates qe = (q, x_St, z_St) the post-impact velocity solves
``[De, -E^T; E, 0] [qe'+; F] = [De qe'-; 0]`` (E: swing-foot Jacobian), which conserves the angular
momentum about the impact point; then the legs are relabelled, (q1, q2, q3)+ = (q2, q1, q3)- (seed
eq. 10), and the stance foot moves to the old swing foot. The kinetic energy lost equals
1/2 (qe'- - qe'+)^T De (qe'- - qe'+) (Carnot).

Default parameters: the EPFL MICRO-507 three-link biped used by the three-link biped study (m1 = m2 = 7 kg,
m3 = 17 kg, l1 = l2 = 0.5 m, l3 = 0.35 m, g = 9.81 m/s^2).

Frames: W world, St stance foot, Hip hip joint, Sw swing foot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, PrismaticJoint, RevoluteJoint, RotationalInertia, SpatialInertia

from leglab.config import Check

B_MATRIX = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]])
"""Actuation matrix B: tau = B u (u1 torso/stance leg, u2 torso/swing leg)."""


@dataclass
class Biped3Params:
    """Physical parameters of the three-link biped (three-link biped study / EPFL MICRO-507 values)."""

    m1: float = 7.0
    """Point mass at the middle of the stance leg [kg]."""
    m2: float = 7.0
    """Point mass at the middle of the swing leg [kg] (legs swap roles at impact: keep m2 == m1)."""
    m3: float = 17.0
    """Point mass at the middle of the torso [kg]."""
    l1: float = 0.5
    """Stance leg length, foot to hip [m]."""
    l2: float = 0.5
    """Swing leg length, foot to hip [m] (keep l2 == l1)."""
    l3: float = 0.35
    """Torso length, hip to top [m]; m3 sits at l3 / 2."""
    g: float = 9.81
    """Gravitational acceleration [m/s^2]."""


    def validate(self, check: Check) -> None:
        """Non-physical values or legs that differ (relabelling needs twins) are rejected."""
        for name in ("m1", "m2", "m3"):
            check.range(name, 1e-6, 1e4)
        for name in ("l1", "l2", "l3"):
            check.range(name, 1e-6, 100.0)
        check.range("g", 0.0, 100.0)
        if abs(self.m1 - self.m2) > 1e-12 or abs(self.l1 - self.l2) > 1e-12:
            check.fail("m2", f"the legs must be identical (m1={self.m1}, m2={self.m2}, l1={self.l1}, l2={self.l2}): "
                             "the impact map swaps the stance and swing legs")


# ---------------------------------------------------------------------------------------------
# Closed-form dynamics (plain floats: ~10x faster than numpy for 3x3 inside a Python LeafSystem).
# ---------------------------------------------------------------------------------------------
def mass_matrix(q, p: Biped3Params) -> np.ndarray:
    """M(q), 3x3 [kg m^2]."""
    q1, q2, q3 = float(q[0]), float(q[1]), float(q[2])
    a = p.l1 ** 2 * (p.m1 / 4 + p.m2 + p.m3)
    b = -p.l1 * p.l2 * p.m2 * math.cos(q1 - q2) / 2
    c = p.l1 * p.l3 * p.m3 * math.cos(q1 - q3) / 2
    return np.array([[a, b, c], [b, p.l2 ** 2 * p.m2 / 4, 0.0], [c, 0.0, p.l3 ** 2 * p.m3 / 4]])


def coriolis_matrix(q, dq, p: Biped3Params) -> np.ndarray:
    """C(q, q') (Christoffel form, so M' - 2C is skew), 3x3 [kg m^2/s]."""
    q1, q2, q3 = float(q[0]), float(q[1]), float(q[2])
    d1, d2, d3 = float(dq[0]), float(dq[1]), float(dq[2])
    s12 = p.l1 * p.l2 * p.m2 * math.sin(q1 - q2) / 2
    s13 = p.l1 * p.l3 * p.m3 * math.sin(q1 - q3) / 2
    return np.array([[0.0, -s12 * d2, s13 * d3], [s12 * d1, 0.0, 0.0], [-s13 * d1, 0.0, 0.0]])


def gravity_vector(q, p: Biped3Params) -> np.ndarray:
    """G(q) = dV/dq, 3 [N m]."""
    q1, q2, q3 = float(q[0]), float(q[1]), float(q[2])
    return np.array([
        -p.g * p.l1 * (p.m1 / 2 + p.m2 + p.m3) * math.sin(q1),
        p.g * p.l2 * p.m2 * math.sin(q2) / 2,
        -p.g * p.l3 * p.m3 * math.sin(q3) / 2,
    ])


def hip_jacobian(q, p: Biped3Params) -> np.ndarray:
    """J_Hip = d p_StHip / dq, 2x3 (rows x, z)."""
    q1 = float(q[0])
    return np.array([[p.l1 * math.cos(q1), 0.0, 0.0], [-p.l1 * math.sin(q1), 0.0, 0.0]])


def forward_dynamics(q, dq, u, p: Biped3Params, F_Hip_W=(0.0, 0.0)) -> tuple[float, float, float]:
    """q'' [rad/s^2] of the swing phase for torques u (2) [N m] and a hip force F_Hip_W (2) [N].

    M has the arrow structure [[a, b, c], [b, d, 0], [c, 0, e]]; solved by elimination.
    """
    q1, q2, q3 = float(q[0]), float(q[1]), float(q[2])
    d1, d2, d3 = float(dq[0]), float(dq[1]), float(dq[2])
    u1, u2 = float(u[0]), float(u[1])
    fx, fz = float(F_Hip_W[0]), float(F_Hip_W[1])
    l1, l2, l3, m1, m2, m3, g = p.l1, p.l2, p.l3, p.m1, p.m2, p.m3, p.g
    c12, s12 = math.cos(q1 - q2), math.sin(q1 - q2)
    c13, s13 = math.cos(q1 - q3), math.sin(q1 - q3)
    s1, c1 = math.sin(q1), math.cos(q1)
    a = l1 * l1 * (m1 / 4 + m2 + m3)
    b = -l1 * l2 * m2 * c12 / 2
    c = l1 * l3 * m3 * c13 / 2
    d = l2 * l2 * m2 / 4
    e = l3 * l3 * m3 / 4
    k12 = l1 * l2 * m2 * s12 / 2
    k13 = l1 * l3 * m3 * s13 / 2
    # r = B u + J^T F - C dq - G
    r1 = u1 + l1 * (c1 * fx - s1 * fz) - (-k12 * d2 * d2 + k13 * d3 * d3) + g * l1 * (m1 / 2 + m2 + m3) * s1
    r2 = u2 - k12 * d1 * d1 - g * l2 * m2 * math.sin(q2) / 2
    r3 = -u1 - u2 + k13 * d1 * d1 + g * l3 * m3 * math.sin(q3) / 2
    x1 = (r1 - b * r2 / d - c * r3 / e) / (a - b * b / d - c * c / e)
    return x1, (r2 - b * x1) / d, (r3 - c * x1) / e


# ---------------------------------------------------------------------------------------------
# Kinematics and energy
# ---------------------------------------------------------------------------------------------
def hip_position(q, p: Biped3Params) -> np.ndarray:
    """p_StHip (x, z) [m]."""
    return np.array([p.l1 * math.sin(q[0]), p.l1 * math.cos(q[0])])


def hip_velocity(q, dq, p: Biped3Params) -> np.ndarray:
    """v_WHip (x, z) [m/s] (the stance foot is at rest)."""
    return np.array([p.l1 * math.cos(q[0]) * dq[0], -p.l1 * math.sin(q[0]) * dq[0]])


def swing_foot_position(q, p: Biped3Params) -> np.ndarray:
    """p_StSw (x, z) [m]."""
    return np.array([p.l1 * math.sin(q[0]) - p.l2 * math.sin(q[1]), p.l1 * math.cos(q[0]) - p.l2 * math.cos(q[1])])


def swing_foot_velocity(q, dq, p: Biped3Params) -> np.ndarray:
    """v_WSw (x, z) [m/s]."""
    return np.array([p.l1 * math.cos(q[0]) * dq[0] - p.l2 * math.cos(q[1]) * dq[1],
                     -p.l1 * math.sin(q[0]) * dq[0] + p.l2 * math.sin(q[1]) * dq[1]])


def mass_positions(q, p: Biped3Params) -> np.ndarray:
    """Positions of m1, m2, m3 relative to the stance foot, 3x2 [m]."""
    hx, hz = p.l1 * math.sin(q[0]), p.l1 * math.cos(q[0])
    return np.array([
        [hx / 2, hz / 2],
        [hx - p.l2 / 2 * math.sin(q[1]), hz - p.l2 / 2 * math.cos(q[1])],
        [hx + p.l3 / 2 * math.sin(q[2]), hz + p.l3 / 2 * math.cos(q[2])],
    ])


def mass_jacobians(q, p: Biped3Params) -> np.ndarray:
    """d p_i / dq for the three masses, 3x2x3."""
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c3, s3 = math.cos(q[2]), math.sin(q[2])
    J = np.zeros((3, 2, 3))
    J[0, :, 0] = [p.l1 / 2 * c1, -p.l1 / 2 * s1]
    J[1, :, 0] = [p.l1 * c1, -p.l1 * s1]
    J[1, :, 1] = [-p.l2 / 2 * c2, p.l2 / 2 * s2]
    J[2, :, 0] = [p.l1 * c1, -p.l1 * s1]
    J[2, :, 2] = [p.l3 / 2 * c3, -p.l3 / 2 * s3]
    return J


def kinetic_energy(q, dq, p: Biped3Params) -> float:
    """T = 1/2 q'^T M q' [J]."""
    dq = np.asarray(dq, dtype=float)
    return 0.5 * float(dq @ mass_matrix(q, p) @ dq)


def potential_energy(q, p: Biped3Params) -> float:
    """V [J], zero at the stance foot height (the ground)."""
    z = mass_positions(q, p)[:, 1]
    return p.g * float(p.m1 * z[0] + p.m2 * z[1] + p.m3 * z[2])


def angular_momentum_about(q, dq, p: Biped3Params, p_point) -> float:
    """y-component of the angular momentum of the point masses about p_point (x, z) [kg m^2/s].

    Positive about +y (x-to-z rotation is negative about +y; we use L = sum m (r_z v_x - r_x v_z)).
    """
    pos = mass_positions(q, p) - np.asarray(p_point, dtype=float)
    vel = mass_jacobians(q, p) @ np.asarray(dq, dtype=float)
    masses = (p.m1, p.m2, p.m3)
    return float(sum(m * (r[1] * v[0] - r[0] * v[1]) for m, r, v in zip(masses, pos, vel)))


# ---------------------------------------------------------------------------------------------
# Impact map
# ---------------------------------------------------------------------------------------------
def extended_mass_matrix(q, p: Biped3Params) -> np.ndarray:
    """De(q) for qe = (q1, q2, q3, x_St, z_St), 5x5."""
    De = np.zeros((5, 5))
    De[:3, :3] = mass_matrix(q, p)
    J = mass_jacobians(q, p)
    masses = (p.m1, p.m2, p.m3)
    coupling = sum(m * J[i].T for i, m in enumerate(masses))  # 3x2: sum m_i dp_i/dq^T
    De[:3, 3:] = coupling
    De[3:, :3] = coupling.T
    De[3:, 3:] = (p.m1 + p.m2 + p.m3) * np.eye(2)
    return De


def swing_foot_jacobian_extended(q, p: Biped3Params) -> np.ndarray:
    """E = d p_WSw / dqe, 2x5."""
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    return np.array([[p.l1 * c1, -p.l2 * c2, 0.0, 1.0, 0.0], [-p.l1 * s1, p.l2 * s2, 0.0, 0.0, 1.0]])


RELABEL = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
"""(q1, q2, q3)+ = RELABEL (q1, q2, q3)- (the study's eq. 10)."""


@dataclass
class ImpactResult:
    """Outcome of one heel strike."""

    q_plus: np.ndarray
    """Relabelled post-impact angles [rad]."""
    dq_plus: np.ndarray
    """Relabelled post-impact angular velocities [rad/s]."""
    impulse_W: np.ndarray
    """Impulse of the ground on the new stance foot (x, z) [N s]."""
    step_length: float
    """x of the old swing foot relative to the old stance foot [m]."""
    ke_minus: float
    """Kinetic energy just before the impact [J]."""
    ke_plus: float
    """Kinetic energy just after the impact [J]."""

    @property
    def ke_loss(self) -> float:
        """Kinetic energy lost [J]."""
        return self.ke_minus - self.ke_plus

    @property
    def ke_loss_fraction(self) -> float:
        """Fraction of the kinetic energy lost (0..1)."""
        return self.ke_loss / self.ke_minus if self.ke_minus > 0 else 0.0


def impact_velocity_extended(q, dq, p: Biped3Params) -> tuple[np.ndarray, np.ndarray]:
    """(qe'+ before relabelling (5), impulse F (2)) for a plastic impact of the swing foot."""
    De = extended_mass_matrix(q, p)
    E = swing_foot_jacobian_extended(q, p)
    A = np.zeros((7, 7))
    A[:5, :5] = De
    A[:5, 5:] = -E.T
    A[5:, :5] = E
    rhs = np.zeros(7)
    rhs[:5] = De @ np.concatenate([np.asarray(dq, dtype=float), [0.0, 0.0]])
    sol = np.linalg.solve(A, rhs)
    return sol[:5], sol[5:]


def impact_map(q, dq, p: Biped3Params) -> ImpactResult:
    """Heel strike: plastic impact at the swing foot, then relabelling (the study's eq. 10)."""
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    ve_plus, impulse = impact_velocity_extended(q, dq, p)
    q_plus = RELABEL @ q
    dq_plus = RELABEL @ ve_plus[:3]
    return ImpactResult(q_plus=q_plus, dq_plus=dq_plus, impulse_W=impulse,
                        step_length=float(swing_foot_position(q, p)[0]),
                        ke_minus=kinetic_energy(q, dq, p), ke_plus=kinetic_energy(q_plus, dq_plus, p))


def carnot_energy_loss(q, dq, p: Biped3Params) -> float:
    """Closed-form energy lost in the plastic impact: 1/2 dv^T De dv (Carnot's theorem) [J]."""
    ve_plus, _ = impact_velocity_extended(q, dq, p)
    dv = np.concatenate([np.asarray(dq, dtype=float), [0.0, 0.0]]) - ve_plus
    return 0.5 * float(dv @ extended_mass_matrix(q, p) @ dv)


# ---------------------------------------------------------------------------------------------
# MultibodyPlant twin (for tests and visualization)
# ---------------------------------------------------------------------------------------------
def make_biped3_multibody(params: Biped3Params | None = None, *, floating: bool = False, plant=None):
    """Builds the same three-link biped as a planar MultibodyPlant (point masses, revolute joints).

    ``floating=False``: the stance foot is pinned at the world origin; plant positions are
    ``(q1, q3 - q1, q2 - q1)`` (joints "stance", "torso", "swing"). ``floating=True``: two prismatic
    joints "x_St" and "z_St" carry the stance foot first; positions ``(x_St, z_St, q1, q3 - q1,
    q2 - q1)``. Returns the finalized plant (or the given ``plant``, finalized) and the map
    ``T`` with v_plant = T v_ours (ours: (q', x_St', z_St') when floating).
    """
    p = params or Biped3Params()
    plant = plant if plant is not None else MultibodyPlant(0.0)
    y = np.array([0.0, 1.0, 0.0])
    zero = SpatialInertia.Zero()
    parent = plant.world_frame()
    if floating:
        bx = plant.AddRigidBody("x_carriage", zero)
        bz = plant.AddRigidBody("z_carriage", zero)
        plant.AddJoint(PrismaticJoint("x_St", plant.world_frame(), bx.body_frame(), [1.0, 0.0, 0.0]))
        plant.AddJoint(PrismaticJoint("z_St", bx.body_frame(), bz.body_frame(), [0.0, 0.0, 1.0]))
        parent = bz.body_frame()
    stance = plant.AddRigidBody("stance_leg", _point_mass(p.m1, [0.0, 0.0, p.l1 / 2]))
    torso = plant.AddRigidBody("torso", _point_mass(p.m3, [0.0, 0.0, p.l3 / 2]))
    swing = plant.AddRigidBody("swing_leg", _point_mass(p.m2, [0.0, 0.0, -p.l2 / 2]))
    plant.AddJoint(RevoluteJoint("stance", parent, stance.body_frame(), y))
    hip = plant.AddFrame(_fixed_frame("hip", stance.body_frame(), RigidTransform([0.0, 0.0, p.l1])))
    plant.AddJoint(RevoluteJoint("torso", hip, torso.body_frame(), y))
    plant.AddJoint(RevoluteJoint("swing", hip, swing.body_frame(), y))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -p.g])
    plant.Finalize()
    # v_plant = T v_ours, ours = (q1', q2', q3'[, x_St', z_St']); index by each joint's start.
    n = 5 if floating else 3
    T = np.zeros((n, n))
    rows = {name: plant.GetJointByName(name).velocity_start() for name in ("stance", "torso", "swing")}
    T[rows["stance"], 0] = 1.0
    T[rows["torso"], 2], T[rows["torso"], 0] = 1.0, -1.0
    T[rows["swing"], 1], T[rows["swing"], 0] = 1.0, -1.0
    if floating:
        T[plant.GetJointByName("x_St").velocity_start(), 3] = 1.0
        T[plant.GetJointByName("z_St").velocity_start(), 4] = 1.0
    return plant, T


def _fixed_frame(name, parent, X_PF):
    return FixedOffsetFrame(name, parent, X_PF)


def _point_mass(mass: float, p_BoBcm_B):
    """Spatial inertia of a point mass at p_BoBcm_B (zero rotational inertia about its CoM)."""
    return SpatialInertia.MakeFromCentralInertia(mass, np.asarray(p_BoBcm_B, dtype=float), RotationalInertia(0.0, 0.0, 0.0))
