"""The MuJoCo Ant (gymnasium's ``ant.xml``) as a Drake MultibodyPlant, with the three MJCF fixes made explicit.

Model file: ``models/ant/ant.xml``, an unchanged copy of gymnasium's
``gymnasium/envs/mujoco/assets/ant.xml`` (MIT licence, ``models/ant/LICENSE``): a 0.25 m sphere torso,
four legs of a hip link (hinge about z, +-30 deg) and a lower leg ("ankle" hinge, 30-70 deg), capsules of
radius 0.08 m, density 5 kg/m^3 (total mass 0.911 kg), joint armature 1 kg m^2 and damping 1 N m s/rad,
eight actuators, a floor plane.

Drake's MJCF parser loads it, but differs from MuJoCo in three ways; ``make_ant_plant`` fixes each:

1. **Collision groups.** MuJoCo's ``contype``/``conaffinity`` are ignored: every capsule collides with
   every other one, and the hip capsules start inside the torso sphere, which jams the hips. Fix:
   ``exclude_self_collisions`` filters all collisions among the Ant's own geometries
   (``CollisionFilterDeclaration().ExcludeWithin``); the Ant still collides with the floor.
2. **Gear.** A ``<motor gear="150">`` becomes a ``JointActuator`` whose ``gear_ratio`` only scales the
   reflected (rotor) inertia: the actuation input is the joint torque itself, so u = 1 gives 1 N m where
   MuJoCo gives 150 N m, and the effort limit is 1 N m. Fix (torque mode): the plant builder returns the
   gear, and the diagram multiplies the action by it; the effort limit becomes ``gear * ctrlrange``.
3. **Effort limit of ``<position>`` actuators.** A ``<position kp=...>`` actuator becomes a PD-controlled
   ``JointActuator`` whose effort limit is the smaller of ``ctrlrange`` (the range of *target positions*,
   read as a number without the degree conversion: 30 for the hips, 70 for the ankles; 0.5 for a range
   written in radians) and ``forcerange`` (measured on drake 1.58). Fix: the effort limit is set from
   ``forcerange`` after parsing.

Actuation (``AntModelConfig.actuation``):

* ``"position"`` (default; "more realistic actuator torques" as in Mock and Muknahallipatna 2023): the
  motors are rewritten as MJCF ``<position>`` servos (ctrlrange = the joint range, forcerange = +-
  ``torque_limit_Nm``), and the target positions go through SAP's implicit PD
  (``PdControllerGains(kp_Nm_per_rad, kd_Nm_s_per_rad)`` on each actuator, the plant's desired-state
  port), the PD torque clamped to ``torque_limit_Nm``. The paper gives no gains; ours: kp = 100 N m/rad,
  kd = 10 N m s/rad against the model's 1 kg m^2 armature (natural frequency 10 rad/s, damping ratio
  0.55 with the joint damping of 1 N m s/rad: a target is reached in ~0.2 s, four agent steps) and a
  30 N m limit, a fifth of MuJoCo's 150 N m.
* ``"torque"``: MuJoCo's motors, u in [-1, 1] times the gear (150 N m).

Frames: W world (z up), B torso (floating base, origin at the sphere centre), L_i lower leg i
(``LOWER_LEG_BODIES``), H_i hip link i. The floating joint has q = [qw, qx, qy, qz, x, y, z] and
v = [w_WB_W, v_WB_W], both expressed in W.
"""

from __future__ import annotations

import logging
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, SceneGraph
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, DiscreteContactApproximation, MultibodyPlant
from pydrake.multibody.tree import JointActuatorIndex, ModelInstanceIndex, PdControllerGains
from pydrake.systems.framework import DiagramBuilder

ANT_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "ant")
ANT_XML = os.path.join(ANT_DIR, "ant.xml")

