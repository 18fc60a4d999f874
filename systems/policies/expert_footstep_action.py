r"""`ExpertFootstepAction`: the footstep agent's action that puts the next footstep where a model-based stepping
controller places it (the label of footstep imitation).

The expert is a shadow IS-MPC with adaptive footsteps (``adaptation.landed_footsteps = "plan"``) that solves beside
the walking controller from the same measured state, and walks nothing; its first decision footstep p* is where the
model-based answer would put the next footstep now. It plans from `ExpertCandidatePlan`: the footsteps landed so far
where the walked (displaced) plan has them, the nominal plan ahead. (From the displaced plan itself the loop would
integrate: each tick the expert's correction would move its own candidates, and the footsteps ran 15-18 cm off the
plan in nominal walking on the LIP.) With the
`FootstepDisplacement` conventions (w_1 = 1 for every approach), the next footstep's offset from its nominal is
D_1 + Delta, so the live displacement that puts it at p* is

    Delta = [p*_xy - nominal_xy - D_1,xy,  -D_1,theta],   D_1 = S_0 - next_delta   (S_0 = next_offset),

(the expert keeps the planner's orientations) and the action a = Delta / [max_dx, max_dy, max_dtheta], clipped to
[-1, 1]. Later footsteps follow the approach's weights, as they do for the agent.

Timing: the agent's action at time t is applied by `FootstepDisplacement`'s update at t, to footstep i (the first
not landed at t), while the expert's footsteps and the displacement's state come from their last updates, which
may still count a footstep that lands at t as not landed (each its own way). So the expert's entry e = i -
``chosen_first_index`` is the p* of footstep i, and where the displacement's ``next_index`` j is behind (s = i - j
>= 1) the committed offset of footstep i after the update's shift is the sent offset S_s
(``footstep_displacements``): D_1 = S_s. Without this, every touchdown gave one or two labels of about a step
length.

Frames: W world. Ports of `ExpertCandidatePlan`: input ``walked_plan`` (abstract FootstepPlan), output
``candidate_plan`` (abstract FootstepPlan: the nominal one with the landed footsteps of ``walked_plan``). Ports of
`ExpertFootstepAction`:
  inputs  expert_footsteps        4F  [x, y, z, theta] of the expert's decision footsteps (IsMpc.chosen_footsteps, W)
          expert_first_index      1   IsMpc.chosen_first_index: the plan index of expert_footsteps' first entry
          footstep_displacements  3K  FootstepDisplacement.footstep_displacements, S (m, m, rad; W)
          next_delta              3   FootstepDisplacement.next_delta (m, m, rad; W)
          next_index              1   FootstepDisplacement.next_index
  output  action                  3   normalized action in [-1, 1]
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from leglab.errors import UsageError
from leglab.systems.planners.footstep_plan import FootstepPlan
from leglab.systems.policies.footstep_displacement import FootstepDisplacementConfig


class ExpertFootstepAction(LeafSystem):
    """The normalized displacement action that moves the next footstep onto the expert's (module docstring)."""

    def __init__(self, config: FootstepDisplacementConfig, nominal_plan: FootstepPlan, num_expert_footsteps: int,
                 num_displaced: int = 6):
        """:param num_displaced: K of the `FootstepDisplacement` whose ``footstep_displacements`` this reads."""
        super().__init__()
        if config.learn_xi:
            raise UsageError("ExpertFootstepAction: learn_xi=True is not allowed (the expert has no xi); allowed: "
                             "learn_xi=False")
        self._scale = np.array([config.max_dx, config.max_dy, config.max_dtheta], float)
        self._plan = nominal_plan
        self._F = np.asarray(nominal_plan.footsteps, float)
        self._n_expert, self._K = int(num_expert_footsteps), int(num_displaced)
        self._expert = self.DeclareVectorInputPort("expert_footsteps", 4 * self._n_expert)
        self._expert_first = self.DeclareVectorInputPort("expert_first_index", 1)
        self._sent = self.DeclareVectorInputPort("footstep_displacements", 3 * self._K)
        self._delta = self.DeclareVectorInputPort("next_delta", 3)
        self._index = self.DeclareVectorInputPort("next_index", 1)
        self._action = self.DeclareVectorOutputPort("action", 3, self._calc)

    def get_expert_footsteps_input_port(self):
        return self._expert

    def get_expert_first_index_input_port(self):
        return self._expert_first

    def get_footstep_displacements_input_port(self):
        return self._sent

    def get_next_delta_input_port(self):
        return self._delta

    def get_next_index_input_port(self):
        return self._index

    def get_action_output_port(self):
        return self._action

    def _calc(self, context, out) -> None:
        last = self._F.shape[0] - 1
        i = min(self._plan.first_unlanded(context.get_time()), last)  # where the action will be applied
        j = min(int(round(float(self._index.Eval(context)[0]))), last)  # where the inputs' "next" is
        s = min(max(i - j, 0), self._K - 1)
        e = min(max(i - int(round(float(self._expert_first.Eval(context)[0]))), 0), self._n_expert - 1)
        sent = self._sent.Eval(context).reshape(self._K, 3)
        target = self._expert.Eval(context)[4 * e:4 * e + 2]
        committed = sent[0] - self._delta.Eval(context) if s == 0 else sent[s]  # D_1 (after the shift)
        delta = np.array([target[0] - self._F[i, 0] - committed[0], target[1] - self._F[i, 1] - committed[1],
                          -committed[2]])
        out.SetFromVector(np.clip(delta / self._scale, -1.0, 1.0))


class ExpertCandidatePlan(LeafSystem):
    """The plan the shadow expert places footsteps around: landed footsteps from the walked plan, the nominal
    ones ahead (module docstring)."""

    def __init__(self, nominal_plan: FootstepPlan):
        super().__init__()
        self._nominal = nominal_plan
        self._F = np.asarray(nominal_plan.footsteps, float)
        self._walked = self.DeclareAbstractInputPort("walked_plan", AbstractValue.Make(nominal_plan))
        self._out = self.DeclareAbstractOutputPort(
            "candidate_plan", lambda: AbstractValue.Make(nominal_plan.with_footsteps(self._F)), self._calc)

    def get_walked_plan_input_port(self):
        return self._walked

    def get_candidate_plan_output_port(self):
        return self._out

    def _calc(self, context, value) -> None:
        walked = self._walked.Eval(context)
        landed = walked.first_unlanded(context.get_time())
        F = self._F.copy()
        F[:landed] = np.asarray(walked.footsteps, float)[:landed]
        value.set_value(self._nominal.with_footsteps(F))

