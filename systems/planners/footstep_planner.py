"""`FootstepPlanner`: footsteps from a velocity-command profile or an explicit list, with fixed timing,
and an input that displaces the upcoming footsteps online (used by the footstep-displacement RL task).

Frames: W world (z up); footsteps are world poses of sole frames S, ``[x, y, z=0, theta]`` (m, rad).
Timeline and footstep indexing: see `leglab.systems.planners.footstep_plan` (F_0 = first swing foot's
initial sole, F_1 = first support foot's sole, step s = single support on F_s then double support).

Velocity profile: a virtual unicycle starts at the midpoint of the initial soles and integrates the body-frame
command (vx, vy, omega) of a list of segments ``[duration, vx, vy, omega]``. Footstep F_j (j >= 2) is the
unicycle pose at profile time (j-1) T (T = T_ss + T_ds), offset sideways by +lateral_offset (left foot) or
-lateral_offset (right foot); so consecutive footsteps are v T apart along the path and turn by omega T.
A closing footstep puts the feet side by side at the end.

Displacements: input ``footstep_displacements`` holds (dx, dy, dtheta) in W for the next K footsteps not yet landed:
F_{s+1}, ..., F_{s+K} in single support of step s (F_{s+1} is the swing target), F_{s+2}, ... in double support.
The output plan is the committed plan plus these offsets. At each touchdown (the start of a double support,
checked every ``update_period``) the offset of the footstep just landed (``commit = "touchdown"``), or of all K
(``commit = "accumulate"``, whole-plan displacement), is added permanently to the committed plan, which lives
in the Context's discrete state (so `Simulator` resets restore the nominal plan).

Ports:
  input  footstep_displacements  3K   [dx_i, dy_i, dtheta_i] for i = 1..K, m, m, rad, W (optional; 0 if unconnected)
  output footstep_plan           abstract FootstepPlan (upcoming footsteps with timing)
  output support_foot            1    0 = left, 1 = right (foot on F_s)
  output phase                   1    0 = single support, 1 = double support
  output time_in_phase           1    s
  output remaining_swing_time    1    s (0 in double support)
  output step_index              1    s (step index; 0 in the initial double support)
  output plan_finished           1    1.0 after the final double support, else 0.0
  output upcoming_footsteps      4K   [x, y, z, theta] of the K footsteps not landed yet, W (last one repeated)

Usage::

    planner = builder.AddNamedSystem("planner", FootstepPlanner(FootstepPlannerConfig(
        velocity_segments=[[6.0, 0.1, 0.0, 0.0]])))
    builder.Connect(planner.get_footstep_plan_output_port(), mpc.get_footstep_plan_input_port())
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from leglab.config import Check, validate_config
from leglab.systems.planners.footstep_plan import LEFT, RIGHT, FootstepPlan, wrap_angle


@dataclass
class FootstepPlannerConfig:
    """Footstep plan and timing."""

    ss_duration: float = 0.7
    """Single-support duration, s."""
    ds_duration: float = 0.3
    """Double-support duration between steps, s."""
    initial_ds_duration: float = 2.0
    """Initial double support (ZMP moves from the feet midpoint onto the first support foot), s."""
    final_ds_duration: float = 1.0
    """Final double support (ZMP moves to the midpoint of the last two soles), s."""
    first_swing: str = "right"
    """Foot that swings first: "left" or "right"."""
    initial_left: list[float] = field(default_factory=lambda: [0.0, 0.12, 0.0])
    """Initial left sole [x (m), y (m), theta (rad)] in W."""
    initial_right: list[float] = field(default_factory=lambda: [0.0, -0.12, 0.0])
    """Initial right sole [x (m), y (m), theta (rad)] in W."""
    lateral_offset: float = 0.12
    """Sideways offset of each sole from the unicycle path, m (feet are 2x this apart)."""
    mode: str = "velocity"
    """"velocity" (from velocity_segments) or "explicit" (from explicit_footsteps)."""
    velocity_segments: list[list[float]] = field(default_factory=lambda: [[8.0, 0.1, 0.0, 0.0]])
    """[duration (s), vx (m/s), vy (m/s), omega (rad/s)] body-frame unicycle commands, in order."""
    explicit_footsteps: list[list[float]] = field(default_factory=list)
    """[x (m), y (m), theta (rad)] in W of F_2, F_3, ... (alternating feet, starting with first_swing)."""
    num_displaced: int = 6
    """K: number of upcoming footsteps the displacement input acts on."""
    commit: str = "touchdown"
    """"touchdown": a footstep's offset is frozen when it is landed; "accumulate": all K offsets are added
    permanently at every touchdown (whole-plan displacement)."""
    update_period: float = 0.01
    """Period of the touchdown check that commits displacements, s."""
    t_start: float = 0.0
    """Absolute time at which the plan starts, s."""

    def validate(self, check: Check) -> None:
        check.range("t_start", 0.0, 1e5)
        check.range("ss_duration", 0.05, 10.0)
        check.range("ds_duration", 0.0, 10.0)
        check.range("initial_ds_duration", 0.0, 60.0)
        check.range("final_ds_duration", 0.0, 60.0)
        check.choice("first_swing", ("left", "right"))
        check.choice("mode", ("velocity", "explicit"))
        check.choice("commit", ("touchdown", "accumulate"))
        check.range("num_displaced", 1, 1000)
        check.range("update_period", 1e-4, 1.0)
        check.range("lateral_offset", 0.0, 1.0)
        for name in ("initial_left", "initial_right"):
            if len(getattr(self, name)) != 3:
                check.fail(name, "expected [x, y, theta]")
        for seg in self.velocity_segments:
            if len(seg) != 4 or not 0 <= seg[0] <= 1e4:
                check.fail("velocity_segments", f"entry {seg!r}: expected [duration in [0, 1e4] s, vx, vy, omega]")
            if not (abs(seg[1]) <= MAX_SPEED and abs(seg[2]) <= MAX_SPEED and abs(seg[3]) <= MAX_TURN_RATE):
                check.fail("velocity_segments", f"entry {seg!r}: allowed |vx|, |vy| <= {MAX_SPEED} m/s and "
                                                f"|omega| <= {MAX_TURN_RATE} rad/s")
        for fs in self.explicit_footsteps:
            if len(fs) != 3:
                check.fail("explicit_footsteps", f"entry {fs!r}: expected [x, y, theta]")


MAX_SPEED = 0.5
"""Largest planned walking speed along either axis, m/s (a 0.8 s step then spans 0.4 m: the G1's reach)."""
MAX_TURN_RATE = 1.0
"""Largest planned turning rate, rad/s."""


def _offset_pose(x: float, y: float, theta: float, lateral: float) -> np.ndarray:
    return np.array([x - np.sin(theta) * lateral, y + np.cos(theta) * lateral, 0.0, theta])


def plan_footsteps(config: FootstepPlannerConfig) -> FootstepPlan:
    """The nominal plan of a config (footsteps F_0..F_{M-1}, feet and timing)."""
    validate_config(config)
    left = np.array([config.initial_left[0], config.initial_left[1], 0.0, config.initial_left[2]])
    right = np.array([config.initial_right[0], config.initial_right[1], 0.0, config.initial_right[2]])
    first = RIGHT if config.first_swing == "right" else LEFT
    init = {LEFT: left, RIGHT: right}
    poses = [init[first], init[1 - first]]
    feet = [first, 1 - first]
    T = config.ss_duration + config.ds_duration
    if config.mode == "explicit":
        foot = first
        for x, y, th in config.explicit_footsteps:
            poses.append(np.array([x, y, 0.0, th]))
            feet.append(foot)
            foot = 1 - foot
    else:
        # unicycle from the initial midpoint, integrated with 1 ms midpoint-rule substeps
        mid = 0.5 * (left + right)
        ux, uy = mid[0], mid[1]
        uth = left[3] + 0.5 * float(wrap_angle(right[3] - left[3]))
        seg = np.array(config.velocity_segments, dtype=float).reshape(-1, 4)
        total = float(seg[:, 0].sum())
        n_steps = int(np.floor(total / T + 1e-9))
        ends = np.cumsum(seg[:, 0])
        h = 1e-3
        t = 0.0
        foot = first
        for j in range(n_steps):
            t_goal = (j + 1) * T
            while t < t_goal - 1e-12:
                dt = min(h, t_goal - t)
                i = min(int(np.searchsorted(ends, t + 0.5 * dt, side="right")), len(seg) - 1)
                vx, vy, om = seg[i, 1:]
                thm = uth + 0.5 * om * dt
                ux += (np.cos(thm) * vx - np.sin(thm) * vy) * dt
                uy += (np.sin(thm) * vx + np.cos(thm) * vy) * dt
                uth += om * dt
                t += dt
            lat = config.lateral_offset if foot == LEFT else -config.lateral_offset
            poses.append(_offset_pose(ux, uy, uth, lat))
            feet.append(foot)
            foot = 1 - foot
        if n_steps > 0:  # closing step: feet side by side at the final unicycle pose
            lat = config.lateral_offset if foot == LEFT else -config.lateral_offset
            poses.append(_offset_pose(ux, uy, uth, lat))
            feet.append(foot)
    return FootstepPlan(np.array(poses), np.array(feet, dtype=int), config.ss_duration, config.ds_duration,
                        config.initial_ds_duration, config.final_ds_duration, config.t_start)


class FootstepPlanner(LeafSystem):
    """Footstep plan source with online displacement of the next K footsteps (see the module docstring).

    Ports:
      input  footstep_displacements  3K       m, m, rad, W (optional)
      output footstep_plan           abstract FootstepPlan
      output support_foot            1        0 left / 1 right
      output phase                   1        0 single / 1 double support
      output time_in_phase           1        s
      output remaining_swing_time    1        s
      output step_index              1        -
      output plan_finished           1        0/1
      output upcoming_footsteps      4K       m, rad, W
    """

    def __init__(self, config: FootstepPlannerConfig | None = None):
        super().__init__()
        self._config = config or FootstepPlannerConfig()
        self._nominal = plan_footsteps(self._config)
        self._last_plan: FootstepPlan | None = None
        self._K = int(self._config.num_displaced)
        M = self._nominal.num_footsteps
        # discrete state: committed footsteps (M x 4, row-major) then [index of the first footstep not landed]
        x0 = np.concatenate([self._nominal.footsteps.ravel(), [float(self._nominal.first_unlanded(0.0))]])
        self._state = self.DeclareDiscreteState(x0)
        self._M = M
        self._disp_port = self.DeclareVectorInputPort("footstep_displacements", 3 * self._K)
        self.DeclarePeriodicDiscreteUpdateEvent(self._config.update_period, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)
        state_ticket = {self.discrete_state_ticket(self._state), self._disp_port.ticket()}
        timed = state_ticket | {self.time_ticket()}
        self._plan_port = self.DeclareAbstractOutputPort(
            "footstep_plan", lambda: AbstractValue.Make(self._nominal.with_footsteps(self._nominal.footsteps)),
            self._calc_plan, prerequisites_of_calc=state_ticket)

        def scalar(name, fn):
            return self.DeclareVectorOutputPort(name, 1, lambda c, out: out.SetAtIndex(0, fn(c)),
                                                prerequisites_of_calc=timed)

        self._support_port = scalar("support_foot", lambda c: self._info(c).support_foot)
        self._phase_port = scalar("phase", lambda c: self._info(c).phase)
        self._time_in_phase_port = scalar("time_in_phase", lambda c: self._info(c).time_in_phase)
        self._remaining_port = scalar("remaining_swing_time", lambda c: self._info(c).remaining_swing_time)
        self._step_port = scalar("step_index", lambda c: self._info(c).step_index)
        self._finished_port = scalar("plan_finished", lambda c: float(self._info(c).finished))
        self._upcoming_port = self.DeclareVectorOutputPort("upcoming_footsteps", 4 * self._K, self._calc_upcoming,
                                                           prerequisites_of_calc=timed)

    # ---- accessors ----------------------------------------------------------------------------------
    @property
    def config(self) -> FootstepPlannerConfig:
        return self._config

    @property
    def nominal_plan(self) -> FootstepPlan:
        """The plan before any displacement."""
        return self._nominal

    def get_footstep_displacements_input_port(self):
        return self._disp_port

    def get_footstep_plan_output_port(self):
        return self._plan_port

    def get_support_foot_output_port(self):
        return self._support_port

    def get_phase_output_port(self):
        return self._phase_port

    def get_time_in_phase_output_port(self):
        return self._time_in_phase_port

    def get_remaining_swing_time_output_port(self):
        return self._remaining_port

    def get_step_index_output_port(self):
        return self._step_port

    def get_plan_finished_output_port(self):
        return self._finished_port

    def get_upcoming_footsteps_output_port(self):
        return self._upcoming_port

    # ---- internals ----------------------------------------------------------------------------------
    def _committed(self, context) -> np.ndarray:
        x = context.get_discrete_state(self._state).get_value()
        return x[: 4 * self._M].reshape(self._M, 4)

    def _base_index(self, context) -> int:
        """Index of the first footstep not landed yet (the first one the input displaces), from the state."""
        return int(round(context.get_discrete_state(self._state).get_value()[4 * self._M]))

    def _displacements(self, context) -> np.ndarray:
        """(K, 3) offsets from the input (zeros when unconnected)."""
        if not self._disp_port.HasValue(context):
            return np.zeros((self._K, 3))
        return np.asarray(self._disp_port.Eval(context), dtype=float).reshape(self._K, 3)

    def _apply(self, committed: np.ndarray, base: int, disp: np.ndarray, count: int) -> np.ndarray:
        """committed + offsets of the first `count` footsteps F_base, F_base+1, ...; returns a copy."""
        F = committed.copy()
        n = max(0, min(count, self._M - base))
        if n:
            j = slice(base, base + n)
            F[j, 0] += disp[:n, 0]
            F[j, 1] += disp[:n, 1]
            F[j, 3] = wrap_angle(F[j, 3] + disp[:n, 2])
        return F

    def displaced_footsteps(self, context) -> np.ndarray:
        """(M, 4) footsteps of the current plan: committed + the live input offsets."""
        return self._apply(self._committed(context), self._base_index(context), self._displacements(context), self._K)

    def _calc_plan(self, context, value) -> None:
        if self._disp_port.HasValue(context):
            F = self.displaced_footsteps(context)
        else:  # no input: the committed footsteps as they are (the same values; no copy needed to compare)
            F = self._committed(context)
        # reuse the last plan object when the footsteps did not change (it keeps its cached ZMP keyframes); a
        # pure memo of a function of F, so it does not depend on which context asked
        last = self._last_plan
        if last is None or not np.array_equal(last.footsteps, F):
            last = self._last_plan = self._nominal.with_footsteps(F)  # with_footsteps copies F
        value.set_value(last)

    def _info(self, context):
        return self._nominal.phase_at(context.get_time())

    def _calc_upcoming(self, context, out) -> None:
        F = self.displaced_footsteps(context)
        base = self._base_index(context)
        idx = np.minimum(np.arange(base, base + self._K), self._M - 1)
        out.SetFromVector(F[idx].ravel())

    def _update(self, context, discrete_state) -> EventStatus:
        old = self._base_index(context)
        new = self._nominal.first_unlanded(context.get_time())
        if new == old:
            return EventStatus.Succeeded()  # discrete_state holds the current values already
        x = context.get_discrete_state(self._state).get_value().copy()
        if new > old:
            # touchdown of F_old: freeze its offset (or all K offsets when accumulating)
            count = self._K if self._config.commit == "accumulate" else 1
            committed = self._apply(x[: 4 * self._M].reshape(self._M, 4), old, self._displacements(context), count)
            x[: 4 * self._M] = committed.ravel()
        x[4 * self._M] = new
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)
        return EventStatus.Succeeded()



