"""Random external pushes on configured bodies (the humanoid protocol of the IS-MPC report).

Protocol (IS-MPC report, "Disturbances / Setup"): at every control period (default 0.01 s), with
probability ``probability_per_period`` (default 3 %), a force starts on a body drawn uniformly
from the configured list; its magnitude is uniform in [``magnitude_min_N``, ``magnitude_max_N``]
(default [30, 87] N) and its direction uniform on the unit sphere (or on the horizontal unit
circle with ``horizontal_only``, on the circle of a plane with ``plane_normal_W`` for planar
robots, or +-``axis_W`` with a random sign, e.g. a cart-pole's rail). It is held constant, in the world frame, for
``duration_sec`` (rounded to whole periods, at least one; default one period), applied at a
fixed point of the body (its origin unless ``points_B`` says otherwise). While a force is active
no new one starts; the period on which it ends may start the next one, so with the default
one-period duration every period is an independent Bernoulli trial.

Randomness: the seed is a numeric parameter of the Context (``set_seed`` / ``reset``); the
sample of period k comes from ``np.random.default_rng([seed, salt, k])`` in the periodic
discrete update and is kept in discrete state. Calc methods only read state.

Timing: the update at t_k = k * period sets the force for [t_k, t_k+1). A discrete plant
updating at the same instant t_k reads the value held before that update (Drake's simultaneous
discrete updates), so the plant feels each force one plant step later, for the same duration.

Frames: W world, B the pushed body, Bo its origin, Bq the application point.

Usage::

    from leglab.systems.disturbances.external_force_source import (
        ExternalForceConfig, ExternalForceSource)
    config = ExternalForceConfig(body_names=["torso_link", "pelvis", "left_ankle_roll_link",
                                             "right_ankle_roll_link"], seed=7)
    pushes = builder.AddNamedSystem("pushes", ExternalForceSource(config, plant))
    builder.Connect(pushes.get_spatial_forces_output_port(),
                    plant.get_applied_spatial_force_input_port())
    # leglab.training.drake_env.DrakeEnv reset_handler: a fresh seed from the env's generator
    def reset_handler(simulator, root_context, rng):
        pushes.reset(pushes.GetMyMutableContextFromRoot(root_context), rng)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import BasicVector, LeafSystem

from leglab.errors import UsageError
from leglab.config import Check, validate_config
from leglab.systems.disturbances._common import (MAX_SEED, SeedParameter, period_index, resolve_bodies,
                                                seed_from, step_rng)

_SALT = 0x5EED0F0C  # separates this stream from other seeded systems with the same seed

# discrete state layout
_SLOT, _F, _LEFT = 0, slice(1, 4), 4
_STATE_SIZE = 5


@dataclass
class ExternalForceConfig:
    """Random external forces (defaults: the IS-MPC report's humanoid protocol)."""

    body_names: list[str] = field(default_factory=list)
    """Names of the bodies that may be pushed (each drawn with equal probability)."""
    probability_per_period: float = 0.03
    """Probability that a force starts in a period while none is active, in [0, 1]."""
    period_sec: float = 0.01
    """Sampling (control) period, in seconds."""
    magnitude_min_N: float = 30.0
    """Smallest force magnitude, in newtons."""
    magnitude_max_N: float = 87.0
    """Largest force magnitude, in newtons."""
    duration_sec: float = 0.01
    """How long each force is held, in seconds (rounded to whole periods, at least one)."""
    horizontal_only: bool = False
    """Directions uniform on the horizontal circle (z = 0) instead of the sphere."""
    plane_normal_W: list[float] = field(default_factory=list)
    """If set: directions uniform on the circle of the plane with this normal (world frame),
    e.g. [0, 1, 0] for a planar robot moving in the x-z plane."""
    axis_W: list[float] = field(default_factory=list)
    """If set: directions +-axis (random sign; world frame), e.g. [1, 0, 0] for a cart-pole."""
    start_time_sec: float = 0.0
    """No force starts before this time, in seconds (lets a robot settle)."""
    seed: int = 0
    """Default seed (a Context parameter; change it with set_seed/reset)."""

    def validate(self, check: Check) -> None:
        check.range("probability_per_period", 0.0, 1.0)
        check.range("period_sec", 1e-6, 1e4)
        check.range("magnitude_max_N", 0.0, 1e6)
        check.range("magnitude_min_N", 0.0, self.magnitude_max_N)
        check.range("duration_sec", 1e-6, 1e4)
        check.range("start_time_sec", 0.0, 1e6)
        check.range("seed", 0, MAX_SEED)
        if isinstance(self.seed, float) and not self.seed.is_integer():
            check.fail("seed", f"needs an integer in [0, {MAX_SEED}]")
        modes = [bool(self.horizontal_only), len(self.plane_normal_W) > 0, len(self.axis_W) > 0]
        if sum(modes) > 1:
            check.fail("horizontal_only", "horizontal_only, plane_normal_W and axis_W are exclusive; set at most one")
        for name in ("plane_normal_W", "axis_W"):
            vector = getattr(self, name)
            if len(vector) and (len(vector) != 3 or not np.linalg.norm(np.asarray(vector, dtype=float)) > 0):
                check.fail(name, "allowed: [] or a non-zero 3-vector")
        if isinstance(self.body_names, str):
            check.fail("body_names", "allowed: a list of body names")


class ExternalForceSource(SeedParameter, LeafSystem):
    """Random pushes: a seeded, periodic, event-updated source of ExternallyAppliedSpatialForce.

    Ports:
        spatial_forces (output, abstract): list[ExternallyAppliedSpatialForce], empty or one
            force F_Bq_W (N, world frame, no torque) at p_BoBq_B (m, body frame); connect to
            ``plant.get_applied_spatial_force_input_port()`` (or a SpatialForceConcatenator).
        force_W (output, 3): the current force, N, world frame (zeros when none).
        active_body (output, 1): BodyIndex of the pushed body as a float, or -1.

    State: discrete [slot (index into the body list, -1 idle), F_W (3, N), periods left].
    Parameter: seed (one double holding an integer).
    """

    def __init__(
        self,
        config: ExternalForceConfig,
        plant=None,
        *,
        body_indices: Sequence[BodyIndex] | None = None,
        model_instance=None,
        points_B: Sequence[Sequence[float]] | None = None,
    ):
        """
        :param config: the protocol; ``config.body_names`` are looked up in ``plant`` unless
            ``body_indices`` is given (then ``plant`` may be None and the names are ignored).
        :param plant: the MultibodyPlant the forces go to (only used to resolve names; not kept).
        :param body_indices: the bodies to push, instead of names.
        :param model_instance: restricts the name lookup to one model instance.
        :param points_B: application point p_BoBq_B (m) per body, in the same order; default origins.
        """
        super().__init__()
        validate_config(config)
        self._config = _copy(config)
        self._basis = _direction_basis(config)
        if body_indices is not None:
            self._bodies = [BodyIndex(int(b)) for b in body_indices]
        else:
            if plant is None:
                raise UsageError("ExternalForceSource needs a plant to look up body_names (or body_indices)")
            self._bodies = resolve_bodies(plant, config.body_names, model_instance)
        if not self._bodies:
            raise UsageError("body_names=[] is not allowed; allowed: at least one body name")
        if points_B is None:
            self._points_B = [np.zeros(3) for _ in self._bodies]
        else:
            if len(points_B) != len(self._bodies):
                raise UsageError(
                    f"points_B has {len(points_B)} entries; allowed: one per body ({len(self._bodies)})"
                )
            self._points_B = [np.asarray(p, dtype=float).reshape(3) for p in points_B]
        self._steps = max(1, int(round(config.duration_sec / config.period_sec)))

        self._seed_index = self.DeclareNumericParameter(BasicVector([float(config.seed)]))
        initial = np.zeros(_STATE_SIZE)
        initial[_SLOT] = -1.0
        self._state_index = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(config.period_sec, 0.0, self._update)

        self._spatial_forces_port = self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc={self.xd_ticket()},
        )
        self._force_port = self.DeclareVectorOutputPort(
            "force_W", 3, self._calc_force, prerequisites_of_calc={self.xd_ticket()}
        )
        self._active_body_port = self.DeclareVectorOutputPort(
            "active_body", 1, self._calc_active_body, prerequisites_of_calc={self.xd_ticket()}
        )

    # ---- accessors -------------------------------------------------------------------------
    def get_spatial_forces_output_port(self):
        return self._spatial_forces_port

    def get_force_output_port(self):
        return self._force_port

    def get_active_body_output_port(self):
        return self._active_body_port

    def body_indices(self) -> list[BodyIndex]:
        """The bodies that may be pushed, in configuration order."""
        return list(self._bodies)

    def duration_periods(self) -> int:
        """How many periods each force is held."""
        return self._steps

    def config(self) -> ExternalForceConfig:
        return _copy(self._config)

    # ---- seeding ---------------------------------------------------------------------------
    def reset(self, context, rng_or_seed: "int | np.random.Generator") -> None:
        """Gym reset hook: reseeds (an int, or a seed drawn from a Generator) and clears any force."""
        self.set_seed(context, seed_from(rng_or_seed))
        state = np.zeros(_STATE_SIZE)
        state[_SLOT] = -1.0
        context.SetDiscreteState(self._state_index, state)

    # ---- events and outputs ----------------------------------------------------------------
    def _update(self, context, discrete_state) -> None:
        config = self._config
        x = context.get_discrete_state(self._state_index).get_value()
        new = discrete_state.get_mutable_vector(self._state_index)
        if x[_SLOT] >= 0 and x[_LEFT] > 1:
            value = x.copy()
            value[_LEFT] -= 1
            new.SetFromVector(value)
            return
        value = np.zeros(_STATE_SIZE)
        value[_SLOT] = -1.0
        t = context.get_time()
        if t >= config.start_time_sec - 1e-9 * config.period_sec:
            k = period_index(t, config.period_sec)
            rng = step_rng(self.get_seed(context), _SALT, k)
            if rng.random() < config.probability_per_period:
                slot = int(rng.integers(len(self._bodies)))
                magnitude = rng.uniform(config.magnitude_min_N, config.magnitude_max_N)
                value[_SLOT] = slot
                value[_F] = magnitude * _random_direction(rng, self._basis)
                value[_LEFT] = self._steps
        new.SetFromVector(value)

    def _calc_spatial_forces(self, context, output) -> None:
        x = context.get_discrete_state(self._state_index).get_value()
        forces = []
        if x[_SLOT] >= 0:
            slot = int(x[_SLOT])
            force = ExternallyAppliedSpatialForce()
            force.body_index = self._bodies[slot]
            force.p_BoBq_B = self._points_B[slot]
            force.F_Bq_W = SpatialForce(np.zeros(3), x[_F].copy())
            forces.append(force)
        output.set_value(forces)

    def _calc_force(self, context, output) -> None:
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector(x[_F] if x[_SLOT] >= 0 else np.zeros(3))

    def _calc_active_body(self, context, output) -> None:
        x = context.get_discrete_state(self._state_index).get_value()
        output.SetAtIndex(0, float(int(self._bodies[int(x[_SLOT])])) if x[_SLOT] >= 0 else -1.0)


