"""The DAQ abstraction: a backend protocol, its capability report and a backend registry.

A backend moves volts: it reads the six sensor channels and writes the eight amplifier command
voltages once per sample clock. Everything in SI (calibration, limits, the watchdog) happens
above it, in :mod:`positioner_driver.driver`, identically for every backend.

New backends (e.g. a LabJack) register a factory under a name::

    register_backend('labjack', lambda config: LabJackBackend(config))

and are then selected with the node's ``backend`` parameter; the node is not touched.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from positioner_description import Stage
from positioner_driver.calibration import Calibration
from positioner_driver.errors import BackendUnavailableError, ConfigError

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class DaqCapabilities:
    """What a backend's hardware can do (reported by :meth:`DaqBackend.open`)."""

    backend: str
    hardware_timed: bool
    """True if ``wait_for_sample`` waits on a hardware sample clock (else a software schedule)."""
    ai_range_v: tuple[float, float]
    ao_range_v: tuple[float, float]
    ai_resolution_bits: int
    ao_resolution_bits: int
    rate_hz: float
    description: str = ''
    current_readback: bool = False
    """True if the backend reads the coil currents back (``read_currents()``, eight currents of
    the period that just ended [A]); the driver then runs its open-coil test on them."""
    readback_lag_samples: int = 0
    """Whole periods by which the read-back trails the last command written: 0 where the
    current of the period that just ended is the last command's (the command is output when
    written), 1 where a written command is output on the next sample clock, the edge the
    read-back is sampled on (hardware-timed single point) [1]."""

    amplifier_fault_lines: bool = False
    """True if the backend reads the amplifiers' fault lines each sample
    (``read_amplifier_faults()``); the driver flags a coil failed while its line is asserted."""

    def __post_init__(self) -> None:
        lag = self.readback_lag_samples
        if isinstance(lag, bool) or not isinstance(lag, int) or not 0 <= lag <= 10:
            raise ConfigError(f'readback_lag_samples must be an int in 0..10, got {lag!r}')


@dataclass(frozen=True)
class SampleTick:
    """One sample-clock tick as returned by :meth:`DaqBackend.wait_for_sample`."""

    index: int
    """Monotonic sample index; gaps mean missed ticks [1]."""
    time_s: float
    """Acquisition time of the sample (wall clock, or simulated time for a simulated plant) [s]."""
    lateness_s: float
    """How late the wait returned versus the tick's deadline (0 when unknown) [s]."""
    late: bool
    """True if one or more ticks were missed since the previous wait (an overrun)."""
    missed: int = 0
    """Number of ticks skipped since the previous wait [1]."""


@dataclass(frozen=True)
class DaqConfig:
    """Everything a backend factory receives. ``options`` holds backend-specific settings."""

    stage: Stage
    calibration: Calibration
    rate_hz: float = 1000.0
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 20000.0):
            raise ConfigError(f'rate_hz must lie in [1, 20000] Hz, got {self.rate_hz}')

    @property
    def period_s(self) -> float:
        """Sample period [s]."""
        return 1.0 / self.rate_hz


@runtime_checkable
class DaqBackend(Protocol):
    """A data-acquisition device seen as volts in, volts out, and a sample clock.

    Life cycle: ``open()`` (allocate, start the clock, outputs at 0 A) -> repeatedly
    ``wait_for_sample()``, ``read_sensors()``, ``write_coils()`` -> ``close()`` (outputs at 0 A,
    release). ``close()`` must be safe to call more than once and after a failed ``open()``.
    """

    def open(self) -> DaqCapabilities:
        """Open the device, start the sample clock and return its capabilities."""
        ...

    def close(self) -> None:
        """Drive the outputs to zero current and release the device (idempotent)."""
        ...

    def wait_for_sample(self) -> SampleTick:
        """Block until the next sample clock tick (hardware-timed or drift-free software)."""
        ...

    def read_sensors(self) -> FloatArray:
        """The six sensor voltages [V] of the current tick, sensor order s1..s6."""
        ...

    def write_coils(self, volts: FloatArray) -> None:
        """Write the eight amplifier command voltages [V], coil order x1..z4."""
        ...

    def zero_volts(self) -> FloatArray:
        """The eight voltages that command zero coil current [V] (calibration offsets)."""
        ...


@runtime_checkable
class CurrentReadback(Protocol):
    """A backend that reads the coil currents back (``DaqCapabilities.current_readback``)."""

    def read_currents(self) -> FloatArray:
        """The eight coil currents [A] of the tick's sample, coil order x1..z4: the current of
        the period that just ended, driven by the command written ``readback_lag_samples``
        cycles before the last one (0: the last command itself). Called after
        :meth:`DaqBackend.read_sensors`, it reads nothing more from the device."""
        ...


BackendFactory = Callable[[DaqConfig], DaqBackend]
_REGISTRY: dict[str, BackendFactory] = {}


def register_backend(name: str, factory: BackendFactory, *, replace: bool = False) -> None:
    """Make a backend available under ``name`` (the node's ``backend`` parameter)."""
    if not name or not name.replace('_', '').isalnum():
        raise ConfigError(f'backend name must be a non-empty identifier, got {name!r}')
    if name in _REGISTRY and not replace:
        raise ConfigError(f'backend {name!r} is already registered (pass replace=True)')
    _REGISTRY[name] = factory


def available_backends() -> tuple[str, ...]:
    """Names of the registered backends, sorted."""
    _register_builtins()
    return tuple(sorted(_REGISTRY))


def create_backend(name: str, config: DaqConfig) -> DaqBackend:
    """Instantiate the backend registered as ``name`` (does not open it)."""
    _register_builtins()
    factory = _REGISTRY.get(name)
    if factory is None:
        raise BackendUnavailableError(
            f'unknown DAQ backend {name!r}; available: {list(available_backends())}'
        )
    return factory(config)


def _register_builtins() -> None:
    if 'sim' not in _REGISTRY:
        from positioner_driver.sim_backend import make_sim_backend

        _REGISTRY['sim'] = make_sim_backend
    if 'nidaqmx' not in _REGISTRY:
        from positioner_driver.nidaqmx_backend import make_nidaqmx_backend

        _REGISTRY['nidaqmx'] = make_nidaqmx_backend


def quantize(volts: FloatArray, range_v: tuple[float, float], bits: int) -> FloatArray:
    """Round ``volts`` to the code grid of a ``bits``-bit converter over ``range_v``, clipped.

    ``bits <= 0`` disables quantization (clipping only). NaN stays NaN.
    """
    low, high = range_v
    clipped: FloatArray = np.clip(np.asarray(volts, dtype=np.float64), low, high)
    if bits <= 0:
        return clipped
    lsb = (high - low) / (2**bits - 1)
    result: FloatArray = low + np.round((clipped - low) / lsb) * lsb
    return result


@runtime_checkable
class AmplifierFaultLines(Protocol):
    """A backend that reads the amplifiers' fault lines (``amplifier_fault_lines``)."""

    def read_amplifier_faults(self) -> npt.NDArray[np.bool_]:
        """Per coil x1..z4: its amplifier's fault line asserted in the tick's sample (read with
        :meth:`DaqBackend.read_sensors`)."""
        ...
