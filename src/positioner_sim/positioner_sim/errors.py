"""Errors of positioner_sim: every error raised by this package derives from SimError."""


class SimError(Exception):
    """Base class of all errors raised by positioner_sim."""


class ConfigError(SimError, ValueError):
    """An invalid configuration value (raised from config dataclasses' ``__post_init__``)."""
