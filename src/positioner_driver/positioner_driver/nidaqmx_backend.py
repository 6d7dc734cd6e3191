"""The ``nidaqmx`` backend: NI-DAQmx cards through NI's ``nidaqmx`` Python package.

Two tasks: an AI voltage task with the six sensor channels and an AO voltage task with the
eight amplifier channels (channel map, ranges and AI terminal configuration from the
calibration file). Where the calibration file names the amplifiers' current monitors, their
eight AI channels follow the sensors' in the same task: one read per tick gives the sensors
and the coil currents of the same sample (``DaqCapabilities.current_readback``,
:meth:`NidaqmxBackend.read_currents`). Where it names the amplifiers' fault lines, a third,
on-demand digital-input task (one channel per line) is read right after each AI sample
(``DaqCapabilities.amplifier_fault_lines``, :meth:`NidaqmxBackend.read_amplifier_faults`).
Timing:

* ``hw_single_point`` -- hardware-timed single point (the NI mode for control loops): the AI
  task runs on its own sample clock, the AO task on the AI sample clock
  (``/<dev>/ai/SampleClock``), ``wait_for_next_sample_clock`` blocks on the hardware tick and
  reports lateness (``is_late``).
* ``software`` -- on-demand AI/AO on a drift-free software schedule (devices without HWTSP,
  e.g. most USB cards).
* ``auto`` (default) -- try ``hw_single_point``, fall back to ``software`` if the device
  refuses it.

Current read-back and timing: on demand, a command is output when it is written, so the
sample of the next tick reads the current it drove over the period that just ended. In
hardware-timed single point the AO task puts a written command out on the next sample clock,
the same edge the AI task samples on: the current it drives is read one tick later
(``DaqCapabilities.readback_lag_samples = 1``), and the driver pairs each read-back with the
command it belongs to.

The vendor package is imported in :meth:`NidaqmxBackend.open` only, so the driver imports and
tests without it; a missing package or NI driver raises :class:`BackendUnavailableError`
naming what to install.
"""

from __future__ import annotations

import importlib
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_description import COIL_NAMES
from positioner_driver.amplifier_channels import physical_line
from positioner_driver.clock import SoftwareSampleClock
from positioner_driver.daq import DaqCapabilities, DaqConfig, FloatArray, SampleTick
from positioner_driver.errors import BackendUnavailableError, ConfigError, DaqError

TIMING_MODES = ('auto', 'hw_single_point', 'software')
INSTALL_HINT = (
    'install the Python package with `pip install nidaqmx` and the NI-DAQmx '
    'driver (Windows/Linux: `python -m nidaqmx installdriver`, or from ni.com)'
)
_TERMINALS = {
    'differential': 'DIFF',
    'rse': 'RSE',
    'nrse': 'NRSE',
    'pseudo_differential': 'PSEUDO_DIFF',
    'default': 'DEFAULT',
}


@dataclass(frozen=True)
class NidaqmxOptions:
    """Options of the NI backend (``DaqConfig.options`` keys of the same names)."""

    timing: str = 'auto'
    ao_clock_source: str = ''
    """AO sample clock terminal in HWTSP mode; '' = ``/<first AI device>/ai/SampleClock``."""
    timeout_s: float = 1.0
    device: str = ''
    """Overrides the calibration file's ``device`` prefix when non-empty."""

    def __post_init__(self) -> None:
        if self.timing not in TIMING_MODES:
            raise ConfigError(f'nidaqmx timing must be one of {TIMING_MODES}, got {self.timing!r}')
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0.0):
            raise ConfigError(f'nidaqmx timeout_s must be positive, got {self.timeout_s}')

    @classmethod
    def from_mapping(cls, options: Mapping[str, Any]) -> NidaqmxOptions:
        """Build from ``DaqConfig.options``; unknown keys are rejected."""
        known = {'timing', 'ao_clock_source', 'timeout_s', 'device'}
        unknown = set(options) - known
        if unknown:
            raise ConfigError(
                f'nidaqmx backend: unknown options {sorted(unknown)}; known {sorted(known)}'
            )
        return cls(**dict(options))


