"""The driver core: one sample-clock cycle of DAQ -> SI -> safety -> DAQ, for any backend.

``Driver.cycle()`` is what the node's loop thread runs each period::

    tick = backend.wait_for_sample()         # hardware-timed, or drift-free software schedule
    volts = backend.read_sensors()           # six AI voltages
    distance, status = calibration + checks  # metres; OUT_OF_RANGE / STALE flags
    currents = safety.step(sensors_ok)       # latest command through the safety rules
    backend.write_coils(amps -> volts)       # eight AO voltages

Where the backend reads the coil currents back (``DaqCapabilities.current_readback``) each
cycle compares them with the currents written the cycle before (``readback_lag_samples``
cycles earlier where the backend's read-back trails its output)
(:class:`~positioner_driver.coil_monitor.CoilMonitor`): a coil that stops carrying its
current is reported in :attr:`Driver.coil_failed`; so is a coil whose amplifier's fault line
is asserted, where the backend reads them (``DaqCapabilities.amplifier_fault_lines``). From
the next cycle on every command is carried over to the other coils before it is written (the
least-norm currents of the same wrench, eq. 6: ``i' = pinv(W_r) W i``,
:mod:`~positioner_driver.coil_failure`), so the platen holds until the controller has solved
its own allocation again (a command that already leaves the failed coils out passes
unchanged). When the failed coils leave an axis without actuation (two of one group: x1 x2 y1
y2 or z1..z4) the stage lands and latches FAULT with the reason.

Commands arrive asynchronously through :meth:`Driver.submit_command` (thread-safe); the one
applied in cycle k is the newest accepted before it (one period of transport latency). Any
exception of the backend zeroes the outputs at once and latches FAULT.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import cast

import numpy as np
import numpy.typing as npt

from positioner_description import (
    COIL_NAMES,
    SensorStatus,
    Stage,
)
from positioner_driver.calibration import Calibration
from positioner_driver.coil_failure import CoilFailures
from positioner_driver.coil_monitor import CoilMonitor, CoilMonitorConfig
from positioner_driver.daq import (
    AmplifierFaultLines,
    CurrentReadback,
    DaqBackend,
    DaqCapabilities,
    FloatArray,
    SampleTick,
)
from positioner_driver.errors import ConfigError, DaqError
from positioner_driver.safety import DriverState, SafetyConfig, SafetySupervisor

StatusArray = npt.NDArray[np.uint8]


@dataclass(frozen=True)
class DriverConfig:
    """Driver settings (the limits themselves come from the stage description)."""

    rate_hz: float = 1000.0
    watchdog_periods: int = 20
    landing_duration_s: float = 0.5
    stale_samples: int = 25
    """Consecutive bit-identical AI voltages that mark a sensor STALE (stuck); 0 disables."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 20000.0):
            raise ConfigError(f'rate_hz must lie in [1, 20000] Hz, got {self.rate_hz}')
        if not 0 <= self.stale_samples <= 100000:
            raise ConfigError(f'stale_samples must be in [0, 100000], got {self.stale_samples}')

    @property
    def period_s(self) -> float:
        """Sample period [s]."""
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class CycleResult:
    """What one cycle measured and applied."""

    tick: SampleTick
    volts: FloatArray
    distance_m: FloatArray
    status: StatusArray
    currents_a: FloatArray
    state: DriverState
    error: str = ''


@dataclass
class TimingWindow:
    """Loop timing statistics over a reporting window (wall clock)."""

    cycles: int = 0
    period_sum_s: float = 0.0
    period_max_s: float = 0.0
    lateness_max_s: float = 0.0
    periods_s: list[float] = field(default_factory=list)

    @property
    def period_mean_s(self) -> float:
        """Mean measured period [s] (NaN before two cycles)."""
        return self.period_sum_s / len(self.periods_s) if self.periods_s else math.nan


