"""Tests of leglab.systems.disturbances: random pushes, scheduled pushes, concatenation, noise, latency."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource, VectorLogSink
from pydrake.trajectories import PiecewisePolynomial

from leglab.errors import UsageError
from leglab.systems.disturbances import (
    ExternalForceConfig,
    ExternalForceSource,
    Push,
    ScheduledPushSource,
    SensorNoise,
    SpatialForceConcatenator,
    make_delay,
    set_delay_initial_value,
)

PERIOD = 0.01
BODY_NAMES = ["torso", "pelvis", "left_foot", "right_foot"]


def _plant(time_step: float = 0.01, mass: float = 2.0) -> MultibodyPlant:
    """A plant with free bodies named like a humanoid's, no gravity."""
    plant = MultibodyPlant(time_step)
    for name in BODY_NAMES + ["arm"]:
        plant.AddRigidBody(name, SpatialInertia.SolidSphereWithMass(mass, 0.1))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    return plant


def _run_source(config: ExternalForceConfig, periods: int, plant=None):
    """Simulates the source alone; returns (force per period (periods, 3), body index per period)."""
    plant = plant or _plant()
    builder = DiagramBuilder()
    source = builder.AddSystem(ExternalForceSource(config, plant))
    force_log = builder.AddSystem(VectorLogSink(3, config.period_sec))
    body_log = builder.AddSystem(VectorLogSink(1, config.period_sec))
    builder.Connect(source.get_force_output_port(), force_log.get_input_port())
    builder.Connect(source.get_active_body_output_port(), body_log.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(periods * config.period_sec)
    context = simulator.get_context()
    # The log sample at t_k (a publish at the end of the step) holds the value of period k-1.
    forces = force_log.FindLog(context).data().T[1 : periods + 1]
    bodies = body_log.FindLog(context).data()[0, 1 : periods + 1]
    return forces, bodies, source, plant


# ---------------------------------------------------------------------------------------------
# ExternalForceSource
# ---------------------------------------------------------------------------------------------
def test_external_force_statistics_match_seed000_protocol():
    n = 20000
    config = ExternalForceConfig(body_names=BODY_NAMES, seed=11)
    forces, bodies, source, plant = _run_source(config, n)
    magnitude = np.linalg.norm(forces, axis=1)
    active = bodies >= 0
    # an active period has a force and a pushed body, an idle one neither
    np.testing.assert_array_equal(active, magnitude > 0)
    starts = int(active.sum())  # duration = one period: every active period is a start
    p = config.probability_per_period
    mean, sd = n * p, np.sqrt(n * p * (1 - p))
    assert abs(starts - mean) < 4 * sd, (starts, mean, sd)
    m = magnitude[active]
    assert m.min() >= 30.0 and m.max() <= 87.0
    assert m.min() < 31.5 and m.max() > 85.5  # spans the interval
    assert abs(m.mean() - 58.5) < 4 * (57 / np.sqrt(12)) / np.sqrt(m.size)
    u = forces[active] / m[:, None]
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, atol=1e-12)
    # uniform on the sphere: mean ~ 0, second moments ~ I/3
    assert np.all(np.abs(u.mean(axis=0)) < 4 / np.sqrt(3 * m.size))
    np.testing.assert_allclose(np.diag(u.T @ u) / m.size, 1 / 3, atol=0.06)
    # only configured bodies, all of them, about equally often
    expected = {int(b) for b in source.body_indices()}
    assert expected == {int(plant.GetBodyByName(name).index()) for name in BODY_NAMES}
    drawn, counts = np.unique(bodies[active].astype(int), return_counts=True)
    assert set(drawn.tolist()) == expected
    assert np.all(np.abs(counts / starts - 0.25) < 0.06)


def test_external_force_horizontal_only():
    config = ExternalForceConfig(body_names=["pelvis"], probability_per_period=0.5, horizontal_only=True)
    forces, bodies, _, _ = _run_source(config, 2000)
    active = bodies >= 0
    assert active.sum() > 800
    np.testing.assert_array_equal(forces[active, 2], 0.0)
    u = forces[active, :2] / np.linalg.norm(forces[active, :2], axis=1)[:, None]
    np.testing.assert_allclose(np.diag(u.T @ u) / len(u), 0.5, atol=0.06)


