"""Errors of positioner_control: every error raised by this package derives from ControlError."""


class ControlError(Exception):
    """Base class of all errors raised by positioner_control."""


class ConfigError(ControlError, ValueError):
    """An invalid configuration value (raised from config dataclasses' ``__post_init__``)."""


class EstimationError(ControlError, ValueError):
    """Sensor data the pose estimator cannot use at all (wrong shape, non-finite time)."""


class AllocationError(ControlError):
    """A coil-current demand that cannot be allocated at all (e.g. the bias exceeds a limit)."""


class CoilFailureError(AllocationError):
    """Coils excluded (failed or by choice) so that a DOF can no longer be actuated."""


class TrajectoryError(ControlError, ValueError):
    """A setpoint profile that is malformed or would leave the travel / exceed a motion limit."""
