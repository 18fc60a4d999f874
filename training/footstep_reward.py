r"""Reward and curriculum of the footstep-displacement agent (IS-MPC report, "Rewards", "Curriculum Learning").

Reward of one agent step (all terms pure functions of the quantities named below)::

    R = r_state + r_phase + r_cp + r_CoM + r_fs  [+ r_L]

    r_state = alive_bonus                 robot alive, solvers fine
              penalty                     IS-MPC solution inaccurate (MpcStatus 1) or MPC failure (>= 3)
              penalty * 0.5               IS-MPC hit its iteration limit (MpcStatus 2)
              penalty * 3                 inverse dynamics infeasible
              penalty * 5                 feet collide
              penalty * fall_factor       fall (not in the seed; its simulator stops on solver failures)
    r_phase = r_swing = -w_h (z_c - h)^2 + w_a_swing a^T a / (dt_r + 1e-3)    in single support
              r_ds    = -w_a_ds a^T a                                          in double support
    r_cp    = checkpoint_bonus            when the count of landed footsteps reaches a multiple of 3
              checkpoint_bonus + end_bonus  when the plan is finished
    r_CoM   = Ker_vx(xdot_c - xdot_c^r) + Ker_vy(ydot_c - ydot_c^r)    (support-sole frame S)
    r_fs    = -Ker_f1(|Delta f|^2) + Ker_f2(|Delta f^r|^2)
    r_L     = Ker_L(|e_L|),  e_L = L_des - L  (option "learned angular momentum")
    Ker_v(e) = w_v exp(-(e / sigma_v)^2)

``a`` is the agent's normalized action (in [-1, 1]); ``dt_r`` the remaining swing time (s); ``Delta f``
the displacement of the next footstep commanded by this action (m, from the plan without it); ``Delta f^r``
the distance of the next footstep from its nominal (m). The slide writes ``+ w_a a^T a / (dt_r + 1e-3)`` in
the swing term: with a positive weight that would *reward* large actions just before touchdown, so the
weight here is signed and its default is negative (a penalty that grows as touchdown approaches). Likewise
``r_fs1 = -Ker_f1(|Delta f|^2)`` is, as on the slide, a negative kernel (largest in magnitude at zero
displacement); its default weight is small. Every weight is a field of ``FootstepRewardConfig``.

Curriculum (``SlopeCurriculum``): points start at 0; +2 for a plan completed without failure, -1 for a
failure (never below 0); 6 points -> next level (points back to 0). The slope of an episode is drawn
with magnitude uniform in [3.4, 6.8] deg * level / 100 (about x and y independently, random signs).

Frames: S support-sole frame (origin at the sole centre, yaw of the foot, z up).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from leglab.config import Check, validate_config
from leglab.systems.disturbances.scheduled_push import StrongPushConfig
from leglab.systems.estimators.walking_monitor import FALL, FEET_COLLISION, ID_INFEASIBLE, MPC_FAILURE, SIM_FAILURE

# termination reason codes (leglab.systems.estimators.walking_monitor)
# IS-MPC status codes (leglab.systems.controllers.is_mpc_problem.MpcStatus)
MPC_INACCURATE, MPC_MAX_ITERATIONS = 1, 2


@dataclass
class FootstepRewardConfig:
    """Weights of the reward terms (see the module docstring)."""

    alive_bonus: float = 1.0
    """Reward per agent step while walking with healthy solvers, -."""
    penalty: float = -10.0
    """Base failure penalty (negative), -; scaled by 0.5 / 3 / 5 / fall_factor per cause."""
    fall_factor: float = 3.0
    """Penalty multiplier for a fall, -."""
    com_height: float = 0.66
    """h: the IS-MPC CoM height above the support sole, m."""
    w_h: float = 10.0
    """Weight of (z_c - h)^2 in single support, 1/m^2."""
    w_a_swing: float = -1e-3
    """Weight of a^T a / (dt_r + 1e-3) in single support (signed; negative = penalty), s."""
    w_a_ds: float = 0.05
    """Weight of the action penalty -w a^T a in double support, -."""
    checkpoint_every: int = 3
    """Footsteps between checkpoint bonuses, -."""
    checkpoint_bonus: float = 5.0
    """Bonus when a multiple of checkpoint_every footsteps has landed, -."""
    end_bonus: float = 20.0
    """Extra bonus when the plan is finished, -."""
    w_vx: float = 0.5
    """Weight of the CoM x-velocity kernel, -."""
    sigma_vx: float = 0.1
    """Width of the CoM x-velocity kernel, m/s."""
    w_vy: float = 0.5
    """Weight of the CoM y-velocity kernel, -."""
    sigma_vy: float = 0.1
    """Width of the CoM y-velocity kernel, m/s."""
    w_f1: float = 0.05
    """Weight of r_fs1 = -Ker_f1(|Delta f|^2), -."""
    sigma_f1: float = 0.01
    """Width of Ker_f1, m^2."""
    w_f2: float = 0.5
    """Weight of r_fs2 = Ker_f2(|Delta f^r|^2), -."""
    sigma_f2: float = 0.01
    """Width of Ker_f2, m^2."""
    w_L: float = 0.5
    """Weight of r_L = Ker_L(|e_L|) (used only with the learned angular momentum option), -."""
    sigma_L: float = 2.0
    """Width of Ker_L, kg m^2/s (L about the support sole reaches ~8 kg m^2/s in nominal walking)."""

    def validate(self, check: Check) -> None:
        check.bounded("alive_bonus", "checkpoint_bonus", "end_bonus", "fall_factor", "w_L", "w_a_ds", "w_a_swing",
                      "w_f1", "w_f2", "w_h", "w_vx", "w_vy")
        check.range("com_height", 0.0, 5.0)
        check.range("penalty", -1e6, 0.0)
        check.range("checkpoint_every", 1, 1000)
        for name in ("sigma_vx", "sigma_vy", "sigma_f1", "sigma_f2", "sigma_L"):
            check.range(name, 1e-9, 1e6)


def kernel(e, w: float, sigma: float) -> float:
    """Ker_v(e) = w exp(-(e / sigma)^2)."""
    return float(w * np.exp(-(float(e) / sigma) ** 2))


def state_reward(reason: int, mpc_status: float, c: FootstepRewardConfig) -> float:
    """r_state from the termination reason code and the current IS-MPC status."""
    reason = int(reason)
    if reason == FEET_COLLISION:
        return 5.0 * c.penalty
    if reason == ID_INFEASIBLE:
        return 3.0 * c.penalty
    if reason == MPC_FAILURE:
        return c.penalty
    if reason in (FALL, SIM_FAILURE):  # a NaN state counts as the fall it almost always is
        return c.fall_factor * c.penalty
    status = int(round(float(mpc_status)))
    if status == MPC_INACCURATE:
        return c.penalty
    if status == MPC_MAX_ITERATIONS:
        return 0.5 * c.penalty
    return c.alive_bonus


def phase_reward(single_support: bool, com_z_in_support: float, remaining_swing_time: float, action,
                 c: FootstepRewardConfig) -> float:
    """r_phase: r_swing in single support, r_ds in double support (action normalized)."""
    a = np.asarray(action, dtype=float).reshape(-1)
    aa = float(a @ a)
    if single_support:
        return -c.w_h * (float(com_z_in_support) - c.com_height) ** 2 + c.w_a_swing * aa / (
            max(float(remaining_swing_time), 0.0) + 1e-3)
    return -c.w_a_ds * aa


def checkpoint_reward(landed_before: int, landed_now: int, finished_now: bool, finished_before: bool,
                      c: FootstepRewardConfig) -> float:
    """r_cp: a checkpoint bonus for every multiple of checkpoint_every landed footsteps crossed in
    (landed_before, landed_now], and checkpoint + end bonus when the plan has just finished."""
    n = c.checkpoint_every
    crossed = int(landed_now // n) - int(landed_before // n) if landed_now > landed_before else 0
    r = c.checkpoint_bonus * max(crossed, 0)
    if finished_now and not finished_before:
        r += c.checkpoint_bonus + c.end_bonus
    return float(r)


def com_velocity_reward(v_com_S, v_ref_S, c: FootstepRewardConfig) -> float:
    """r_CoM = Ker_vx(e_x) + Ker_vy(e_y) on the horizontal CoM velocity error (m/s)."""
    e = np.asarray(v_com_S, float)[:2] - np.asarray(v_ref_S, float)[:2]
    return kernel(e[0], c.w_vx, c.sigma_vx) + kernel(e[1], c.w_vy, c.sigma_vy)


def footstep_reward(delta_f, delta_f_ref, c: FootstepRewardConfig) -> float:
    """r_fs = -Ker_f1(|Delta f|^2) + Ker_f2(|Delta f^r|^2) (xy parts, m)."""
    d1 = float(np.sum(np.asarray(delta_f, float)[:2] ** 2))
    d2 = float(np.sum(np.asarray(delta_f_ref, float)[:2] ** 2))
    return -kernel(d1, c.w_f1, c.sigma_f1) + kernel(d2, c.w_f2, c.sigma_f2)


def angular_momentum_reward(e_L, c: FootstepRewardConfig) -> float:
    """r_L = Ker_L(|e_L|) (kg m^2/s)."""
    return kernel(np.linalg.norm(np.asarray(e_L, float)), c.w_L, c.sigma_L)


@dataclass
class RewardInputs:
    """The quantities of one agent step that the reward reads."""

    reason: int = 0
    """Termination reason code (WalkingMonitor)."""
    mpc_status: float = 0.0
    """IS-MPC status code."""
    single_support: bool = False
    """True in single support."""
    com_z_in_support: float = 0.66
    """CoM height above the support sole, m."""
    remaining_swing_time: float = 0.0
    """s."""
    action: np.ndarray | None = None
    """Normalized action of this step."""
    landed_before: int = 0
    """Footsteps landed at the previous agent step."""
    landed_now: int = 0
    """Footsteps landed now."""
    finished_before: bool = False
    finished_now: bool = False
    v_com_S: np.ndarray | None = None
    """CoM velocity in S, m/s."""
    v_ref_S: np.ndarray | None = None
    """IS-MPC CoM reference velocity in S, m/s."""
    delta_f: np.ndarray | None = None
    """Displacement of the next footstep commanded by this action (x, y), m."""
    delta_f_ref: np.ndarray | None = None
    """Next footstep minus its nominal (x, y), m."""
    e_L: np.ndarray | None = None
    """L_des - L (kg m^2/s) or None when the option is off."""


def reward_terms(x: RewardInputs, c: FootstepRewardConfig) -> dict[str, float]:
    """All terms by name (``state``, ``phase``, ``cp``, ``com``, ``fs``, ``L``) and their ``total``."""
    z2 = np.zeros(2)
    a = np.zeros(1) if x.action is None else x.action
    terms = {
        "state": state_reward(x.reason, x.mpc_status, c),
        "phase": phase_reward(x.single_support, x.com_z_in_support, x.remaining_swing_time, a, c),
        "cp": checkpoint_reward(x.landed_before, x.landed_now, x.finished_now, x.finished_before, c),
        "com": com_velocity_reward(z2 if x.v_com_S is None else x.v_com_S, z2 if x.v_ref_S is None else x.v_ref_S, c),
        "fs": footstep_reward(z2 if x.delta_f is None else x.delta_f, z2 if x.delta_f_ref is None else x.delta_f_ref, c),
        "L": 0.0 if x.e_L is None else angular_momentum_reward(x.e_L, c),
    }
    terms["total"] = float(sum(terms.values()))
    return terms


# --- curriculum --------------------------------------------------------------------------------------
@dataclass
class CurriculumConfig:
    """Slope curriculum of the IS-MPC report, optionally extended over strong-push magnitude."""

    enabled: bool = True
    """Use the curriculum (False: level fixed at initial_level)."""
    initial_level: int = 0
    """Level at the start, 0..max_level."""
    max_level: int = 100
    """Highest level (slope range x level / 100)."""
    slope_min_deg: float = 3.4
    """Lower end of the full slope range, deg (YAML convenience; converted to rad internally)."""
    slope_max_deg: float = 6.8
    """Upper end of the full slope range, deg."""
    success_points: int = 2
    """Points for a plan completed without failure."""
    failure_points: int = 1
    """Points subtracted on a failure."""
    level_up_points: int = 6
    """Points needed to level up."""
    push_start_fraction: float = 1.0
    """Strong-push magnitudes over the curriculum (with ``env.strong_pushes``): at level 0 they are drawn in
    [low_n, low_n + push_start_fraction (high_n - low_n)], and the upper end grows linearly to high_n at max_level
    (1.0: no push curriculum, the whole range from the start). Only with ``slope: curriculum`` (training); a fixed
    slope setting, as in the held-out evaluations, draws from the whole range."""

    def validate(self, check: Check) -> None:
        check.range("push_start_fraction", 0.0, 1.0)
        check.range("max_level", 1, 10_000)
        check.range("initial_level", 0, self.max_level)
        check.range("slope_min_deg", 0.0, 17.0)
        check.range("slope_max_deg", self.slope_min_deg, 17.0)
        check.range("success_points", 0, 1000)
        check.range("failure_points", 0, 1000)
        check.range("level_up_points", 1, 1000)


class SlopeCurriculum:
    """Points and level of the slope curriculum; kept across episodes (one per env object)."""

    def __init__(self, config: CurriculumConfig | None = None):
        self.config = config or CurriculumConfig()
        validate_config(self.config)
        self.level = int(self.config.initial_level)
        self.points = 0

    def state(self) -> dict:
        """Level and points (what a resumed run restores: `set_state`)."""
        return {"level": int(self.level), "points": int(self.points)}

    def set_state(self, state: dict) -> None:
        self.level = min(max(int(state["level"]), 0), self.config.max_level)
        self.points = max(int(state["points"]), 0)

    def update(self, outcome: str) -> None:
        """outcome: "success" (plan completed without failure), "failure", or anything else (no change)."""
        c = self.config
        if not c.enabled:
            return
        if outcome == "success":
            self.points += c.success_points
        elif outcome == "failure":
            self.points = max(0, self.points - c.failure_points)
        if self.points >= c.level_up_points and self.level < c.max_level:
            self.level += 1
            self.points = 0

    def slope_range_rad(self) -> tuple[float, float]:
        """[low, high] of the slope magnitude at the current level, rad."""
        f = self.level / self.config.max_level
        return np.deg2rad(self.config.slope_min_deg) * f, np.deg2rad(self.config.slope_max_deg) * f

    def push_range_fraction(self) -> float:
        """The share of the strong-push magnitude range [low_n, high_n] open at the current level, 0..1."""
        c = self.config
        f = self.level / c.max_level if c.enabled else 1.0
        return c.push_start_fraction + (1.0 - c.push_start_fraction) * f

    def strong_pushes_at_level(self, config: StrongPushConfig) -> StrongPushConfig:
        """The strong-push protocol with its magnitude range capped at the current level (``push_range_fraction``)."""
        return dataclasses.replace(config, high_n=config.low_n + (config.high_n - config.low_n)
                                   * self.push_range_fraction())

    def sample_slope(self, rng: np.random.Generator) -> tuple[float, float]:
        """(slope_x_rad, slope_y_rad): magnitudes uniform in the level's range, random signs."""
        return sample_slope(rng, *self.slope_range_rad())


def sample_slope(rng: np.random.Generator, low_rad: float, high_rad: float) -> tuple[float, float]:
    """(slope_x_rad, slope_y_rad): magnitudes uniform in [low_rad, high_rad] about x and y independently,
    random signs."""
    mags = rng.uniform(low_rad, high_rad, size=2) if high_rad > 0 else np.zeros(2)
    signs = rng.choice([-1.0, 1.0], size=2)
    return float(mags[0] * signs[0]), float(mags[1] * signs[1])