def import_nidaqmx() -> ModuleType:
    """Import the vendor package or raise BackendUnavailableError saying what to install."""
    try:
        return importlib.import_module('nidaqmx')
    except ImportError as error:
        raise BackendUnavailableError(
            f'DAQ backend "nidaqmx" needs NI\'s nidaqmx package, which is not importable '
            f'({error}); {INSTALL_HINT}'
        ) from error


class NidaqmxBackend:
    """NI-DAQmx AI (6 sensors, 8 current monitors if calibrated) + AO (8 amplifiers) tasks; see
    the module docstring."""

    def __init__(self, config: DaqConfig, options: NidaqmxOptions) -> None:
        self.config = config
        self.options = options
        cal = config.calibration
        device = options.device or cal.device
        self.ai_channels = tuple(_physical(c.channel, device) for c in cal.sensors)
        self.ao_channels = tuple(_physical(c.channel, device) for c in cal.coils)
        monitors = cal.current_monitors
        self.monitor_channels = (
            ()
            if monitors is None
            else tuple(_physical(c.channel, device) for c in monitors.channels)
        )
        """The current monitors' AI channels x1..z4 (after the sensors' in the AI task)."""
        self._monitor_volts = np.full(len(self.monitor_channels), np.nan)
        faults = cal.fault_lines
        self.fault_lines = (
            () if faults is None else tuple(physical_line(f.line, device) for f in faults.lines)
        )
        """The amplifiers' fault lines x1..z4 (the digital-input task's channels)."""
        self._faults = np.zeros(len(COIL_NAMES), dtype=np.bool_)
        self._di: Any = None
        self._zero = np.clip(cal.amps_to_volts(np.zeros(8)), *cal.coil_voltage_range_v)
        self._ni: ModuleType | None = None
        self._ai: Any = None
        self._ao: Any = None
        self.hardware_timed = False
        self._clock = SoftwareSampleClock(config.period_s)
        self._index = -1
        self._capabilities: DaqCapabilities | None = None

    # -- DaqBackend --------------------------------------------------------------------------
    def open(self) -> DaqCapabilities:
        """Create and start both tasks with zero current commanded."""
        self._ni = import_nidaqmx()
        try:
            self._create_tasks()
            self.hardware_timed = self._configure_timing()
            self._ao.write([float(v) for v in self._zero], auto_start=False)
            self._ao.start()
            self._ai.start()
            if self._di is not None:
                self._di.start()
        except BackendUnavailableError:
            self.close()
            raise
        except Exception as error:
            self.close()
            raise DaqError(
                f'NI-DAQmx: opening AI {list(self.ai_channels)} / AO '
                f'{list(self.ao_channels)} failed: {error}'
            ) from error
        if not self.hardware_timed:
            self._clock.start()
        self._index = -1
        self._monitor_volts[:] = np.nan
        self._faults[:] = False
        self._capabilities = self._report()
        return self._capabilities

    def close(self) -> None:
        """Write zero current, stop and clear both tasks (idempotent, never raises)."""
        if self._ao is not None:
            try:
                self._ao.write([float(v) for v in self._zero], timeout=self.options.timeout_s)
            except Exception:  # noqa: BLE001,S110 - best effort: the task may already be dead
                pass
        for task in (self._ai, self._ao, self._di):
            if task is None:
                continue
            for action in ('stop', 'close'):
                try:
                    getattr(task, action)()
                except Exception:  # noqa: BLE001,S112
                    continue
        self._ai = self._ao = self._di = None

    def wait_for_sample(self) -> SampleTick:
        """Hardware tick (``wait_for_next_sample_clock``) or the software schedule."""
        ai = self._require_ai()
        if not self.hardware_timed:
            return self._clock.wait()
        waiter = getattr(ai, 'wait_for_next_sample_clock', None)
        is_late = False
        try:
            if waiter is not None:
                is_late = bool(waiter(timeout=self.options.timeout_s))
        except Exception as error:
            raise DaqError(f'NI-DAQmx: wait for next sample clock failed: {error}') from error
        self._index += 1
        return SampleTick(
            index=self._index,
            time_s=time.time(),
            lateness_s=0.0,
            late=is_late,
            missed=1 if is_late else 0,
        )

    def read_sensors(self) -> FloatArray:
        """One sample of the AI task [V]: the six sensors returned, the current monitors kept
        for :meth:`read_currents`."""
        ai = self._require_ai()
        try:
            data = ai.read(timeout=self.options.timeout_s)
        except Exception as error:
            raise DaqError(
                f'NI-DAQmx: AI read of {list(self.ai_channels + self.monitor_channels)} '
                f'failed: {error}'
            ) from error
        volts = np.asarray(data, dtype=np.float64).reshape(-1)
        count = len(self.ai_channels) + len(self.monitor_channels)
        if volts.shape != (count,):
            raise DaqError(f'NI-DAQmx: AI read returned {volts.shape} values, expected {count}')
        self._monitor_volts = volts[len(self.ai_channels) :]
        if self._di is not None:
            self._faults = self._read_fault_lines()
        return volts[: len(self.ai_channels)]

    def read_amplifier_faults(self) -> npt.NDArray[np.bool_]:
        """Per coil x1..z4: its amplifier's fault line at the active level, read right after
        the last AI sample (all False without fault lines or before the first sample)."""
        return self._faults.copy()

    def read_currents(self) -> FloatArray:
        """The eight coil currents [A] of the last AI sample (coil order x1..z4), from the
        amplifiers' current monitors (``i = offset_a + scale_a_per_v * v``); NaN before the
        first sample.

        Raises
        ------
        DaqError
            The calibration names no current monitors (``current_readback`` is false).
        """
        monitors = self.config.calibration.current_monitors
        if monitors is None:
            raise DaqError(
                'NI-DAQmx: no current read-back: the calibration file has no current_monitors'
            )
        return monitors.volts_to_amps(self._monitor_volts)

    def write_coils(self, volts: FloatArray) -> None:
        """One sample to the eight AO channels [V] (clipped to the AO range)."""
        if self._ao is None:
            raise DaqError('NI-DAQmx backend is not open')
        v = np.asarray(volts, dtype=np.float64)
        if v.shape != (8,) or not np.all(np.isfinite(v)):
            raise DaqError(f'NI-DAQmx: write needs 8 finite voltages, got {v!r}')
        v = np.clip(v, *self.config.calibration.coil_voltage_range_v)
        try:
            self._ao.write([float(x) for x in v], timeout=self.options.timeout_s)
        except Exception as error:
            raise DaqError(
                f'NI-DAQmx: AO write to {list(self.ao_channels)} failed: {error}'
            ) from error

    def zero_volts(self) -> FloatArray:
        """AO voltages that command 0 A [V]."""
        return self._zero.copy()

    # -- internals ---------------------------------------------------------------------------
    def _create_tasks(self) -> None:
        ni = self._ni
        assert ni is not None
        cal = self.config.calibration
        try:
            self._ai = ni.Task('positioner_sensors')
            self._ao = ni.Task('positioner_coils')
        except Exception as error:
            raise BackendUnavailableError(
                f'NI-DAQmx: cannot create a task ({type(error).__name__}: {error}); is the '
                f'NI-DAQmx driver installed? {INSTALL_HINT}'
            ) from error
        terminal = getattr(ni.constants.TerminalConfiguration, _TERMINALS[cal.terminal_config])
        low, high = cal.sensor_voltage_range_v
        for channel in self.ai_channels:
            self._ai.ai_channels.add_ai_voltage_chan(
                channel, min_val=low, max_val=high, terminal_config=terminal
            )
        if cal.current_monitors is not None:
            low, high = cal.current_monitors.voltage_range_v
            for channel in self.monitor_channels:
                self._ai.ai_channels.add_ai_voltage_chan(
                    channel, min_val=low, max_val=high, terminal_config=terminal
                )
        low, high = cal.coil_voltage_range_v
        for channel in self.ao_channels:
            self._ao.ao_channels.add_ao_voltage_chan(channel, min_val=low, max_val=high)
        if self.fault_lines:
            self._di = ni.Task('positioner_amplifier_faults')
            per_line = ni.constants.LineGrouping.CHAN_PER_LINE
            for line in self.fault_lines:
                self._di.di_channels.add_di_chan(line, line_grouping=per_line)

    def _read_fault_lines(self) -> npt.NDArray[np.bool_]:
        faults = self.config.calibration.fault_lines
        assert faults is not None
        try:
            levels = np.asarray(self._di.read(timeout=self.options.timeout_s), dtype=np.bool_)
        except Exception as error:
            raise DaqError(
                f'NI-DAQmx: DI read of the fault lines {list(self.fault_lines)} failed: {error}'
            ) from error
        if levels.shape != (len(COIL_NAMES),):
            raise DaqError(f'NI-DAQmx: DI read returned {levels.shape} values, expected 8')
        return faults.asserted(levels)

    def _configure_timing(self) -> bool:
        if self.options.timing == 'software':
            return False
        ni = self._ni
        assert ni is not None
        mode = ni.constants.AcquisitionType.HW_TIMED_SINGLE_POINT
        source = self.options.ao_clock_source or (
            f'/{self.ai_channels[0].split("/")[0]}/ai/SampleClock'
        )
        try:
            self._ai.timing.cfg_samp_clk_timing(self.config.rate_hz, sample_mode=mode)
            self._ao.timing.cfg_samp_clk_timing(
                self.config.rate_hz, source=source, sample_mode=mode
            )
            commit = ni.constants.TaskMode.TASK_COMMIT
            self._ao.control(commit)
            self._ai.control(commit)
        except Exception as error:
            if self.options.timing == 'hw_single_point':
                raise DaqError(
                    f'NI-DAQmx: hardware-timed single point refused: {error}'
                ) from error
            self.close()
            self._create_tasks()
            return False
        return True

    def _report(self) -> DaqCapabilities:
        cal = self.config.calibration

        def bits(collection: Any, attribute: str) -> int:
            try:
                return int(getattr(collection[0], attribute))
            except Exception:  # noqa: BLE001 - a capability we cannot query is reported as 0
                return 0

        timing = 'hardware-timed single point' if self.hardware_timed else 'software-timed'
        readback = bool(self.monitor_channels)
        monitors = f'; current monitors {list(self.monitor_channels)}' if readback else ''
        if self.fault_lines:
            monitors += f'; fault lines {list(self.fault_lines)}'
        return DaqCapabilities(
            backend='nidaqmx',
            hardware_timed=self.hardware_timed,
            ai_range_v=cal.sensor_voltage_range_v,
            ao_range_v=cal.coil_voltage_range_v,
            ai_resolution_bits=bits(self._ai.ai_channels, 'ai_resolution'),
            ao_resolution_bits=bits(self._ao.ao_channels, 'ao_resolution'),
            rate_hz=self.config.rate_hz,
            description=f'NI-DAQmx {timing}; AI {list(self.ai_channels)}; '
            f'AO {list(self.ao_channels)}{monitors}',
            current_readback=readback,
            readback_lag_samples=1 if readback and self.hardware_timed else 0,
            amplifier_fault_lines=bool(self.fault_lines),
        )

    def _require_ai(self) -> Any:
        if self._ai is None:
            raise DaqError('NI-DAQmx backend is not open')
        return self._ai


def _physical(channel: str, device: str) -> str:
    return channel if '/' in channel or not device else f'{device}/{channel}'


def make_nidaqmx_backend(config: DaqConfig) -> NidaqmxBackend:
    """Factory registered as ``nidaqmx`` (options: see :class:`NidaqmxOptions`)."""
    return NidaqmxBackend(config, NidaqmxOptions.from_mapping(config.options))
