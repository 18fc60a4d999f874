"""WalkingReference: the MPC and swing-foot references as the inverse-dynamics QP's inputs (G1 walking)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.systems.framework import LeafSystem, ValueProducer

from leglab.models.g1 import SOLE_CENTER_F
from leglab.systems.estimators.walking_state_estimator import SharedPlantContext
from leglab.systems.planners.footstep_plan import LEFT, RIGHT


class WalkingReference(LeafSystem):
    """Turns the MPC and swing-foot references into the inverse-dynamics QP's inputs.

    Swing-sole references come from the SwingFootTrajectory system's outputs. With ``terrain_follow`` the ground is taken to be the plane of
    the support sole (the only ground knowledge the controllers have: the robot's own foot): swing-sole
    targets are lifted onto that plane (height, and its slope in the sole velocity/acceleration) and get the
    support sole's roll and pitch; the CoM height reference is h above that plane at the CoM's xy (so it
    does not step when the support changes on a slope). Contact mode from the swing law; torso yaw = mean
    of the two sole yaw references.

    Ports:
      inputs   com_position, com_velocity, com_acceleration (3 each, W; from IsMpc), support_foot (1: 0 left /
               1 right), plant_state (nq+nv), {left,right}_foot_{pose,velocity,acceleration} (6 each, W;
               from SwingFootTrajectory), {left,right}_foot_in_contact (1); or, instead of those eight,
               foot_references (abstract: SwingFootTrajectory.foot_references, read when connected)
      outputs  com_desired (9), left_foot_desired (18), right_foot_desired (18), contact_mode (2),
               torso_desired (3) -- the InverseDynamicsQp layouts.
    """

    def __init__(self, plant, foot_bodies, com_height: float, terrain_follow: bool = True,
                 plant_context: SharedPlantContext | None = None):
        """:param plant_context: a scratch plant Context shared with other systems of the diagram (its own when
            None)."""
        super().__init__()
        self._h = float(com_height)
        self._follow = bool(terrain_follow)
        self._plant = plant
        self._kin = plant_context or SharedPlantContext(plant)
        self._feet = foot_bodies
        self._foot_in = {(foot, kind): self.DeclareVectorInputPort(f"{side}_foot_{kind}", 1 if kind == "in_contact" else 6)
                         for foot, side in ((LEFT, "left"), (RIGHT, "right"))
                         for kind in ("pose", "velocity", "acceleration", "in_contact")}
        self._p = {n: self.DeclareVectorInputPort(n, 3) for n in ("com_position", "com_velocity", "com_acceleration")}
        # optional: the same four swing references of both feet in one value (SwingFootTrajectory.foot_references);
        # when connected it is read instead of the eight vector inputs
        self._foot_refs = self.DeclareAbstractInputPort("foot_references", AbstractValue.Make(dict()))
        self._support = self.DeclareVectorInputPort("support_foot", 1)
        self._state = self.DeclareVectorInputPort("plant_state", plant.num_positions() + plant.num_velocities())
        self._cache = self.DeclareCacheEntry(
            "references", ValueProducer(allocate=lambda: AbstractValue.Make(dict()), calc=self._calc),
            prerequisites_of_calc={self.all_input_ports_ticket(), self.time_ticket()})
        deps = {self._cache.ticket()}

        def out(name, size, key):
            return self.DeclareVectorOutputPort(name, size, lambda c, o: o.SetFromVector(self._cache.Eval(c)[key]),
                                                prerequisites_of_calc=deps)

        self._com_out = out("com_desired", 9, "com")
        self._foot_out = [out("left_foot_desired", 18, LEFT), out("right_foot_desired", 18, RIGHT)]
        self._contact_out = out("contact_mode", 2, "contact")
        self._torso_out = out("torso_desired", 3, "torso")

    def _ground(self, context) -> tuple[np.ndarray, np.ndarray, RotationMatrix]:
        """(support sole centre p_WSo, ground normal n_W, tilt rotation) as measured from the support sole."""
        if not self._follow:
            return np.zeros(3), np.array([0.0, 0.0, 1.0]), RotationMatrix()
        support = int(round(float(self._support.Eval(context)[0])))
        X = self._plant.EvalBodyPoseInWorld(self._kin.at(self._state.Eval(context)), self._feet[support])
        R = X.rotation().matrix()
        p = R @ SOLE_CENTER_F + X.translation()
        rpy = RollPitchYaw(X.rotation())
        return p, R[:, 2].copy(), RotationMatrix(RollPitchYaw(rpy.roll_angle(), rpy.pitch_angle(), 0.0))

    def _calc(self, context, value) -> None:
        p_s, n, R_tilt = self._ground(context)
        z = float(p_s[2])
        slope = -n[:2] / n[2]  # dz/dx, dz/dy of the ground plane through the support sole
        p = np.array(self._p["com_position"].Eval(context))
        v = np.array(self._p["com_velocity"].Eval(context))
        a = np.array(self._p["com_acceleration"].Eval(context))
        # h above the support plane under the CoM: continuous across support changes on a uniform slope
        # (both soles on one plane), where "h above the support sole" would step by the soles' height difference.
        p[2] = self._h + z + slope @ (p[:2] - p_s[:2])
        v[2], a[2] = slope @ v[:2], slope @ a[:2]
        result = {"com": np.concatenate([p, v, a])}
        contact = np.zeros(2)
        yaw = {}
        refs = self._foot_refs.Eval(context) if self._foot_refs.HasValue(context) else None
        for foot in (LEFT, RIGHT):
            if refs is not None:
                pose, vel, acc = (np.array(a) for a in refs[foot][:3])
                in_contact = bool(refs[foot][3])
            else:
                pose, vel, acc = (np.array(self._foot_in[(foot, kind)].Eval(context))
                                  for kind in ("pose", "velocity", "acceleration"))
                in_contact = self._foot_in[(foot, "in_contact")].Eval(context)[0] > 0.5
            yaw[foot] = pose[5]
            pose[2] += z + slope @ (pose[:2] - p_s[:2])  # on the plane of the support sole
            vel[5] += slope @ vel[3:5]
            acc[5] += slope @ acc[3:5]
            if self._follow:
                pose[3:6] = RollPitchYaw(R_tilt.multiply(RotationMatrix.MakeZRotation(pose[5]))).vector()
            result[foot] = np.concatenate([pose[:3], pose[3:6], vel[3:6], vel[0:3], acc[3:6], acc[0:3]])
            contact[foot] = 1.0 if in_contact else 0.0
        result["contact"] = contact
        yl, yr = yaw[LEFT], yaw[RIGHT]
        result["torso"] = np.array([0.0, 0.0, yl + 0.5 * float((yr - yl + np.pi) % (2 * np.pi) - np.pi)])
        value.set_value(result)

    def get_com_desired_output_port(self):
        return self._com_out

    def get_foot_desired_output_port(self, i: int):
        return self._foot_out[i]

    def get_contact_mode_output_port(self):
        return self._contact_out

    def get_torso_desired_output_port(self):
        return self._torso_out
