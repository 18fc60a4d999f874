"""The prepared G1 model loads offline, has the documented sizes and stands under joint PD."""

from __future__ import annotations

import os

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from leglab.errors import UsageError
from leglab.models.g1 import (G1_DIR, SOLE_POINTS_F, G1PlantConfig, actuated_position_indices, add_g1,
                              effort_limits, make_g1_plant)


def test_prepared_files_small_and_licensed():
    total = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(G1_DIR) for f in fs)
    assert total < 8e6
    assert os.path.isfile(os.path.join(G1_DIR, "LICENSE"))
    with open(os.path.join(G1_DIR, "g1_legs.urdf")) as f:
        text = f.read()
    assert ".STL" not in text and "package://" not in text


@pytest.mark.parametrize("variant, nq, nv, nu", [("legs", 19, 18, 12), ("full", 36, 35, 29)])
def test_dimensions(variant, nq, nv, nu):
    plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.002)
    add_g1(plant, variant)
    plant.Finalize()
    assert (plant.num_positions(), plant.num_velocities(), plant.num_actuators()) == (nq, nv, nu)
    assert np.allclose(effort_limits(plant)[:6], [88, 139, 88, 139, 35, 35])
    assert plant.num_collision_geometries() == 8


def test_standing_pose_feet_flat():
    builder = DiagramBuilder()
    g1 = make_g1_plant(builder)
    plant = g1.plant
    context = plant.CreateDefaultContext()
    assert abs(g1.q0[6] - 0.784) < 0.005
    z = [(plant.EvalBodyPoseInWorld(context, foot) @ SOLE_POINTS_F.T)[2] for foot in g1.foot_bodies]
    assert np.allclose(np.concatenate(z), 0.0, atol=1e-6)


def test_bad_variant_is_usage_error():
    with pytest.raises(UsageError):
        make_g1_plant(DiagramBuilder(), G1PlantConfig(variant="arms"))


def test_stands_five_seconds_under_joint_pd():
    builder = DiagramBuilder()
    g1 = make_g1_plant(builder, G1PlantConfig(pd_kp=4000.0, pd_kd=80.0))
    plant = g1.plant
    iq = actuated_position_indices(plant)
    desired = builder.AddSystem(ConstantVectorSource(np.concatenate([g1.q0[iq], np.zeros(len(iq))])))
    builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(g1.model))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(plant.num_actuators())))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    q_start = plant.GetPositions(plant_context).copy()
    simulator.AdvanceTo(5.0)
    q = plant.GetPositions(plant_context)
    assert np.linalg.norm(q[4:6] - q_start[4:6]) < 0.01
    assert abs(q[6] - q_start[6]) < 0.02
