"""Prepares the Unitree Go2 (example-robot-data 6.0.0 ``go2_description``) for Drake; run once, outputs committed.

    python -m leglab.models.prepare_go2        # writes models/go2/{go2.urdf, visuals/*.dae, LICENSE, NOTICE}

Why: Drake rejects the STL collision meshes of the Go2 ("MakeConvexHull only applies to .obj, .vtk and .gltf")
and the URDF declares no actuators. This script

  * replaces every collision by primitives (body frame of each link, metres): a base box, a cylinder for
    every hip motor (front and rear: upstream the front hips have no collision at all, and rolling over
    needs them), a box per thigh, a cylinder per calf and a sphere of radius 0.022 m per foot,
  * gives every collision explicit Drake friction (mu = 1; the env re-assigns it per episode),
  * adds a SimpleTransmission/actuator for each of the 12 revolute joints (Drake takes the effort limit
    from the URDF joint limit: 23.7 N m hips and thighs, 45.43 N m calves),
  * copies the DAE visuals unchanged (Meshcat draws them) and points the URDF at them,
  * keeps the upstream licence (MPL-2.0) next to the files.

The summed mass stays the URDF's, 16.1 kg (the QRC 2024 Go2 paper states 13 kg for the robot).
"""

from __future__ import annotations

import os
import shutil
import sys
import xml.etree.ElementTree as ET

from leglab.models.prepare_g1 import example_robot_data_dir

LEGS = ("FL", "FR", "RL", "RR")
"""Leg prefixes: front-left, front-right, rear-left, rear-right."""

FOOT_RADIUS = 0.022
"""Foot sphere radius, m (Unitree's go2 description)."""

# Primitive collisions per link kind: (shape, size, xyz, rpy). Sizes: box (lx, ly, lz), cylinder (radius,
# length), sphere (radius), metres; the y offsets of hip cylinders are mirrored for right legs (sign +1 left).
BASE_BOX = ((0.3762, 0.0935, 0.114), (0.0, 0.0, 0.0))
HIP_CYLINDER = ((0.046, 0.04), (0.0, 0.08, 0.0), (1.5707963, 0.0, 0.0))
THIGH_BOX = ((0.213, 0.0245, 0.034), (0.0, 0.0, -0.1065), (0.0, 1.5707963, 0.0))
CALF_CYLINDER = ((0.013, 0.16), (0.006, 0.0, -0.095), (0.0, -0.1, 0.0))
FOOT_SPHERE = (FOOT_RADIUS, (-0.002, 0.0, 0.0))


def _fmt(values) -> str:
    return " ".join(f"{v:g}" for v in values)


def _collision(link: ET.Element, name: str, xyz, rpy, shape: str, **size) -> None:
    col = ET.SubElement(link, "collision", {"name": name})
    ET.SubElement(col, "origin", {"xyz": _fmt(xyz), "rpy": _fmt(rpy)})
    geometry = ET.SubElement(col, "geometry")
    ET.SubElement(geometry, shape, {k: (_fmt(v) if isinstance(v, tuple) else f"{v:g}") for k, v in size.items()})
    props = ET.SubElement(col, "drake:proximity_properties")
    ET.SubElement(props, "drake:mu_dynamic", {"value": "1.0"})
    ET.SubElement(props, "drake:mu_static", {"value": "1.0"})


def _replace_collisions(root: ET.Element) -> None:
    links = {link.get("name"): link for link in root.findall("link")}
    for link in links.values():
        for col in list(link.findall("collision")):
            link.remove(col)
    size, xyz = BASE_BOX
    _collision(links["base"], "base_box", xyz, (0, 0, 0), "box", size=size)
    for leg in LEGS:
        side = 1.0 if leg[1] == "L" else -1.0
        (r, length), (x, y, z), rpy = HIP_CYLINDER
        _collision(links[f"{leg}_hip"], f"{leg}_hip_cylinder", (x, side * y, z), rpy, "cylinder", radius=r,
                   length=length)
        size, xyz, rpy = THIGH_BOX
        _collision(links[f"{leg}_thigh"], f"{leg}_thigh_box", xyz, rpy, "box", size=size)
        (r, length), xyz, rpy = CALF_CYLINDER
        _collision(links[f"{leg}_calf"], f"{leg}_calf_cylinder", xyz, rpy, "cylinder", radius=r, length=length)
        r, xyz = FOOT_SPHERE
        _collision(links[f"{leg}_foot"], f"{leg}_foot_sphere", xyz, (0, 0, 0), "sphere", radius=r)


