"""The driver's lifecycle state follows its safety state (pure; the node applies it).

The lifecycle node is *active* exactly while the outputs are live or about to be: the
supervisor ARMED, or waiting to arm (``arm_when_steady``). Whatever ends that -- a watchdog
landing, a sensor or DAQ fault, ``~/disarm`` or ``~/land`` -- deactivates the node (active ->
inactive: :meth:`DriverNode.on_deactivate` finishes the landing and disarms), so that
``ros2 lifecycle get /driver`` tells the truth. Arming with ``~/arm`` while inactive activates
it (without arming again); activating an inactive node arms as always.
"""

from __future__ import annotations

from positioner_driver.safety import DriverState

ACTIVATE = 'activate'
DEACTIVATE = 'deactivate'


def outputs_live(state: DriverState, arm_pending: bool) -> bool:
    """True while the supervisor applies commands (ARMED) or waits to arm."""
    return state == DriverState.ARMED or (arm_pending and state == DriverState.DISARMED)


def lifecycle_transition(lifecycle: str, state: DriverState, arm_pending: bool) -> str | None:
    """The transition that brings the lifecycle state ``lifecycle`` (its label: 'active',
    'inactive', ...) in line with the safety state: :data:`ACTIVATE`, :data:`DEACTIVATE`, or
    None (in line, or in a state no transition of these two leaves)."""
    if lifecycle == 'active' and not outputs_live(state, arm_pending):
        return DEACTIVATE
    if lifecycle == 'inactive' and state == DriverState.ARMED:
        return ACTIVATE
    return None
