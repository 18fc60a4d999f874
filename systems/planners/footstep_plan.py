"""`FootstepPlan`: the small value object that flows from `FootstepPlanner` to IS-MPC and the swing-foot
trajectory (carried by an abstract-valued port).

Frames: W world (z up). A footstep is the world pose of a sole frame S (origin at the sole centre on the
contact plane, x forward): ``[x, y, z, theta]`` (m, m, m, rad; theta = yaw about W z).

Timeline (fixed timings, all in s, absolute simulation time)::

    footsteps F_0, F_1, ..., F_{M-1}; F_0 = first swing foot's initial sole, F_1 = first support foot's sole
    [t_start, t_1)                     initial double support: ZMP centre moves mid(F_0, F_1) -> F_1
    step s = 1 .. M-2, t_s = t_1 + (s-1) (T_ss + T_ds):
      [t_s, t_s + T_ss)                single support on F_s; the swing foot goes F_{s-1} -> F_{s+1}
      [t_s + T_ss, t_s + T_ss + T_ds)  double support; ZMP centre moves F_s -> F_{s+1}
    last step s = M-2: its double support lasts T_final and ends at mid(F_{M-2}, F_{M-1}); then finished.

With M == 2 (no steps) the ZMP centre stays at mid(F_0, F_1) and the plan is finished after t_1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

SINGLE_SUPPORT = 0
"""`phase` value: single support."""
DOUBLE_SUPPORT = 1
"""`phase` value: double support (initial, between steps, final)."""
LEFT = 0
"""Foot index of the left foot (leglab's walking stack: 0 = left, 1 = right)."""
RIGHT = 1
"""Foot index of the right foot."""


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


@dataclass
class PhaseInfo:
    """Where a plan stands at one time."""

    step_index: int
    """Index s of the current step (0 during the initial double support)."""
    phase: int
    """SINGLE_SUPPORT or DOUBLE_SUPPORT."""
    time_in_phase: float
    """Time since the phase started, s."""
    remaining_swing_time: float
    """Time left in the current single support, s (0 in double support)."""
    support_foot: int
    """LEFT or RIGHT: the foot on F_s (the foot carrying the ZMP at the start of the phase)."""
    swing_foot: int
    """The other foot (swinging in single support)."""
    finished: bool
    """True after the final double support."""

    @property
    def first_unlanded(self) -> int:
        """Index of the first footstep not touched down yet (see `FootstepPlan.first_unlanded`)."""
        return self.step_index + 1 + (1 if self.phase == DOUBLE_SUPPORT else 0)


@dataclass
class FootstepPlan:
    """Footsteps with fixed single/double support timing (see the module docstring for the timeline)."""

    footsteps: np.ndarray = field(default_factory=lambda: np.array([[0.0, 0.12, 0.0, 0.0], [0.0, -0.12, 0.0, 0.0]]))
    """(M, 4) sole poses [x, y, z, theta] in W (m, rad); M >= 2."""
    feet: np.ndarray = field(default_factory=lambda: np.array([LEFT, RIGHT]))
    """(M,) foot of each footstep, LEFT or RIGHT (alternating)."""
    ss_duration: float = 0.7
    """Single-support duration T_ss, s."""
    ds_duration: float = 0.3
    """Double-support duration T_ds between steps, s."""
    initial_ds_duration: float = 2.0
    """Initial double-support duration, s."""
    final_ds_duration: float = 1.0
    """Final double-support duration T_final, s."""
    t_start: float = 0.0
    """Absolute time at which the plan starts, s."""

    # ---- timing -------------------------------------------------------------------------------------
    @property
    def num_footsteps(self) -> int:
        return int(self.footsteps.shape[0])

    @property
    def step_duration(self) -> float:
        return self.ss_duration + self.ds_duration

    @property
    def t_first_step(self) -> float:
        """t_1: start of the first single support, s."""
        return self.t_start + self.initial_ds_duration

    def step_start_time(self, s: int) -> float:
        """Start time of step s (its single support), s; step 0 starts at t_start."""
        return self.t_start if s <= 0 else self.t_first_step + (s - 1) * self.step_duration

    @property
    def t_end(self) -> float:
        """Time at which the plan is finished, s."""
        M = self.num_footsteps
        if M <= 2:
            return self.t_first_step
        return self.step_start_time(M - 2) + self.ss_duration + self.final_ds_duration

    def step_index_at(self, t: float) -> int:
        M = self.num_footsteps
        if M <= 2 or t < self.t_first_step:
            return 0
        x = (t - self.t_first_step) / self.step_duration + 1e-12
        return int(min(M - 2, 1 + (math.floor(x) if math.isfinite(x) else x)))  # np.floor's value, without its cost

    def phase_at(self, t: float) -> PhaseInfo:
        """Step index, phase, times and feet at time t (s)."""
        M = self.num_footsteps
        s = self.step_index_at(t)
        if s == 0:
            support = int(self.feet[1])
            finished = M <= 2 and t >= self.t_first_step
            return PhaseInfo(0, DOUBLE_SUPPORT, max(0.0, t - self.t_start), 0.0, support, 1 - support, finished)
        ts = self.step_start_time(s)
        support = int(self.feet[s])
        tau = t - ts
        if tau < self.ss_duration:
            return PhaseInfo(s, SINGLE_SUPPORT, tau, self.ss_duration - tau, support, 1 - support, False)
        return PhaseInfo(s, DOUBLE_SUPPORT, tau - self.ss_duration, 0.0, support, 1 - support, t >= self.t_end)

    # ---- ZMP reference (centre of the moving constraint) --------------------------------------------
    def _keyframes(self) -> tuple[np.ndarray, np.ndarray]:
        """Times (K,) and poses (K, 4) of the piecewise-linear ZMP-centre reference (theta unwrapped).

        Cached on first use: treat a plan as immutable (use `with_footsteps` for a changed copy).
        """
        return self._cached("_keyframe_cache", self._compute_keyframes)

    def _cached(self, name: str, compute):
        """``compute()``, cached in the instance under ``name`` on first use."""
        value = self.__dict__.get(name)
        if value is None:
            value = self.__dict__[name] = compute()
        return value

    def _compute_keyframes(self) -> tuple[np.ndarray, np.ndarray]:
        F = np.array(self.footsteps, dtype=float)
        M = F.shape[0]
        mid_first = _mid_pose(F[0], F[1])
        if M <= 2:
            return np.array([self.t_start]), mid_first[None, :]
        # [t_start, t_1, then for steps s = 1..M-3 (end of its single support, end of its double support), the last
        # single support's end, t_end]; poses [mid(F0, F1), F1, (F_s, F_s+1) for those steps, F_{M-2}, mid(F_{M-2},
        # F_{M-1})]
        s = np.arange(1, M - 2)
        ts = self.t_first_step + (s - 1) * self.step_duration  # step_start_time(s), vectorized
        inner_t = np.empty(2 * s.size)
        inner_t[0::2], inner_t[1::2] = ts + self.ss_duration, ts + self.step_duration
        t_last = self.step_start_time(M - 2)
        times = np.concatenate([[self.t_start, self.t_first_step], inner_t,
                                [t_last + self.ss_duration, t_last + self.ss_duration + self.final_ds_duration]])
        poses = np.empty((times.size, 4))
        poses[0], poses[1] = mid_first, F[1]
        poses[2:-2:2], poses[3:-2:2] = F[1:M - 2], F[2:M - 1]
        poses[-2], poses[-1] = F[M - 2], _mid_pose(F[M - 2], F[M - 1])
        # unwrap theta so that linear interpolation takes the short way round
        poses[:, 3] = poses[0, 3] + np.concatenate([[0.0], np.cumsum(wrap_angle(np.diff(poses[:, 3])))])
        return times, poses

    def _keyframe_sources(self) -> np.ndarray:
        """(K, M) weights of the footsteps in each keyframe pose of `_keyframes` (x, y, z part): keyframe i is
        sum_j S[i, j] F_j (a sole, or the midpoint of two). Cached on first use, as the keyframes."""
        return self._cached("_keyframe_sources_cache", self._compute_keyframe_sources)

    def _slot_tables(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """(edges, sources^T, increasing) for `zmp_reference_slots`, cached as the keyframes: ``edges`` are the
        keyframe times with the first and last replaced by -inf and inf, so that ``edges.searchsorted(t, "right")
        - 1`` is the keyframe segment of t clamped to the first and last; sources^T: `_keyframe_sources` transposed
        (M, K), C order; ``increasing``: the keyframe times strictly increase (no empty segment)."""
        def compute():
            kt = self._keyframes()[0]
            edges = kt.copy()
            edges[0], edges[-1] = -np.inf, np.inf
            return edges, self._keyframe_sources().T.copy(), bool(np.all(np.diff(kt) > 0.0))
        return self._cached("_slot_tables_cache", compute)

    def _compute_keyframe_sources(self) -> np.ndarray:
        M = self.num_footsteps
        if M <= 2:
            S = np.zeros((1, M))
            S[0, 0] = S[0, 1] = 0.5
            return S
        K = 2 * (M - 3) + 4
        S = np.zeros((K, M))
        S[0, 0] = S[0, 1] = 0.5                            # mid(F0, F1)
        S[1, 1] = 1.0
        s = np.arange(1, M - 2)
        S[2 * s, s], S[2 * s + 1, s + 1] = 1.0, 1.0        # F_s, F_s+1 around the double support after step s
        S[K - 2, M - 2] = 1.0
        S[K - 1, M - 2] = S[K - 1, M - 1] = 0.5            # mid(F_{M-2}, F_{M-1})
        return S

    def zmp_reference_weights(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A (n, M), theta (n,)): the ZMP-box centre at each time is ``A @ footsteps[:, :3]`` (x, y, z; linear in
        the footstep positions, so IS-MPC can make them decision variables) and its orientation is theta (rad,
        fixed by the plan). Equal to `zmp_reference` for the plan's own footsteps."""
        kt, kp = self._keyframes()
        S = self._keyframe_sources()
        times = np.asarray(times, dtype=float)
        n = times.size
        if kt.size == 1:
            return np.repeat(S, n, axis=0), np.full(n, kp[0, 3])
        i = np.minimum(np.maximum(np.searchsorted(kt, times, side="right") - 1, 0), kt.size - 2)
        span = kt[i + 1] - kt[i]
        alpha = np.where(span > 0, (times - kt[i]) / np.where(span > 0, span, 1.0), 1.0)
        alpha = np.minimum(np.maximum(alpha, 0.0), 1.0)  # np.clip, without its overhead
        A = (1.0 - alpha)[:, None] * S[i] + alpha[:, None] * S[i + 1]
        theta = np.interp(times, kt, kp[:, 3])
        return A, theta

    def zmp_reference_slots(self, times: np.ndarray, slots: np.ndarray, footsteps: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(B (n, S), r (n, 3), theta (n,)) for IS-MPC with adaptive footsteps, without the (n, M) weight matrix:
        B = ``zmp_reference_weights(times)[0][:, slots]`` (the weights of the footsteps ``slots``, indices < M) and
        r the ZMP-box centres (x, y, z) of the plan with its footstep poses replaced by ``footsteps`` (M, >= 3), i.e.
        ``A @ footsteps[:, :3]`` up to rounding; theta as `zmp_reference_weights`. B and r are views (transposed) of
        one array."""
        kt, kp = self._keyframes()
        S = self._keyframe_sources()
        times = np.asarray(times, dtype=float)
        ns = len(slots)
        edges, ST, increasing = self._slot_tables()
        # [weights of the slots | keyframe positions with these footsteps] (transposed: one row per column),
        # interpolated together
        XT = np.concatenate([ST.take(slots, axis=0), (S @ np.asarray(footsteps, dtype=float)[:, :3]).T])
        n = times.size
        if kt.size == 1:
            Y = np.repeat(XT.T, n, axis=0)
            return Y[:, :ns], Y[:, ns:], np.full(n, kp[0, 3])
        i1 = edges.searchsorted(times, side="right")  # the segment i1 - 1 (as zmp_reference_weights' i)
        i = i1 - 1
        k0 = kt[i]
        span = kt[i1] - k0
        if increasing:  # every span > 0: the guards of zmp_reference_weights would change nothing
            alpha = (times - k0) / span
        else:
            alpha = np.where(span > 0, (times - k0) / np.where(span > 0, span, 1.0), 1.0)
        np.minimum(np.maximum(alpha, 0.0, out=alpha), 1.0, out=alpha)
        Y = XT.take(i, axis=1)
        Y *= 1.0 - alpha
        Y1 = XT.take(i1, axis=1)
        Y1 *= alpha
        Y += Y1
        return Y[:ns].T, Y[ns:].T, np.interp(times, kt, kp[:, 3])

    def first_unlanded(self, t: float) -> int:
        """Index of the first footstep that has not touched down at time t (s): s + 1 in single support of step
        s, s + 2 in its double support (the swing target of step s lands at the start of its double support)."""
        return self.phase_at(t).first_unlanded

    def zmp_reference(self, times: np.ndarray) -> np.ndarray:
        """(len(times), 4): centre [x, y, z, theta] of the ZMP constraint box at each time (s).

        Constant at the sole F_s in single support, linear between soles in double support, held
        before t_start and after t_end.
        """
        kt, kp = self._keyframes()
        times = np.asarray(times, dtype=float)
        if kt.size == 1:
            return np.repeat(kp, times.size, axis=0)
        out = np.empty((times.size, 4))
        for i in range(4):
            out[:, i] = np.interp(times, kt, kp[:, i])
        return out

    def zmp_reference_height(self, t: float) -> float:
        """z of `zmp_reference` at one time t (s)."""
        kt, kp = self._keyframes()
        if kt.size == 1:
            return float(kp[0, 2])
        return float(np.interp(t, kt, kp[:, 2]))

    def with_footsteps(self, footsteps: np.ndarray) -> "FootstepPlan":
        """A copy with other footstep poses (same feet and timing)."""
        return FootstepPlan(np.array(footsteps, dtype=float), self.feet.copy(), self.ss_duration, self.ds_duration,
                            self.initial_ds_duration, self.final_ds_duration, self.t_start)

    def shifted(self, time_shift: float) -> "FootstepPlan":
        """A copy whose whole timeline starts ``time_shift`` s earlier (same footsteps): the current phase is
        ``time_shift`` shorter (IS-MPC's step timing adaptation shortens the current single support this way)."""
        return FootstepPlan(self.footsteps.copy(), self.feet.copy(), self.ss_duration, self.ds_duration,
                            self.initial_ds_duration, self.final_ds_duration, self.t_start - float(time_shift))


def _mid_pose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    mid = 0.5 * (np.asarray(a, dtype=float) + np.asarray(b, dtype=float))
    mid[3] = a[3] + 0.5 * wrap_angle(b[3] - a[3])
    return mid
