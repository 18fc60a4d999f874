"""Edits of upstream URDFs shared by the offline model preparations (models/prepare_*.py)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

ACTUATED_JOINT_TYPES = ("revolute", "continuous", "prismatic")


def add_transmissions(root: ET.Element, joint_types: tuple[str, ...] = ACTUATED_JOINT_TYPES) -> None:
    """One SimpleTransmission per joint of ``joint_types`` (Drake makes each a JointActuator whose effort limit
    is the joint's URDF ``effort``); actuator ``<joint>_motor`` for joint ``<joint>_joint``."""
    for joint in root.findall("joint"):
        if joint.get("type") not in joint_types:
            continue
        name = joint.get("name")
        t = ET.SubElement(root, "transmission", {"name": name.replace("_joint", "_transmission")})
        ET.SubElement(t, "type").text = "transmission_interface/SimpleTransmission"
        j = ET.SubElement(t, "joint", {"name": name})
        ET.SubElement(j, "hardwareInterface").text = "hardware_interface/EffortJointInterface"
        a = ET.SubElement(t, "actuator", {"name": name.replace("_joint", "_motor")})
        ET.SubElement(a, "mechanicalReduction").text = "1"
