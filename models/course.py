"""A QRC-like quadruped course from a YAML file: sections along the world x axis, each expanded into boxes.

The ICRA 2024 Quadruped Robot Challenge course (the QRC 2024 Go2 paper, Sec. 3.2) chains rough-terrain modules:
crossing ramps, soft foam, pallet steps with pipes, K-rail diagonals, a crate stepfield with holes. Here every
section is built from boxes welded to the world (a non-convex mesh ground acts as its convex hull in Drake):

| kind | built as |
|---|---|
| ``ramps`` | ``count`` ramps up to ``height_m`` and back down, each a staircase of thin slabs (rise ``step_m``), |
|           | yawed by ``yaw_deg`` (diagonal, crossing ramps); Go2's TerrainBox has yaw only, so no tilted box  |
| ``steps`` | ``count`` box steps up by ``height_m`` each, a landing, then ``count`` steps down (pallet steps)   |
| ``obstacles`` | pillars of side ``obstacle_size_m`` and height ``wall_height_m`` at ``obstacles_xy_m``         |
| ``narrow`` | two walls leaving a ``gap_m`` passage centred on y = ``center_y_m``, ``length_m`` long            |
| ``bar_grid`` | a grid of bars (``height_m`` high, ``bar_width_m`` wide, cells ``spacing_m``) that traps feet    |

Frames: W world (z up); the course runs along +x from the start at x = 0, y = 0. Positions of a section's pieces
(``obstacles_xy_m``, ``boxes``) are relative to [x_start_m, 0, 0]. Heights are above the ground plane z = 0.

Usage::

    course = load_course(COURSE_FILES["qrc"])
    boxes = course_boxes(course)                           # list[CourseBox] in W
    plant_config.terrain_boxes = terrain_boxes(course)     # -> make_go2_plant
    section_index(course, x)                               # which section the point x (m) is in (-1: before)
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.yaml import yaml_load_typed

from leglab.config import resolve_annotations
from leglab.errors import UsageError
from leglab.models.go2 import TerrainBox

COURSE_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "courses")
COURSE_FILES = {"qrc": os.path.join(COURSE_DIR, "qrc_course.yaml")}
"""Shipped courses by short name."""
SECTION_KINDS = ("ramps", "steps", "obstacles", "narrow", "bar_grid", "boxes")
OBSTACLE_MIN_HEIGHT_M = 0.2
"""Boxes at least this tall are obstacles for the range scan (walls, pillars); lower ones are terrain, m."""


@dataclass
class CourseBox:
    """One box of the course."""

    center_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Centre [x, y, z], m (in W once built; relative to the section's start inside a section's ``boxes``)."""
    size_m: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.1])
    """Side lengths along the box's own axes, m."""
    yaw_deg: float = 0.0
    """Rotation about z, deg."""


@dataclass
class CourseSection:
    """One section; which fields matter depends on ``kind`` (see the module docstring)."""

    name: str = "section"
    kind: str = "boxes"
    x_start_m: float = 0.0
    """Where the section starts along x, m."""
    length_m: float = 1.0
    """Extent along x, m (the section ends at x_start_m + length_m)."""
    height_m: float = 0.05
    """Ramp peak, step rise or bar height, m."""
    step_m: float = 0.015
    """Rise of one slab of a ramp's staircase, m."""
    count: int = 1
    """Ramps, or steps up (and as many down)."""
    spacing_m: float = 0.16
    """Bar grid cell size, m."""
    bar_width_m: float = 0.03
    """Bar width, m."""
    width_m: float = 1.6
    """Lateral extent of ramps, steps and bar grids, m."""
    gap_m: float = 0.6
    """Width of a narrow passage, m."""
    center_y_m: float = 0.0
    """Lateral centre of a narrow passage, m."""
    yaw_deg: float = 0.0
    """Yaw of ramps, deg (crossing ramps lie diagonally)."""
    obstacles_xy_m: list[list[float]] = field(default_factory=list)
    """Pillar centres [x, y] relative to the section start, m."""
    obstacle_size_m: float = 0.25
    """Pillar side, m."""
    boxes: list[CourseBox] = field(default_factory=list)
    """Extra boxes, relative to [x_start_m, 0, 0]."""


