"""Errors of positioner_runtime: every error raised by this package derives from
:class:`PositionerRuntimeError` (named so it does not shadow the built-in ``RuntimeError``)."""


class PositionerRuntimeError(Exception):
    """Base class of all errors raised by positioner_runtime."""


class ConfigError(PositionerRuntimeError, ValueError):
    """An invalid parameter row or parameter value (CPU list, SCHED_FIFO priority)."""
