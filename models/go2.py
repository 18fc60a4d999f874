"""Unitree Go2 quadruped for Drake: plant builder, nominal pose, joint order and named bodies.

The model files under ``models/go2/`` are made once by ``models/prepare_go2.py`` from example-robot-data
6.0.0 (MPL-2.0, ``models/go2/LICENSE``): DAE visuals, primitive collisions (base box, hip cylinders front and
rear, thigh boxes, calf cylinders, foot spheres of radius 0.022 m), 12 actuators with the URDF effort limits
(23.7 N m hips and thighs, 45.43 N m calves). Summed mass 16.1 kg (the QRC 2024 Go2 paper: 13 kg).

Joint PD (the QRC 2024 Go2 paper: Kp 28 N m/rad, Kd 0.7 N m s/rad) runs inside the plant as SAP's implicit PD:
each actuator gets ``PdControllerGains`` and the plant's ``desired_state`` input (12 positions then 12
velocities, actuator order = ``JOINTS``) sets the targets; the PD torque is clamped to the effort limit.
The discrete contact approximation is set to SAP explicitly (Drake 1.58 defaults to "lagged").

Frames: W world (z up), B base (floating, x forward, y left, z up), F foot bodies ``{leg}_foot``.
The floating joint has q = [qw, qx, qy, qz, x, y, z] and v = [w_WB_W, v_WB_W] (both in W).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Box, CollisionFilterDeclaration, GeometrySet, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import ModelInstanceIndex, PdControllerGains
from pydrake.systems.framework import DiagramBuilder

from leglab.models.terrain import GROUND_COLLISIONS, add_ground

GO2_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "go2")
URDF = os.path.join(GO2_DIR, "go2.urdf")

LEGS = ("FL", "FR", "RL", "RR")
"""Leg prefixes, in the order used everywhere in leglab's quadruped stack."""
JOINT_KINDS = ("hip", "thigh", "calf")
JOINTS = tuple(f"{leg}_{kind}_joint" for leg in LEGS for kind in JOINT_KINDS)
"""The 12 actuated joints, leg by leg (hip abduction about x, thigh and calf pitch about y)."""
FOOT_BODIES = tuple(f"{leg}_foot" for leg in LEGS)
FOOT_RADIUS = 0.022
"""Foot sphere radius, m."""
FOOT_CENTER_F = np.array([-0.002, 0.0, 0.0])
"""Foot sphere centre in the foot body frame, m."""

NOMINAL_JOINTS = {"FL_hip_joint": 0.1, "FR_hip_joint": -0.1, "RL_hip_joint": 0.1, "RR_hip_joint": -0.1,
                  "FL_thigh_joint": 0.8, "FR_thigh_joint": 0.8, "RL_thigh_joint": 1.0, "RR_thigh_joint": 1.0,
                  "FL_calf_joint": -1.5, "FR_calf_joint": -1.5, "RL_calf_joint": -1.5, "RR_calf_joint": -1.5}
"""Nominal (default) joint angles of unitree_rl_gym's Go2 config, rad."""

# Leg geometry from the URDF (base frame B, metres): hip joint positions, the thigh joint's lateral offset
# from the hip joint, and the thigh and calf lengths.
P_BH = {"FL": np.array([0.1934, 0.0465, 0.0]), "FR": np.array([0.1934, -0.0465, 0.0]),
        "RL": np.array([-0.1934, 0.0465, 0.0]), "RR": np.array([-0.1934, -0.0465, 0.0])}
"""Hip (abduction) joint origins in B, m."""
HIP_OFFSET = 0.0955
"""Lateral offset hip joint -> thigh joint, m (+y for left legs, -y for right legs)."""
THIGH_LENGTH = 0.213
"""Thigh joint -> calf joint, m."""
CALF_LENGTH = 0.213
"""Calf joint -> foot body origin, m."""


@dataclass
class TerrainBox:
    """A box welded to the world (steps, obstacles): rough terrain built from boxes, since a non-convex mesh
    ground acts as its convex hull in Drake."""

    center_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Box centre in W, m."""
    size_m: list[float] = field(default_factory=lambda: [1.0, 1.0, 0.05])
    """Box side lengths along its own x, y, z, m."""
    yaw_rad: float = 0.0
    """Rotation about W's z axis, rad."""

    def validate(self, check) -> None:
        check.range("center_m", -1000.0, 1000.0)
        check.range("size_m", 1e-4, 1000.0)
        if len(self.center_m) != 3 or len(self.size_m) != 3:
            check.fail("center_m", "center_m and size_m need three values each")


@dataclass
class Go2PlantConfig:
    """How the Go2 plant is built."""

    time_step: float = 0.005
    """Discrete plant step, s (5 ms; the implicit PD is also stable at 10 ms)."""
    pd_kp: float = 28.0
    """Stiffness of the implicit joint PD, N m/rad (the QRC 2024 Go2 paper)."""
    pd_kd: float = 0.7
    """Damping of the implicit joint PD, N m s/rad (the QRC 2024 Go2 paper)."""
    ground_friction: float = 1.0
    """Coulomb friction of the ground (static = dynamic); the robot's geometries have mu = 1 and Drake
    combines two coefficients as 2 a b / (a + b)."""
    self_collisions: bool = False
    """Whether the robot's own geometries collide with each other (off: only robot-world contact)."""
    terrain_boxes: list[TerrainBox] = field(default_factory=list)
    """Boxes welded to the world on top of the ground plane (friction as the ground)."""
    ground_collision: str = "halfspace"
    """The ground's collision shape (`leglab.models.terrain.add_ground`): ``box`` where it is re-tilted while the
    plant runs (slopes drawn per episode)."""

    def validate(self, check) -> None:
        check.range("time_step", 1e-4, 0.02)
        check.range("pd_kp", 0.0, 1000.0)
        check.range("pd_kd", 0.0, 100.0)
        check.range("ground_friction", 0.0, 5.0)
        check.choice("ground_collision", GROUND_COLLISIONS)


