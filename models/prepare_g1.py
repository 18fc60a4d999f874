"""Prepares the Unitree G1 (example-robot-data 6.0.0) for Drake; run once, outputs committed.

    python -m leglab.models.prepare_g1        # writes models/g1/{*.urdf, meshes/*.obj, LICENSE}

Why: Drake rejects the STL collision meshes of the G1 and Meshcat does not draw STL visuals.
This script
  * converts every referenced visual STL to a small OBJ (vertex-clustering decimation, numpy only,
    to at most ``MAX_FACES`` triangles per mesh),
  * drops every mesh collision and keeps only the 4 sole spheres (radius 5 mm) per foot that the
    URDF already has under each ``*_ankle_roll_link``,
  * adds a SimpleTransmission/actuator for every actuated joint (effort limit from the URDF),
  * writes two variants: ``g1_29dof.urdf`` (all 29 joints actuated) and ``g1_legs.urdf``
    (waist, arms and wrists welded at zero: nq = 19, nv = 18, 12 actuators).
"""

from __future__ import annotations

import copy
import glob
import os
import shutil
import site
import sys
import xml.etree.ElementTree as ET

import numpy as np

from leglab.models.urdf_tools import add_transmissions, prepare_into_models

MAX_FACES = 3000
"""Triangle budget per visual mesh after decimation."""

LEG_JOINT_SUFFIXES = ("hip_pitch_joint", "hip_roll_joint", "hip_yaw_joint", "knee_joint",
                      "ankle_pitch_joint", "ankle_roll_joint")


def example_robot_data_dir() -> str:
    """The ``share/example-robot-data`` folder of the installed example-robot-data wheel."""
    candidates = []
    for base in site.getsitepackages() + [site.getusersitepackages()]:
        candidates.append(os.path.join(base, "cmeel.prefix", "share", "example-robot-data"))
    candidates.append(os.path.join(sys.prefix, "lib", f"python{sys.version_info.major}.{sys.version_info.minor}",
                                   "site-packages", "cmeel.prefix", "share", "example-robot-data"))
    for c in candidates:
        if os.path.isdir(c):
            return c
    raise FileNotFoundError("example-robot-data is not installed (pip install example-robot-data)")


def _decimate(vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertex-clustering decimation: snaps vertices to a grid, grows the cell until few faces remain."""
    if len(faces) <= max_faces:
        return vertices, faces
    extent = float(np.max(vertices.max(0) - vertices.min(0)))
    cell = extent / 200.0
    for _ in range(40):
        keys = np.floor((vertices - vertices.min(0)) / cell).astype(np.int64)
        _, cluster, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        cluster = cluster.reshape(-1)
        new_faces = cluster[faces]
        ok = (new_faces[:, 0] != new_faces[:, 1]) & (new_faces[:, 1] != new_faces[:, 2]) & (
            new_faces[:, 0] != new_faces[:, 2])
        new_faces = new_faces[ok]
        new_faces = np.unique(new_faces, axis=0)
        if len(new_faces) <= max_faces:
            new_vertices = np.zeros((len(counts), 3))
            np.add.at(new_vertices, cluster, vertices)
            new_vertices /= counts[:, None]
            used = np.unique(new_faces)
            remap = -np.ones(len(new_vertices), dtype=np.int64)
            remap[used] = np.arange(len(used))
            return new_vertices[used], remap[new_faces]
        cell *= 1.25
    raise RuntimeError("decimation did not converge")


def _write_obj(path: str, vertices: np.ndarray, faces: np.ndarray) -> None:
    with open(path, "w") as f:
        f.write("# Decimated from the Unitree G1 STL of example-robot-data (BSD-3-Clause)\n")
        for v in vertices:
            f.write(f"v {v[0]:.5f} {v[1]:.5f} {v[2]:.5f}\n")
        for t in faces:
            f.write(f"f {t[0] + 1} {t[1] + 1} {t[2] + 1}\n")


def _convert_meshes(root: ET.Element, mesh_src: str, mesh_dst: str) -> None:
    import trimesh

    os.makedirs(mesh_dst, exist_ok=True)
    for mesh in root.iter("mesh"):
        name = os.path.basename(mesh.get("filename"))
        stem = os.path.splitext(name)[0]
        out = os.path.join(mesh_dst, stem + ".obj")
        if not os.path.exists(out):
            m = trimesh.load(os.path.join(mesh_src, name), force="mesh")
            v, f = _decimate(np.asarray(m.vertices, float), np.asarray(m.faces, np.int64), MAX_FACES)
            _write_obj(out, v, f)
        mesh.set("filename", f"meshes/{stem}.obj")


def _strip_mesh_collisions(root: ET.Element) -> None:
    for link in root.iter("link"):
        for col in list(link.findall("collision")):
            if col.find("geometry/sphere") is None:
                link.remove(col)


def _add_contact_properties(root: ET.Element) -> None:
    """Gives the sole spheres explicit Drake friction (mu = 1); the ground sets its own."""
    root.set("xmlns:drake", "http://drake.mit.edu")
    for col in root.iter("collision"):
        props = ET.SubElement(col, "drake:proximity_properties")
        ET.SubElement(props, "drake:mu_dynamic", {"value": "1.0"})
        ET.SubElement(props, "drake:mu_static", {"value": "1.0"})


def _weld_non_leg_joints(root: ET.Element) -> None:
    for joint in root.findall("joint"):
        if joint.get("type") != "revolute" or joint.get("name").endswith(LEG_JOINT_SUFFIXES):
            continue
        joint.set("type", "fixed")
        for tag in ("axis", "limit", "dynamics"):
            for e in joint.findall(tag):
                joint.remove(e)


def _clean(root: ET.Element) -> None:
    for joint in root.findall("joint"):
        joint.attrib.pop("dont_collapse", None)


def prepare(out_dir: str) -> None:
    erd = example_robot_data_dir()
    src = os.path.join(erd, "robots", "g1_description")
    tree = ET.parse(os.path.join(src, "urdf", "g1_29dof_rev_1_0.urdf"))
    root = tree.getroot()
    _convert_meshes(root, os.path.join(src, "meshes"), os.path.join(out_dir, "meshes"))
    _strip_mesh_collisions(root)
    _add_contact_properties(root)
    _clean(root)
    legs = copy.deepcopy(root)
    _weld_non_leg_joints(legs)
    for variant, r in (("g1_29dof", root), ("g1_legs", legs)):
        add_transmissions(r)
        r.set("name", variant)
        ET.indent(r)
        header = ("<?xml version=\"1.0\"?>\n<!-- Generated by leglab/models/prepare_g1.py from example-robot-data "
                  "6.0.0 g1_29dof_rev_1_0.urdf (BSD-3-Clause, see LICENSE). Do not edit. -->\n")
        with open(os.path.join(out_dir, f"{variant}.urdf"), "w") as f:
            f.write(header + ET.tostring(r, encoding="unicode") + "\n")

    site_packages = os.path.dirname(os.path.dirname(os.path.dirname(erd)))
    hits = glob.glob(os.path.join(site_packages, "example_robot_data-*.dist-info", "licenses", "LICENSE"))
    if not hits:
        raise FileNotFoundError("example-robot-data LICENSE not found")
    shutil.copy(hits[0], os.path.join(out_dir, "LICENSE"))


if __name__ == "__main__":
    sys.exit(prepare_into_models(prepare, "g1"))