@dataclass
class CommandWindow:
    """Arrival statistics of the accepted commands over a reporting window (wall clock).

    ``lag_max_periods``: most sample periods between the sample a command answers and the tick
    the driver is at when it arrives (0 = within the same period: the one-period latency of
    :meth:`Driver.cycle`). ``transport_max_s``: longest publish-to-arrival delay the node
    measured (the command's header stamp against the arrival time).
    """

    count: int = 0
    gap_max_s: float = 0.0
    transport_max_s: float = 0.0
    lag_max_periods: int = 0


class Driver:
    """DAQ backend + calibration + safety supervisor, one :meth:`cycle` per sample clock."""

    def __init__(
        self,
        backend: DaqBackend,
        stage: Stage,
        calibration: Calibration,
        config: DriverConfig | None = None,
    ) -> None:
        self.backend = backend
        self.stage = stage
        self.calibration = calibration
        self.config = config or DriverConfig()
        calibration.validate_for_stage(stage)
        self.safety = SafetySupervisor(
            SafetyConfig.from_stage(
                stage,
                self.config.period_s,
                self.config.watchdog_periods,
                self.config.landing_duration_s,
            )
        )
        self.capabilities: DaqCapabilities | None = None
        self.overruns = 0
        self.missed_ticks = 0
        self.errors = 0
        self.last_error = ''
        self._lock = threading.Lock()
        self._window = TimingWindow()
        self._commands = CommandWindow()
        self._tick_index = -1
        self._last_wake: float | None = None
        self._last_command_wall: float | None = None
        self._last_command_index = -1
        self._last_volts: FloatArray | None = None
        self._same_count = np.zeros(6, dtype=np.int64)
        self._range = tuple(float(x) for x in stage.sensor_range_m)
        self.coil_monitor = CoilMonitor(CoilMonitorConfig(dt_s=self.config.period_s))
        self.coil_failures = CoilFailures(stage)
        self._written: deque[FloatArray] = deque([np.zeros(len(COIL_NAMES))], maxlen=1)
        """The last ``1 + readback_lag_samples`` commands written, oldest first."""
        self._readback: CurrentReadback | None = None
        self._fault_lines: AmplifierFaultLines | None = None

    # -- life cycle --------------------------------------------------------------------------
    def open(self) -> DaqCapabilities:
        """Open the backend and drive zero current."""
        self.capabilities = self.backend.open()
        lag = self.capabilities.readback_lag_samples
        self._written = deque([np.zeros(len(COIL_NAMES))] * (lag + 1), maxlen=lag + 1)
        caps = self.capabilities
        self._readback = self._fault_lines = None
        for flag, kind, method in (
            (caps.current_readback, CurrentReadback, 'read_currents'),
            (caps.amplifier_fault_lines, AmplifierFaultLines, 'read_amplifier_faults'),
        ):
            if flag and not isinstance(self.backend, kind):
                self.backend.close()
                raise DaqError(f'backend {caps.backend!r}: its capabilities need {method}()')
        if caps.current_readback:
            self._readback = cast(CurrentReadback, self.backend)
        if caps.amplifier_fault_lines:
            self._fault_lines = cast(AmplifierFaultLines, self.backend)
        self.backend.write_coils(self.backend.zero_volts())
        return self.capabilities

    def close(self) -> None:
        """Zero the outputs and close the backend (never raises for a failed zero write)."""
        with self._lock:
            self.safety.disarm()
        try:
            self.backend.write_coils(self.backend.zero_volts())
        except Exception as error:  # noqa: BLE001 - closing must go on whatever failed
            self.last_error = f'zero write at close failed: {error}'
        finally:
            self.backend.close()

    # -- requests (any thread) ---------------------------------------------------------------
    def submit_command(
        self, currents: npt.ArrayLike, sample_index: int = -1, transport_s: float = math.nan
    ) -> bool:
        """Offer a coil-current command [A]; True if accepted (see :mod:`safety`).

        ``sample_index``: the sample the command answers; ``transport_s``: its publish-to-
        arrival delay if known. Both only feed :meth:`take_command_window`.
        """
        with self._lock:
            accepted = self.safety.submit(currents)
            if accepted:
                now = time.perf_counter()
                window = self._commands
                window.count += 1
                if self._last_command_wall is not None:
                    window.gap_max_s = max(window.gap_max_s, now - self._last_command_wall)
                if math.isfinite(transport_s):
                    window.transport_max_s = max(window.transport_max_s, transport_s)
                if sample_index >= 0 and self._tick_index >= 0:
                    lag = self._tick_index - sample_index
                    window.lag_max_periods = max(window.lag_max_periods, lag)
                self._last_command_wall = now
                self._last_command_index = sample_index
            return accepted

    def arm(self) -> None:
        """Enable outputs (raises SafetyError if refused)."""
        with self._lock:
            self.safety.arm()

    def arm_when_steady(self, periods: int) -> None:
        """Arm once commands have arrived steadily for ``periods`` periods (safety rule 8)."""
        with self._lock:
            self.safety.arm_when_steady(periods)

    def disarm(self) -> None:
        """Outputs to zero at once."""
        with self._lock:
            self.safety.disarm()

    def land(self, reason: str = 'land requested') -> None:
        """Controlled landing ramp, for ``reason`` (logged and on the status)."""
        with self._lock:
            self.safety.land(reason)

    @property
    def state(self) -> DriverState:
        """Current safety state."""
        return self.safety.state

    def command_age_s(self) -> float:
        """Wall time since the last accepted command [s] (inf if none)."""
        last = self._last_command_wall
        return math.inf if last is None else time.perf_counter() - last

    def take_timing_window(self) -> TimingWindow:
        """Return the timing statistics since the previous call and start a new window."""
        with self._lock:
            window, self._window = self._window, TimingWindow()
        return window

    def take_command_window(self) -> CommandWindow:
        """Return the command arrival statistics since the previous call; start a new window."""
        with self._lock:
            window, self._commands = self._commands, CommandWindow()
        return window

    # -- the cycle ---------------------------------------------------------------------------
    def cycle(self) -> CycleResult:
        """Run one sample-clock cycle; a backend exception zeroes outputs and latches FAULT."""
        try:
            tick = self.backend.wait_for_sample()
            wake = time.perf_counter()
            volts = np.asarray(self.backend.read_sensors(), dtype=np.float64)
            if volts.shape != (6,):
                raise DaqError(f'backend returned {volts.shape} sensor values, expected (6,)')
        except Exception as error:  # noqa: BLE001 - any backend failure must make outputs safe
            return self._fail(f'{type(error).__name__}: {error}')
        self._record_timing(tick, wake)
        if self._readback is not None:
            try:
                measured = np.asarray(self._readback.read_currents(), dtype=np.float64)
            except Exception as error:  # noqa: BLE001
                return self._fail(f'{type(error).__name__}: {error}', tick, volts)
            # held against the command that drove it: readback_lag_samples before the last
            new = self.coil_monitor.update(self._written[0], measured)
            self._flag_coils(new, 'open', 'current read-back', tick.time_s)
        if self._fault_lines is not None:
            try:
                asserted = np.asarray(self._fault_lines.read_amplifier_faults(), dtype=np.bool_)
            except Exception as error:  # noqa: BLE001
                return self._fail(f'{type(error).__name__}: {error}', tick, volts)
            self._flag_coils(asserted, 'failed', 'amplifier fault line', tick.time_s)
        distance = self.calibration.volts_to_metres(volts)
        status = self.sensor_status(volts, distance)
        bad = (
            [
                f'{self.stage.sensors[k].name} {SensorStatus(int(s)).name}'
                for k, s in enumerate(status)
                if s != SensorStatus.OK
            ]
            if status.any()
            else []
        )
        with self._lock:
            currents = self.safety.step(not bad, ', '.join(bad))
            state = self.safety.state
        currents = self.coil_failures.carried_over(currents)
        try:
            self.backend.write_coils(self.calibration.amps_to_volts(currents))
        except Exception as error:  # noqa: BLE001
            return self._fail(f'{type(error).__name__}: {error}', tick, volts, distance, status)
        self._written.append(currents)
        return CycleResult(tick, volts, distance, status, currents, state)

    def _flag_coils(self, flagged: npt.NDArray[np.bool_], what: str, cause: str, t: float) -> None:
        """Flag failed coils (:class:`CoilFailures`); land if an axis is lost."""
        axes = self.coil_failures.flag(flagged, what, cause, t)
        if axes:
            failed = self.coil_failures.failed_names
            with self._lock:
                self.safety.fault(
                    f'coils {failed} failed: {", ".join(axes)} without actuation', land=True
                )

    @property
    def coil_failed(self) -> npt.NDArray[np.bool_]:
        """Per coil: flagged failed by the current read-back or its amplifier's fault line
        (stays until the driver is rebuilt)."""
        return self.coil_failures.failed

    @property
    def coil_reason(self) -> str:
        """Which coils failed, when and by what, and the landing reason if an axis was lost."""
        return self.coil_failures.reason

    def sensor_status(self, volts: FloatArray, distance: FloatArray) -> StatusArray:
        """Per-sensor status: OUT_OF_RANGE (range, rail, non-finite), STALE (stuck), else OK."""
        low_v, high_v = self.calibration.sensor_voltage_range_v
        lsb = 1e-6 * (high_v - low_v)
        status = np.zeros(6, dtype=np.uint8)
        lo, hi = self._range
        out = ~np.isfinite(distance) | (distance < lo) | (distance > hi)
        out |= (volts >= high_v - lsb) | (volts <= low_v + lsb)
        status[out] = SensorStatus.OUT_OF_RANGE
        if self.config.stale_samples > 0:
            if self._last_volts is not None:
                same = volts == self._last_volts
                self._same_count = np.where(same, self._same_count + 1, 0)
            self._last_volts = volts.copy()
            stale = (self._same_count >= self.config.stale_samples) & ~out
            status[stale] = SensorStatus.STALE
        return status

    def _record_timing(self, tick: SampleTick, wake: float) -> None:
        with self._lock:
            self._tick_index = tick.index
            if tick.late:
                self.overruns += 1
                self.missed_ticks += tick.missed
            window = self._window
            window.cycles += 1
            window.lateness_max_s = max(window.lateness_max_s, tick.lateness_s)
            if self._last_wake is not None:
                period = wake - self._last_wake
                window.periods_s.append(period)
                window.period_sum_s += period
                window.period_max_s = max(window.period_max_s, period)
        self._last_wake = wake

    def fail_safe(self, reason: str) -> None:
        """Latch FAULT and zero the outputs at once (for failures outside :meth:`cycle`)."""
        self._fail(reason)

    def _fail(
        self,
        reason: str,
        tick: SampleTick | None = None,
        volts: FloatArray | None = None,
        distance: FloatArray | None = None,
        status: StatusArray | None = None,
    ) -> CycleResult:
        self.errors += 1
        self.last_error = reason
        with self._lock:
            self.safety.fault(f'DAQ error: {reason}', land=False)
        try:
            self.backend.write_coils(self.backend.zero_volts())
        except Exception as error:  # noqa: BLE001
            self.last_error = f'{reason}; zero write failed too: {error}'
        nan6 = np.full(6, np.nan)
        return CycleResult(
            tick or SampleTick(index=-1, time_s=math.nan, lateness_s=0.0, late=False),
            nan6 if volts is None else volts,
            nan6 if distance is None else distance,
            np.full(6, SensorStatus.FAULT, dtype=np.uint8) if status is None else status,
            np.zeros(8),
            DriverState.FAULT,
            error=reason,
        )