@dataclass
class Go2Handles:
    """Named pieces of a Go2 plant inside a builder."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    model: ModelInstanceIndex
    config: Go2PlantConfig
    base: object = None
    """The floating base body."""
    feet: tuple = ()
    """Foot bodies in LEGS order."""
    q_nominal_joints: np.ndarray = field(default_factory=lambda: np.zeros(12))
    """NOMINAL_JOINTS in JOINTS (= actuator) order, rad."""
    q0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Standing plant positions: nominal joints, base level, feet on z = 0."""
    q_indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """Plant position index of each joint in JOINTS order."""
    v_indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """Plant velocity index of each joint in JOINTS order."""
    effort_limits: np.ndarray = field(default_factory=lambda: np.zeros(12))
    """Actuator effort limits in JOINTS order, N m."""
    position_lower: np.ndarray = field(default_factory=lambda: np.zeros(12))
    """URDF joint lower limits in JOINTS order, rad."""
    position_upper: np.ndarray = field(default_factory=lambda: np.zeros(12))
    """URDF joint upper limits in JOINTS order, rad."""


def nominal_joint_vector() -> np.ndarray:
    """NOMINAL_JOINTS in JOINTS order, rad."""
    return np.array([NOMINAL_JOINTS[j] for j in JOINTS])


def make_go2_plant(builder: DiagramBuilder, config: Go2PlantConfig | None = None) -> Go2Handles:
    """Adds a finalized Go2 plant (SAP, implicit PD) + scene graph + flat ground to ``builder``.

    The plant's ``desired_state`` input (24: JOINTS positions, then velocities) must be connected."""
    config = config or Go2PlantConfig()
    plant_config = MultibodyPlantConfig(time_step=config.time_step, discrete_contact_approximation="sap",
                                        contact_model="point")
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    (model,) = Parser(plant).AddModels(URDF)
    add_ground(plant, friction=config.ground_friction, collision=config.ground_collision)
    for i, box in enumerate(config.terrain_boxes):
        X_WT = RigidTransform(RollPitchYaw(0.0, 0.0, box.yaw_rad), np.asarray(box.center_m, float))
        plant.RegisterCollisionGeometry(plant.world_body(), X_WT, Box(*box.size_m), f"terrain_box_{i}",
                                        CoulombFriction(config.ground_friction, config.ground_friction))
        plant.RegisterVisualGeometry(plant.world_body(), X_WT, Box(*box.size_m), f"terrain_box_{i}_visual",
                                     np.array([0.5, 0.45, 0.4, 1.0]))
    actuators = [plant.GetJointActuatorByName(j.replace("_joint", "_motor"), model) for j in JOINTS]
    if [a.index() for a in actuators] != sorted(a.index() for a in actuators):
        raise RuntimeError("Go2 actuators are not in JOINTS order (models/go2/go2.urdf changed?)")
    for actuator in actuators:
        actuator.set_controller_gains(PdControllerGains(p=config.pd_kp, d=config.pd_kd))
    plant.Finalize()
    if not config.self_collisions:
        robot = GeometrySet([g for b in plant.GetBodyIndices(model)
                             for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))])
        scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(robot))
    joints = [plant.GetJointByName(j, model) for j in JOINTS]
    handles = Go2Handles(
        plant=plant, scene_graph=scene_graph, model=model, config=config,
        base=plant.GetBodyByName("base", model), feet=tuple(plant.GetBodyByName(n, model) for n in FOOT_BODIES),
        q_nominal_joints=nominal_joint_vector(),
        q_indices=np.array([j.position_start() for j in joints]),
        v_indices=np.array([j.velocity_start() for j in joints]),
        effort_limits=np.array([a.effort_limit() for a in actuators]),
        position_lower=np.array([j.position_lower_limits()[0] for j in joints]),
        position_upper=np.array([j.position_upper_limits()[0] for j in joints]),
    )
    handles.q0 = standing_positions(handles, handles.q_nominal_joints)
    plant.SetDefaultPositions(handles.q0)
    return handles


def standing_positions(handles: Go2Handles, joint_angles: np.ndarray, *, ground_z: float = 0.0) -> np.ndarray:
    """Plant q with ``joint_angles`` (JOINTS order, rad), the base level and the lowest foot sphere touching
    z = ground_z."""
    plant = handles.plant
    context = plant.CreateDefaultContext()
    q = plant.GetPositions(context)
    q[handles.q_indices] = joint_angles
    plant.SetPositions(context, q)
    plant.SetFreeBodyPose(context, handles.base, RigidTransform())
    lowest = min(plant.EvalBodyPoseInWorld(context, f).multiply(FOOT_CENTER_F)[2] for f in handles.feet)
    plant.SetFreeBodyPose(context, handles.base, RigidTransform([0.0, 0.0, ground_z - lowest + FOOT_RADIUS]))
    return plant.GetPositions(context).copy()


def tilted_with_ground(handles: Go2Handles, q: np.ndarray, X_WG: RigidTransform) -> np.ndarray:
    """Plant q of a pose on level ground at z = 0 (e.g. `standing_positions`) moved rigidly by X_WG, the pose of a
    ground plane (surface z_G = 0): the same stance on that plane, every foot where it was relative to the ground."""
    plant = handles.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(q, float))
    X_WB = plant.EvalBodyPoseInWorld(context, handles.base)
    plant.SetFreeBodyPose(context, handles.base, X_WG.multiply(X_WB))
    return plant.GetPositions(context).copy()
