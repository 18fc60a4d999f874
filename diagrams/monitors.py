"""Simulator monitors shared by the diagrams' simulation loops and the gym adapter."""

from __future__ import annotations

from typing import Callable

import numpy as np
from pydrake.systems.framework import EventStatus

from leglab.errors import NON_FINITE_MESSAGE

__all__ = ["NON_FINITE_MESSAGE", "finite_state_monitor"]


def finite_state_monitor(system, monitor: Callable | None = None) -> Callable:
    """A Simulator monitor that fails (``AdvanceTo`` raises) when the continuous state is not finite, then
    defers to ``monitor``. Every simulation with an error-controlled integrator needs it: on a NaN state the
    integrator's step size can shrink forever, and no fall test is ever true."""

    def check(root_context):
        if not np.isfinite(root_context.get_continuous_state_vector().CopyToVector()).all():
            return EventStatus.Failed(system, NON_FINITE_MESSAGE)
        return monitor(root_context) if monitor is not None else EventStatus.DidNothing()

    return check
