"""Unitree G1 humanoid for Drake: plant builder, standing pose and named frames.

The model files under ``models/g1/`` are made once by ``models/prepare_g1.py`` from example-robot-data
6.0.0 (BSD-3-Clause, ``models/g1/LICENSE``): OBJ visuals, 4 sole spheres (radius 5 mm) per foot as the
only collision geometry, one actuator per actuated joint with the URDF effort limit.

Variants: ``"legs"`` (waist, arms and wrists welded: nq = 19, nv = 18, 12 actuators) and ``"full"``
(29 actuated joints: nq = 36, nv = 35).

Frames: W world (z up), P pelvis (floating base), T torso, L/R left/right ``*_ankle_roll_link`` (the foot
bodies), S sole frame of a foot (origin at the sole centre on the contact plane, axes of the foot body).
The floating joint has q = [qw, qx, qy, qz, x, y, z] and v = [w_WP_W, v_WP_W] (both in W).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import JacobianWrtVariable, JointActuatorIndex, ModelInstanceIndex, PdControllerGains
from pydrake.systems.framework import DiagramBuilder

from leglab.config import Check, validate_config
from leglab.errors import check_choice
from leglab.models.terrain import add_ground

G1_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "g1")
URDF = {"legs": os.path.join(G1_DIR, "g1_legs.urdf"), "full": os.path.join(G1_DIR, "g1_29dof.urdf")}

FOOT_BODIES = ("left_ankle_roll_link", "right_ankle_roll_link")
"""Foot bodies, left then right (index 0 = left, 1 = right everywhere in leglab's walking stack)."""

SOLE_POINTS_F = np.array([[-0.05, 0.025, -0.035], [-0.05, -0.025, -0.035],
                          [0.12, 0.03, -0.035], [0.12, -0.03, -0.035]])
"""Bottom points of the 4 sole spheres in the foot body frame (sphere centre z = -0.03, radius 5 mm), m."""

SOLE_CENTER_F = np.array([0.035, 0.0, -0.035])
"""Sole frame origin in the foot frame: centre of the sole rectangle on its contact plane, m."""

SOLE_HALF_LENGTH = 0.085
"""Half length (x) of the sole contact rectangle, m."""
SOLE_HALF_WIDTH = 0.0275
"""Half width (y) of the sole contact rectangle (mean of 25 and 30 mm), m."""

LEG_JOINTS = tuple(f"{side}_{j}_joint" for side in ("left", "right")
                   for j in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll"))

STANDING_JOINTS = {"hip_pitch": -0.1, "knee": 0.3, "ankle_pitch": -0.2}
"""Flat-footed standing pose (rad); other joints zero."""


@dataclass
class G1PlantConfig:
    """How the G1 plant is built."""

    variant: str = "legs"
    """"legs" (waist and arms welded, 12 actuators) or "full" (29 actuators)."""
    time_step: float = 0.002
    """Discrete plant step, s."""
    discrete_contact_approximation: str = "sap"
    """Drake discrete contact approximation: "sap", "lagged" or "similar"."""
    ground_friction: float = 1.0
    """Coulomb friction of the ground (static = dynamic), dimensionless."""
    slope_x_rad: float = 0.0
    """Ground rotation about the world x axis, rad (> 0 rises along +y; see models/terrain.py); unknown to
    the controllers."""
    slope_y_rad: float = 0.0
    """Ground rotation about the world y axis, rad (> 0 falls along +x); unknown to the controllers."""
    joint_damping: float = 0.0
    """Viscous damping set on every actuated joint, N*m*s/rad (0 keeps the URDF value, none)."""
    pd_kp: float = 0.0
    """Stiffness of the plant's implicit joint PD (SAP only), N*m/rad; 0 = torque control only. When > 0
    the plant's ``desired_state`` input must be connected (positions then velocities of the actuated joints)."""
    pd_kd: float = 0.0
    """Damping of the plant's implicit joint PD, N*m*s/rad."""
    sap_near_rigid_threshold: float = 1.0
    """SAP's near-rigid threshold (Drake's default 1.0): SAP regularizes contacts stiffer than it can resolve in
    about this many time steps, so their compliance comes from the time step, not from their stiffness (neither
    the penetration allowance nor a point stiffness changes it). At 1.0 the 4 sole spheres are soft:
    the standing G1 sinks 1-4 mm at a 2-4 ms step (14-45 kN/m per sphere), and on one foot their roll stiffness
    (about 50-110 N m/rad) is below the toppling stiffness m g h (about 210 N m/rad), so a G1 whose joints are
    locked with its CoM over one sole tips over within 2-3 s. At 0.01 the spheres keep their stiffness
    (about 500 kN/m, under 0.1 mm sinkage) and that stance is statically stable, as on a rigid sole."""

    def validate(self, check: Check) -> None:
        check.choice("variant", URDF)
        check.choice("discrete_contact_approximation", ("sap", "lagged", "similar"))
        check.range("time_step", 1e-4, 0.02)
        check.range("ground_friction", 0.05, 3.0)
        check.range("slope_x_rad", -0.3, 0.3)
        check.range("slope_y_rad", -0.3, 0.3)
        check.range("joint_damping", 0.0, 1e4)
        check.range("pd_kp", 0.0, 1e5)
        check.range("pd_kd", 0.0, 1e4)
        check.range("sap_near_rigid_threshold", 0.0, 10.0)
        if (self.pd_kp > 0 or self.pd_kd > 0) and self.discrete_contact_approximation != "sap":
            check.fail("pd_kp", "the implicit PD (pd_kp, pd_kd > 0) needs discrete_contact_approximation='sap'")


@dataclass
class G1Handles:
    """Named pieces of a G1 plant inside a builder."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    model: ModelInstanceIndex
    config: G1PlantConfig
    foot_bodies: tuple = ()
    """(left, right) foot bodies (``*_ankle_roll_link``)."""
    pelvis: object = None
    torso: object = None
    q0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Standing configuration (plant positions), feet flat on z = 0."""


def add_g1(plant: MultibodyPlant, variant: str = "legs") -> ModelInstanceIndex:
    """Adds the prepared G1 URDF to an unfinalized plant."""
    check_choice("g1.variant", variant, URDF)
    (model,) = Parser(plant).AddModels(URDF[variant])
    return model


def make_g1_plant(builder: DiagramBuilder, config: G1PlantConfig | None = None) -> G1Handles:
    """Adds a finalized G1 plant + scene graph + ground to ``builder``; returns named handles."""
    config = config or G1PlantConfig()
    validate_config(config)
    plant_config = MultibodyPlantConfig(time_step=config.time_step,
                                        discrete_contact_approximation=config.discrete_contact_approximation,
                                        sap_near_rigid_threshold=config.sap_near_rigid_threshold)
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    model = add_g1(plant, config.variant)
    add_ground(plant, slope_x_rad=config.slope_x_rad, slope_y_rad=config.slope_y_rad, friction=config.ground_friction)
    if config.joint_damping > 0:
        for i in range(plant.num_actuators()):
            joint = plant.get_joint_actuator(JointActuatorIndex(i)).joint()
            joint.set_default_damping(config.joint_damping)
    if config.pd_kp > 0 or config.pd_kd > 0:
        for i in range(plant.num_actuators()):
            plant.get_mutable_joint_actuator(JointActuatorIndex(i)).set_controller_gains(PdControllerGains(p=config.pd_kp, d=config.pd_kd))
    plant.Finalize()
    handles = G1Handles(plant=plant, scene_graph=scene_graph, model=model, config=config,
                        foot_bodies=tuple(plant.GetBodyByName(n) for n in FOOT_BODIES),
                        pelvis=plant.GetBodyByName("pelvis"), torso=plant.GetBodyByName("torso_link"))
    handles.q0 = standing_positions(plant)
    plant.SetDefaultPositions(handles.q0)
    return handles


def standing_positions(plant: MultibodyPlant, joint_angles: dict | None = None) -> np.ndarray:
    """Standing q: STANDING_JOINTS on both legs, pelvis level, lowest sole point at z = 0 (flat ground)."""
    angles = dict(STANDING_JOINTS if joint_angles is None else joint_angles)
    context = plant.CreateDefaultContext()
    for side in ("left", "right"):
        for j, value in angles.items():
            plant.GetJointByName(f"{side}_{j}_joint").set_angle(context, value)
    pelvis = plant.GetBodyByName("pelvis")
    plant.SetFreeBodyPose(context, pelvis, RigidTransform())
    lowest = min(
        (plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(n)) @ SOLE_POINTS_F.T)[2].min() for n in FOOT_BODIES)
    plant.SetFreeBodyPose(context, pelvis, RigidTransform([0.0, 0.0, -lowest]))
    return plant.GetPositions(context).copy()


def actuated_velocity_indices(plant: MultibodyPlant) -> np.ndarray:
    """Velocity index of each actuator's joint, in actuator order."""
    return np.array([plant.get_joint_actuator(i).joint().velocity_start() for i in plant.GetJointActuatorIndices()])


def actuated_position_indices(plant: MultibodyPlant) -> np.ndarray:
    """Position index of each actuator's joint, in actuator order."""
    return np.array([plant.get_joint_actuator(i).joint().position_start() for i in plant.GetJointActuatorIndices()])


def effort_limits(plant: MultibodyPlant) -> np.ndarray:
    """Actuator effort limits (N*m), in actuator order."""
    return np.array([plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices()])


def standing_positions_on_ground(plant: MultibodyPlant, X_WG: RigidTransform, q_start: np.ndarray,
                                 iterations: int = 30) -> np.ndarray:
    """Standing q with both soles flat on the ground plane X_WG, the pelvis upright and the CoM above the
    soles' midpoint (damped least-squares IK from ``q_start``, the flat-ground standing pose).

    The sole targets are the flat-ground sole poses rotated with the ground about the world origin.
    """
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q_start)
    W = plant.world_frame()
    feet = [plant.GetBodyByName(n) for n in FOOT_BODIES]
    pelvis = plant.GetBodyByName("pelvis")
    X_FS = RigidTransform(SOLE_CENTER_F)
    R_G = RigidTransform(X_WG.rotation())
    targets = [RigidTransform(X_WG.translation()) @ R_G @ (plant.EvalBodyPoseInWorld(ctx, f) @ X_FS) for f in feet]
    com_target = 0.5 * (targets[0].translation() + targets[1].translation())
    q = np.array(q_start, float)
    for _ in range(iterations):
        plant.SetPositions(ctx, q)
        rows, errs = [], []
        for f, X_t in zip(feet, targets):
            X = plant.EvalBodyPoseInWorld(ctx, f) @ X_FS
            rows.append(plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, f.body_frame(), SOLE_CENTER_F,
                                                          W, W))
            aa = X_t.rotation().multiply(X.rotation().inverse()).ToAngleAxis()
            errs.append(np.concatenate([aa.axis() * aa.angle(), X_t.translation() - X.translation()]))
        Jp = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, pelvis.body_frame(), np.zeros(3), W, W)[:3]
        aa = RotationMatrix().multiply(plant.EvalBodyPoseInWorld(ctx, pelvis).rotation().inverse()).ToAngleAxis()
        rows.append(Jp)
        errs.append(aa.axis() * aa.angle())
        Jc = plant.CalcJacobianCenterOfMassTranslationalVelocity(ctx, JacobianWrtVariable.kV, W, W)[:2]
        rows.append(Jc)
        errs.append(com_target[:2] - plant.CalcCenterOfMassPositionInWorld(ctx)[:2])
        J, e = np.vstack(rows), np.concatenate(errs)
        if np.max(np.abs(e)) < 1e-7:
            break
        dv = J.T @ np.linalg.solve(J @ J.T + 1e-8 * np.eye(len(e)), e)
        q = q + plant.MapVelocityToQDot(ctx, dv)
        q[:4] /= np.linalg.norm(q[:4])
    return q