def _point_visuals(root: ET.Element) -> list[str]:
    names = []
    for mesh in root.iter("mesh"):
        name = os.path.basename(mesh.get("filename"))
        mesh.set("filename", f"visuals/{name}")
        names.append(name)
    return sorted(set(names))


def _add_transmissions(root: ET.Element) -> None:
    for joint in root.findall("joint"):
        if joint.get("type") != "revolute":
            continue
        name = joint.get("name")
        t = ET.SubElement(root, "transmission", {"name": name.replace("_joint", "_transmission")})
        ET.SubElement(t, "type").text = "transmission_interface/SimpleTransmission"
        j = ET.SubElement(t, "joint", {"name": name})
        ET.SubElement(j, "hardwareInterface").text = "hardware_interface/EffortJointInterface"
        a = ET.SubElement(t, "actuator", {"name": name.replace("_joint", "_motor")})
        ET.SubElement(a, "mechanicalReduction").text = "1"


def _clean(root: ET.Element) -> None:
    for joint in root.findall("joint"):
        joint.attrib.pop("dont_collapse", None)


def prepare(out_dir: str) -> None:
    """Writes go2.urdf, visuals/ and LICENSE into ``out_dir``."""
    src = os.path.join(example_robot_data_dir(), "robots", "go2_description")
    root = ET.parse(os.path.join(src, "urdf", "go2.urdf")).getroot()
    root.set("xmlns:drake", "http://drake.mit.edu")
    _replace_collisions(root)
    visuals = _point_visuals(root)
    _add_transmissions(root)
    _clean(root)
    root.set("name", "go2")
    ET.indent(root)
    header = ("<?xml version=\"1.0\"?>\n<!-- Generated by leglab/models/prepare_go2.py from example-robot-data "
              "6.0.0 robots/go2_description/urdf/go2.urdf (upstream unitreerobotics/unitree_ros, MPL-2.0, see "
              "LICENSE): primitive collisions, 12 SimpleTransmissions. Do not edit. -->\n")
    with open(os.path.join(out_dir, "go2.urdf"), "w") as f:
        f.write(header + ET.tostring(root, encoding="unicode") + "\n")
    os.makedirs(os.path.join(out_dir, "visuals"), exist_ok=True)
    for name in visuals:
        shutil.copy(os.path.join(src, "visuals", name), os.path.join(out_dir, "visuals", name))
    licence = "/usr/share/common-licenses/MPL-2.0"
    if not os.path.isfile(licence):
        raise FileNotFoundError(f"{licence}: the MPL-2.0 text is needed next to the Go2 files")
    shutil.copy(licence, os.path.join(out_dir, "LICENSE"))
    with open(os.path.join(out_dir, "NOTICE"), "w") as f:
        f.write("go2.urdf and visuals/*.dae: Unitree Go2 description from example-robot-data 6.0.0\n"
                "(robots/go2_description; upstream https://github.com/unitreerobotics/unitree_ros, licence "
                "MPL-2.0, full text in LICENSE).\nModified by leglab/models/prepare_go2.py: collisions replaced "
                "by primitives, transmissions added. The DAE visuals are unchanged.\n")


def main() -> int:
    out_dir = os.path.join(os.path.dirname(os.path.abspath(__file__)), "go2")
    os.makedirs(out_dir, exist_ok=True)
    prepare(out_dir)
    total = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(out_dir) for f in fs)
    print(f"wrote {out_dir} ({total / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