ACTUATED_JOINTS = ("hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3")
"""Joints in actuator order (the order of ant.xml's <actuator> block, gymnasium's Ant action order)."""
TORSO_BODY = "torso"
HIP_BODIES = ("aux_1", "aux_2", "aux_3", "aux_4")
"""Hip links (after the hip hinge), legs 1-4; capsule from the origin to (+-0.2, +-0.2, 0) m."""
LOWER_LEG_BODIES = ("body4", "body7", "body10", "body13")
"""Lower legs (after the ankle hinge; Drake's names for ant.xml's unnamed bodies), legs 1-4; capsule from the
origin to (+-0.4, +-0.4, 0) m, whose far end is the foot."""
HIP_LINK_END_B = np.array([[0.2, 0.2, 0.0], [-0.2, 0.2, 0.0], [-0.2, -0.2, 0.0], [0.2, -0.2, 0.0]])
"""Far end of each hip link's capsule in its own frame [m] (legs 1-4)."""
FOOT_POINT_L = np.array([[0.4, 0.4, 0.0], [-0.4, 0.4, 0.0], [-0.4, -0.4, 0.0], [0.4, -0.4, 0.0]])
"""Centre of the foot end of each lower-leg capsule in its own frame [m] (legs 1-4)."""
MUJOCO_GEAR = 150.0
"""ant.xml's motor gear: MuJoCo's torque per unit control [N m]."""
INITIAL_TORSO_HEIGHT_M = 0.75
PARSER_WARNINGS = ("option timestep/integrator", "texture", "light", "camera", "torsional and rolling friction",
                   "contype/conaffinity (fix 1)", "asymmetric ctrlrange of the ankles' <position> servos (fix 3)")
"""What Drake 1.58's MJCF parser warns about in ant.xml (silenced while parsing; the ones that matter are fixed)."""
"""ant.xml's torso height at the default pose [m]."""


@dataclass
class AntModelConfig:
    """The Ant plant: time step, actuation and the MJCF fixes (each can be turned off to show the bug)."""

    time_step_sec: float = 0.01
    """Discrete MultibodyPlant step [s] (SAP contact); ant.xml's own MuJoCo timestep is 0.01 s."""
    actuation: str = "position"
    """"position" (SAP implicit PD on target positions) or "torque" (MuJoCo's motors, u times the gear)."""
    kp_Nm_per_rad: float = 100.0
    """Position servo stiffness [N m/rad] (ours; the paper gives none)."""
    kd_Nm_s_per_rad: float = 10.0
    """Position servo damping [N m s/rad] (ours)."""
    torque_limit_Nm: float = 30.0
    """Position servo torque limit: the MJCF forcerange and the PD clamp [N m] (ours; MuJoCo's Ant: 150)."""
    exclude_self_collisions: bool = True
    """Fix 1: filter collisions among the Ant's own geometries (False reproduces the jammed hips)."""
    scale_torque_by_gear: bool = True
    """Fix 2 (torque mode): effort limit gear * ctrlrange, and the diagram multiplies u by the gear."""
    effort_limit_from_forcerange: bool = True
    """Fix 3 (position mode): effort limit from forcerange, not ctrlrange (False keeps Drake's ~0.5 N m)."""

    def validate(self, check) -> None:
        check.range("time_step_sec", 1e-4, 0.02)
        check.choice("actuation", ("position", "torque"))
        check.range("kp_Nm_per_rad", 0.0, None)
        check.range("kd_Nm_s_per_rad", 0.0, None)
        check.range("torque_limit_Nm", 1e-3, None)