@dataclass
class CourseConfig:
    """A course: sections in order along x, side walls, the waypoints a path follower walks, the goal."""

    name: str = "course"
    sections: list[CourseSection] = field(default_factory=list)
    waypoints_m: list[list[float]] = field(default_factory=lambda: [[0.0, 0.0], [11.0, 0.0]])
    """Path [x, y] in W, m, from the start to past the goal line: a path follower stops within its goal tolerance
    of the last waypoint, so a path that ends on the goal line leaves the robot standing just short of it."""
    goal_x_m: float = 10.0
    """The course is done when the base passes this x, m."""
    corridor_width_m: float = 2.0
    """Distance between the side walls, m (0: no walls)."""
    wall_height_m: float = 0.5
    """Height of walls and pillars, m."""
    wall_thickness_m: float = 0.1
    """m."""


def load_course(path: str) -> CourseConfig:
    """Reads a course YAML (unknown keys are errors); UsageError for a missing or bad file."""
    if not os.path.isfile(path):
        raise UsageError(f"course file {path!r} does not exist; shipped: {', '.join(COURSE_FILES)}")
    resolve_annotations(CourseConfig)
    try:
        course = yaml_load_typed(schema=CourseConfig, filename=path)
    except (RuntimeError, AssertionError, ValueError) as e:
        raise UsageError(f"course file {path!r}: {' '.join(str(e).split())}") from None
    check_course(course)
    return course


def check_course(course: CourseConfig) -> None:
    """UsageError for sections out of order, unknown kinds, non-positive sizes or fewer than 2 waypoints."""
    previous_end = -math.inf
    for s in course.sections:
        if s.kind not in SECTION_KINDS:
            raise UsageError(f"course section {s.name!r}: kind={s.kind!r}; allowed: {', '.join(SECTION_KINDS)}")
        for name in ("length_m", "height_m", "step_m", "spacing_m", "bar_width_m", "width_m", "gap_m",
                     "obstacle_size_m"):
            if not getattr(s, name) > 0:
                raise UsageError(f"course section {s.name!r}: {name}={getattr(s, name)!r} must be > 0")
        if s.count < 1:
            raise UsageError(f"course section {s.name!r}: count={s.count!r} must be >= 1")
        if s.x_start_m < previous_end - 1e-9:
            raise UsageError(f"course section {s.name!r}: starts at {s.x_start_m} m inside the previous section")
        previous_end = s.x_start_m + s.length_m
    if len(course.waypoints_m) < 2 or any(len(w) != 2 for w in course.waypoints_m):
        raise UsageError("course waypoints_m needs at least two [x, y] points")


def _box(x, y, z_bottom, sx, sy, sz, yaw_deg=0.0) -> CourseBox:
    return CourseBox(center_m=[float(x), float(y), float(z_bottom + sz / 2)], size_m=[float(sx), float(sy), float(sz)],
                     yaw_deg=float(yaw_deg))


