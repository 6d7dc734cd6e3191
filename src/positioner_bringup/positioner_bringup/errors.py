"""Errors of positioner_bringup: every error raised by this package derives from BringupError."""


class BringupError(Exception):
    """Base class of all errors raised by positioner_bringup."""


class ConfigError(BringupError, ValueError):
    """An invalid configuration value (raised from config dataclasses' ``__post_init__``)."""
