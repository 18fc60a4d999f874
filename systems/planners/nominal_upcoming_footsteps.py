"""NominalUpcomingFootsteps: the next K footsteps of the nominal plan, aligned with the planner's."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem



class NominalUpcomingFootsteps(LeafSystem):
    """The next K footsteps of the nominal (undisplaced) plan, aligned with the planner's
    ``upcoming_footsteps`` (same first index: the first footstep not landed yet at the context time).

    Ports: output nominal_upcoming_footsteps 4K [x, y, z, theta] per footstep (m, rad, W; last one repeated).
    """

    def __init__(self, plan, num_footsteps: int):
        super().__init__()
        self._plan = plan
        self._K = int(num_footsteps)
        self.DeclareVectorOutputPort("nominal_upcoming_footsteps", 4 * self._K, self._calc,
                                     prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context, out) -> None:
        base = self._plan.first_unlanded(context.get_time())
        idx = np.minimum(np.arange(base, base + self._K), self._plan.num_footsteps - 1)
        out.SetFromVector(np.asarray(self._plan.footsteps)[idx].ravel())
