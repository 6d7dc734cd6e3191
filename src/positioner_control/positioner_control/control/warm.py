"""Compile (or load from numba's on-disk cache) every kernel of the controllers, ahead of use.

Call :func:`warm_up` once after installing (bootstrap) so that the many short-lived processes
of the tests and the graph load the compiled control step from the cache instead of each
compiling it (seconds) on its first state.
"""

from __future__ import annotations

import numpy as np

from positioner_control.control import control_law, setpoint_shaper
from positioner_control.control.config import CONTROLLER_KINDS
from positioner_control.control.controller import make_controller
from positioner_control.control.setpoint import SetpointSample
from positioner_description import load_stage

KERNELS = (control_law.control_law_step, setpoint_shaper.shape_step)
"""Every compiled entry point of the controller core (their callees compile with them)."""


def warm_up() -> tuple[str, ...]:
    """Run one valid and one invalid step of every law with the argument types of real use.

    Returns the names of the kernels that are compiled now (empty when numba is missing or
    disabled: the plain-Python kernels need no compilation).
    """
    stage = load_stage()
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    for kind in CONTROLLER_KINDS:
        controller = make_controller(kind, stage)
        controller.step(np.array(stage.operating_pose), np.zeros(6), setpoint)
        controller.step(np.zeros(6), np.zeros(6), setpoint, valid=False)
    return tuple(kernel.__name__ for kernel in KERNELS if getattr(kernel, 'signatures', None))