class PlanPhase(LeafSystem):
    """Phase signals of whatever `FootstepPlan` arrives on its input (e.g. IS-MPC's own plan after step timing
    adaptation), with the same names and meanings as the `FootstepPlanner` outputs.

    Ports:
      input  footstep_plan         abstract FootstepPlan
      output support_foot          1   0 left / 1 right (foot on F_s)
      output phase                 1   0 single / 1 double support
      output time_in_phase         1   s
      output remaining_swing_time  1   s (0 in double support)
      output step_index            1   -
      output plan_finished         1   0/1
    """

    def __init__(self):
        super().__init__()
        self._plan_port = self.DeclareAbstractInputPort("footstep_plan", AbstractValue.Make(FootstepPlan()))
        deps = {self._plan_port.ticket(), self.time_ticket()}
        self._ports = {}
        for name, fn in (("support_foot", lambda i: i.support_foot), ("phase", lambda i: i.phase),
                         ("time_in_phase", lambda i: i.time_in_phase),
                         ("remaining_swing_time", lambda i: i.remaining_swing_time),
                         ("step_index", lambda i: i.step_index), ("plan_finished", lambda i: float(i.finished))):
            self._ports[name] = self.DeclareVectorOutputPort(
                name, 1, lambda c, out, fn=fn: out.SetAtIndex(0, fn(self._plan_port.Eval(c).phase_at(c.get_time()))),
                prerequisites_of_calc=deps)

    def get_footstep_plan_input_port(self):
        return self._plan_port

    def get_support_foot_output_port(self):
        return self._ports["support_foot"]

    def get_plan_finished_output_port(self):
        return self._ports["plan_finished"]
