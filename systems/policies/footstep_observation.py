r"""`FootstepObservation`: the footstep agent's observation (IS-MPC report, "Observations"), in the support-sole frame.

    S = [sigma_k, dt_r, p_c, pdot_c, p_z, pdot_c^r, p_z^r, L, sigma_{k+1}, sigma_{k+1}^r] (+ e_L) (+ delta)

All positions, velocities and angles are relative to the current support sole S (the measured sole of the
planner's support foot: origin at the sole centre, yaw of the foot, z up). Layout (``OBSERVATION_NAMES``,
25 entries; 27 with ``e_L``; 2 more with ``f_ext``, 3 more with ``delta``):

    0      sigma            support foot: +1 left, -1 right
    1      dt_r             remaining swing time, s (0 in double support)
    2:5    p_SCom           CoM position in S, m (z = height above the sole)
    5:8    v_SCom           CoM velocity in S, m/s
    8:10   p_SZmp           measured ZMP in S (x, y), m
    10:12  v_SComRef        IS-MPC CoM reference velocity in S (x, y), m/s
    12:14  p_SZmpRef        IS-MPC ZMP reference in S (x, y), m
    14:17  L_S              angular momentum about the support sole centre, expressed in S, kg m^2/s
    17:21  next             next footstep (the first not landed, as displaced): x, y (m), cos, sin of its
                            yaw relative to S
    21:25  next_nominal     the same footstep in the nominal plan: x, y, cos, sin
    25:27  e_L              L_des - L_S (x, y), kg m^2/s (only with an angular-momentum reference)
    next 2 f_ext            the external force estimate (`ExternalForceObserver`) in S (x, y), N; only with
                            ``observe_external_force``: what pushes the robot now, seen within a few plant steps
                            (the state it moves takes far longer to show it)
    last 3 delta            the live part of the next footstep's offset, `FootstepDisplacement.next_delta`: x, y
                            (m, in S) and theta (rad); only with ``observe_next_delta``. The rest of the offset
                            (committed at earlier touchdowns) is next - delta: without it the two cannot be told
                            apart, and an action that places the next footstep somewhere is not a function of the
                            observation.

The angular-momentum reference L_des(t) is a table (times, [L_x, L_y] in S) recorded from a nominal
IS-MPC run (``record_angular_momentum`` in leglab.training.tasks.humanoid_footstep); it is linearly interpolated in time.

Frames: W world (z up); S support sole (heading frame).

Ports:
  inputs
    support_foot              1     0 = left, 1 = right (planner)
    remaining_swing_time      1     s (planner)
    com                       6     [p_WCom, v_WCom], m, m/s, W (estimator)
    support_sole_pose         4     [x, y, z, yaw] of S in W, m, rad (estimator)
    zmp                       3     measured ZMP, m, W (estimator)
    desired_com_velocity      3     m/s, W (IS-MPC)
    desired_zmp_position      3     m, W (IS-MPC)
    angular_momentum_support  3     kg m^2/s, W (estimator)
    upcoming_footsteps        4K    [x, y, z, theta] of the footsteps not landed yet, W (planner)
    next_delta                3     m, m, rad, W (FootstepDisplacement; only with ``observe_next_delta``)
    external_force            3     N, W (ExternalForceObserver; only with ``observe_external_force``)
  output
    observation               25 (+2 with e_L, +2 with f_ext, +3 with delta)
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from leglab.errors import UsageError
from leglab.systems.planners.footstep_plan import LEFT, FootstepPlan

OBSERVATION_NAMES = (
    ["sigma", "dt_r", "p_c_x", "p_c_y", "p_c_z", "v_c_x", "v_c_y", "v_c_z", "p_z_x", "p_z_y", "v_ref_x", "v_ref_y",
     "p_zref_x", "p_zref_y", "L_x", "L_y", "L_z", "next_x", "next_y", "next_cos", "next_sin",
     "nom_x", "nom_y", "nom_cos", "nom_sin"])
"""Names of the 25 base entries (see the module docstring)."""
L_XY = slice(OBSERVATION_NAMES.index("L_x"), OBSERVATION_NAMES.index("L_y") + 1)
"""The angular momentum about the support sole, x and y (support frame), in the observation."""
E_L_NAMES = ["e_L_x", "e_L_y"]
E_L = slice(len(OBSERVATION_NAMES), len(OBSERVATION_NAMES) + len(E_L_NAMES))
"""Where e_L sits in the observation (with an angular-momentum reference)."""
F_EXT_NAMES = ["f_ext_x", "f_ext_y"]
"""Names of the external-force entries (with ``observe_external_force``: before the live offset's)."""
DELTA_NAMES = ["delta_x", "delta_y", "delta_theta"]
"""Names of the live-offset entries (with ``observe_next_delta``: the last three)."""

_VECTOR_INPUTS = (("support_foot", 1), ("remaining_swing_time", 1), ("com", 6), ("support_sole_pose", 4), ("zmp", 3),
                  ("desired_com_velocity", 3), ("desired_zmp_position", 3), ("angular_momentum_support", 3))


def _R_SW(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def pose_in_support(pose_W: np.ndarray, sole_W: np.ndarray) -> np.ndarray:
    """[x, y, cos, sin] of a footstep [x, y, z, theta] (W) relative to the sole [x, y, z, yaw] (W)."""
    R = _R_SW(sole_W[3])
    p = R @ (np.array([pose_W[0], pose_W[1], 0.0]) - np.array([sole_W[0], sole_W[1], 0.0]))
    d = float(pose_W[3] - sole_W[3])
    return np.array([p[0], p[1], np.cos(d), np.sin(d)])


def support_frame_observation(values: dict, nominal_next_W: np.ndarray, L_des_S: np.ndarray | None = None,
                              next_delta_W: np.ndarray | None = None,
                              external_force_W: np.ndarray | None = None) -> np.ndarray:
    """The observation vector from the input values (dict by port name), the nominal next footstep (W), the
    angular-momentum reference (2, S) or None, the live offset [dx, dy, dtheta] (W) or None, and the external force
    estimate (3, W) or None."""
    sole = np.asarray(values["support_sole_pose"], float)
    R = _R_SW(sole[3])
    o_W = sole[:3]
    com = np.asarray(values["com"], float)
    sigma = 1.0 if int(round(float(values["support_foot"][0]))) == LEFT else -1.0
    p_c = R @ (com[:3] - o_W)
    v_c = R @ com[3:6]
    p_z = (R @ (np.asarray(values["zmp"], float) - o_W))[:2]
    v_ref = (R @ np.asarray(values["desired_com_velocity"], float))[:2]
    p_zr = (R @ (np.asarray(values["desired_zmp_position"], float) - o_W))[:2]
    L = R @ np.asarray(values["angular_momentum_support"], float)
    nxt = pose_in_support(np.asarray(values["upcoming_footsteps"], float)[:4], sole)
    nom = pose_in_support(np.asarray(nominal_next_W, float), sole)
    parts = [[sigma, max(float(values["remaining_swing_time"][0]), 0.0)], p_c, v_c, p_z, v_ref, p_zr, L, nxt, nom]
    if L_des_S is not None:
        parts.append(np.asarray(L_des_S, float)[:2] - L[:2])
    if external_force_W is not None:
        parts.append((R @ np.asarray(external_force_W, float))[:2])
    if next_delta_W is not None:
        d = np.asarray(next_delta_W, float)
        parts.append([*(R[:2, :2] @ d[:2]), d[2]])
    return np.concatenate([np.asarray(p, float).ravel() for p in parts])


class FootstepObservation(LeafSystem):
    """The IS-MPC report observation in the support-sole frame (see the module docstring).

    :param nominal_plan: the nominal FootstepPlan (the nominal next footstep is looked up by time).
    :param num_displaced: K of the planner's ``upcoming_footsteps`` (4K).
    :param angular_momentum_reference: optional (times (n,), L_des (n, 2) in S) -> adds e_L.
    :param observe_next_delta: adds the ``next_delta`` input and the live offset (delta) entries.
    :param observe_external_force: adds the ``external_force`` input and the f_ext entries.
    """

    def __init__(self, nominal_plan: FootstepPlan, num_displaced: int = 6,
                 angular_momentum_reference: tuple[np.ndarray, np.ndarray] | None = None,
                 observe_next_delta: bool = False, observe_external_force: bool = False):
        super().__init__()
        self._plan = nominal_plan.with_footsteps(nominal_plan.footsteps)
        self._F = np.array(self._plan.footsteps, dtype=float)
        self._K = int(num_displaced)
        self._L_ref = None
        if angular_momentum_reference is not None:
            t, L = angular_momentum_reference
            t, L = np.asarray(t, float).reshape(-1), np.asarray(L, float).reshape(len(t), -1)
            if t.size < 1 or L.shape[1] < 2 or np.any(np.diff(t) <= 0):
                raise UsageError("angular_momentum_reference: needs increasing times (n,) and values (n, 2)")
            self._L_ref = (t, L[:, :2])
        self._inputs = {name: self.DeclareVectorInputPort(name, n) for name, n in _VECTOR_INPUTS}
        self._inputs["upcoming_footsteps"] = self.DeclareVectorInputPort("upcoming_footsteps", 4 * self._K)
        if observe_next_delta:
            self._inputs["next_delta"] = self.DeclareVectorInputPort("next_delta", 3)
        if observe_external_force:
            self._inputs["external_force"] = self.DeclareVectorInputPort("external_force", 3)
        self._size = len(self.names)
        self._out = self.DeclareVectorOutputPort("observation", self._size, self._calc,
                                                 prerequisites_of_calc={self.all_input_ports_ticket(),
                                                                        self.time_ticket()})

    @property
    def names(self) -> list[str]:
        return (list(OBSERVATION_NAMES) + (E_L_NAMES if self._L_ref is not None else [])
                + (F_EXT_NAMES if "external_force" in self._inputs else [])
                + (DELTA_NAMES if "next_delta" in self._inputs else []))

    @property
    def size(self) -> int:
        return self._size

    def get_input(self, name: str):
        """Input port by name (see the Ports block)."""
        return self._inputs[name]

    def get_observation_output_port(self):
        return self._out

    def nominal_next(self, t: float) -> np.ndarray:
        """Nominal pose [x, y, z, theta] (W) of the first footstep not landed at time t."""
        return self._F[min(self._plan.first_unlanded(t), self._F.shape[0] - 1)]

    def L_des(self, t: float) -> np.ndarray | None:
        if self._L_ref is None:
            return None
        times, L = self._L_ref
        return np.array([np.interp(t, times, L[:, 0]), np.interp(t, times, L[:, 1])])

    def _calc(self, context, output) -> None:
        values = {name: port.Eval(context) for name, port in self._inputs.items()}
        t = context.get_time()
        output.SetFromVector(support_frame_observation(values, self.nominal_next(t), self.L_des(t),
                                                       values.get("next_delta"), values.get("external_force")))
