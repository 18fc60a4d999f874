"""`WalkingStateEstimator`: the quantities a walking controller and a footstep agent observe.

From the plant state and the plant's contact results it computes the CoM position/velocity, the measured
ZMP (centre of pressure of the contact forces on the feet), the normal force on each foot, the angular
momentum about the CoM and about the support sole, and the same quantities in the support-sole frame.

Measured ZMP: with contact points p_i and forces f_i (on the feet, in W), on the horizontal plane through
the force-weighted mean height h of the points,
    x_zmp = sum(x_i fz_i - (z_i - h) fx_i) / sum fz_i,   y_zmp = sum(y_i fz_i - (z_i - h) fy_i) / sum fz_i.
With no normal force (both feet in the air) the ZMP output is the CoM ground projection.

Frames: W world (z up); S support sole frame (origin at the sole centre, yaw of the foot, z up: the sole's
roll and pitch are ignored so that S is a heading frame); Com centre of mass.

Ports:
  inputs
    plant_state             nq+nv     plant positions then velocities.
    contact_results         abstract  the plant's ContactResults (point contacts).
    support_foot            1         0 = left, 1 = right (optional: if unconnected the foot carrying the
                                      larger normal force).
  outputs
    com                     6         [p_WCom (m), v_WCom (m/s)] in W.
    zmp                     3         measured ZMP p_WZmp (m) in W.
    foot_normal_forces      2         total contact normal force on the left and right foot (N).
    contact_force           3         total contact force of the ground on the feet (N, W), over the plant step
                                      that ended at the current state (the plant's sampled contact results).
    angular_momentum_com    3         L_WCom (kg m^2/s): angular momentum about the CoM, in W.
    angular_momentum_support 3        L_WSo: angular momentum about the support sole centre, in W.
    support_sole_pose       4         [x, y, z, yaw] of S in W (m, rad).
    com_in_support          6         [p_SCom, v_SCom] expressed in S (m, m/s).
    zmp_in_support          3         p_SZmp expressed in S (m).
    feet_poses              8         [x, y, z, yaw] of the left then right sole frame in W (m, rad).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.systems.framework import LeafSystem, ValueProducer


def _yaw_rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def measured_zmp(points_W: np.ndarray, forces_W: np.ndarray) -> tuple[np.ndarray, float]:
    """(p_WZmp, total normal force) of point forces (n, 3) at points (n, 3); ZMP is NaN if no normal force."""
    points_W = np.asarray(points_W, float).reshape(-1, 3)
    forces_W = np.asarray(forces_W, float).reshape(-1, 3)
    fz = forces_W[:, 2]
    total = float(fz.sum())
    if total <= 1e-6:
        return np.full(3, np.nan), total
    h = float(points_W[:, 2] @ fz) / total
    dz = points_W[:, 2] - h
    x = float(points_W[:, 0] @ fz - dz @ forces_W[:, 0]) / total
    y = float(points_W[:, 1] @ fz - dz @ forces_W[:, 1]) / total
    return np.array([x, y, h]), total


class SharedPlantContext:
    """One scratch plant Context for the systems of a diagram that compute kinematics from the plant state (the
    walking estimator, reference, torso-up signal and inverse-dynamics QP): ``at(x)`` writes the state only when it
    differs from the last one written, so the plant's kinematics caches in that Context (poses, velocities) are
    computed once per state rather than once per system. It is a memo of the state values, not of who asks: use it
    for one simulation at a time (as each system's own scratch Context before it)."""

    def __init__(self, plant: MultibodyPlant):
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self._x = None

    def at(self, x: np.ndarray):
        """The scratch plant Context at state x = [q; v] (not to be modified by the caller)."""
        prev = self._x
        if prev is None or prev.shape != x.shape or not (prev == x).all():  # np.array_equal, without its overhead
            self.plant.SetPositionsAndVelocities(self.context, x)
            self._x = np.array(x, dtype=float)
        return self.context


class WalkingStateEstimator(LeafSystem):
    """CoM, measured ZMP, angular momentum and support-frame quantities (see the module docstring).

    A scratch plant context lives in the system object (use one instance per simulator).
    """

    def __init__(self, plant: MultibodyPlant, foot_bodies, sole_center_F: np.ndarray,
                 plant_context: SharedPlantContext | None = None):
        """:param plant_context: a scratch plant Context shared with other systems of the diagram (its own when
            None)."""
        super().__init__()
        self._plant = plant
        self._kin = plant_context or SharedPlantContext(plant)
        self._feet = list(foot_bodies)
        self._foot_index = {int(b.index()): i for i, b in enumerate(self._feet)}
        self._X_FS = RigidTransform(np.asarray(sole_center_F, float))
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("plant_state", nx)
        self._contact_port = self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        self._support_port = self.DeclareVectorInputPort("support_foot", 1)
        # Three cache entries, so that each output computes only what it needs (a walking controller reads the CoM
        # and the feet every period, the rest only when logged or observed): the kinematics (plant state), the
        # contact forces (contact results), and what also depends on the support foot.
        def entry(name, calc, prerequisites):
            return self.DeclareCacheEntry(name, ValueProducer(allocate=lambda: AbstractValue.Make(dict()), calc=calc),
                                          prerequisites_of_calc=prerequisites)

        self._kin_cache = entry("kinematics", self._calc_kinematics, {self._state_port.ticket()})
        self._contact_cache = entry("contact", self._calc_contact, {self._contact_port.ticket()})
        self._cache = entry("estimate", self._calc_estimate,
                            {self._kin_cache.ticket(), self._contact_cache.ticket(), self._support_port.ticket(),
                             self._state_port.ticket()})

        def out(name, size, key, cache):
            return self.DeclareVectorOutputPort(
                name, size, lambda c, o: o.SetFromVector(cache.Eval(c)[key]), prerequisites_of_calc={cache.ticket()})

        self._com_port = out("com", 6, "com", self._kin_cache)
        self._zmp_port = out("zmp", 3, "zmp", self._cache)
        self._fn_port = out("foot_normal_forces", 2, "fn", self._contact_cache)
        self._f_total_port = out("contact_force", 3, "f_total", self._contact_cache)
        self._L_com_port = out("angular_momentum_com", 3, "L_com", self._cache)
        self._L_sup_port = out("angular_momentum_support", 3, "L_sup", self._cache)
        self._sup_pose_port = out("support_sole_pose", 4, "sup_pose", self._cache)
        self._com_s_port = out("com_in_support", 6, "com_s", self._cache)
        self._zmp_s_port = out("zmp_in_support", 3, "zmp_s", self._cache)
        self._feet_port = out("feet_poses", 8, "feet", self._kin_cache)

    # ----- accessors
    def get_state_input_port(self):
        return self._state_port

    def get_contact_results_input_port(self):
        return self._contact_port

    def get_support_foot_input_port(self):
        return self._support_port

    def get_com_output_port(self):
        return self._com_port

    def get_zmp_output_port(self):
        return self._zmp_port

    def get_foot_normal_forces_output_port(self):
        return self._fn_port

    def get_contact_force_output_port(self):
        return self._f_total_port

    def get_angular_momentum_com_output_port(self):
        return self._L_com_port

    def get_angular_momentum_support_output_port(self):
        return self._L_sup_port

    def get_support_sole_pose_output_port(self):
        return self._sup_pose_port

    def get_com_in_support_output_port(self):
        return self._com_s_port

    def get_zmp_in_support_output_port(self):
        return self._zmp_s_port

    def get_feet_poses_output_port(self):
        return self._feet_port

    # ----- computation
    def _foot_forces(self, contact: ContactResults):
        """Contact points (n, 3), forces on the feet (n, 3) and per-foot normal force totals."""
        points, forces, feet = [], [], []
        index = self._foot_index
        for i in range(contact.num_point_pair_contacts()):
            info = contact.point_pair_contact_info(i)
            b = int(info.bodyB_index())
            if b in index:
                forces.append(info.contact_force())
                feet.append(index[b])
            else:
                a = int(info.bodyA_index())
                if a not in index:
                    continue
                forces.append(-info.contact_force())
                feet.append(index[a])
            points.append(info.contact_point())
        points, forces = np.array(points).reshape(-1, 3), np.array(forces).reshape(-1, 3)
        fn = np.zeros(len(self._feet))
        for k, fz in zip(feet, forces[:, 2]):  # in contact order, as a running sum per foot
            fn[k] += fz
        return points, forces, fn

    def _calc_kinematics(self, context, value) -> None:
        """CoM position and velocity, and the sole poses, from the plant state."""
        plant = self._plant
        ctx = self._kin.at(self._state_port.Eval(context))
        p_com = plant.CalcCenterOfMassPositionInWorld(ctx)
        v_com = plant.CalcCenterOfMassTranslationalVelocityInWorld(ctx)
        feet = []
        for body in self._feet:
            X_WS = plant.EvalBodyPoseInWorld(ctx, body) @ self._X_FS
            yaw = RollPitchYaw(X_WS.rotation()).yaw_angle()
            feet.append(np.concatenate([X_WS.translation(), [yaw]]))
        value.set_value({"p_com": p_com, "v_com": v_com, "com": np.concatenate([p_com, v_com]), "feet_list": feet,
                         "feet": np.concatenate(feet)})

    def _calc_contact(self, context, value) -> None:
        """Per-foot normal forces and the measured ZMP (NaN without normal force), from the contact results."""
        points, forces, fn = self._foot_forces(self._contact_port.Eval(context))
        zmp, _ = measured_zmp(points, forces)
        value.set_value({"fn": fn, "zmp": zmp, "f_total": forces.sum(axis=0)})

    def _calc_estimate(self, context, value) -> None:
        """The outputs that depend on the support foot, and the angular momenta (the other outputs as well)."""
        plant = self._plant
        kin, contact = self._kin_cache.Eval(context), self._contact_cache.Eval(context)
        p_com, v_com, feet, fn, zmp = kin["p_com"], kin["v_com"], kin["feet_list"], contact["fn"], contact["zmp"]
        if self._support_port.HasValue(context):
            support = int(round(float(self._support_port.Eval(context)[0])))
        else:
            support = int(np.argmax(fn))
        support = min(max(support, 0), len(self._feet) - 1)
        sup = feet[support]
        if not np.isfinite(zmp).all():
            zmp = np.array([p_com[0], p_com[1], sup[2]])
        ctx = self._kin.at(self._state_port.Eval(context))
        L_com = plant.CalcSpatialMomentumInWorldAboutPoint(ctx, p_com).rotational()
        L_sup = plant.CalcSpatialMomentumInWorldAboutPoint(ctx, sup[:3]).rotational()
        R_WS = _yaw_rotation(sup[3])
        value.set_value({
            "com": kin["com"],
            "zmp": zmp,
            "fn": fn,
            "L_com": np.asarray(L_com),
            "L_sup": np.asarray(L_sup),
            "sup_pose": sup,
            "com_s": np.concatenate([R_WS.T @ (p_com - sup[:3]), R_WS.T @ v_com]),
            "zmp_s": R_WS.T @ (zmp - sup[:3]),
            "feet": kin["feet"],
        })
