"""Tests of leglab.models.terrain: sloped ground pose, height/normal helpers, and contact behaviour."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.geometry import Box, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction, DiscreteContactApproximation
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from leglab.errors import UsageError
from leglab.models.terrain import (
    TerrainConfig,
    add_ground,
    set_ground_pose,
    ground_pose_in_context,
    add_terrain,
    ground_height,
    ground_normal,
    ground_pose,
)

G = 9.81


def test_pose_normal_and_height_agree():
    sx, sy, h = np.deg2rad(3.0), np.deg2rad(-7.0), 0.2
    X_WG = ground_pose(slope_x_rad=sx, slope_y_rad=sy, height_m=h)
    n = ground_normal(slope_x_rad=sx, slope_y_rad=sy)
    np.testing.assert_allclose(np.linalg.norm(n), 1.0)
    np.testing.assert_allclose(X_WG.rotation().matrix()[:, 2], n)
    rng = np.random.default_rng(0)
    for x, y in rng.uniform(-3, 3, size=(10, 2)):
        p = np.array([x, y, ground_height(x, y, slope_x_rad=sx, slope_y_rad=sy, height_m=h)])
        assert abs(X_WG.inverse().multiply(p)[2]) < 1e-12  # on the surface z_G = 0
    # documented signs: +slope_x rises along +y, +slope_y falls along +x
    assert ground_height(0, 1, slope_x_rad=0.1) == pytest.approx(np.tan(0.1))
    assert ground_height(1, 0, slope_y_rad=0.1) == pytest.approx(-np.tan(0.1))
    assert ground_height(5, -4) == 0.0


def _drop(shape, *, slope_x_rad=0.0, slope_y_rad=0.0, friction=1.0, body_friction=1.0, duration=0.6,
          retilt=False, collision="halfspace"):
    """Places `shape` (a Sphere or a cube Box) resting on the sloped ground; returns (p0, p(T), n).

    retilt: build a level ground and tilt it in the simulator's context only (set_ground_pose)."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.001)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    if retilt:
        add_ground(plant, friction=friction, collision=collision)
    else:
        X_WG = add_ground(plant, slope_x_rad=slope_x_rad, slope_y_rad=slope_y_rad, friction=friction,
                          collision=collision)
    if isinstance(shape, Sphere):
        inertia = SpatialInertia.SolidSphereWithMass(1.0, shape.radius())
        half = shape.radius()
    else:
        inertia = SpatialInertia.SolidBoxWithMass(1.0, shape.width(), shape.depth(), shape.height())
        half = shape.height() / 2
    body = plant.AddRigidBody("object", inertia)
    plant.RegisterCollisionGeometry(body, RigidTransform(), shape, "object", CoulombFriction(body_friction, body_friction))
    plant.Finalize()
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    if retilt:
        X_WG = set_ground_pose(plant, context, slope_x_rad=slope_x_rad, slope_y_rad=slope_y_rad)
        assert ground_pose_in_context(plant, context).IsExactlyEqualTo(X_WG)
        assert ground_pose_in_context(plant, plant.CreateDefaultContext()).IsExactlyIdentity()
    n = X_WG.rotation().matrix()[:, 2]
    # resting on the surface (aligned with it), slightly penetrating so contact starts at once
    p0 = np.array([0.0, 0.0, 0.0]) + (half - 1e-4) * n
    plant.SetFreeBodyPose(context, body, RigidTransform(X_WG.rotation(), p0))
    simulator.AdvanceTo(duration)
    p = plant.EvalBodyPoseInWorld(context, body).translation()
    return p0, p, n


@pytest.mark.parametrize("collision", ["halfspace", "box"])
def test_flat_ground_holds_a_box(collision):
    p0, p, n = _drop(Box(0.1, 0.1, 0.1), collision=collision)
    np.testing.assert_allclose(n, [0, 0, 1])
    assert np.linalg.norm(p[:2] - p0[:2]) < 1e-4
    assert abs(p[2] - 0.05) < 2e-3  # rests on z = 0


def test_frictionless_slope_box_slides_downhill_at_g_sin_theta():
    theta = np.deg2rad(10.0)
    T = 0.6
    p0, p, n = _drop(Box(0.1, 0.1, 0.1), slope_y_rad=theta, friction=0.0, body_friction=0.0, duration=T)
    d = p - p0
    downhill = np.array([n[0], n[1], 0.0]) / np.linalg.norm(n[:2])  # +x for +slope_y
    np.testing.assert_allclose(downhill, [1, 0, 0], atol=1e-12)
    assert abs(d[1]) < 1e-4
    travel = np.linalg.norm(d)
    expected = 0.5 * G * np.sin(theta) * T**2
    assert travel == pytest.approx(expected, rel=0.05)
    assert d @ downhill > 0.95 * np.linalg.norm(d[:2])
    assert abs(d @ n) < 2e-3  # stays on the surface


def test_frictional_slope_holds_a_box():
    theta = np.deg2rad(10.0)  # tan(10 deg) = 0.18 < mu = 1
    p0, p, n = _drop(Box(0.1, 0.1, 0.1), slope_x_rad=theta, slope_y_rad=-theta / 2, friction=1.0)
    assert np.linalg.norm(p - p0) < 2e-3


@pytest.mark.parametrize("retilt, collision", [(False, "halfspace"), (True, "halfspace"), (True, "box")])
def test_sphere_rolls_downhill_at_five_sevenths_g_sin_theta(retilt, collision):
    theta = np.deg2rad(8.0)
    T = 0.6
    p0, p, n = _drop(Sphere(0.05), slope_x_rad=theta, friction=1.0, duration=T, retilt=retilt, collision=collision)
    d = p - p0
    # +slope_x: the ground rises along +y, so downhill is -y
    downhill = np.array([n[0], n[1], 0.0]) / np.linalg.norm(n[:2])
    np.testing.assert_allclose(downhill, [0, -1, 0], atol=1e-12)
    assert d[1] < 0 and abs(d[0]) < 1e-4
    expected = 0.5 * (5.0 / 7.0) * G * np.sin(theta) * T**2  # rolling without slipping
    assert np.linalg.norm(d) == pytest.approx(expected, rel=0.08)


def test_add_terrain_and_validation():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.001)
    X_WG = add_terrain(plant, TerrainConfig(slope_x_rad=0.05, slope_y_rad=0.02, friction=0.7, height_m=0.1))
    assert X_WG.IsNearlyEqualTo(ground_pose(slope_x_rad=0.05, slope_y_rad=0.02, height_m=0.1), 1e-15)
    assert len(plant.GetCollisionGeometriesForBody(plant.GetBodyByName("ground"))) == 1
    with pytest.raises(UsageError, match="friction=-0.5"):
        add_ground(plant, friction=-0.5)
    with pytest.raises(UsageError, match="slope_x_rad=2.0"):
        add_ground(plant, slope_x_rad=2.0)
    with pytest.raises(UsageError, match="collision 'mesh'; allowed: halfspace, box"):
        add_ground(plant, collision="mesh")
    plant.Finalize()
    with pytest.raises(UsageError, match="finalized"):
        add_ground(plant)
    context = plant.CreateDefaultContext()
    with pytest.raises(UsageError, match="slope_y_rad=-1.5"):
        set_ground_pose(plant, context, slope_y_rad=-1.5)
    with pytest.raises(UsageError, match="no ground 'floor'"):
        set_ground_pose(plant, context, name="floor")
    assert RotationMatrix(X_WG.rotation()).IsValid()