def _rotated(x0: float, dx: float, dy: float, yaw_deg: float, cx: float) -> tuple[float, float]:
    """A point (dx, dy) from the ramp's centre cx rotated by yaw."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return x0 + cx + c * dx - s * dy, s * dx + c * dy


def section_boxes(s: CourseSection, course: CourseConfig) -> list[CourseBox]:
    """The boxes of one section, in W."""
    x0 = s.x_start_m
    out: list[CourseBox] = []
    if s.kind == "ramps":
        per = s.length_m / s.count
        n = max(int(round(s.height_m / s.step_m)), 1)
        rise = s.height_m / n
        for k in range(s.count):
            cx = (k + 0.5) * per
            for i in range(n):  # slab i spans the ramp's centre +- its half length, stacked by height
                half = 0.5 * per * (1.0 - (i + 0.5) / n) + 0.05
                x, y = _rotated(x0, 0.0, 0.0, s.yaw_deg * (1 if k % 2 == 0 else -1), cx)
                out.append(_box(x, y, i * rise, 2 * half, s.width_m, rise, s.yaw_deg * (1 if k % 2 == 0 else -1)))
    elif s.kind == "steps":
        tread = s.length_m / (2 * s.count + 1)
        for i in range(s.count):  # step i up: from its tread to the mirrored tread down
            x_a = x0 + i * tread
            x_b = x0 + s.length_m - i * tread
            out.append(_box(0.5 * (x_a + x_b), 0.0, i * s.height_m, x_b - x_a, s.width_m, s.height_m))
    elif s.kind == "obstacles":
        for x, y in s.obstacles_xy_m:
            out.append(_box(x0 + x, y, 0.0, s.obstacle_size_m, s.obstacle_size_m, course.wall_height_m))
    elif s.kind == "narrow":
        half_corridor = 0.5 * course.corridor_width_m if course.corridor_width_m > 0 else 1.0
        for side in (1.0, -1.0):
            inner = s.center_y_m + side * 0.5 * s.gap_m
            outer = side * half_corridor
            width = abs(outer - inner)
            if width > 1e-3:
                out.append(_box(x0 + 0.5 * s.length_m, 0.5 * (inner + outer), 0.0, s.length_m, width,
                                course.wall_height_m))
    elif s.kind == "bar_grid":
        nx = max(int(s.length_m / s.spacing_m), 1)
        for i in range(nx + 1):  # bars across the course
            out.append(_box(x0 + i * s.length_m / nx, 0.0, 0.0, s.bar_width_m, s.width_m, s.height_m))
        ny = max(int(s.width_m / s.spacing_m), 1)
        for j in range(ny + 1):  # bars along it
            out.append(_box(x0 + 0.5 * s.length_m, -0.5 * s.width_m + j * s.width_m / ny, 0.0, s.length_m,
                            s.bar_width_m, s.height_m))
    for b in s.boxes:
        out.append(CourseBox(center_m=[x0 + b.center_m[0], b.center_m[1], b.center_m[2]], size_m=list(b.size_m),
                             yaw_deg=b.yaw_deg))
    return out


def course_boxes(course: CourseConfig) -> list[CourseBox]:
    """Every box of the course in W: the sections' and the two side walls (from x = -1 m to the goal + 1 m)."""
    out = [b for s in course.sections for b in section_boxes(s, course)]
    if course.corridor_width_m > 0:
        x_a, x_b = -1.0, course.goal_x_m + 1.0
        for side in (1.0, -1.0):
            y = side * (0.5 * course.corridor_width_m + 0.5 * course.wall_thickness_m)
            out.append(_box(0.5 * (x_a + x_b), y, 0.0, x_b - x_a, course.wall_thickness_m, course.wall_height_m))
    return out


def terrain_boxes(course: CourseConfig) -> list[TerrainBox]:
    """The course as ``Go2PlantConfig.terrain_boxes``."""
    return [TerrainBox(center_m=list(b.center_m), size_m=list(b.size_m), yaw_rad=math.radians(b.yaw_deg))
            for b in course_boxes(course)]


def obstacle_rectangles(course: CourseConfig, min_height_m: float = OBSTACLE_MIN_HEIGHT_M) -> np.ndarray:
    """The obstacles (boxes at least ``min_height_m`` tall) as 2D rectangles: rows [cx, cy, half_x, half_y, yaw]
    (m, m, m, m, rad), for ray casts in the horizontal plane."""
    rows = [[b.center_m[0], b.center_m[1], 0.5 * b.size_m[0], 0.5 * b.size_m[1], math.radians(b.yaw_deg)]
            for b in course_boxes(course) if b.center_m[2] + 0.5 * b.size_m[2] >= min_height_m]
    return np.array(rows, float).reshape(-1, 5)


def section_index(course: CourseConfig, x: float) -> int:
    """Index of the last section whose start the point x (m) has passed; -1 before the first,
    len(sections) once past the goal."""
    if x >= course.goal_x_m:
        return len(course.sections)
    index = -1
    for i, s in enumerate(course.sections):
        if x >= s.x_start_m:
            index = i
    return index