def test_external_force_plane_and_axis_directions():
    normal = np.array([0.0, 1.0, 0.0])  # a planar robot in the x-z plane
    config = ExternalForceConfig(body_names=["pelvis"], probability_per_period=0.5, plane_normal_W=normal.tolist())
    forces, bodies, _, _ = _run_source(config, 2000)
    f = forces[bodies >= 0]
    np.testing.assert_allclose(f @ normal, 0.0, atol=1e-12)
    u = f / np.linalg.norm(f, axis=1)[:, None]
    np.testing.assert_allclose(np.diag(u.T @ u)[[0, 2]] / len(u), 0.5, atol=0.06)
    config = ExternalForceConfig(body_names=["pelvis"], probability_per_period=0.5, axis_W=[2.0, 0.0, 0.0])
    forces, bodies, _, _ = _run_source(config, 2000)
    f = forces[bodies >= 0]
    np.testing.assert_array_equal(f[:, 1:], 0.0)
    assert abs(np.mean(f[:, 0] > 0) - 0.5) < 0.06  # both signs
    assert np.all(np.abs(f[:, 0]) >= 30.0) and np.all(np.abs(f[:, 0]) <= 87.0)


def test_external_force_duration_is_respected():
    config = ExternalForceConfig(body_names=BODY_NAMES, probability_per_period=0.2, duration_sec=0.03, seed=5)
    forces, bodies, source, _ = _run_source(config, 3000)
    assert source.duration_periods() == 3
    # split the timeline into runs of identical force; every non-zero run lasts a multiple of 3
    # periods, and since magnitudes are continuous, two back-to-back pushes differ: exactly 3.
    change = np.any(np.diff(forces, axis=0) != 0, axis=1)
    edges = np.r_[0, np.flatnonzero(change) + 1, len(forces)]
    runs = [(a, b) for a, b in zip(edges[:-1], edges[1:]) if np.any(forces[a] != 0)]
    assert len(runs) > 100
    # the last run may be cut by the end of the simulation
    lengths = [b - a for a, b in runs if b < len(forces)]
    assert set(lengths) == {3}
    for a, b in runs:
        assert len(set(bodies[a:b].tolist())) == 1


def test_external_force_seeding():
    config = ExternalForceConfig(body_names=BODY_NAMES, probability_per_period=0.1, seed=3)
    f1, b1, _, _ = _run_source(config, 1000)
    f2, b2, _, _ = _run_source(config, 1000)
    f3, _, _, _ = _run_source(ExternalForceConfig(body_names=BODY_NAMES, probability_per_period=0.1, seed=4), 1000)
    np.testing.assert_array_equal(f1, f2)
    np.testing.assert_array_equal(b1, b2)
    assert not np.array_equal(f1, f3)


def test_external_force_set_seed_and_reset_in_context():
    plant = _plant()
    config = ExternalForceConfig(body_names=BODY_NAMES, probability_per_period=0.3, seed=1)
    source = ExternalForceSource(config, plant)

    def sequence(seed=None, rng=None):
        simulator = Simulator(source)
        context = simulator.get_mutable_context()
        if seed is not None:
            source.set_seed(context, seed)
        if rng is not None:
            source.reset(context, rng)
        out = []
        for k in range(200):
            simulator.AdvanceTo(k * PERIOD + PERIOD / 2)
            out.append(source.get_force_output_port().Eval(context).copy())
        return np.array(out)

    base = sequence()
    np.testing.assert_array_equal(base, sequence(seed=1))
    assert not np.array_equal(base, sequence(seed=2))
    a = sequence(rng=np.random.default_rng(42))
    np.testing.assert_array_equal(a, sequence(rng=np.random.default_rng(42)))
    assert not np.array_equal(a, sequence(rng=np.random.default_rng(43)))
    ctx = source.CreateDefaultContext()
    source.set_seed(ctx, 12345)
    assert source.get_seed(ctx) == 12345


