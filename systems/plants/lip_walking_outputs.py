"""`LipWalkingOutputs`: the walking estimator's outputs for a `LipPlant` (what `WalkingStateEstimator` gives for
the G1), so that the footstep agent's systems read the same signals from either model.

  * Feet: from the footstep plan the feet walk (``systems/plants/lip_support.py``): landed soles on their
    footsteps, the swing sole moving between footsteps with a ``step_height`` sine lift; z = ground height + lift.
  * Support sole pose: the sole of the ``support_foot`` input (the planner's), as for the G1.
  * Angular momentum: a LIP is a point mass with no centroidal angular momentum (its model assumes Ldot_c = 0), so
    ``angular_momentum_com`` is zero and ``angular_momentum_support`` is the point mass's moment about the support
    sole centre, m (p_Com - p_So) x v_Com (the G1 estimator's quantity without its centroidal part).
  * Foot normal forces: m g n_z on the support sole in single support; in double support split between the two
    soles by where the ZMP lies along the segment between their centres.
  * ``leg_up``: the unit vector from the support polygon's point nearest to the CoM (at the ground) to the CoM
    (at height h): the inclination of the pendulum's virtual leg. `WalkingMonitor` reads it as its ``torso_up``,
    so a fall is "the CoM more than h tan(max_torso_tilt) outside the support polygon".

Frames: W world (z up); S support sole frame (sole centre, foot yaw, z up); Com centre of mass.

Ports:
  inputs
    com                       6         [p_WCom (m), v_WCom (m/s)] in W (LipPlant.com)
    zmp                       3         realized ZMP p_WZmp, m (LipPlant.zmp)
    ground_normal             3         ground normal n in W (LipPlant.ground_normal)
    footstep_plan             abstract  FootstepPlan the feet walk
    support_foot              1         0 = left, 1 = right (planner)
  outputs
    support_sole_pose         4         [x, y, z, yaw] of S in W (m, rad)
    com_in_support            6         [p_SCom, v_SCom] expressed in S (m, m/s)
    zmp_in_support            3         p_SZmp expressed in S (m)
    feet_poses                8         [x, y, z, yaw] of the left then right sole in W (m, rad)
    foot_normal_forces        2         left, right, N
    angular_momentum_com      3         zero (LIP), kg m^2/s
    angular_momentum_support  3         m (p_Com - p_So) x v_Com in W, kg m^2/s
    leg_up                    3         unit vector (see above), W
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from leglab.systems.controllers.lip import GRAVITY
from leglab.systems.planners.footstep_plan import FootstepPlan
from leglab.systems.plants.lip_support import SupportPolygons, feet_poses, nearest_in_polygon, support_soles


def _R_WS(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class LipWalkingOutputs(LeafSystem):
    """Estimator-like outputs of a LIP walking on a footstep plan (see the module docstring)."""

    def __init__(self, *, mass_kg: float, com_height_m: float, sole_half_length: float, sole_half_width: float,
                 step_height: float = 0.06, gravity: float = GRAVITY):
        """:param mass_kg: m, kg. :param com_height_m: h, m. :param sole_half_length: sole box half length, m.
        :param sole_half_width: half width, m. :param step_height: swing lift, m. :param gravity: g, m/s^2."""
        super().__init__()
        self._m, self._h, self._g = float(mass_kg), float(com_height_m), float(gravity)
        self._lift = float(step_height)
        self._polygons = SupportPolygons(sole_half_length, sole_half_width)
        self._com_port = self.DeclareVectorInputPort("com", 6)
        self._zmp_port = self.DeclareVectorInputPort("zmp", 3)
        self._normal_port = self.DeclareVectorInputPort("ground_normal", 3)
        self._plan_port = self.DeclareAbstractInputPort("footstep_plan", AbstractValue.Make(FootstepPlan()))
        self._support_port = self.DeclareVectorInputPort("support_foot", 1)
        deps = {self._com_port.ticket(), self._zmp_port.ticket(), self._normal_port.ticket(), self._plan_port.ticket(),
                self._support_port.ticket(), self.time_ticket()}
        self._feet_cache = self.DeclareCacheEntry(
            "feet", ValueProducer(allocate=lambda: AbstractValue.Make(dict()), calc=self._calc_feet),
            prerequisites_of_calc={self._normal_port.ticket(), self._plan_port.ticket(), self.time_ticket()})
        self._cache = self.DeclareCacheEntry(
            "estimate", ValueProducer(allocate=lambda: AbstractValue.Make(dict()), calc=self._calc_estimate),
            prerequisites_of_calc=deps | {self._feet_cache.ticket()})

        def out(name, size, key, cache):
            return self.DeclareVectorOutputPort(
                name, size, lambda c, o: o.SetFromVector(cache.Eval(c)[key]), prerequisites_of_calc={cache.ticket()})

        self._ports = {name: out(name, size, name, cache) for name, size, cache in (
            ("support_sole_pose", 4, self._cache), ("com_in_support", 6, self._cache),
            ("zmp_in_support", 3, self._cache), ("feet_poses", 8, self._feet_cache),
            ("foot_normal_forces", 2, self._cache), ("angular_momentum_com", 3, self._cache),
            ("angular_momentum_support", 3, self._cache), ("leg_up", 3, self._cache))}

    # ---- accessors ----------------------------------------------------------------------------------
    def get_com_input_port(self):
        return self._com_port

    def get_zmp_input_port(self):
        return self._zmp_port

    def get_ground_normal_input_port(self):
        return self._normal_port

    def get_footstep_plan_input_port(self):
        return self._plan_port

    def get_support_foot_input_port(self):
        return self._support_port

    def get_feet_poses_output_port(self):
        return self._ports["feet_poses"]

    def get_leg_up_output_port(self):
        return self._ports["leg_up"]

    # ---- calc ---------------------------------------------------------------------------------------
    def _calc_feet(self, context, value) -> None:
        n = np.asarray(self._normal_port.Eval(context))
        plan = self._plan_port.Eval(context)
        feet = feet_poses(plan, context.get_time(), self._lift)
        feet[:, 2] += -(feet[:, :2] @ n[:2]) / n[2]  # the plan's z = 0 onto the ground plane
        value.set_value({"feet_list": feet, "feet_poses": feet.ravel()})

    def _calc_estimate(self, context, value) -> None:
        t = context.get_time()
        com = np.asarray(self._com_port.Eval(context))
        zmp = np.asarray(self._zmp_port.Eval(context))
        n = np.asarray(self._normal_port.Eval(context))
        plan = self._plan_port.Eval(context)
        feet = self._feet_cache.Eval(context)["feet_list"]
        support = min(max(int(round(float(self._support_port.Eval(context)[0]))), 0), 1)
        sup = feet[support]
        p, v = com[:3], com[3:]
        R = _R_WS(float(sup[3]))
        r = p - sup[:3]
        weight = self._m * self._g * float(n[2])
        fn = np.zeros(2)
        idx = support_soles(plan, t)
        if len(idx) == 1:
            fn[int(plan.feet[idx[0]])] = weight
        else:
            a, b = plan.footsteps[idx[0], :2], plan.footsteps[idx[1], :2]
            d = b - a
            w = min(max(float((zmp[:2] - a) @ d) / max(float(d @ d), 1e-12), 0.0), 1.0)
            fn[int(plan.feet[idx[0]])], fn[int(plan.feet[idx[1]])] = (1.0 - w) * weight, w * weight
        q = nearest_in_polygon(p[:2], self._polygons(plan, t))
        leg = np.array([p[0] - q[0], p[1] - q[1], self._h])
        value.set_value({
            "support_sole_pose": sup,
            "com_in_support": np.concatenate([R.T @ r, R.T @ v]),
            "zmp_in_support": R.T @ (zmp - sup[:3]),
            "foot_normal_forces": fn,
            "angular_momentum_com": np.zeros(3),
            "angular_momentum_support": self._m * np.array([r[1] * v[2] - r[2] * v[1], r[2] * v[0] - r[0] * v[2],
                                                            r[0] * v[1] - r[1] * v[0]]),
            "leg_up": leg / np.linalg.norm(leg),
        })
