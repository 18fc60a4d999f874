r"""`RecoverySequence`: what runs after a fall (the QRC 2024 Go2 paper, Sec. 5.2): the legs' torque is much reduced
and they are position-controlled toward a folded pose while external forces settle; then, if the robot lies on its
back or side, a scripted roll-over brings it onto its belly; then the stationary policy (or the scripted stand)
tries to stand; if the robot is not upright within ``stand_timeout_sec`` the sequence starts over.

Modes (discrete state, updated every ``period_sec``):

    NORMAL --fallen--> RELAX (relax_sec) --tilt > roll_tilt_deg--> ROLL --> RISE --> STAND --upright held--> NORMAL
                         ^                \--otherwise------------------->/    \--upright held---------> NORMAL
                         +-------------------------stand_timeout_sec------------------+  (retry; ``attempts``
                                                                                          counts the RELAX entries)

NORMAL also enters RELAX when the base stays tilted above ``tilted_deg`` for ``tilted_sec`` without the fall
detector firing: a robot that ends on its side at 35-50 deg (below the detector's 60 deg) is not getting up.

Reduced torque with the plant's implicit PD (tau = Kp (q_target - q) - Kd v): in RELAX the target is
q + torque_fraction (q_pose - q), i.e. an effective stiffness torque_fraction Kp toward q_pose. Upright: base tilt
below ``upright_tilt_deg``.

ROLL (full stiffness; not in the paper, which has its stationary policy do it): on its back, the legs of the upper
side (the side of the body's y axis that points up) swing their thighs past the body's side until their feet point
at the ground (prepare, ``roll_prep_sec``), then extend their calves in ``roll_push_sec``: that side lifts and the
robot rolls about its lower edge onto its belly while the other legs, abducted, stay clear; the push is held until
the tilt falls below ``roll_righted_tilt_deg`` (at most ``roll_hold_sec``), then all legs fold (``roll_fold_sec``)
and RISE starts. On a side (tilt below ``roll_back_tilt_deg``) the lower side's legs push, which rolls the robot
onto its back, and the roll repeats from there (at most ``roll_repeats`` times). The poses are given for pushing
with the left legs and mirrored (legs swapped, hips negated) for the right.

RISE (full stiffness): the legs move from the folded pose to ``rise_pose`` (the stance) in ``rise_sec``, levelled
on a slope (``level_stance``: the downhill legs lengthen); upright held for ``upright_hold_sec`` ends the recovery,
else after ``rise_hold_sec`` more STAND hands the robot to the stationary slot.

Ports:
  input  fallen          1       from FallDetector
  input  plant_state     nq + nv
  output mode            1       0 NORMAL, 1 RELAX, 2 STAND, 3 ROLL, 4 RISE
  output joint_targets  12       the RELAX, ROLL and RISE targets (rad, JOINTS order; meaningful in those modes,
                                 and in NORMAL the levelled stance when built with stance_when_normal)
  output attempts        1       RELAX entries so far
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.models.go2 import LEGS, P_BH, nominal_joint_vector
from leglab.systems.quadruped.leg_kinematics import foot_position, leg_ik, side_sign
from leglab.systems.quadruped.fall_detector import base_tilt, gravity_in_base

NORMAL, RELAX, STAND, ROLL, RISE = 0, 1, 2, 3, 4
MODE_NAMES = ("normal", "relax", "stand", "roll", "rise")
FOLDED_POSE = [0.0, 1.2, -2.6] * 4
"""Hip, thigh, calf of each leg folded under the body (Go2's lying pose), rad."""
ROLL_PREP_POSE = [0.8, 3.4, -2.6, 1.04, 1.2, -2.6, 0.8, 4.4, -2.6, 1.04, 1.2, -2.6]
"""Roll-over with the left legs (FL, FR, RL, RR): left thighs swung past the body's side (front 3.4, rear 4.4 rad,
within the URDF limits 3.49 and 4.54), hips abducted; the right legs folded with their hips at the limit."""
ROLL_PUSH_POSE = [0.8, 3.4, -0.9, 1.04, 1.2, -2.6, 0.8, 4.4, -0.9, 1.04, 1.2, -2.6]
"""... then the left calves extended (-0.9 rad, near their -0.84 limit): the push."""


def mirrored_pose(pose) -> np.ndarray:
    """A 12-joint pose (JOINTS order: FL, FR, RL, RR) with the left and right legs swapped and the hips negated."""
    p = np.asarray(pose, float).reshape(4, 3)[[1, 0, 3, 2]].copy()
    p[:, 0] *= -1.0
    return p.ravel()


@dataclass
class RecoveryConfig:
    """The recovery sequence."""

    period_sec: float = 0.02
    """Update period, s."""
    relax_sec: float = 1.0
    """Time in the reduced-torque phase, s."""
    torque_fraction: float = 0.25
    """Effective stiffness in RELAX as a fraction of the plant's Kp."""
    folded_pose: list[float] = field(default_factory=lambda: list(FOLDED_POSE))
    """RELAX target pose, rad (JOINTS order)."""
    stand_timeout_sec: float = 5.0
    """STAND: retry (RELAX again) when the robot is not upright this long after STAND began, s."""
    tilted_sec: float = 3.0
    """NORMAL: start a recovery when the base is tilted above tilted_deg this long, s (0: only on falls)."""
    tilted_deg: float = 35.0
    """... the tilt of that trigger, deg: above the sag of the nominal stance on a 10 deg slope (about 30 deg), below
    a robot lying on its side on its hips and legs (39-41 deg)."""
    roll_tilt_deg: float = 30.0
    """ROLL after RELAX when the base tilt is above this, deg (180: never roll)."""
    roll_prep_pose: list[float] = field(default_factory=lambda: list(ROLL_PREP_POSE))
    """Roll-over preparation pose for pushing with the left legs, rad (JOINTS order; mirrored for the right)."""
    roll_push_pose: list[float] = field(default_factory=lambda: list(ROLL_PUSH_POSE))
    """Roll-over push pose for the left legs, rad (JOINTS order; mirrored for the right)."""
    roll_prep_sec: float = 1.0
    """Time to move from the folded pose to the preparation pose, s."""
    roll_push_sec: float = 0.2
    """Time of the push (preparation to push pose), s: a fast push rolls the robot, a slow one only tilts it."""
    roll_hold_sec: float = 0.6
    """Longest hold of the push pose, s (ends early below roll_righted_tilt_deg)."""
    roll_righted_tilt_deg: float = 60.0
    """The push ends once the base tilt falls below this, deg."""
    roll_fold_sec: float = 1.0
    """Time to fold all legs after the push, before RISE (or the next roll), s."""
    rise_pose: list[float] = field(default_factory=lambda: nominal_joint_vector().tolist())
    """RISE: the pose the legs move to from the folded pose, rad (default: the nominal stance)."""
    rise_sec: float = 1.0
    """RISE: time of that move, s (the stance pose applied at once throws the robot over on a slope)."""
    rise_hold_sec: float = 3.0
    """RISE: after the move, hold the levelled stance up to this long for the robot to be upright, then STAND, s."""
    level_gain: float = 1.5
    """RISE: leg-length change per metre of a foot's height below the level plane (1: exact levelling of a rigid
    robot; more makes up for the soft PD's sag under the downhill legs; 0: the rise pose as it is)."""
    level_max_m: float = 0.08
    """RISE: largest leg-length change, m."""
    roll_back_tilt_deg: float = 120.0
    """Above this tilt the robot is on its back (the upper side's legs push), below it on a side (the lower
    side's legs push it onto its back), deg."""
    roll_repeats: int = 2
    """Rolls that may follow the first one within one attempt while the tilt stays above roll_tilt_deg."""
    upright_tilt_deg: float = 25.0
    """Upright below this tilt, deg."""
    upright_hold_sec: float = 1.0
    """... held this long to end the recovery, s."""

    def validate(self, check) -> None:
        check.range("period_sec", 0.001, 1.0)
        check.range("relax_sec", 0.0, 60.0)
        check.range("torque_fraction", 0.0, 1.0)
        check.range("stand_timeout_sec", 0.1, 600.0)
        check.range("upright_tilt_deg", 0.0, 90.0)
        check.range("upright_hold_sec", 0.0, 60.0)
        check.range("roll_tilt_deg", 0.0, 180.0)
        check.range("tilted_sec", 0.0, 600.0)
        check.range("tilted_deg", 0.0, 180.0)
        check.range("roll_back_tilt_deg", 0.0, 180.0)
        check.range("roll_repeats", 0, 10)
        check.range("roll_righted_tilt_deg", 0.0, 180.0)
        for name in ("roll_prep_sec", "roll_push_sec", "roll_hold_sec", "roll_fold_sec"):
            check.range(name, 0.0, 60.0)
        check.range("rise_sec", 0.0, 60.0)
        check.range("rise_hold_sec", 0.0, 60.0)
        check.range("level_gain", 0.0, 10.0)
        check.range("level_max_m", 0.0, 0.2)
        for name in ("folded_pose", "roll_prep_pose", "roll_push_pose", "rise_pose"):
            check.range(name, -5.0, 5.0)
            if len(getattr(self, name)) != 12:
                check.fail(name, "needs 12 joint angles")


_MODE, _T, _UPRIGHT_T, _ATTEMPTS, _SIDE, _FOLD_T, _REPEATS = 0, 1, 2, 3, 4, 5, 6
"""Memory: mode, time in mode (s), upright time in STAND or tilted time in NORMAL (s), attempts, roll side (0 left legs push, 1 right), time in mode
when the roll's fold began (-1: not yet), rolls repeated in this attempt."""


class RecoverySequence(LeafSystem):
    """Relax, stand, retry (see the module docstring)."""

    def __init__(self, config: RecoveryConfig | None = None, *, nq: int, nv: int, q_indices,
                 stance_when_normal: bool = False):
        """:param q_indices: plant position index of each joint (JOINTS order).
        :param stance_when_normal: in NORMAL output the levelled rise pose instead of the RELAX targets (the
            sequence as the stationary policy's prior: after standing up it holds the stance)."""
        super().__init__()
        self.config = config or RecoveryConfig()
        self.stance_when_normal = bool(stance_when_normal)
        self.nq = int(nq)
        self.q_indices = np.asarray(q_indices, int)
        self.q_pose = np.asarray(self.config.folded_pose, float)
        self.q_rise = np.asarray(self.config.rise_pose, float)
        self._rise_feet = [(P_BH[leg], foot_position(self.q_rise[3 * i:3 * i + 3], side_sign(leg)), side_sign(leg))
                           for i, leg in enumerate(LEGS)]
        prep, push = np.asarray(self.config.roll_prep_pose, float), np.asarray(self.config.roll_push_pose, float)
        self._roll_poses = ((prep, push), (mirrored_pose(prep), mirrored_pose(push)))
        self._fallen = self.DeclareVectorInputPort("fallen", 1)
        self._state = self.DeclareVectorInputPort("plant_state", self.nq + int(nv))
        self._memory = self.DeclareDiscreteState(np.array([NORMAL, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(self.config.period_sec, 0.0, self._update)
        self._mode = self.DeclareVectorOutputPort("mode", 1, self._calc_mode, prerequisites_of_calc={self.xd_ticket()})
        self._targets = self.DeclareVectorOutputPort("joint_targets", 12, self._calc_targets)
        self._attempts = self.DeclareVectorOutputPort("attempts", 1, self._calc_attempts,
                                                      prerequisites_of_calc={self.xd_ticket()})

    def get_fallen_input_port(self):
        return self._fallen

    def get_plant_state_input_port(self):
        return self._state

    def get_mode_output_port(self):
        return self._mode

    def get_joint_targets_output_port(self):
        return self._targets

    def get_attempts_output_port(self):
        return self._attempts

    def _update(self, context, discrete_state) -> None:
        c = self.config
        m = context.get_discrete_state(self._memory).get_value().copy()
        mode = int(round(m[_MODE]))
        m[_T] += c.period_sec
        if mode == NORMAL:
            tilted = c.tilted_sec > 0 and base_tilt(self._state.Eval(context)[0:4]) > np.deg2rad(c.tilted_deg)
            m[_UPRIGHT_T] = m[_UPRIGHT_T] + c.period_sec if tilted else 0.0  # NORMAL: the time tilted
            if self._fallen.Eval(context)[0] > 0.5 or (tilted and m[_UPRIGHT_T] >= c.tilted_sec - 1e-9):
                m[_MODE], m[_T], m[_ATTEMPTS] = RELAX, 0.0, m[_ATTEMPTS] + 1
        elif mode == RELAX:
            if m[_T] >= c.relax_sec - 1e-9:
                quaternion = self._state.Eval(context)[0:4]
                if base_tilt(quaternion) > np.deg2rad(c.roll_tilt_deg):
                    self._start_roll(m, quaternion, repeats=0)
                else:
                    m[_MODE], m[_T], m[_UPRIGHT_T] = RISE, 0.0, 0.0
        elif mode == ROLL:
            pushed = m[_T] - c.roll_prep_sec - c.roll_push_sec  # time in the push pose
            if m[_FOLD_T] < 0.0 and pushed >= 0.0:
                righted = base_tilt(self._state.Eval(context)[0:4]) < np.deg2rad(c.roll_righted_tilt_deg)
                if righted or pushed >= c.roll_hold_sec - 1e-9:
                    m[_FOLD_T] = m[_T]
            if m[_FOLD_T] >= 0.0 and m[_T] - m[_FOLD_T] >= c.roll_fold_sec - 1e-9:
                quaternion = self._state.Eval(context)[0:4]
                if base_tilt(quaternion) > np.deg2rad(c.roll_tilt_deg) and m[_REPEATS] < c.roll_repeats:
                    self._start_roll(m, quaternion, repeats=m[_REPEATS] + 1)  # e.g. a side roll that ended on the back
                else:
                    m[_MODE], m[_T], m[_UPRIGHT_T] = RISE, 0.0, 0.0
        elif mode == RISE:
            tilt = base_tilt(self._state.Eval(context)[0:4])
            upright = m[_T] >= c.rise_sec - 1e-9 and tilt < np.deg2rad(c.upright_tilt_deg)
            m[_UPRIGHT_T] = m[_UPRIGHT_T] + c.period_sec if upright else 0.0
            if m[_UPRIGHT_T] >= c.upright_hold_sec - 1e-9:
                m[_MODE], m[_T], m[_UPRIGHT_T] = NORMAL, 0.0, 0.0
            elif m[_T] >= c.rise_sec + c.rise_hold_sec - 1e-9:
                m[_MODE], m[_T], m[_UPRIGHT_T] = STAND, 0.0, 0.0
        else:  # STAND
            tilt = base_tilt(self._state.Eval(context)[0:4])
            m[_UPRIGHT_T] = m[_UPRIGHT_T] + c.period_sec if tilt < np.deg2rad(c.upright_tilt_deg) else 0.0
            if m[_UPRIGHT_T] >= c.upright_hold_sec - 1e-9:
                m[_MODE], m[_T], m[_UPRIGHT_T] = NORMAL, 0.0, 0.0
            elif m[_T] >= c.stand_timeout_sec - 1e-9:
                m[_MODE], m[_T], m[_ATTEMPTS] = RELAX, 0.0, m[_ATTEMPTS] + 1
        discrete_state.get_mutable_vector(self._memory).SetFromVector(m)

    def start(self, context) -> None:
        """Starts a recovery now (RELAX, one more attempt), as a detected fall would: e.g. at the reset of an episode
        that begins fallen."""
        m = context.get_discrete_state(self._memory).get_value().copy()
        m[_MODE], m[_T], m[_UPRIGHT_T], m[_ATTEMPTS] = RELAX, 0.0, 0.0, m[_ATTEMPTS] + 1
        context.SetDiscreteState(self._memory, m)

    def _start_roll(self, m: np.ndarray, quaternion: np.ndarray, repeats: float) -> None:
        """Enters ROLL in memory ``m``. On the back (tilt above roll_back_tilt_deg) the legs of the upper side push
        (the robot rolls over its lower edge onto its belly); on a side, those of the lower side (it rolls onto its
        back, from where the next roll lands it on its belly)."""
        upper = 0.0 if gravity_in_base(quaternion)[1] < 0.0 else 1.0  # 0: the left side is up
        on_back = base_tilt(quaternion) > np.deg2rad(self.config.roll_back_tilt_deg)
        m[_MODE], m[_T], m[_FOLD_T], m[_REPEATS] = ROLL, 0.0, -1.0, repeats
        m[_SIDE] = upper if on_back else 1.0 - upper

    def _calc_mode(self, context, output: BasicVector) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._memory).GetAtIndex(_MODE))

    def _calc_attempts(self, context, output: BasicVector) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._memory).GetAtIndex(_ATTEMPTS))

    def _calc_targets(self, context, output: BasicVector) -> None:
        m = context.get_discrete_state(self._memory).get_value()
        mode = int(round(m[_MODE]))
        if mode == ROLL:
            output.SetFromVector(self.roll_targets(m[_T], int(m[_SIDE]), m[_FOLD_T]))
            return
        if mode == RISE or (mode == NORMAL and self.stance_when_normal):
            c = self.config
            if mode == NORMAL:
                output.SetFromVector(self.level_stance(gravity_in_base(self._state.Eval(context)[0:4])))
                return
            stance = self.level_stance(gravity_in_base(self._state.Eval(context)[0:4]))
            output.SetFromVector(_blend(self.q_pose, stance, m[_T] / c.rise_sec if c.rise_sec > 0 else 1.0))
            return
        q = self._state.Eval(context)[self.q_indices]
        output.SetFromVector(q + self.config.torque_fraction * (self.q_pose - q))

    def level_stance(self, g_B: np.ndarray) -> np.ndarray:
        """The rise pose with each leg lengthened (shortened) by level_gain x the height its foot lies below (above)
        the level plane through the base, for the gravity direction g_B (unit, in B): on a slope the downhill legs
        extend and the base levels. Each change is clipped to level_max_m; joint angles by leg IK."""
        c = self.config
        q = self.q_rise.copy()
        if c.level_gain <= 0.0:
            return q
        up = max(-float(g_B[2]), 0.5)
        for i, (p_BH, p_HF, sign) in enumerate(self._rise_feet):
            drop = c.level_gain * (g_B[0] * (p_BH[0] + p_HF[0]) + g_B[1] * (p_BH[1] + p_HF[1])) / up
            target = p_HF.copy()
            target[2] -= min(max(drop, -c.level_max_m), c.level_max_m)
            q[3 * i:3 * i + 3] = leg_ik(target, sign)
        return q

    def roll_targets(self, t: float, side: int, fold_t: float = -1.0) -> np.ndarray:
        """ROLL joint targets (12, rad) at time t in the mode (s), pushing with the left (side 0) or right legs;
        ``fold_t`` is the time the fold began (-1: not yet)."""
        c = self.config
        prep, push = self._roll_poses[side]
        if fold_t >= 0.0:
            return _blend(push, self.q_pose, (t - fold_t) / c.roll_fold_sec if c.roll_fold_sec > 0 else 1.0)
        if t < c.roll_prep_sec:
            return _blend(self.q_pose, prep, t / c.roll_prep_sec)
        return _blend(prep, push, (t - c.roll_prep_sec) / c.roll_push_sec if c.roll_push_sec > 0 else 1.0)


def _blend(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """a to b with a smoothstep of s in [0, 1]."""
    s = min(max(float(s), 0.0), 1.0)
    s = s * s * (3.0 - 2.0 * s)
    return (1.0 - s) * a + s * b
