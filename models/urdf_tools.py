"""Edits of upstream URDFs shared by the offline model preparations (models/prepare_*.py)."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from typing import Callable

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


def prepare_into_models(prepare: Callable[[str], None], name: str) -> int:
    """Runs ``prepare(models/<name>/)`` (creating the folder) and prints its size; the scripts' entry point."""
    out_dir = os.path.join(os.path.dirname(os.path.abspath(__file__)), name)
    os.makedirs(out_dir, exist_ok=True)
    prepare(out_dir)
    total = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(out_dir) for f in fs)
    print(f"wrote {out_dir} ({total / 1e6:.1f} MB)")
    return 0
