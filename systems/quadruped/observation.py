"""`Go2Observation`: the QRC 2024 Go2 paper's actor observation s_t and three exponential moving averages of it.

s_t (45 entries, legged_gym's scales) = [
    joint angles minus the nominal pose (12, rad),
    joint velocities * 0.05 (12, rad/s),
    base angular velocity in B * 0.25 (3, rad/s),
    gravity direction in B (3, unit vector),
    command [vx * 2, vy * 2, wz * 0.25] (3; m/s, rad/s),
    previous action (n_a: 12 joint entries, plus the frequency offset with the trotting prior),
    gait phase [sin, cos] (2, only with the trotting prior) ]

The paper concatenates s_t with three EMAs s^ema(alpha) = alpha s^ema + (1 - alpha) s_t (alphas not given in
the paper: ``alphas``, per agent step), giving 4 x 45 = 180 entries; with the prior 4 x 48 = 192.

Timing: the EMAs and the previous action live in discrete state, updated every ``period_sec`` (the agent
step). The output at t_{k+1} uses the stored EMA (up to t_k) and the current plant state, and the update at
t_{k+1} stores exactly that value, so what the agent sees is what is averaged. The stored previous action is
the action applied during the last agent step (the action input is sampled at each update, i.e. right after
the agent set it).

Frames: W world (z up), B base. R_WB from the base quaternion; w_WB_B = R_WB^T w_WB_W.

Ports:
  input  plant_state  nq + nv
  input  command      3        [vx, vy, wz] (m/s, rad/s)
  input  action       n_a      the policy action (normalized)
  input  phase        2        [sin, cos] of the trotting phase (only when phase_size = 2)
  input  enabled      1        update the EMAs (> 0.5) or hold them (only with ``gated``: an observation read
                               only now and then, e.g. the idle policy's, reset when it starts being read)
  output observation  4 n_s    [s_t, ema(alpha_1), ema(alpha_2), ema(alpha_3)]
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

JOINT_VELOCITY_SCALE = 0.05
ANGULAR_VELOCITY_SCALE = 0.25
COMMAND_SCALE = np.array([2.0, 2.0, 0.25])
"""legged_gym's observation scales (lin_vel 2.0, ang_vel 0.25, dof_vel 0.05)."""


def rotation_wb(quaternion_wxyz: np.ndarray) -> np.ndarray:
    """R_WB (3x3) of a quaternion [w, x, y, z], normalized here: the quaternion in a discrete plant's state drifts
    from unit length when the base spins (Drake normalizes before use, drake#14800; about 17 % after 1 s of a
    tumbling Go2), and the unnormalized formula would then not be a rotation."""
    w, x, y, z = np.asarray(quaternion_wxyz, float) / np.linalg.norm(quaternion_wxyz)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


class Go2Observation(LeafSystem):
    """Actor observation and its EMAs (see the module docstring)."""

    def __init__(self, *, nq: int, nv: int, q_indices: np.ndarray, v_indices: np.ndarray,
                 q_nominal: np.ndarray, action_size: int, phase_size: int = 0, period_sec: float = 0.02,
                 alphas: tuple[float, ...] = (0.5, 0.8, 0.95), gated: bool = False):
        super().__init__()
        self.nq, self.nv = int(nq), int(nv)
        self.q_indices = np.asarray(q_indices, int)
        self.v_indices = np.asarray(v_indices, int) + self.nq  # into the state vector
        self.q_nominal = np.asarray(q_nominal, float)
        self.action_size = int(action_size)
        self.phase_size = int(phase_size)
        self.alphas = np.asarray(alphas, float)
        self.single_size = 12 + 12 + 3 + 3 + 3 + self.action_size + self.phase_size
        self.size = self.single_size * (1 + len(self.alphas))
        self._state_in = self.DeclareVectorInputPort("plant_state", self.nq + self.nv)
        self._command = self.DeclareVectorInputPort("command", 3)
        self._action = self.DeclareVectorInputPort("action", self.action_size)
        self._phase = self.DeclareVectorInputPort("phase", self.phase_size) if self.phase_size else None
        self._enabled = self.DeclareVectorInputPort("enabled", 1) if gated else None
        # memory: [ema_1 .. ema_m, previous action]
        self._memory = self.DeclareDiscreteState(self.single_size * len(self.alphas) + self.action_size)
        self.DeclarePeriodicDiscreteUpdateEvent(float(period_sec), 0.0, self._update)
        self._output = self.DeclareVectorOutputPort("observation", self.size, self._calc)

    def get_plant_state_input_port(self):
        return self._state_in

    def get_command_input_port(self):
        return self._command

    def get_action_input_port(self):
        return self._action

    def get_phase_input_port(self):
        return self._phase

    def get_observation_output_port(self):
        return self._output

    def get_enabled_input_port(self):
        """The gate of the EMA updates (only with ``gated``)."""
        return self._enabled

    def current(self, context, previous_action: np.ndarray) -> np.ndarray:
        """s_t from the current plant state and inputs, with the given previous action."""
        x = self._state_in.Eval(context)
        R_WB = rotation_wb(x[0:4])
        w_B = R_WB.T @ x[self.nq:self.nq + 3]
        g_B = -R_WB[2, :]  # R_WB^T [0, 0, -1]
        parts = [x[self.q_indices] - self.q_nominal, JOINT_VELOCITY_SCALE * x[self.v_indices],
                 ANGULAR_VELOCITY_SCALE * w_B, g_B, COMMAND_SCALE * self._command.Eval(context), previous_action]
        if self._phase is not None:
            parts.append(self._phase.Eval(context))
        return np.concatenate(parts)

    def _stacked(self, context) -> tuple[np.ndarray, np.ndarray]:
        memory = context.get_discrete_state(self._memory).get_value()
        n, m = self.single_size, len(self.alphas)
        s = self.current(context, memory[n * m:])
        emas = memory[:n * m].reshape(m, n)
        emas = self.alphas[:, None] * emas + (1.0 - self.alphas[:, None]) * s[None, :]
        return s, emas

    def reset(self, context) -> None:
        """Sets every EMA to s_t of the current state (previous action zero): call after setting the state."""
        m = len(self.alphas)
        s = self.current(context, np.zeros(self.action_size))
        context.SetDiscreteState(self._memory, np.concatenate([np.tile(s, m), np.zeros(self.action_size)]))

    def _update(self, context, discrete_state) -> None:
        if self._enabled is not None and self._enabled.Eval(context)[0] <= 0.5:
            return
        _, emas = self._stacked(context)
        discrete_state.get_mutable_vector(self._memory).SetFromVector(
            np.concatenate([emas.ravel(), self._action.Eval(context)]))

    def _calc(self, context, output: BasicVector) -> None:
        s, emas = self._stacked(context)
        output.SetFromVector(np.concatenate([s, emas.ravel()]))


class BaseVelocityInBase(LeafSystem):
    """v_WB_B * scale: the base's linear velocity in its own frame (a privileged critic input).

    Ports:
      input  plant_state     nq + nv
      output base_velocity   3   m/s * scale
    """

    def __init__(self, nq: int, nv: int, *, scale: float = 1.0):
        super().__init__()
        self.nq = int(nq)
        self.scale = float(scale)
        self.DeclareVectorInputPort("plant_state", self.nq + int(nv))
        self.DeclareVectorOutputPort("base_velocity", 3, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        x = self.get_input_port().Eval(context)
        output.SetFromVector(self.scale * (rotation_wb(x[0:4]).T @ x[self.nq + 3:self.nq + 6]))
