"""ExternalForceObserver: the external force from the change of linear momentum less contact forces and gravity, on
a discrete MultibodyPlant (a box on the ground, pushed) and on the G1 footstep env (a scheduled strong push)."""

import numpy as np
import pytest
from pydrake.geometry import Box
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (AddMultibodyPlantSceneGraph, CoulombFriction, ExternallyAppliedSpatialForce,
                                     MultibodyPlant)
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantValueSource, VectorLogSink

from leglab.errors import UsageError
from leglab.systems.estimators.external_force_observer import ExternalForceObserver

H = 0.002
MASS = 2.0


class _BoxCom(LeafSystem):
    """[p, v] of the box's CoM and the total contact force on it (the two observer inputs) from the plant."""

    def __init__(self, plant: MultibodyPlant, body):
        super().__init__()
        self._plant, self._body = plant, body
        self._ctx = plant.CreateDefaultContext()
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self._contact = self.DeclareAbstractInputPort("contact", plant.get_contact_results_output_port().Allocate())
        self.DeclareVectorOutputPort("com", 6, self._com)
        self.DeclareVectorOutputPort("contact_force", 3, self._force)

    def _com(self, context, out):
        self._plant.SetPositionsAndVelocities(self._ctx, self._state.Eval(context))
        X = self._plant.EvalBodyPoseInWorld(self._ctx, self._body)
        V = self._plant.EvalBodySpatialVelocityInWorld(self._ctx, self._body)
        out.SetFromVector(np.concatenate([X.translation(), V.translational()]))

    def _force(self, context, out):
        results = self._contact.Eval(context)
        f = np.zeros(3)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            sign = 1.0 if info.bodyB_index() == self._body.index() else -1.0
            f += sign * info.contact_force()
        out.SetFromVector(f)


def _box_on_ground(push_N: np.ndarray, gain: float):
    """A 2 kg box resting on the ground under a constant push at its centre; returns the logged estimate (3, n)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, H)
    body = plant.AddRigidBody("box", SpatialInertia(MASS, np.zeros(3), UnitInertia.SolidBox(0.2, 0.2, 0.2)))
    friction = CoulombFriction(1.0, 1.0)
    plant.RegisterCollisionGeometry(body, RigidTransform(), Box(0.2, 0.2, 0.2), "box", friction)
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([0, 0, -0.5]), Box(5, 5, 1), "ground",
                                    friction)
    plant.Finalize()
    force = ExternallyAppliedSpatialForce()
    force.body_index = body.index()
    force.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(push_N, float))
    source = builder.AddSystem(ConstantValueSource(AbstractValue.Make([force])))
    builder.Connect(source.get_output_port(), plant.get_applied_spatial_force_input_port())
    com = builder.AddSystem(_BoxCom(plant, body))
    builder.Connect(plant.get_state_output_port(), com.GetInputPort("state"))
    builder.Connect(plant.get_contact_results_output_port(), com.GetInputPort("contact"))
    observer = builder.AddSystem(ExternalForceObserver(MASS, H, gain))
    builder.Connect(com.GetOutputPort("com"), observer.get_com_input_port())
    builder.Connect(com.GetOutputPort("contact_force"), observer.get_contact_force_input_port())
    log = builder.AddSystem(VectorLogSink(3, H))
    builder.Connect(observer.get_external_force_output_port(), log.get_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetFreeBodyPose(plant.GetMyMutableContextFromRoot(ctx), body, RigidTransform([0, 0, 0.0995]))
    sim.AdvanceTo(0.5)
    return log.FindLog(sim.get_context()).data()


@pytest.mark.parametrize("push", [[3.0, -4.0, 0.0], [30.0, 0.0, 5.0]])
def test_estimate_is_the_push_whether_friction_holds_the_box_or_not(push):
    """Held by friction (5 N < 19.6 N) or sliding (30 N), the box's momentum changes only by the push, the contact
    force and gravity: the deadbeat estimate (G h = 1) is the push at every step once the box has settled."""
    data = _box_on_ground(np.array(push), gain=1.0 / H)
    late = data[:, -100:]
    assert np.allclose(late, np.array(push)[:, None], atol=1e-6 * 30.0 + 0.02), late[:, -3:]


def test_gain_filters_the_estimate():
    """G = 20 1/s: after 0.4 s (8 time constants) the estimate has converged to the push; at one time constant it is
    about 63 % of it."""
    data = _box_on_ground(np.array([10.0, 0.0, 0.0]), gain=20.0)
    assert data[0, -1] == pytest.approx(10.0, abs=0.05)
    k = int(round(0.05 / H))  # 1/G after the start (the first update sets the reference)
    assert 0.5 * 10.0 < data[0, k + 1] < 0.75 * 10.0, data[0, :k + 3]


def test_bad_parameters_name_the_value():
    with pytest.raises(UsageError, match="mass_kg"):
        ExternalForceObserver(0.0, H)
    with pytest.raises(UsageError, match="period_sec"):
        ExternalForceObserver(1.0, -1.0)


def test_footstep_env_observes_a_strong_push():
    """On the G1 footstep env (100 Hz agent), the f_ext entries stay small in nominal walking and read the 60 N push
    while it lasts, within a few plant steps of its start."""
    from leglab.systems.disturbances.scheduled_push import StrongPushConfig
    from leglab.training.tasks.humanoid_footstep import make_env

    env = make_env(plans=["forward"], random_forces=False, observe_external_force=True, action_repeat=1,
                   strong_pushes=StrongPushConfig(enabled=True, low_n=60.0, high_n=60.0))
    obs, _ = env.reset(seed=3)
    h = env.unwrapped.current.h
    i = h.observation.names.index("f_ext_x")
    walking = h.walking
    ctx = env.unwrapped.drake_env.context
    push = walking.pushes.pushes(walking.pushes.GetMyContextFromRoot(ctx))[0]
    zero = np.zeros(env.action_space.shape, np.float32)
    before, during = [], []
    while True:
        obs, _, term, trunc, info = env.step(zero)
        t, f = info["time"], float(np.linalg.norm(obs[i:i + 2]))
        if 0.5 < t < push.start_sec:
            before.append(f)
        elif push.start_sec + 0.01 < t < push.start_sec + push.duration_sec:
            during.append(f)
        if term or trunc or t > push.start_sec + push.duration_sec:
            break
    assert before and during, (push, t)
    assert np.percentile(before, 99) < 10.0 and np.median(before) < 2.0, np.percentile(before, [50, 99, 100])
    assert np.allclose(during, 60.0, atol=6.0), during


def test_lip_model_refuses_the_force_observation():
    from leglab.errors import ConfigError
    from leglab.training.tasks.humanoid_footstep import make_env

    with pytest.raises(ConfigError, match="observe_external_force.*model g1"):
        make_env(model="lip", observe_external_force=True)
