"""`TrottingGenerator`: a trotting trajectory generator, the model-based gait prior of the Go2 policies.

A phase phi (rad, discrete state) advances at the gait frequency f = base_frequency_hz + frequency_offset
(input, clipped to [min_frequency_hz, max_frequency_hz]): phi <- phi + 2 pi f dt every ``period_sec``.
Diagonal legs move together (FL and RR at phi, FR and RL at phi + pi); each leg swings for the first
``1 - duty_factor`` of its cycle and stands for the rest. Foot placement is Raibert's: the hip of leg i moves
over the ground at the commanded v_i = [vx - wz y_Hi, vy + wz x_Hi] (B frame), a stance foot sweeps back
from its landing point to its lift-off point v_i T_stance / 2 behind the nominal foot (T_stance =
duty_factor / f), and the landing point is the neutral point of the measured hip velocity plus a feedback
k (v - v_cmd) (``velocity_gain_sec``; clipped to ``max_half_step_m``). In swing the foot moves along a quintic
time law and lifts by ``swing_height_m`` * 64 s^3 (1 - s)^3 (zero vertical velocity and acceleration at lift-off
and touchdown). Joint targets come from the closed-form leg IK (``leglab.systems.quadruped.leg_kinematics``)
around the nominal feet of the Go2's nominal pose; stance legs add a gravity feed-forward -J^T [0, 0, F] / Kp
(F = stance_load_kg g / number of stance legs) because the paper's soft PD (Kp 28) otherwise sags about
0.2 rad under load. Defaults were tuned by hand on flat ground in this simulation (5 ms, Kp 28, Kd 0.7).

The policies modulate it as in Iscen et al., "Policies Modulating Trajectory Generators" (2018): they add
residual joint targets and choose the frequency offset. The generator alone trots in place at zero command.

Frames: B base (x forward, y left); H hip frame of a leg (origin at its hip joint, axes of B).

Ports:
  input  command             3  [vx (m/s), vy (m/s), wz (rad/s)], in B's heading frame
  input  frequency_offset    1  Hz, added to base_frequency_hz
  input  base_velocity       3  v_WB_B (m/s): Raibert's velocity feedback (unused when velocity_gain_sec = 0)
  output joint_targets      12  rad, leglab.models.go2.JOINTS order
  output phase               2  [sin phi, cos phi]

The targets are computed in the periodic update (from the inputs at that instant) and held in discrete state:
``joint_targets`` is a state output port, so the plant reads it without calling Python.

Usage::

    tg = builder.AddNamedSystem("tg", TrottingGenerator(TrottingGeneratorConfig(), period_sec=0.005))
    builder.Connect(command.get_output_port(), tg.get_command_input_port())
    builder.Connect(offset.get_output_port(), tg.get_frequency_offset_input_port())
    tg.get_joint_targets_output_port()   # -> + residual -> the plant's desired state
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.models.go2 import LEGS, P_BH, nominal_joint_vector
from leglab.systems.quadruped.leg_kinematics import foot_jacobian, foot_position, leg_ik, side_sign

GRAVITY = 9.81
"""m/s^2."""

LEG_PHASE_OFFSET = {"FL": 0.0, "RR": 0.0, "FR": np.pi, "RL": np.pi}
"""Trot: the diagonal pairs are half a cycle apart, rad."""


@dataclass
class TrottingGeneratorConfig:
    """Shape and timing of the trot."""

    base_frequency_hz: float = 2.5
    """Gait frequency with zero offset, Hz (cycles per second of one leg)."""
    min_frequency_hz: float = 1.0
    """Lowest gait frequency after the offset, Hz (> 0)."""
    max_frequency_hz: float = 4.0
    """Highest gait frequency after the offset, Hz."""
    duty_factor: float = 0.5
    """Fraction of a cycle a leg is in stance (0.5: trot, two feet down at any time)."""
    swing_height_m: float = 0.08
    """Apex of the swing-foot lift above its nominal height, m."""
    max_half_step_m: float = 0.15
    """Largest foot displacement from its nominal point along the ground, m."""
    step_gain: float = 1.0
    """Multiplier of the Raibert half step (> 1 compensates the soft PD's lag), dimensionless."""
    phase_lead_sec: float = 0.0
    """The targets are those of phi + 2 pi f phase_lead_sec: a lead against the PD's tracking lag, s."""
    velocity_gain_sec: float = 0.15
    """Raibert's feedback k: the feet land k (v - v_cmd) further along the base velocity error, s (0: open
    loop, the base_velocity input is then unused). In simulation the base velocity is the true one; on a
    robot it is the proprioceptive leg-odometry estimate the QRC 2024 Go2 paper uses for stuck detection."""
    stance_load_kg: float = 16.1
    """Mass carried by the stance legs for the gravity feed-forward, kg (the model's 16.1 kg; 0 turns it off):
    each stance leg's targets are offset by -J^T [0, 0, m g / n_stance] / stance_kp so the soft PD holds the
    pose under load."""
    stance_kp: float = 28.0
    """The PD stiffness the feed-forward divides by, N m/rad (the plant's Kp)."""
    foot_x_offset_m: float = 0.02
    """Shift of the nominal feet along x of B, m (< 0 puts the feet behind their hips)."""
    base_height_offset_m: float = 0.0
    """Shift of the nominal feet along z of B, m (> 0 lowers the feet, i.e. raises the base)."""

    def validate(self, check) -> None:
        check.range("base_frequency_hz", 0.1, 10.0)
        check.range("min_frequency_hz", 0.1, 10.0)
        check.range("max_frequency_hz", self.min_frequency_hz, 10.0)
        check.range("duty_factor", 0.2, 0.8)
        check.range("swing_height_m", 0.0, 0.2)
        check.range("max_half_step_m", 0.0, 0.3)
        check.range("step_gain", 0.0, 5.0)
        check.range("phase_lead_sec", 0.0, 0.5)
        check.range("velocity_gain_sec", 0.0, 1.0)
        check.range("stance_load_kg", 0.0, 100.0)
        check.range("stance_kp", 1.0, 1000.0)
        check.range("foot_x_offset_m", -0.15, 0.15)
        check.range("base_height_offset_m", -0.1, 0.1)


def _quintic(s: float) -> float:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _bump(s: float) -> float:
    u = s * (1.0 - s)
    return 64.0 * u**3


class TrottingGenerator(LeafSystem):
    """Trotting joint targets from a phase in the Context (see the module docstring)."""

    def __init__(self, config: TrottingGeneratorConfig | None = None, *, period_sec: float = 0.005):
        super().__init__()
        self.config = config or TrottingGeneratorConfig()
        if not period_sec > 0:
            raise ValueError(f"period_sec={period_sec!r} must be > 0")
        self.period_sec = float(period_sec)
        q0 = nominal_joint_vector()
        self._signs = [side_sign(leg) for leg in LEGS]
        self._p_HF0 = []
        for i in range(len(LEGS)):
            p = foot_position(q0[3 * i:3 * i + 3], self._signs[i])
            self._p_HF0.append((float(p[0]) + self.config.foot_x_offset_m, float(p[1]),
                                float(p[2]) - self.config.base_height_offset_m))
        self._p_BH = [(float(P_BH[leg][0]), float(P_BH[leg][1])) for leg in LEGS]
        self._offsets = [LEG_PHASE_OFFSET[leg] for leg in LEGS]
        self._command = self.DeclareVectorInputPort("command", 3)
        self._frequency_offset = self.DeclareVectorInputPort("frequency_offset", 1)
        self._base_velocity = self.DeclareVectorInputPort("base_velocity", 3)
        self._phase_state = self.DeclareDiscreteState(1)
        # the targets are computed in the update and held as state: one Python call per period, and the output
        # is a state output port (no Python at the plant's reads)
        self._target_state = self.DeclareDiscreteState(self._targets_at(0.0, np.zeros(3), self.config.base_frequency_hz,
                                                                        None))
        self.DeclarePeriodicDiscreteUpdateEvent(self.period_sec, 0.0, self._advance)
        self._targets = self.DeclareStateOutputPort("joint_targets", self._target_state)
        self._phase_out = self.DeclareVectorOutputPort("phase", 2, self._calc_phase)

    # --- ports ---
    def get_command_input_port(self):
        return self._command

    def get_frequency_offset_input_port(self):
        return self._frequency_offset

    def get_base_velocity_input_port(self):
        return self._base_velocity

    def get_joint_targets_output_port(self):
        return self._targets

    def get_phase_output_port(self):
        return self._phase_out

    # --- state ---
    def set_phase(self, context, phi: float) -> None:
        """Sets phi (rad) in this system's context and the held targets to those of phi with the current inputs
        (call after the command and the plant state are set)."""
        phi = float(phi) % (2 * np.pi)
        context.get_mutable_discrete_state(self._phase_state).SetAtIndex(0, phi)
        context.get_mutable_discrete_state(self._target_state).SetFromVector(self._targets_from_inputs(context, phi))

    def frequency_hz(self, context) -> float:
        """The gait frequency after the offset and clipping, Hz."""
        df = float(self._frequency_offset.Eval(context)[0])
        c = self.config
        return min(max(c.base_frequency_hz + df, c.min_frequency_hz), c.max_frequency_hz)

    def _advance(self, context, discrete_state) -> None:
        phi = context.get_discrete_state(self._phase_state).GetAtIndex(0)
        phi = (phi + 2 * np.pi * self.frequency_hz(context) * self.period_sec) % (2 * np.pi)
        discrete_state.get_mutable_vector(self._phase_state).SetAtIndex(0, phi)
        discrete_state.get_mutable_vector(self._target_state).SetFromVector(self._targets_from_inputs(context, phi))

    def foot_targets(self, phi: float, command, frequency_hz: float,
                     base_velocity=None) -> tuple[list[list[float]], list[bool]]:
        """p_HF targets [x, y, z] of the four legs (m) at phase phi, for command [vx, vy, wz] and the frequency,
        and whether each leg is in stance."""
        c = self.config
        vx, vy, wz = float(command[0]), float(command[1]), float(command[2])
        t_stance = c.duty_factor / frequency_hz
        swing = 1.0 - c.duty_factor
        feedback = base_velocity is not None and c.velocity_gain_sec > 0
        if feedback:
            bx, by = float(base_velocity[0]), float(base_velocity[1])
        two_pi = 2.0 * math.pi
        out, stance = [], []
        for i in range(len(LEGS)):
            hx, hy = self._p_BH[i][0], self._p_BH[i][1]
            # lift-off: this far behind nominal (commanded hip velocity over ground x half the stance time)
            lx, ly = self._clip((vx - wz * hy) * 0.5 * t_stance * c.step_gain,
                                (vy + wz * hx) * 0.5 * t_stance * c.step_gain)
            if feedback:  # Raibert: neutral point of the measured hip velocity + k (v - v_cmd)
                dx, dy = self._clip((bx - wz * hy) * 0.5 * t_stance + c.velocity_gain_sec * (bx - vx),
                                    (by + wz * hx) * 0.5 * t_stance + c.velocity_gain_sec * (by - vy))
            else:
                dx, dy = lx, ly
            tau = ((phi + self._offsets[i]) % two_pi) / two_pi
            x0, y0, z0 = self._p_HF0[i]
            if tau < swing:  # swing: from behind (lift-off) to the landing point, lifted
                s = tau / swing
                w = _quintic(s)
                out.append([x0 - lx + (dx + lx) * w, y0 - ly + (dy + ly) * w, z0 + c.swing_height_m * _bump(s)])
                stance.append(False)
            else:  # stance: from the landing point back to the lift-off point, on the ground
                s = (tau - swing) / c.duty_factor
                out.append([x0 + dx * (1.0 - s) - lx * s, y0 + dy * (1.0 - s) - ly * s, z0])
                stance.append(True)
        return out, stance

    def _clip(self, x: float, y: float) -> tuple[float, float]:
        n = math.hypot(x, y)
        m = self.config.max_half_step_m
        return (x * m / n, y * m / n) if n > m else (x, y)

    def _targets_from_inputs(self, context, phi: float) -> np.ndarray:
        f = self.frequency_hz(context)
        v = self._base_velocity.Eval(context) if self.config.velocity_gain_sec > 0 else None
        return self._targets_at(phi + 2 * math.pi * f * self.config.phase_lead_sec, self._command.Eval(context), f, v)

    def _targets_at(self, phi: float, command, f: float, v) -> np.ndarray:
        """Joint targets (12, rad) at phase phi."""
        feet, stance = self.foot_targets(phi, command, f, v)
        c = self.config
        load = c.stance_load_kg * GRAVITY / max(4.0 * c.duty_factor, 1.0)  # N per stance leg
        q = np.empty(12)
        for i, (p, sign, down) in enumerate(zip(feet, self._signs, stance)):
            q_leg = leg_ik(p, sign)
            if down and load > 0:
                q_leg -= foot_jacobian(q_leg, sign)[2, :] * (load / c.stance_kp)  # -J^T [0, 0, F] / kp
            q[3 * i:3 * i + 3] = q_leg
        return q

    def _calc_phase(self, context, output: BasicVector) -> None:
        phi = context.get_discrete_state(self._phase_state).GetAtIndex(0)
        output.SetFromVector([np.sin(phi), np.cos(phi)])
