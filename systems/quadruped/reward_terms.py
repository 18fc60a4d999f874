"""`Go2RewardTerms`: legged_gym's reward terms and the QRC 2024 Go2 paper's own, one output entry each (unweighted).

Weights (the paper's Table 4) and the agent step dt multiply them in the task (legged_gym scales every term by
dt). Definitions (B base frame, v_B / w_B base linear / angular velocity in B, g_B gravity direction in B,
c the command [vx, vy, wz], tau the joint torques, F_i the normal-ish contact force magnitude of foot i, N):

  tracking_lin_vel         exp(-|c_xy - v_B,xy|^2 / 0.25)                              legged_gym
  tracking_ang_vel         exp(-(c_wz - w_B,z)^2 / 0.25)                               legged_gym
  tracking_lin_vel_var     exp(-|c_xy - v_B,xy|^2 / sigma), sigma = clamp(|c_xy|^2, 0.01, 0.25)   paper
  lin_vel_z                v_B,z^2;  ang_vel_xy  |w_B,xy|^2;  orientation  |g_B,xy|^2    legged_gym
  torques                  sum tau^2;  dof_acc  sum ((qd - qd_prev) / dt)^2;  action_rate  sum (a - a_prev)^2
  collision                number of thigh and calf bodies touching anything with > 0.1 N
  dof_pos_limits           sum of joint excursions beyond the soft limits (soft_limit of each URDF range)
  torque_limits            sum max(|tau| - soft_torque_limit * effort_limit, 0)
  feet_air_time            sum over feet touching down now of (air time - 0.5 s), zero when |c_xy| < 0.1
  body_pose                -g_B . o_target, o_target = [0, 0, 1] (1 upright)                paper
  joint_pose               sum_j exp(-(q_j - q_j,nominal)^2 / 0.03)                        paper
  feet_contact             prod_i exp(-|p_i - p_hip,i|^2_xy / 0.3) clamp(F_i, 0, 1)        paper
  feet_contact_count_gt    log(T_s + 1), T_s the time (s) more than three feet have been in contact   paper
  slip                     sum_i |v_foot,i| 1(F_i > 10 N)                                  paper
  support_phase_ratio_std  std_i r_i, r_i <- (1 - 0.9) 1(F_i > 10 N) + 0.9 r_i              paper
  base_contact             1 when the base touches anything (for termination; weight it if wanted)

Memory (discrete state, updated every ``period_sec`` = the agent step; same timing rule as Go2Observation:
the output at t_{k+1} and the update at t_{k+1} agree): previous joint velocities, the last two actions, r_i,
T_s, air times, last contacts.

Ports:
  input  plant_state              nq + nv
  input  body_poses               abstract list of RigidTransform (the plant's body_poses)
  input  body_spatial_velocities  abstract list of SpatialVelocity (the plant's body_spatial_velocities)
  input  contact_results          abstract ContactResults
  input  net_actuation            12 (N m, actuator order)
  input  command                  3
  input  action                   n_a
  output reward_terms             len(TERMS)
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.systems.quadruped.observation import rotation_wb

TERMS = ("tracking_lin_vel", "tracking_ang_vel", "tracking_lin_vel_var", "lin_vel_z", "ang_vel_xy", "orientation",
         "torques", "dof_acc", "action_rate", "collision", "dof_pos_limits", "torque_limits", "feet_air_time",
         "body_pose", "joint_pose", "feet_contact", "feet_contact_count_gt", "slip", "support_phase_ratio_std",
         "base_contact")
"""Names of the reward_terms entries, in order."""
TERM_INDEX = {name: i for i, name in enumerate(TERMS)}

CONTACT_FORCE_N = 1.0
"""A foot is in contact above this force (legged_gym: 1 N)."""
FIRM_CONTACT_N = 10.0
"""Firm contact threshold of slip and support_phase_ratio_std (the paper: 10 N)."""
SUPPORT_ALPHA = 0.9
"""Smoothing of the stance ratio r_i (the paper: 0.9)."""
TRACKING_SIGMA = 0.25
JOINT_POSE_SIGMA = 0.03
FEET_CONTACT_SIGMA = 0.3


class Go2RewardTerms(LeafSystem):
    """Reward terms of the Go2 tasks (see the module docstring)."""

    def __init__(self, *, nq: int, nv: int, q_indices, v_indices, q_nominal, position_lower, position_upper,
                 effort_limits, foot_bodies, penalized_bodies, base_body, hip_offsets_B, action_size: int,
                 poses_model: AbstractValue, velocities_model: AbstractValue, joint_action_size: int = 12,
                 period_sec: float = 0.02, soft_limit: float = 0.9, soft_torque_limit: float = 0.9):
        """``poses_model`` / ``velocities_model``: model values of the plant's body_poses and
        body_spatial_velocities ports (``port.Allocate()``)."""
        super().__init__()
        self.nq, self.nv = int(nq), int(nv)
        self.q_indices = np.asarray(q_indices, int)
        self.v_indices = np.asarray(v_indices, int) + self.nq
        self.q_nominal = np.asarray(q_nominal, float)
        mid = 0.5 * (np.asarray(position_lower) + np.asarray(position_upper))
        half = 0.5 * (np.asarray(position_upper) - np.asarray(position_lower)) * soft_limit
        self.soft_lower, self.soft_upper = mid - half, mid + half
        self.torque_cap = soft_torque_limit * np.asarray(effort_limits, float)
        self.foot_bodies = [int(b) for b in foot_bodies]
        self.foot_of_body = {b: i for i, b in enumerate(self.foot_bodies)}
        self.penalized = set(int(b) for b in penalized_bodies)
        self.base_body = int(base_body)
        self.hip_offsets_B = np.asarray(hip_offsets_B, float)
        self.action_size = int(action_size)
        self.joint_action_size = int(joint_action_size)
        self.dt = float(period_sec)
        self._state_in = self.DeclareVectorInputPort("plant_state", self.nq + self.nv)
        self._poses = self.DeclareAbstractInputPort("body_poses", poses_model)
        self._velocities = self.DeclareAbstractInputPort("body_spatial_velocities", velocities_model)
        self._contacts = self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        self._tau = self.DeclareVectorInputPort("net_actuation", 12)
        self._command = self.DeclareVectorInputPort("command", 3)
        self._action = self.DeclareVectorInputPort("action", self.action_size)
        n_a = self.action_size
        # memory: qd_prev 12 | a_prev n_a | a_cur n_a | r 4 | T_s 1 | air 4 | last_contact 4
        self._sizes = dict(qd=12, a_prev=n_a, a_cur=n_a, r=4, ts=1, air=4, last=4)
        offsets, o = {}, 0
        for k, n in self._sizes.items():
            offsets[k] = slice(o, o + n)
            o += n
        self._slices = offsets
        self._memory = self.DeclareDiscreteState(o)
        self.DeclarePeriodicDiscreteUpdateEvent(self.dt, 0.0, self._update)
        self._output = self.DeclareVectorOutputPort("reward_terms", len(TERMS), self._calc)

    # ports
    def get_plant_state_input_port(self):
        return self._state_in

    def get_body_poses_input_port(self):
        return self._poses

    def get_body_spatial_velocities_input_port(self):
        return self._velocities

    def get_contact_results_input_port(self):
        return self._contacts

    def get_net_actuation_input_port(self):
        return self._tau

    def get_command_input_port(self):
        return self._command

    def get_action_input_port(self):
        return self._action

    def get_reward_terms_output_port(self):
        return self._output

    def reset(self, context) -> None:
        """Clears the memory (previous velocities from the current state; r_i = 1, all feet down)."""
        x = self._state_in.Eval(context)
        m = np.zeros(context.get_discrete_state(self._memory).size())
        m[self._slices["qd"]] = x[self.v_indices]
        m[self._slices["r"]] = 1.0
        m[self._slices["last"]] = 1.0
        context.SetDiscreteState(self._memory, m)

    def foot_forces(self, context) -> tuple[np.ndarray, bool, int]:
        """(contact force magnitude per foot (N), base touching, number of penalized bodies touching)."""
        results = self._contacts.Eval(context)
        forces = np.zeros(4)
        base = False
        touching = set()
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            f = float(np.linalg.norm(info.contact_force()))
            for b in (int(info.bodyA_index()), int(info.bodyB_index())):
                if b in self.foot_of_body:
                    forces[self.foot_of_body[b]] += f
                elif b == self.base_body and f > 0.1:
                    base = True
                elif b in self.penalized and f > 0.1:
                    touching.add(b)
        return forces, base, len(touching)

    def _terms(self, context) -> np.ndarray:
        """The reward terms at the current time."""
        s = self._slices
        mem = context.get_discrete_state(self._memory).get_value()
        x = self._state_in.Eval(context)
        R_WB = rotation_wb(x[0:4])
        w_B = R_WB.T @ x[self.nq:self.nq + 3]
        v_B = R_WB.T @ x[self.nq + 3:self.nq + 6]
        g_B = -R_WB[2, :]
        c = self._command.Eval(context)
        q = x[self.q_indices]
        qd = x[self.v_indices]
        tau = self._tau.Eval(context)
        forces, base_contact, n_touching = self.foot_forces(context)
        contact = forces > CONTACT_FORCE_N
        firm = forces > FIRM_CONTACT_N
        poses = self._poses.Eval(context)
        velocities = self._velocities.Eval(context)

        t = np.zeros(len(TERMS))
        e_xy = float(np.sum((c[:2] - v_B[:2]) ** 2))
        t[TERM_INDEX["tracking_lin_vel"]] = np.exp(-e_xy / TRACKING_SIGMA)
        t[TERM_INDEX["tracking_ang_vel"]] = np.exp(-(c[2] - w_B[2]) ** 2 / TRACKING_SIGMA)
        sigma = float(np.clip(np.sum(c[:2] ** 2), 0.01, 0.25))
        t[TERM_INDEX["tracking_lin_vel_var"]] = np.exp(-e_xy / sigma)
        t[TERM_INDEX["lin_vel_z"]] = v_B[2] ** 2
        t[TERM_INDEX["ang_vel_xy"]] = float(np.sum(w_B[:2] ** 2))
        t[TERM_INDEX["orientation"]] = float(np.sum(g_B[:2] ** 2))
        t[TERM_INDEX["torques"]] = float(np.sum(tau ** 2))
        t[TERM_INDEX["dof_acc"]] = float(np.sum(((qd - mem[s["qd"]]) / self.dt) ** 2))
        t[TERM_INDEX["action_rate"]] = float(np.sum((mem[s["a_cur"]] - mem[s["a_prev"]]) ** 2))
        t[TERM_INDEX["collision"]] = float(n_touching)
        t[TERM_INDEX["dof_pos_limits"]] = float(np.sum(np.clip(self.soft_lower - q, 0, None)
                                                       + np.clip(q - self.soft_upper, 0, None)))
        t[TERM_INDEX["torque_limits"]] = float(np.sum(np.clip(np.abs(tau) - self.torque_cap, 0, None)))
        # feet air time (legged_gym): first contact after a swing
        air = mem[s["air"]] + self.dt
        contact_filt = contact | (mem[s["last"]] > 0.5)
        first = (mem[s["air"]] > 0) & contact_filt
        moving = float(np.linalg.norm(c[:2]) > 0.1)
        t[TERM_INDEX["feet_air_time"]] = float(np.sum((air - 0.5) * first)) * moving
        t[TERM_INDEX["body_pose"]] = -float(g_B[2]) * 1.0  # -g_B . [0, 0, 1]
        t[TERM_INDEX["joint_pose"]] = float(np.sum(np.exp(-(q - self.q_nominal) ** 2 / JOINT_POSE_SIGMA)))
        p_WB = x[4:7]
        prod = 1.0
        slip = 0.0
        for i, b in enumerate(self.foot_bodies):
            p_foot = poses[b].translation()
            p_hip = p_WB + R_WB @ self.hip_offsets_B[i]
            prod *= np.exp(-float(np.sum((p_foot[:2] - p_hip[:2]) ** 2)) / FEET_CONTACT_SIGMA) * min(forces[i], 1.0)
            if firm[i]:
                slip += float(np.linalg.norm(velocities[b].translational()))
        t[TERM_INDEX["feet_contact"]] = prod
        ts = mem[s["ts"]][0] + self.dt if int(np.sum(contact)) > 3 else 0.0
        t[TERM_INDEX["feet_contact_count_gt"]] = np.log(ts + 1.0)
        t[TERM_INDEX["slip"]] = slip
        r = (1.0 - SUPPORT_ALPHA) * firm + SUPPORT_ALPHA * mem[s["r"]]
        t[TERM_INDEX["support_phase_ratio_std"]] = float(np.std(r))
        t[TERM_INDEX["base_contact"]] = 1.0 if base_contact else 0.0

        return t

    def _next_memory(self, context, contact: np.ndarray, firm: np.ndarray) -> np.ndarray:
        """The memory after this agent step, from the contacts now (see the module docstring)."""
        s = self._slices
        mem = context.get_discrete_state(self._memory).get_value()
        x = self._state_in.Eval(context)
        new = np.array(mem, copy=True)
        new[s["qd"]] = x[self.v_indices]
        new[s["a_prev"]] = mem[s["a_cur"]]
        new[s["a_cur"]] = self._action.Eval(context)
        new[s["r"]] = (1.0 - SUPPORT_ALPHA) * firm + SUPPORT_ALPHA * mem[s["r"]]
        new[s["ts"]] = mem[s["ts"]][0] + self.dt if int(np.sum(contact)) > 3 else 0.0
        contact_filt = contact | (mem[s["last"]] > 0.5)
        new[s["air"]] = np.where(contact_filt, 0.0, mem[s["air"]] + self.dt)
        new[s["last"]] = contact.astype(float)
        return new

    def _update(self, context, discrete_state) -> None:
        forces, _, _ = self.foot_forces(context)
        discrete_state.get_mutable_vector(self._memory).SetFromVector(
            self._next_memory(context, forces > CONTACT_FORCE_N, forces > FIRM_CONTACT_N))

    def _calc(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._terms(context))
