"""Errors of positioner_runtime: every error raised by this package derives from
:class:`PositionerRuntimeError` (named so it does not shadow the built-in ``RuntimeError``)."""


class PositionerRuntimeError(Exception):
    """Base class of all errors raised by positioner_runtime."""


class ConfigError(PositionerRuntimeError, ValueError):
    """An invalid parameter row or parameter value (CPU list, SCHED_FIFO priority)."""


CONFIGURE_FAILED = 'configure failed'
"""What a node logs (at error level, one line with the reason) when it cannot start from its
parameters or files; a supervisor (the ``positioner`` runner) watches its children for it."""