def test_external_force_reaches_the_plant():
    """The body's momentum equals the impulse of the forces the source produced."""
    plant_step = PERIOD  # same grid as the source: event times coincide exactly
    mass = 2.0
    builder = DiagramBuilder()
    plant = builder.AddSystem(_plant(plant_step, mass))
    config = ExternalForceConfig(body_names=["pelvis"], probability_per_period=1.0)
    source = builder.AddSystem(ExternalForceSource(config, plant))
    builder.Connect(source.get_spatial_forces_output_port(), plant.get_applied_spatial_force_input_port())
    log = builder.AddSystem(VectorLogSink(3, PERIOD))
    builder.Connect(source.get_force_output_port(), log.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(5 * PERIOD + PERIOD / 2)
    context = simulator.get_context()
    forces = log.FindLog(context).data().T[1:6]  # forces of periods 0..4
    assert np.all(np.linalg.norm(forces, axis=1) >= 30.0)
    plant_context = plant.GetMyContextFromRoot(context)
    body = plant.GetBodyByName("pelvis")
    v = body.EvalSpatialVelocityInWorld(plant_context).translational()
    # the plant update at t_k reads the force held before the source's update at t_k
    np.testing.assert_allclose(mass * v, PERIOD * forces.sum(axis=0), rtol=1e-10, atol=1e-12)
    other = plant.GetBodyByName("torso").EvalSpatialVelocityInWorld(plant_context).translational()
    np.testing.assert_array_equal(other, 0.0)


def test_external_force_spatial_forces_output():
    plant = _plant()
    source = ExternalForceSource(
        ExternalForceConfig(body_names=["torso"], probability_per_period=1.0),
        plant,
        points_B=[[0.0, 0.0, 0.05]],
    )
    simulator = Simulator(source)
    simulator.AdvanceTo(PERIOD / 2)
    context = simulator.get_context()
    forces = source.get_spatial_forces_output_port().Eval(context)
    assert len(forces) == 1
    assert forces[0].body_index == plant.GetBodyByName("torso").index()
    np.testing.assert_array_equal(forces[0].p_BoBq_B, [0.0, 0.0, 0.05])
    np.testing.assert_array_equal(forces[0].F_Bq_W.rotational(), 0.0)
    np.testing.assert_array_equal(forces[0].F_Bq_W.translational(), source.get_force_output_port().Eval(context))
    assert source.get_active_body_output_port().Eval(context)[0] == int(forces[0].body_index)


def test_external_force_start_time():
    config = ExternalForceConfig(body_names=["torso"], probability_per_period=1.0, start_time_sec=0.5)
    forces, _, _, _ = _run_source(config, 100)
    assert np.all(forces[:50] == 0) and np.all(np.linalg.norm(forces[50:], axis=1) > 0)


@pytest.mark.parametrize(
    "changes, text",
    [
        (dict(probability_per_period=-0.1), "probability_per_period=-0.1"),
        (dict(probability_per_period=1.5), "probability_per_period=1.5"),
        (dict(magnitude_min_N=90.0), "magnitude_min_N=90.0"),
        (dict(magnitude_min_N=-1.0, magnitude_max_N=5.0), "magnitude_min_N=-1.0"),
        (dict(period_sec=0.0), "period_sec=0.0"),
        (dict(duration_sec=-0.01), "duration_sec=-0.01"),
        (dict(body_names=["torso", "tail"]), "'tail'"),
        (dict(body_names=[]), "body_names=[]"),
        (dict(body_names="torso"), "body_names='torso'"),
        (dict(horizontal_only=True, axis_W=[1.0, 0.0, 0.0]), "exclusive"),
        (dict(plane_normal_W=[0.0, 0.0]), "plane_normal_W="),
        (dict(seed=-3), "seed=-3"),
    ],
)
def test_external_force_bad_config(changes, text):
    config = ExternalForceConfig(body_names=["torso"])
    for key, value in changes.items():
        setattr(config, key, value)
    with pytest.raises(UsageError, match=text.replace("[", r"\[").replace("]", r"\]")):
        ExternalForceSource(config, _plant())


# ---------------------------------------------------------------------------------------------
# ScheduledPushSource and SpatialForceConcatenator
# ---------------------------------------------------------------------------------------------
def test_scheduled_push_output_timing_is_exact():
    plant = _plant()
    pushes = [
        Push(start_sec=0.1, body_name="pelvis", force_W=[10.0, -2.0, 3.0], duration_sec=0.05),
        Push(start_sec=0.12, body_name="left_foot", force_W=[0.0, 5.0, 0.0], duration_sec=0.01, p_BoBq_B=[0.1, 0, 0]),
    ]
    source = ScheduledPushSource(pushes, plant)
    context = source.CreateDefaultContext()

    def at(t):
        context.SetTime(t)
        return source.get_spatial_forces_output_port().Eval(context), source.get_force_output_port().Eval(context)

    assert at(0.0999999)[0] == []
    forces, total = at(0.1)
    assert len(forces) == 1 and forces[0].body_index == plant.GetBodyByName("pelvis").index()
    np.testing.assert_array_equal(total, [10.0, -2.0, 3.0])
    forces, total = at(0.125)
    assert len(forces) == 2
    np.testing.assert_array_equal(forces[1].p_BoBq_B, [0.1, 0.0, 0.0])
    np.testing.assert_array_equal(total, [10.0, 3.0, 3.0])
    assert len(at(0.13)[0]) == 1
    assert len(at(0.1499999)[0]) == 1
    assert at(0.15)[0] == []
    np.testing.assert_array_equal(at(0.2)[1], 0.0)


def test_scheduled_push_impulse_on_plant():
    """On a 1 ms discrete plant the push acts on exactly the 50 steps in [0.1, 0.15)."""
    h, mass = 0.001, 2.0
    builder = DiagramBuilder()
    plant = builder.AddSystem(_plant(h, mass))
    F = np.array([4.0, 0.0, -1.0])
    source = builder.AddSystem(
        ScheduledPushSource([Push(start_sec=0.1, body_name="torso", force_W=F.tolist(), duration_sec=0.05)], plant)
    )
    builder.Connect(source.get_spatial_forces_output_port(), plant.get_applied_spatial_force_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    body = plant.GetBodyByName("torso")

    def velocity(t):
        simulator.AdvanceTo(t)
        return body.EvalSpatialVelocityInWorld(plant_context).translational()

    np.testing.assert_array_equal(velocity(0.1), 0.0)  # state after the update at 0.099
    np.testing.assert_allclose(mass * velocity(0.1005), F * h, rtol=1e-9)  # update at t = 0.1 pushed
    np.testing.assert_allclose(mass * velocity(0.1495), F * 0.05, rtol=1e-9)
    np.testing.assert_allclose(mass * velocity(0.3), F * 0.05, rtol=1e-9)


def test_scheduled_push_unknown_body():
    with pytest.raises(UsageError, match="'nose'"):
        ScheduledPushSource([Push(body_name="nose")], _plant())


def test_concatenator_joins_lists():
    plant = _plant()
    builder = DiagramBuilder()
    a = builder.AddSystem(ScheduledPushSource([Push(0.0, "torso", [1, 0, 0], 1.0)], plant))
    b = builder.AddSystem(
        ScheduledPushSource([Push(0.0, "pelvis", [0, 1, 0], 1.0), Push(0.0, "arm", [0, 0, 1], 1.0)], plant)
    )
    join = builder.AddSystem(SpatialForceConcatenator(3))  # input 2 left unconnected
    builder.Connect(a.get_spatial_forces_output_port(), join.get_spatial_forces_input_port(0))
    builder.Connect(b.get_spatial_forces_output_port(), join.get_spatial_forces_input_port(1))
    builder.ExportOutput(join.get_spatial_forces_output_port(), "spatial_forces")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    forces = diagram.GetOutputPort("spatial_forces").Eval(context)
    names = [plant.get_body(f.body_index).name() for f in forces]
    assert names == ["torso", "pelvis", "arm"]
    with pytest.raises(UsageError, match="num_inputs=0"):
        SpatialForceConcatenator(0)
    # the plant accepts the output type
    assert isinstance(
        plant.get_applied_spatial_force_input_port().Allocate(),
        type(AbstractValue.Make([ExternallyAppliedSpatialForce()])),
    )


# ---------------------------------------------------------------------------------------------
# SensorNoise
# ---------------------------------------------------------------------------------------------
def _ramp_source(builder, size: int):
    """u_i(t) = t for every coordinate (first-order hold between 0 and 100 s)."""
    traj = PiecewisePolynomial.FirstOrderHold([0.0, 100.0], np.array([[0.0, 100.0]] * size))
    return builder.AddSystem(TrajectorySource(traj))


def test_sensor_noise_statistics_and_hold():
    sigma = np.array([0.0, 0.5, 2.0])
    n = 6000
    builder = DiagramBuilder()
    noise = builder.AddSystem(SensorNoise(sigma, period_sec=PERIOD, seed=9))
    ramp = _ramp_source(builder, 3)
    builder.Connect(ramp.get_output_port(), noise.get_signal_input_port())
    log = builder.AddSystem(VectorLogSink(3, PERIOD))
    builder.Connect(noise.get_noise_output_port(), log.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(n * PERIOD)
    w = log.FindLog(simulator.get_context()).data().T[1 : n + 1]
    np.testing.assert_array_equal(w[:, 0], 0.0)
    std = w.std(axis=0)
    np.testing.assert_allclose(std[1:], sigma[1:], rtol=0.05)
    assert np.all(np.abs(w.mean(axis=0)[1:]) < 4 * sigma[1:] / np.sqrt(n))
    lag1 = np.corrcoef(w[1:, 2], w[:-1, 2])[0, 1]
    assert abs(lag1) < 0.05  # a fresh sample each period
    # held within a period, and added to the signal
    context = simulator.get_mutable_context()
    noise_context = noise.GetMyContextFromRoot(context)
    simulator.AdvanceTo(n * PERIOD + 0.002)
    y1 = noise.get_noisy_signal_output_port().Eval(noise_context).copy()
    w1 = noise.get_noise_output_port().Eval(noise_context).copy()
    simulator.AdvanceTo(n * PERIOD + 0.008)
    w2 = noise.get_noise_output_port().Eval(noise_context).copy()
    np.testing.assert_array_equal(w1, w2)
    np.testing.assert_allclose(y1, n * PERIOD + 0.002 + w1, atol=1e-9)


def test_sensor_noise_seeding_and_validation():
    noise = SensorNoise([1.0, 1.0], seed=1)

    def first_samples(seed):
        simulator = Simulator(noise)
        noise.get_signal_input_port().FixValue(simulator.get_mutable_context(), [0.0, 0.0])
        if seed is not None:
            noise.reset(simulator.get_mutable_context(), seed)
        out = []
        for k in range(20):
            simulator.AdvanceTo(k * PERIOD + PERIOD / 2)
            out.append(noise.get_noise_output_port().Eval(simulator.get_context()).copy())
        return np.array(out)

    np.testing.assert_array_equal(first_samples(None), first_samples(1))
    assert not np.array_equal(first_samples(1), first_samples(np.random.default_rng(0)))
    with pytest.raises(UsageError, match="-0.1"):
        SensorNoise([1.0, -0.1])
    with pytest.raises(UsageError, match="period_sec=0"):
        SensorNoise([1.0], period_sec=0)


# ---------------------------------------------------------------------------------------------
# latency
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("k", [0, 1, 4])
def test_delay_is_exactly_k_periods(k):
    period = 0.01
    builder = DiagramBuilder()
    ramp = _ramp_source(builder, 2)
    delay = builder.AddSystem(make_delay(period, k, 2))
    builder.Connect(ramp.get_output_port(), delay.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    delay_context = delay.GetMyContextFromRoot(context)
    set_delay_initial_value(delay, delay_context, [-1.0, -2.0])
    for n in range(12):
        simulator.AdvanceTo(n * period + period / 2)
        y = delay.get_output_port().Eval(delay_context)
        if n - k >= 0:
            np.testing.assert_allclose(y, (n - k) * period, atol=1e-12)  # u(t_{n-k}) = t_{n-k}
        else:
            np.testing.assert_array_equal(y, [-1.0, -2.0])


def test_delay_validation():
    with pytest.raises(UsageError, match="delay_steps=-1"):
        make_delay(0.01, -1, 3)
    with pytest.raises(UsageError, match="period_sec=0"):
        make_delay(0.0, 1, 3)
    forces = make_delay(0.01, 2, abstract_model_value=AbstractValue.Make([ExternallyAppliedSpatialForce()]))
    assert forces.get_input_port().get_data_type() == forces.get_output_port().get_data_type()


def test_scheduled_push_schedule_is_a_context_parameter():
    """set_pushes redraws the schedule in one context (another context keeps the default); limits are named."""
    plant = _plant()
    source = ScheduledPushSource([Push(0.0, "torso", [1.0, 0.0, 0.0], 1.0)], plant, slots=2, body_names=["pelvis"])
    redrawn, default = source.CreateDefaultContext(), source.CreateDefaultContext()
    source.set_pushes(redrawn, [Push(0.5, "pelvis", [0.0, 2.0, 0.0], 0.1), Push(0.55, "torso", [0.0, 0.0, 3.0], 0.1)])
    for t, expected in ((0.0, [0, 0, 0]), (0.52, [0, 2, 0]), (0.58, [0, 2, 3]), (0.62, [0, 0, 3]), (0.65, [0, 0, 0])):
        redrawn.SetTime(t)
        np.testing.assert_array_equal(source.get_force_output_port().Eval(redrawn), expected)
    default.SetTime(0.52)
    np.testing.assert_array_equal(source.get_force_output_port().Eval(default), [1, 0, 0])
    assert [p.body_name for p in source.pushes(redrawn)] == ["pelvis", "torso"]
    with pytest.raises(UsageError, match="at most slots=2"):
        source.set_pushes(redrawn, [Push(0.0, "torso")] * 3)
    with pytest.raises(UsageError, match="'arm'.*allowed: torso, pelvis"):
        source.set_pushes(redrawn, [Push(0.0, "arm")])
    no_plant = ScheduledPushSource(slots=1)  # force vector only (the biped's hip)
    ctx = no_plant.CreateDefaultContext()
    no_plant.set_pushes(ctx, [Push(0.0, "", [5.0, 0.0, 0.0], 1.0)])
    assert no_plant.get_spatial_forces_output_port().Eval(ctx) == []
    np.testing.assert_array_equal(no_plant.get_force_output_port().Eval(ctx), [5, 0, 0])