@dataclass
class AntPlant:
    """Handles returned by ``make_ant_plant``."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    model_instance: ModelInstanceIndex
    actuator_indices: list[JointActuatorIndex]
    """In ``ACTUATED_JOINTS`` order."""
    joint_lower: np.ndarray
    """Lower position limit of each actuated joint [rad]."""
    joint_upper: np.ndarray
    """Upper position limit of each actuated joint [rad]."""
    gear: np.ndarray
    """MJCF gear of each actuator (torque mode multiplies u by it)."""
    config: AntModelConfig


def ant_mjcf(config: AntModelConfig) -> str:
    """ant.xml's text; in position mode its <motor>s become <position> servos (ctrlrange = the joint
    range in degrees, kp, forcerange = +- torque_limit_Nm), as a MuJoCo user would write them."""
    tree = ET.parse(ANT_XML)
    if config.actuation == "position":
        root = tree.getroot()
        ranges = {j.get("name"): j.get("range") for j in root.iter("joint") if j.get("range")}
        block = root.find("actuator")
        for i, motor in enumerate(list(block)):
            joint = motor.get("joint")
            servo = ET.Element("position", {
                "name": f"servo_{joint}", "joint": joint, "ctrllimited": "true", "ctrlrange": ranges[joint],
                "forcelimited": "true", "forcerange": f"{-config.torque_limit_Nm:g} {config.torque_limit_Nm:g}",
                "kp": f"{config.kp_Nm_per_rad:g}"})
            block.remove(motor)
            block.insert(i, servo)
    return ET.tostring(tree.getroot(), encoding="unicode")


def make_ant_plant(builder: DiagramBuilder, config: AntModelConfig | None = None) -> AntPlant:
    """Adds the Ant (and ant.xml's floor) to ``builder`` with the three fixes; finalizes the plant."""
    config = config or AntModelConfig()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, config.time_step_sec)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    parser = Parser(plant)
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.ERROR)  # ant.xml's known, harmless parser warnings (see PARSER_WARNINGS)
    try:
        (model,) = parser.AddModelsFromString(ant_mjcf(config), "xml")
    finally:
        drake_log.setLevel(level)
    if config.exclude_self_collisions:
        exclude_self_collisions(plant, scene_graph, model)

    indices = [_actuator_of(plant, name, model) for name in ACTUATED_JOINTS]
    gear = np.array([plant.get_joint_actuator(i).default_gear_ratio() for i in indices])
    for i in indices:
        actuator = plant.get_joint_actuator(i)
        if config.actuation == "position":
            actuator.set_controller_gains(PdControllerGains(p=config.kp_Nm_per_rad, d=config.kd_Nm_s_per_rad))
            if config.effort_limit_from_forcerange:
                actuator.set_effort_limit(config.torque_limit_Nm)
        elif config.scale_torque_by_gear:
            # ctrlrange is +-1: MuJoCo's largest torque is gear * 1.
            actuator.set_effort_limit(actuator.default_gear_ratio() * actuator.effort_limit())
    plant.Finalize()
    joints = [plant.get_joint_actuator(i).joint() for i in indices]
    lower = np.array([j.position_lower_limits()[0] for j in joints])
    upper = np.array([j.position_upper_limits()[0] for j in joints])
    return AntPlant(plant, scene_graph, model, indices, lower, upper, gear, config)


def exclude_self_collisions(plant: MultibodyPlant, scene_graph: SceneGraph, model: ModelInstanceIndex) -> None:
    """Fix 1: no collisions among the geometries of ``model`` (MuJoCo's contype/conaffinity do this for the Ant)."""
    ids = []
    for body_index in plant.GetBodyIndices(model):
        ids.extend(plant.GetCollisionGeometriesForBody(plant.get_body(body_index)))
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids)))


def _actuator_of(plant: MultibodyPlant, joint_name: str, model: ModelInstanceIndex) -> JointActuatorIndex:
    joint = plant.GetJointByName(joint_name, model)
    for i in range(plant.num_actuators()):
        index = JointActuatorIndex(i)
        if plant.get_joint_actuator(index).joint().name() == joint.name() and \
                plant.get_joint_actuator(index).model_instance() == model:
            return index
    raise ValueError(f"joint {joint_name!r} of ant.xml has no actuator")


def default_positions(ant: AntPlant) -> np.ndarray:
    """ant.xml's init_qpos as a Drake q: torso at 0.75 m, upright, hips 0, ankles at +-1 rad clipped to the
    joint range (MuJoCo's init_qpos puts them at +-1 rad)."""
    plant = ant.plant
    q = plant.GetDefaultPositions().copy()
    body = plant.GetBodyByName(TORSO_BODY, ant.model_instance)
    start = body.floating_positions_start()
    q[start:start + 7] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, INITIAL_TORSO_HEIGHT_M]
    for name in ACTUATED_JOINTS:
        joint = plant.GetJointByName(name, ant.model_instance)
        value = 0.0 if name.startswith("hip") else float(np.sign(joint.position_upper_limits()[0])) * 1.0
        q[joint.position_start()] = np.clip(value, joint.position_lower_limits()[0], joint.position_upper_limits()[0])
    return q
