"""Tests of leglab.systems.estimators.energy_observer on closed-form LIP trajectories."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import VectorLogSink

from leglab.errors import UsageError
from leglab.systems.estimators.energy_observer import EnergyObserver, EnergyObserverConfig

G_ACC, H, MASS, T = 9.81, 0.7, 30.0, 0.01
ETA2 = G_ACC / H
ETA = np.sqrt(ETA2)


@dataclass
class Segment:
    t0: float
    zmp0: np.ndarray  # horizontal ZMP at t0 (m)
    zmp_rate: np.ndarray  # dZMP/dt (m/s), constant in the segment
    force: np.ndarray  # horizontal external force (N), constant in the segment
    support: float = 0.0


class ClosedFormLip:
    """Exact LIP: pddot = eta^2 (p - p_z) + f / m with piecewise-linear ZMP and piecewise-constant f.

    Inside a segment, q = p_z - f / (m eta^2) is linear in t, so e = p - q obeys e'' = eta^2 e.
    """

    def __init__(self, segments: list[Segment], p0, v0):
        self.segments = segments
        self.starts = [(np.asarray(p0, float), np.asarray(v0, float))]
        for seg, nxt in zip(segments[:-1], segments[1:]):
            self.starts.append(self._propagate(seg, *self.starts[-1], nxt.t0 - seg.t0))

    @staticmethod
    def _propagate(seg: Segment, p, v, tau):
        q0 = seg.zmp0 - seg.force / (MASS * ETA2)
        e0, edot0 = p - q0, v - seg.zmp_rate
        c, s = np.cosh(ETA * tau), np.sinh(ETA * tau)
        e = e0 * c + edot0 * s / ETA
        edot = e0 * ETA * s + edot0 * c
        q = q0 + seg.zmp_rate * tau
        return e + q, edot + seg.zmp_rate

    def index(self, t: float) -> int:
        i = 0
        while i + 1 < len(self.segments) and t >= self.segments[i + 1].t0:
            i += 1
        return i

    def state(self, t: float):
        i = self.index(t)
        seg = self.segments[i]
        p, v = self._propagate(seg, *self.starts[i], t - seg.t0)
        zmp = seg.zmp0 + seg.zmp_rate * (t - seg.t0)
        return p, v, zmp, seg.support, seg.force


class LipSource(LeafSystem):
    """Outputs the closed-form LIP at the context time (3D: z = H, zdot = 0; ZMP z = 0)."""

    def __init__(self, lip: ClosedFormLip):
        super().__init__()
        self._lip = lip
        t = {self.time_ticket()}
        self.DeclareVectorOutputPort("p", 3, lambda c, o: o.SetFromVector(np.r_[lip.state(c.get_time())[0], H]), t)
        self.DeclareVectorOutputPort("v", 3, lambda c, o: o.SetFromVector(np.r_[lip.state(c.get_time())[1], 0.0]), t)
        self.DeclareVectorOutputPort("zmp", 3, lambda c, o: o.SetFromVector(np.r_[lip.state(c.get_time())[2], 0.0]), t)
        self.DeclareVectorOutputPort("support", 1, lambda c, o: o.SetAtIndex(0, lip.state(c.get_time())[3]), t)


def run_observer(lip, duration, config=None, connect_support=True):
    config = config or EnergyObserverConfig(com_height_m=H, gravity=G_ACC, threshold=0.005)
    builder = DiagramBuilder()
    source = builder.AddSystem(LipSource(lip))
    observer = builder.AddSystem(EnergyObserver(config))
    builder.Connect(source.GetOutputPort("p"), observer.get_com_position_input_port())
    builder.Connect(source.GetOutputPort("v"), observer.get_com_velocity_input_port())
    builder.Connect(source.GetOutputPort("zmp"), observer.get_zmp_input_port())
    if connect_support:
        builder.Connect(source.GetOutputPort("support"), observer.get_support_foot_input_port())
    logs = {}
    for name, port in [
        ("r", observer.get_residual_output_port()),
        ("detected", observer.get_disturbance_detected_output_port()),
    ]:
        logs[name] = builder.AddSystem(VectorLogSink(1, config.period_sec))
        builder.Connect(port, logs[name].get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    # sample at t_k holds the value set by the update at t_{k-1}
    times = logs["r"].FindLog(context).sample_times()[1:] - config.period_sec
    r = logs["r"].FindLog(context).data()[0, 1:]
    detected = logs["detected"].FindLog(context).data()[0, 1:]
    return times, r, detected


def periodic_walk(step_sec=0.4, steps=8, width=0.1, length=0.15, push=None):
    """Lateral ZMP alternating +-width, forward ZMP advancing by `length`, each step held
    constant; CoM on the exact periodic orbit. `push` = (t0, t1, force_xy) splits segments."""
    c, s = np.cosh(ETA * step_sec), np.sinh(ETA * step_sec)
    M = np.array([[c, s / ETA], [ETA * s, c]])
    # lateral: M (y0 - a, v0) + (a, 0) = -(y0, v0), a = +width in the first step
    A = M + np.eye(2)
    y0, vy0 = np.linalg.solve(A, -(M @ np.array([-width, 0.0])) - np.array([width, 0.0]))
    # forward: M (x0, v0) = (x0 + L, v0) with ZMP at 0 in the first step
    x0, vx0 = np.linalg.solve(M - np.eye(2), np.array([length, 0.0]))
    segments = []
    for k in range(steps):
        zmp = np.array([k * length, width if k % 2 == 0 else -width])
        segments.append(Segment(k * step_sec, zmp, np.zeros(2), np.zeros(2), support=float(k % 2)))
    if push is not None:
        t0, t1, f = push
        out = []
        for seg in segments:
            out.append(seg)
        for tp, force in [(t0, np.asarray(f, float)), (t1, np.zeros(2))]:
            i = max(j for j, seg in enumerate(out) if seg.t0 <= tp)
            seg = out[i]
            new = Segment(tp, seg.zmp0 + seg.zmp_rate * (tp - seg.t0), seg.zmp_rate, force, seg.support)
            if seg.t0 == tp:
                out[i] = new
            else:
                out.insert(i + 1, new)
            # later segments (until the next push boundary) keep this force
            for j in range(i + 2, len(out)):
                if out[j].t0 < t1 and tp == t0:
                    out[j] = Segment(out[j].t0, out[j].zmp0, out[j].zmp_rate, force, out[j].support)
        segments = out
    return ClosedFormLip(segments, [x0, y0], [vx0, vy0])


def test_periodic_orbit_is_consistent():
    lip = periodic_walk()
    p, v, _, _, _ = lip.state(0.0)
    p4, v4, _, _, _ = lip.state(0.8 - 1e-12)  # two steps: back to the same lateral state
    np.testing.assert_allclose([p4[1], v4[1]], [p[1], v[1]], atol=1e-9)
    np.testing.assert_allclose(v4[0], v[0], atol=1e-9)


def test_residual_vanishes_on_exact_lip_with_support_resets():
    lip = periodic_walk()
    times, r, detected = run_observer(lip, 3.0)
    assert np.max(np.abs(r)) < 1e-9, np.max(np.abs(r))
    assert not detected.any()


def test_residual_vanishes_on_lip_with_continuous_moving_zmp():
    # ZMP moving linearly with rate changes (IS-MPC-like), no support resets
    segments = [
        Segment(0.0, np.array([0.0, 0.0]), np.array([0.2, 0.1]), np.zeros(2)),
        Segment(0.35, np.array([0.07, 0.035]), np.array([0.25, -0.05]), np.zeros(2)),
        Segment(0.8, np.array([0.1825, 0.0125]), np.array([0.2, 0.05]), np.zeros(2)),
    ]
    p0 = np.array([-0.05, 0.02])
    v0 = segments[0].zmp_rate - ETA * (p0 - segments[0].zmp0)  # no divergent component at t = 0
    lip = ClosedFormLip(segments, p0, v0)
    times, r, detected = run_observer(lip, 1.0, connect_support=False)
    p, v, *_ = lip.state(1.0)
    assert 0.1 < np.linalg.norm(v) < 2.0  # a real, walking-sized motion
    # O(T^3) quadrature error, far below a push's response (test below: > 1e-2)
    assert np.max(np.abs(r)) < 2e-5, np.max(np.abs(r))
    assert not detected.any()


def test_residual_reacts_to_force_pulse_as_filtered_external_power():
    force = np.array([40.0, 25.0])
    t0, t1 = 0.5, 0.65
    lip = periodic_walk(push=(t0, t1, force))
    config = EnergyObserverConfig(com_height_m=H, gravity=G_ACC, gain=20.0, threshold=0.005)
    times, r, detected = run_observer(lip, 1.6, config)
    # reference: G/(s+G) applied to n(t) = pdot^T f / (m eta^2), on a fine grid
    dt = 1e-4
    fine = np.arange(0.0, 1.6, dt)
    n = np.array([lip.state(t)[1] @ lip.state(t)[4] / (MASS * ETA2) for t in fine])
    ref = np.zeros_like(n)
    for i in range(1, len(n)):
        ref[i] = ref[i - 1] + dt * config.gain * (n[i - 1] - ref[i - 1])
    ref_at = np.interp(times, fine, ref)
    before = times < t0
    assert np.max(np.abs(r[before])) < 1e-9
    during = (times >= t0 + 0.05) & (times < t1)
    assert np.max(np.abs(r[during])) > 0.01
    # r follows the filtered external power (tolerance: sampling at 100 Hz of a 20 1/s filter)
    peak = np.max(np.abs(ref_at))
    assert np.max(np.abs(r[times < 0.8] - ref_at[times < 0.8])) < 0.1 * peak
    # detection: on during the push, never before it
    assert detected[during].all()
    assert not detected[before].any()


def test_reset_at_support_change():
    # a push over a support change: r is large before, exactly 0 right at the change
    lip = periodic_walk(push=(0.25, 0.55, np.array([60.0, 0.0])))
    times, r, _ = run_observer(lip, 1.0)
    k_change = int(round(0.4 / T))
    assert abs(r[k_change - 1]) > 0.01
    assert r[k_change] == 0.0
    # without the support input the ZMP jump is misread as external power
    _, r_no_reset, _ = run_observer(periodic_walk(), 1.0, connect_support=False)
    assert np.max(np.abs(r_no_reset)) > 1e-3
    # explicit reset
    observer = EnergyObserver()
    context = observer.CreateDefaultContext()
    context.SetDiscreteState(np.arange(13.0))
    observer.reset(context)
    assert observer.get_residual_output_port().Eval(context)[0] == 0.0


def test_hold_keeps_detection_on():
    lip = periodic_walk(push=(0.5, 0.6, np.array([60.0, 30.0])))
    base = EnergyObserverConfig(com_height_m=H, gravity=G_ACC, threshold=0.01)
    held = EnergyObserverConfig(com_height_m=H, gravity=G_ACC, threshold=0.01, hold_sec=0.3)
    times, _, d0 = run_observer(lip, 1.5, base)
    _, _, d1 = run_observer(lip, 1.5, held)
    assert d0.any()
    last_on = times[d0 > 0].max()
    assert np.all(d1[d0 > 0] == 1)
    assert d1[(times > last_on) & (times < last_on + 0.25)].all()
    assert d1.sum() > d0.sum()


def test_vertical_channel_uses_vrp():
    # constant-height LIP in 3D: the VRP term vanishes, so the 3D observer also reads zero
    lip = periodic_walk()
    config = EnergyObserverConfig(com_height_m=H, gravity=G_ACC, include_vertical=True)
    _, r, _ = run_observer(lip, 2.0, config)
    assert np.max(np.abs(r)) < 1e-9


def test_bad_config():
    with pytest.raises(UsageError, match="com_height_m=0"):
        EnergyObserver(EnergyObserverConfig(com_height_m=0.0))
    with pytest.raises(UsageError, match="gain=-1"):
        EnergyObserver(EnergyObserverConfig(gain=-1.0))
    with pytest.raises(UsageError, match="input_dim=4"):
        EnergyObserver(input_dim=4)


def test_residual_gate_passes_action_only_on_detection():
    from pydrake.systems.primitives import ConstantVectorSource

    from leglab.systems.policies.residual_gate import ResidualGate, gate_action

    lip = periodic_walk(push=(0.5, 0.65, np.array([40.0, 25.0])))
    config = EnergyObserverConfig(com_height_m=H, gravity=G_ACC, threshold=0.005)
    builder = DiagramBuilder()
    source = builder.AddSystem(LipSource(lip))
    observer = builder.AddSystem(EnergyObserver(config))
    builder.Connect(source.GetOutputPort("p"), observer.get_com_position_input_port())
    builder.Connect(source.GetOutputPort("v"), observer.get_com_velocity_input_port())
    builder.Connect(source.GetOutputPort("zmp"), observer.get_zmp_input_port())
    builder.Connect(source.GetOutputPort("support"), observer.get_support_foot_input_port())
    agent = builder.AddSystem(ConstantVectorSource([0.05, -0.02, 0.1]))
    gate = builder.AddSystem(ResidualGate(3))
    builder.Connect(agent.get_output_port(), gate.get_action_input_port())
    builder.Connect(observer.get_disturbance_detected_output_port(), gate.get_gate_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = gate.GetMyContextFromRoot(simulator.get_context())
    simulator.AdvanceTo(0.3)
    np.testing.assert_array_equal(gate.get_gated_action_output_port().Eval(context), 0.0)
    simulator.AdvanceTo(0.6)
    np.testing.assert_array_equal(gate.get_gated_action_output_port().Eval(context), [0.05, -0.02, 0.1])
    np.testing.assert_array_equal(gate_action([1.0, 2.0], 0.0, neutral=[3.0, 3.0]), [3.0, 3.0])
    with pytest.raises(UsageError, match="size=0"):
        ResidualGate(0)
