"""Building a node in ``main()``: a configuration it refuses is one log line and exit 1.

ROS plumbing (it imports rclpy), hence named like a node module. Every node's ``main()`` builds
its node with :func:`build_node`: a bad parameter (a wrong type, out of range) or a file that
does not load (``<file>: <key>: <reason>``) is logged as ``configure failed: <reason>`` on one
line, never as a traceback, and ``main()`` returns :data:`START_FAILED_STATUS`. The runner
(``positioner run``) watches its children for :data:`~positioner_runtime.errors.CONFIGURE_FAILED`
and fails the run at once with the reason.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from rclpy.exceptions import ParameterException
from rclpy.logging import get_logger
from rclpy.utilities import try_shutdown

from positioner_runtime.errors import CONFIGURE_FAILED

__all__ = ['START_FAILED_STATUS', 'build_node']

START_FAILED_STATUS = 1
"""The exit status of a ``main()`` whose node could not be built."""

NodeT = TypeVar('NodeT')


def build_node(
    factory: Callable[[], NodeT], name: str, errors: tuple[type[Exception], ...] = ()
) -> NodeT | None:
    """``factory()``, or None after one error log line when the node refuses its configuration.

    Parameters
    ----------
    factory
        Builds the node (its class, or a lambda passing arguments).
    name
        The node's name, for the log line.
    errors
        The package's own errors a refused configuration raises (e.g. its ``ConfigError``
        and the description's ``DescriptionError``); rclpy's ``ParameterException`` (a value
        of the wrong type or out of range) is always caught.

    Returns
    -------
    NodeT or None
        The node; None once ``[<name>]: configure failed: <reason>`` is logged (one line) and
        rclpy is shut down. Any other exception propagates.
    """
    try:
        return factory()
    except (ParameterException, *errors) as error:
        reason = ' '.join(str(error).split()) or type(error).__name__
        get_logger(name).error(f'{CONFIGURE_FAILED}: {reason}')
        try_shutdown()
        return None
