"""The model-based one-leg QP acting through the agent's interface: a demonstrator for imitation.

``leglab/G1OneLeg-v0``'s agent commands joint velocities that integrate into the targets q_d of the plant's
implicit joint PD (``JointVelocityCommand``); the model-based controller (``make_g1_one_leg_qp``) commands
torques. ``QpVelocityExpert`` bridges the two. Each agent step it solves the schedule and the inverse-dynamics
QP at the env's current state (its own copy of the QP diagram, used as a calculator: the env's state and
time are copied in, the QP's update is forced), turns the QP's torques into the PD targets that produce them,

    q* = q + (tau_QP + kd v) / kp          (actuator order; kp, kd: the env's PD gains)

and commands the velocity that brings the env's targets to q* within the step,

    a = clip((q*_a - q_d,a) / dt / v_cap, -1, 1)      on the action joints a (the others hold their nominal angle).

So the expert's action is the agent's action: normalized, in the thesis's 10 action joints, capped at the
env's velocity fraction. It needs the current state: the same conversion from a torque solved one agent
step earlier fell within 6-8 s on the soft soles of before session 24 (3 seeds), and its support sole lifts within
0.9-1.8 s on the stiff soles (2 seeds), where on time it holds 20 s (2 of 2).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from leglab.diagrams.g1_one_leg import make_g1_one_leg_qp
from leglab.models.g1 import actuated_position_indices, actuated_velocity_indices
from leglab.training.drake_env import DrakeEnv
from leglab.training.tasks.g1_one_leg import G1OneLegTaskEnvConfig


class QpVelocityExpert:
    """The one-leg QP as normalized joint-velocity commands of a ``leglab/G1OneLeg-v0`` env (module docstring).

    :param env: a velocity-command env (``make_env``; not the residual env).
    :param config: that env's config (its ``qp`` section is the controller; its QP period becomes the agent step).
    """

    def __init__(self, env: DrakeEnv, config: G1OneLegTaskEnvConfig):
        if config.residual.enabled:
            raise ValueError("QpVelocityExpert acts through the velocity-command env; residual.enabled must be false")
        handles = env.handles
        self._env = env
        qp_config = dataclasses.replace(
            config.qp, id_qp=dataclasses.replace(config.qp.id_qp, period_sec=config.agent_step_sec))
        self._qp = make_g1_one_leg_qp(qp_config)
        self._qp_context = self._qp.diagram.CreateDefaultContext()
        self._qp_plant_context = self._qp.plant.GetMyMutableContextFromRoot(self._qp_context)
        self._tau = self._qp.diagram.GetOutputPort("tau_command")
        self._state = handles.diagram.GetOutputPort("plant_state")
        plant = handles.plant
        self._iq = actuated_position_indices(plant)
        self._iv = actuated_velocity_indices(plant)
        self._nq = plant.num_positions()
        self._kp, self._kd = config.model.g1.pd_kp, config.model.g1.pd_kd
        self._command = handles.command
        self._act = self._command.action_actuators
        self._v_cap = self._command.velocity_limit
        self._dt = config.agent_step_sec

    @property
    def action_actuators(self) -> np.ndarray:
        """Actuator index of each action joint (the action's order)."""
        return self._act

    def target_offsets(self) -> np.ndarray:
        """q_d - q of the action joints [rad]: the env's PD targets minus the joint angles (the integrator state
        the expert acts on; the thesis's observation does not contain it)."""
        context = self._env.simulator.get_context()
        x = np.asarray(self._state.Eval(context))
        return (self._command.targets(self._command.GetMyContextFromRoot(context)) - x[:self._nq][self._iq])[self._act]

    def reset(self) -> None:
        """Starts the QP's schedule and warm start over from the env's (just reset) state."""
        self._copy_state()
        self._qp.diagram.ExecuteInitializationEvents(self._qp_context)

    def action(self) -> np.ndarray:
        """The normalized action (n_a, in [-1, 1]) at the env's current state and time (one QP solve)."""
        return self.velocity_action(self.pd_target_offsets())

    def pd_target_offsets(self) -> np.ndarray:
        """q* - q of the action joints [rad]: the QP's torques at the env's current state and time as offsets of
        the PD targets from the joint angles, (tau + kd v) / kp. Solves the QP (advances its schedule): once per
        agent step."""
        x = self._copy_state()
        self._qp.diagram.ExecuteForcedEvents(self._qp_context)
        tau = np.asarray(self._tau.Eval(self._qp_context))
        v = x[self._nq:]
        return ((tau + self._kd * v[self._iv]) / self._kp)[self._act]

    def velocity_action(self, pd_target_offsets: np.ndarray) -> np.ndarray:
        """The normalized action that moves the env's PD targets to q + ``pd_target_offsets`` (action joints,
        [rad]) within the step, under the cap: clip(((q* - q) - (q_d - q)) / dt / v_cap, -1, 1)."""
        return np.clip((np.asarray(pd_target_offsets) - self.target_offsets()) / self._dt / self._v_cap, -1.0, 1.0)

    def _copy_state(self) -> np.ndarray:
        context = self._env.simulator.get_context()
        x = np.array(self._state.Eval(context))
        self._qp_context.SetTime(context.get_time())
        self._qp.plant.SetPositionsAndVelocities(self._qp_plant_context, x)
        return x