def _copy(config: ExternalForceConfig) -> ExternalForceConfig:
    return dataclasses.replace(
        config,
        body_names=list(config.body_names),
        plane_normal_W=list(config.plane_normal_W),
        axis_W=list(config.axis_W),
    )


def _direction_basis(config: ExternalForceConfig) -> np.ndarray | None:
    """None: sphere; one row: an axis (random sign); two rows: an orthonormal basis of a plane."""
    if len(config.axis_W):
        axis = np.asarray(config.axis_W, dtype=float)
        return (axis / np.linalg.norm(axis))[None, :]
    normal = None
    if config.horizontal_only:
        normal = np.array([0.0, 0.0, 1.0])
    elif len(config.plane_normal_W):
        normal = np.asarray(config.plane_normal_W, dtype=float)
        normal = normal / np.linalg.norm(normal)
    if normal is None:
        return None
    if abs(normal[2]) > 0.9:
        e1 = np.cross([0.0, 1.0, 0.0], normal)
    else:
        e1 = np.cross(normal, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    return np.vstack([e1, e2])


def _random_direction(rng: np.random.Generator, basis: np.ndarray | None) -> np.ndarray:
    """A unit vector: uniform on the sphere (normalized Gaussian), on a plane's circle, or +-axis."""
    if basis is not None and basis.shape[0] == 1:
        return basis[0] * (1.0 if rng.random() < 0.5 else -1.0)
    if basis is not None:
        angle = rng.uniform(0.0, 2.0 * np.pi)
        return np.cos(angle) * basis[0] + np.sin(angle) * basis[1]
    while True:
        v = rng.standard_normal(3)
        n = np.linalg.norm(v)
        if n > 1e-9:
            return v / n
