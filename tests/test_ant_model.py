"""The Ant plant (models/ant.py): the three MJCF fixes, the position servos, standing."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from leglab.diagrams.ant import AntConfig, make_ant
from leglab.models.ant import (ACTUATED_JOINTS, ANT_XML, MUJOCO_GEAR, AntModelConfig, ant_mjcf, default_positions,
                               make_ant_plant)


def _plant(config: AntModelConfig):
    builder = DiagramBuilder()
    ant = make_ant_plant(builder, config)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = ant.plant.GetMyMutableContextFromRoot(context)
    ant.plant.SetPositions(plant_context, default_positions(ant))
    return ant, diagram, context, plant_context


def _hip_angle_after_torque(exclude: bool, torque_Nm: float = 5.0, seconds: float = 0.3) -> float:
    ant, diagram, context, pc = _plant(AntModelConfig(actuation="torque", exclude_self_collisions=exclude))
    u = np.zeros(len(ACTUATED_JOINTS))
    u[ACTUATED_JOINTS.index("hip_1")] = torque_Nm
    ant.plant.get_actuation_input_port().FixValue(pc, u)
    Simulator(diagram, context).AdvanceTo(seconds)
    return ant.plant.GetJointByName("hip_1").get_angle(pc)


def test_model_file_is_gymnasiums_ant_with_its_licence():
    import os

    with open(ANT_XML) as f:
        text = f.read()
    assert '<mujoco model="ant">' in text and text.count("<motor ") == 8
    with open(os.path.join(os.path.dirname(ANT_XML), "LICENSE")) as f:
        assert "MIT License" in f.read()


def test_fix1_hip_moves_freely_under_torque_only_with_self_collisions_excluded():
    free = _hip_angle_after_torque(exclude=True)
    jammed = _hip_angle_after_torque(exclude=False)
    # 5 N m on the hip's 1 kg m^2 armature (damping 1 N m s/rad): ~0.2 rad in 0.3 s; the jammed hip does not move.
    assert free > 0.1
    assert abs(jammed) < 1e-3


def test_fix2_torque_scaled_by_gear():
    for scale, expected in ((True, MUJOCO_GEAR), (False, 1.0)):
        h = make_ant(AntConfig(model=AntModelConfig(actuation="torque", scale_torque_by_gear=scale)))
        context = h.diagram.CreateDefaultContext()
        action = np.zeros(8)
        action[0] = 1.0
        h.diagram.GetInputPort("action").FixValue(context, action)
        pc = h.plant.GetMyContextFromRoot(context)
        Simulator(h.diagram, context).AdvanceTo(h.ant.config.time_step_sec)  # net actuation: of the last step
        tau = h.plant.get_net_actuation_output_port().Eval(pc)
        assert tau[0] == pytest.approx(expected)  # MuJoCo: u = 1 -> 150 N m; Drake alone: 1 N m
        limits = [h.plant.get_joint_actuator(i).effort_limit() for i in h.ant.actuator_indices]
        assert limits == pytest.approx([expected] * 8)


def test_fix3_position_servo_effort_limit_from_forcerange():
    assert "<position" in ant_mjcf(AntModelConfig()) and "forcerange" in ant_mjcf(AntModelConfig())
    fixed, _, _, _ = _plant(AntModelConfig(torque_limit_Nm=50.0))
    broken, _, _, _ = _plant(AntModelConfig(torque_limit_Nm=50.0, effort_limit_from_forcerange=False))
    limit = lambda ant: np.array([ant.plant.get_joint_actuator(i).effort_limit() for i in ant.actuator_indices])  # noqa
    assert limit(fixed) == pytest.approx(50.0 * np.ones(8))
    # Without the fix the hips get their ctrlrange "-30 30" (degrees, read as 30 N m) instead of forcerange.
    hips = [i for i, name in enumerate(ACTUATED_JOINTS) if name.startswith("hip")]
    assert limit(broken)[hips] == pytest.approx(30.0 * np.ones(4))


def test_position_servo_gains_and_torque_clamp():
    config = AntModelConfig()
    h = make_ant(AntConfig(model=config))
    for i in h.ant.actuator_indices:
        gains = h.plant.get_joint_actuator(i).get_controller_gains()
        assert (gains.p, gains.d) == (config.kp_Nm_per_rad, config.kd_Nm_s_per_rad)
    context = h.diagram.CreateDefaultContext()
    pc = h.plant.GetMyMutableContextFromRoot(context)
    h.plant.SetPositions(pc, default_positions(h.ant))
    action = np.zeros(8)
    action[ACTUATED_JOINTS.index("hip_1")] = 1.0  # target +30 deg, 0.52 rad away: kp e = 52 N m > 30 N m limit
    h.diagram.GetInputPort("action").FixValue(context, action)
    Simulator(h.diagram, context).AdvanceTo(0.005)
    tau = h.plant.get_net_actuation_output_port().Eval(pc)
    assert abs(tau[ACTUATED_JOINTS.index("hip_1")]) == pytest.approx(config.torque_limit_Nm, rel=1e-6)
    # Small error: unclamped PD, tau = kp (q_d - q) - kd v (+ the hip's own state after one step).
    assert np.all(np.abs(np.delete(tau, ACTUATED_JOINTS.index("hip_1"))) < config.torque_limit_Nm)


def test_ant_stands_on_its_servos():
    h = make_ant(AntConfig())
    context = h.diagram.CreateDefaultContext()
    pc = h.plant.GetMyMutableContextFromRoot(context)
    q0 = default_positions(h.ant)
    h.plant.SetPositions(pc, q0)
    mid, half = 0.5 * (h.ant.joint_upper + h.ant.joint_lower), 0.5 * (h.ant.joint_upper - h.ant.joint_lower)
    q_joints = np.array([h.plant.GetJointByName(n).get_angle(pc) for n in ACTUATED_JOINTS])
    h.diagram.GetInputPort("action").FixValue(context, (q_joints - mid) / half)
    Simulator(h.diagram, context).AdvanceTo(2.0)
    q = h.plant.GetPositions(pc)
    assert q[:4] == pytest.approx([1, 0, 0, 0], abs=1e-6)  # upright
    assert 0.5 < q[6] < 0.6  # settles at 0.556 m (ant.xml's init_qpos: 0.55 m)
    assert h.plant.CalcTotalMass(pc) == pytest.approx(0.9109, abs=1e-3)
