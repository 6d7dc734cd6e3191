"""Errors raised by the stage description."""


class DescriptionError(Exception):
    """Base class of every error raised by positioner_description."""


class ConfigError(DescriptionError):
    """The stage description file is missing, malformed or physically inconsistent."""
