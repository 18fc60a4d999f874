r"""`LipPlant`: a 3D linear inverted pendulum (LIP) that stands in for the G1 and its whole-body controller.

Model (per horizontal axis, W frame; eta = sqrt(g_n / h), g_n = g n_z the gravity component along the ground
normal n, h the CoM height above the ground)::

    pddot = eta^2 (p - z) + a_ext,    a_ext = force_gain F_xy / m + slope_gravity_gain g_t

p: CoM (x, y), m; z: the realized ZMP (x, y), m; F_xy: the horizontal external force on the CoM, N (the z
component is ignored); g_t: the xy part of the gravity component along the ground plane, g_t = g_W - (g_W . n) n
with g_W = [0, 0, -g], m/s^2. The CoM height is h above the ground under the CoM: p_z = z_G(p_x, p_y) + h, so
pzdot = grad z_G . pdot (the LIP keeps no vertical dynamics).

Slope: the pendulum is referenced to the ground plane (its leg balances the normal part of gravity as on flat
ground) and the in-plane part of gravity pushes the CoM downhill, a constant acceleration g sin(slope) (0.58 m/s^2
at 3.4 deg) that IS-MPC, which knows only flat ground, does not model. ``slope_gravity_gain`` scales it (1 = the
full in-plane component; the G1, whose torso and gravity stay vertical, feels far less: the default 0.1 is fit to G1
runs, see the field).
The slope is a numeric parameter of the Context (``set_slope``, same convention as ``models/terrain.py``), so one
built diagram walks any slope.

Realized ZMP: the ZMP command is the IS-MPC output the whole-body layer receives: ``zmp_command`` (its
``desired_zmp_position``) and ``zmp_velocity_command`` (its ``desired_zmp_velocity``, the input held over its tick).
Over an interval [t_k, t] that ends before IS-MPC's next tick these are the ramp IS-MPC solved at t_k, z_c(t_k + s)
= z_c0 + zdot_c s (``command_lookahead_sec``, IS-MPC's ``reference_lookahead``, is taken out of the position). With
``zmp_lag_sec`` tau > 0 the realized ZMP follows the ramp through a first-order lag (exact solution of tau zdot =
z_c - z for the end value); with tau = 0 it is the command. Gaussian noise n (``zmp_noise_std_m``, white or with
correlation time ``zmp_noise_correlation_sec``, sampled per period) is added (the whole-body layer's tracking error:
the realized ZMP is clamp(lagged command + n)). Both ends are clamped to the support polygon (the support
sole box in single support, the convex hull of both soles in double support, from the ``footstep_plan`` input at t_k
and t), and the ZMP moves linearly between them.

Timing (no delay): the state holds the LIP at the last update t_k; the outputs are the LIP integrated exactly from
there to the context time t under that ZMP (direct feedthrough from the command inputs, whose IS-MPC source has
none), and the periodic update every ``period_sec`` (a constructor argument) stores them. So IS-MPC at t_{k+1} reads the exact CoM at t_{k+1}
that its own plan of t_k produced, and the ZMP applied over [t_k, t_{k+1}] is the one solved at t_k from the state at
t_k. (The G1's inverse-dynamics QP reads IS-MPC one control period late; ``zmp_lag_sec`` can stand for that.) The
external force is sampled at each update and held over the next interval (an ExternalForceSource force reaches the
LIP one period late, as it reaches the G1's plant one plant step late).

Integration: exact for the linear ZMP and the held a_ext (cosh/sinh closed form: a_ext shifts the ZMP by
-a_ext / eta^2), so a constant-force, linear-ZMP interval has no discretization error, at any period.

Randomness: the noise seed is a numeric parameter of the Context (Drake's RandomSource pattern, as in
``systems/disturbances/_common.py``): period k draws from ``np.random.default_rng([seed, salt, k])``; Calc methods
only read state.

Frames: W world (z up). G the ground plane through the W origin (normal n).

Ports:
  input  zmp_command           3        commanded ZMP p_WZmp at t_k, m (IsMpc desired_zmp_position; z ignored)
  input  zmp_velocity_command  3        commanded ZMP velocity, m/s (IsMpc desired_zmp_velocity; z ignored)
  input  footstep_plan         abstract FootstepPlan the feet walk (support polygon and timing)
  input  external_force        3        F_W on the CoM, N (optional: zero when unconnected; z ignored)
  output com                   6        [p_WCom (m), v_WCom (m/s)] in W at the context time (z: h above the ground)
  output zmp                   3        realized ZMP p_WZmp at the context time, m, on the ground
  output ground_normal         3        unit normal n of the ground in W
  output lip_state             11       the discrete state (below)

State: discrete [p (2), v (2), z_lag (2, the noise-free lagged command), F (2), t_k, n (2, the noise)] at the last
update (m, m/s, m, N, s, m).
Parameters: seed (1), slope [slope_x_rad, slope_y_rad] (2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem, NumericParameterIndex, ValueProducer

from leglab.config import Check, validate_config
from leglab.models.g1 import SOLE_HALF_LENGTH, SOLE_HALF_WIDTH
from leglab.models.terrain import ground_normal
from leglab.systems.controllers.lip import GRAVITY
from leglab.systems.disturbances._common import MAX_SEED, SeedParameter, period_index, step_rng
from leglab.systems.planners.footstep_plan import FootstepPlan
from leglab.systems.plants.lip_support import SupportPolygons, nearest_in_polygon

_SALT = 0x11F0A1  # separates this stream from other seeded systems with the same seed
G1_MASS_KG = 33.3
"""Total mass of the legs-only G1, kg (docs: drake-facts.md "Robot models")."""

# discrete state layout (and of the "now" cache entry: [p, v, z realized, z_lag, n], Z = its realized ZMP)
P, V, ZL, F, TK, N = slice(0, 2), slice(2, 4), slice(4, 6), slice(6, 8), 8, slice(9, 11)
Z = slice(4, 6)
STATE_SIZE = 11


@dataclass
class LipPlantConfig:
    """The reduced-order plant (SI units). The CoM height h and gravity g come from IS-MPC's config (the builder
    passes them), so the LIP and its controller agree on the model."""

    mass_kg: float = G1_MASS_KG
    """Mass the external forces accelerate, kg."""
    sole_half_length: float = SOLE_HALF_LENGTH
    """Half length of a sole box (the ZMP limit), m."""
    sole_half_width: float = SOLE_HALF_WIDTH
    """Half width of a sole box, m."""
    zmp_lag_sec: float = 0.0
    """Time constant tau of the realized ZMP's first-order lag behind the command, s (0: none). Fit to logged G1 runs
    (spot and forward plans, no forces, measured ZMP against IS-MPC's desired ZMP every 0.01 s after 0.3 s): a lag of
    0.01 s (the G1's one-period delay) leaves the smallest residual, rms x/y 19.8/6.9 mm (forward) and 9.1/6.8 mm
    (spot); 0 gives 19.8/7.5 and 9.1/7.4, 0.05 gives 22.9/15.9 and 9.2/16.1. The rest is not a lag: see the noise."""
    zmp_noise_std_m: float = 0.0
    """Standard deviation of the Gaussian noise on the realized ZMP, per axis (W), m (0: none)."""
    zmp_noise_correlation_sec: float = 0.0
    """Correlation time of that noise, s: an Ornstein-Uhlenbeck process sampled every period, n_{k+1} = rho n_k +
    sqrt(1 - rho^2) std w_k, rho = exp(-T / this) (0: white, a new sample each period). Fit (the residual above, after
    the 0.01 s lag): lateral (y) std 6.8-6.9 mm with a lag-1 autocorrelation of 0.74-0.76 per 0.01 s (correlation
    time 32-36 ms); forward (x) std 9.1 mm (spot) / 19.8 mm (forward) with a correlation time of 0.25 / 0.6 s, a slow
    tracking error rather than noise. So a G1-like setting is zmp_lag_sec 0.01, zmp_noise_std_m 0.007,
    zmp_noise_correlation_sec 0.04 (both axes share std and time here); the defaults (0) are the ideal whole-body
    layer. With that setting nominal spot/forward still finish and a 20 N, 0.1 s lateral push at 3 s is lost (seeds
    0, 1), which the default LIP recovers (the G1 recovers about 25 N)."""
    force_gain: float = 1.0
    """Scale of the external force's effect on the CoM, - (1: F / m)."""
    slope_gravity_gain: float = 0.1
    """Scale of the in-plane gravity component on a slope, - (1: the full g_t, a pendulum balancing along the ground
    normal; 0: slopes only raise the ground). Fit to the G1 (forward plan, zero action, no forces, seed 0, fixed
    slopes [about x, about y] deg): the G1 finished 1/3, 3/1, 0/2, 2/0, 4/1, 1/4, 1/6.8 and failed 5.5/1 (2.1 s),
    6.8/1 (1.9 s), 8/1 (0.2 s); gain 0.1 gives the same pass/fail pattern (its failures come earlier: 0.7, 0.4,
    0.3 s), 0.05 and 0 pass 5.5/1 and 6.8/1, 0.2 fails 4/1, 1 fails every slope within 0.8 s."""
    seed: int = 0
    """Default noise seed (a Context parameter; ``set_seed``)."""

    def validate(self, check: Check) -> None:
        check.range("mass_kg", 1e-3, 1e6)
        check.range("sole_half_length", 0.0, 1.0)
        check.range("sole_half_width", 0.0, 1.0)
        check.range("zmp_lag_sec", 0.0, 10.0)
        check.range("zmp_noise_std_m", 0.0, 1.0)
        check.range("zmp_noise_correlation_sec", 0.0, 100.0)
        check.range("force_gain", 0.0, 100.0)
        check.range("slope_gravity_gain", 0.0, 100.0)
        check.range("seed", 0, MAX_SEED)


def lip_period(p: np.ndarray, v: np.ndarray, z0: np.ndarray, z1: np.ndarray, a_ext: np.ndarray, eta: float,
               T: float) -> tuple[np.ndarray, np.ndarray]:
    """(p, v) after T (s) of pddot = eta^2 (p - z) + a_ext with z moving linearly from z0 to z1 (per axis, exact).

    e = p - z + a_ext / eta^2 obeys eddot = eta^2 e (z is linear), so with zdot = (z1 - z0) / T:
    e(T) = e0 ch + (v0 - zdot) sh / eta and v(T) = zdot + e0 eta sh + (v0 - zdot) ch.
    """
    zdot = (z1 - z0) / T
    ch, sh = math.cosh(eta * T), math.sinh(eta * T)
    e0 = p - z0 + a_ext / eta**2
    de0 = v - zdot
    p1 = z1 - a_ext / eta**2 + e0 * ch + de0 * sh / eta
    v1 = zdot + e0 * eta * sh + de0 * ch
    return p1, v1


class LipPlant(SeedParameter, LeafSystem):
    """3D LIP driven by IS-MPC's ZMP command (see the module docstring)."""

    def __init__(self, config: LipPlantConfig | None = None, *, com_height_m: float, gravity: float = GRAVITY,
                 period_sec: float = 0.01, command_lookahead_sec: float = 0.0):
        """:param com_height_m: h, CoM height above the ground, m (IS-MPC's ``h``).
        :param gravity: g, m/s^2 (IS-MPC's ``g``).
        :param period_sec: T, the update period (noise sampling), s (the diagram's base period).
        :param command_lookahead_sec: how far ahead of the context time the ``zmp_command`` input is, s (IS-MPC's
            ``reference_lookahead``)."""
        super().__init__()
        self._config = config = config or LipPlantConfig()
        validate_config(config)
        if not (0.01 <= com_height_m <= 10.0 and 0.1 <= gravity <= 100.0 and 1e-4 <= period_sec <= 1.0
                and 0.0 <= command_lookahead_sec <= 1.0):
            raise ValueError(f"com_height_m={com_height_m!r}, gravity={gravity!r}, period_sec={period_sec!r}, "
                             f"command_lookahead_sec={command_lookahead_sec!r}; allowed: h in [0.01, 10] m, "
                             f"g in [0.1, 100] m/s^2, period in [1e-4, 1] s, lookahead in [0, 1] s")
        self._h, self._g, self._lookahead = float(com_height_m), float(gravity), float(command_lookahead_sec)
        self._period = float(period_sec)
        self._ground_memo: tuple = (None, None)
        self._polygons = SupportPolygons(config.sole_half_length, config.sole_half_width)
        self._state = self.DeclareDiscreteState(STATE_SIZE)
        self._seed_index = self.DeclareNumericParameter(BasicVector([float(config.seed)]))
        self._slope_index = self.DeclareNumericParameter(BasicVector([0.0, 0.0]))
        self._zmp_cmd_port = self.DeclareVectorInputPort("zmp_command", 3)
        self._zmp_vel_port = self.DeclareVectorInputPort("zmp_velocity_command", 3)
        self._plan_port = self.DeclareAbstractInputPort("footstep_plan", AbstractValue.Make(FootstepPlan()))
        self._force_port = self.DeclareVectorInputPort("external_force", 3)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)
        slope_ticket = self.numeric_parameter_ticket(NumericParameterIndex(self._slope_index))
        self._now = self.DeclareCacheEntry(
            "lip_now", ValueProducer(allocate=lambda: AbstractValue.Make(np.zeros(10)), calc=self._calc_now),
            prerequisites_of_calc={self.discrete_state_ticket(self._state), self.all_parameters_ticket(),
                                   self._zmp_cmd_port.ticket(), self._zmp_vel_port.ticket(), self._plan_port.ticket(),
                                   self.time_ticket()})
        deps = {self._now.ticket(), slope_ticket}
        self._com_port = self.DeclareVectorOutputPort("com", 6, self._calc_com, prerequisites_of_calc=deps)
        self._zmp_port = self.DeclareVectorOutputPort("zmp", 3, self._calc_zmp, prerequisites_of_calc=deps)
        self._normal_port = self.DeclareVectorOutputPort(
            "ground_normal", 3, lambda c, o: o.SetFromVector(self.ground_normal(c)), prerequisites_of_calc={slope_ticket})
        self._lip_port = self.DeclareStateOutputPort("lip_state", self._state)

    # ---- accessors ----------------------------------------------------------------------------------
    @property
    def config(self) -> LipPlantConfig:
        return self._config

    @property
    def com_height(self) -> float:
        return self._h

    def get_zmp_command_input_port(self):
        return self._zmp_cmd_port

    def get_zmp_velocity_command_input_port(self):
        return self._zmp_vel_port

    def get_footstep_plan_input_port(self):
        return self._plan_port

    def get_external_force_input_port(self):
        return self._force_port

    def get_com_output_port(self):
        return self._com_port

    def get_zmp_output_port(self):
        return self._zmp_port

    def get_ground_normal_output_port(self):
        return self._normal_port

    def get_lip_state_output_port(self):
        return self._lip_port

    # ---- context helpers ----------------------------------------------------------------------------
    def set_state(self, context, com_xy, com_velocity_xy=(0.0, 0.0), zmp_xy=None) -> None:
        """Sets the CoM (m), its velocity (m/s) and the realized ZMP (m; default under the CoM), W xy, at the
        context time (no held force)."""
        p = np.asarray(com_xy, float)[:2]
        z = p if zmp_xy is None else np.asarray(zmp_xy, float)[:2]
        context.SetDiscreteState(self._state, np.concatenate([p, np.asarray(com_velocity_xy, float)[:2], z,
                                                              [0.0, 0.0, context.get_time(), 0.0, 0.0]]))

    def set_slope(self, context, slope_x_rad: float, slope_y_rad: float) -> None:
        """Tilts the ground of this context (``models/terrain.py`` convention, rad)."""
        context.get_mutable_numeric_parameter(self._slope_index).SetFromVector([slope_x_rad, slope_y_rad])

    def slope(self, context) -> tuple[float, float]:
        s = context.get_numeric_parameter(self._slope_index).get_value()
        return float(s[0]), float(s[1])

    def _ground(self, context) -> tuple:
        """(n, eta, slope acceleration) of the context's slope: a memo of a pure function of the slope parameter (not
        of who asks)."""
        slope = self.slope(context)
        if slope != self._ground_memo[0]:
            n = ground_normal(slope_x_rad=slope[0], slope_y_rad=slope[1])
            g_W = np.array([0.0, 0.0, -self._g])
            acc = self._config.slope_gravity_gain * (g_W - (g_W @ n) * n)[:2]
            self._ground_memo = (slope, (n, math.sqrt(self._g * float(n[2]) / self._h), acc))
        return self._ground_memo[1]

    def ground_normal(self, context) -> np.ndarray:
        """Unit normal n of the ground in W."""
        return self._ground(context)[0]

    def eta(self, context) -> float:
        """eta = sqrt(g n_z / h), 1/s."""
        return self._ground(context)[1]

    def slope_acceleration(self, context) -> np.ndarray:
        """xy of the in-plane gravity component times slope_gravity_gain, m/s^2."""
        return self._ground(context)[2]

    # ---- calc and events ----------------------------------------------------------------------------
    def _calc_now(self, context, value) -> None:
        """[p, v, z, z_lag, n] (xy each: CoM, velocity, realized ZMP, noise-free lagged command, noise) at the context
        time t, from the state at t_k (see the module docstring)."""
        c = self._config
        x = context.get_discrete_state(self._state).get_value()
        t_k, t = float(x[TK]), context.get_time()
        tau = t - t_k
        plan = self._plan_port.Eval(context)
        n0 = x[N]
        if tau <= 1e-12:
            z = nearest_in_polygon(x[ZL] + n0, self._polygons(plan, t_k))
            value.set_value(np.concatenate([x[P], x[V], z, x[ZL], n0]))
            return
        zdc = np.asarray(self._zmp_vel_port.Eval(context))[:2]
        zc0 = np.asarray(self._zmp_cmd_port.Eval(context))[:2] - zdc * (tau + self._lookahead)  # command at t_k
        if c.zmp_lag_sec > 0.0:
            lag = c.zmp_lag_sec
            zl0 = x[ZL]
            zl1 = zc0 + zdc * (tau - lag) + (zl0 - zc0 + zdc * lag) * math.exp(-tau / lag)
        else:
            zl0, zl1 = zc0, zc0 + zdc * tau
        n1 = n0
        if c.zmp_noise_std_m > 0.0:
            rng = step_rng(self.get_seed(context), _SALT, period_index(t_k, self._period))
            rho = math.exp(-self._period / c.zmp_noise_correlation_sec) if c.zmp_noise_correlation_sec > 0 else 0.0
            n1 = rho * n0 + math.sqrt(1.0 - rho * rho) * c.zmp_noise_std_m * rng.normal(0.0, 1.0, 2)
        z0 = nearest_in_polygon(zl0 + n0, self._polygons(plan, t_k))
        z1 = nearest_in_polygon(zl1 + n1, self._polygons(plan, t))
        a_ext = self.slope_acceleration(context) + c.force_gain * x[F] / c.mass_kg
        p1, v1 = lip_period(x[P], x[V], z0, z1, a_ext, self.eta(context), tau)
        value.set_value(np.concatenate([p1, v1, z1, zl1, n1]))

    def _update(self, context, discrete_state) -> EventStatus:
        now = self._now.Eval(context)
        force = np.asarray(self._force_port.Eval(context))[:2] if self._force_port.HasValue(context) else (0.0, 0.0)
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            np.concatenate([now[0:4], now[6:8], force, [context.get_time()], now[8:10]]))
        return EventStatus.Succeeded()

    def _ground_height(self, context, xy: np.ndarray) -> tuple[float, np.ndarray]:
        """(z_G at xy, grad z_G) of the ground plane through the W origin."""
        n = self.ground_normal(context)
        grad = -n[:2] / n[2]
        return float(grad @ xy), grad

    def _calc_com(self, context, out) -> None:
        x = self._now.Eval(context)
        zg, grad = self._ground_height(context, x[P])
        out.SetFromVector([x[0], x[1], zg + self._h, x[2], x[3], float(grad @ x[V])])

    def _calc_zmp(self, context, out) -> None:
        x = self._now.Eval(context)
        zg, _ = self._ground_height(context, x[Z])
        out.SetFromVector([x[4], x[5], zg])
