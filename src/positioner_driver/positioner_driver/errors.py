"""Errors of positioner_driver: every error raised by this package derives from DriverError."""


class DriverError(Exception):
    """Base class of all errors raised by positioner_driver."""


class ConfigError(DriverError, ValueError):
    """An invalid configuration value (raised from config dataclasses' ``__post_init__``)."""


class CalibrationError(ConfigError):
    """A calibration file is missing, malformed or physically inconsistent (names file and key)."""


class DaqError(DriverError):
    """The data-acquisition hardware (or its simulation) failed while open or running."""


class BackendUnavailableError(DaqError):
    """A DAQ backend cannot be used here (vendor package or driver missing, unknown name)."""


class SafetyError(DriverError):
    """A safety rule refused a request (e.g. arming with a sensor out of range)."""


class CalibrationCheckError(DriverError):
    """A sensor calibration check cannot be made from the record it was given (says why)."""
