"""A stand-in for NI's ``nidaqmx`` package (the vendor API, not our code), for tests.

Implements the part of the API the backend uses: ``Task`` with ``ai_channels`` /
``ao_channels`` / ``di_channels`` (``add_ai_voltage_chan`` / ``add_ao_voltage_chan`` /
``add_di_chan``), ``timing
.cfg_samp_clk_timing``, ``control``, ``start``/``stop``/``close``, ``read``, ``write``,
``wait_for_next_sample_clock``; ``constants`` (with ``LineGrouping``) and ``errors.DaqError``.
Every call is recorded.

The device behind it: the AI task's channels read ``ai_volts`` in the order they were added;
channels past its end read ``monitor(ao_output)`` (a test's model of amplifiers with a
current-monitor output, fed the AO voltages held over the period that just ended), or 0 V. As
on NI hardware, an on-demand AO write is output at once; a write to an AO task in hardware-
timed single point is output on the next sample clock, the edge the AI task samples on (the
AI sample of that tick still sees the output held before it). A digital-input task with one
channel per line reads ``di_levels`` (True = high), on demand.
"""

from __future__ import annotations

import enum
import types
from collections.abc import Callable
from typing import Any


class DaqError(Exception):
    """nidaqmx.errors.DaqError stand-in."""


class AcquisitionType(enum.Enum):
    FINITE = 10178
    CONTINUOUS = 10123
    HW_TIMED_SINGLE_POINT = 12522


class TerminalConfiguration(enum.Enum):
    DEFAULT = -1
    RSE = 10083
    NRSE = 10078
    DIFF = 10106
    PSEUDO_DIFF = 12529


class TaskMode(enum.Enum):
    TASK_COMMIT = 3


class LineGrouping(enum.Enum):
    CHAN_PER_LINE = 0
    CHAN_FOR_ALL_LINES = 1


class Channel:
    def __init__(self, name: str, kwargs: dict[str, Any]) -> None:
        self.name = name
        self.kwargs = kwargs
        self.ai_resolution = 16.0
        self.ao_resolution = 16.0


class Collection(list[Channel]):
    def add_ai_voltage_chan(self, name: str, **kwargs: Any) -> Channel:
        self.append(Channel(name, kwargs))
        return self[-1]

    def add_ao_voltage_chan(self, name: str, **kwargs: Any) -> Channel:
        return self.add_ai_voltage_chan(name, **kwargs)

    def add_di_chan(self, lines: str, **kwargs: Any) -> Channel:
        return self.add_ai_voltage_chan(lines, **kwargs)


class Timing:
    def __init__(self, task: Task) -> None:
        self.task = task
        self.calls: list[tuple[float, dict[str, Any]]] = []

    def cfg_samp_clk_timing(self, rate: float, **kwargs: Any) -> None:
        if self.task.module.refuse_hwtsp:
            raise DaqError('-200077: Requested value is not a supported value (HWTSP)')
        self.calls.append((rate, kwargs))

    @property
    def hw_timed(self) -> bool:
        return any(
            kwargs.get('sample_mode') == AcquisitionType.HW_TIMED_SINGLE_POINT
            for _, kwargs in self.calls
        )


class Task:
    def __init__(self, name: str = '') -> None:
        self.module = MODULE
        if MODULE.driver_missing:
            raise DaqError('DAQmx not found: could not load nicaiu / libnidaqmx.so')
        self.name = name
        self.ai_channels = Collection()
        self.ao_channels = Collection()
        self.di_channels = Collection()
        self.timing = Timing(self)
        self.started = self.closed = False
        self.writes: list[tuple[list[float], dict[str, Any]]] = []
        self.controls: list[TaskMode] = []
        self.reads = 0
        self._sampled: list[float] | None = None
        MODULE.tasks.append(self)

    def control(self, action: TaskMode) -> None:
        self.controls.append(action)

    def start(self) -> None:
        self.started = True

    def stop(self) -> None:
        self.started = False

    def close(self) -> None:
        self.closed = True

    def read(self, timeout: float = 10.0) -> list[float]:
        if MODULE.read_error:
            raise DaqError('-200279: The application is not able to keep up')
        self.reads += 1
        if self.di_channels:
            if MODULE.di_error:
                raise DaqError(
                    '-200284: Some or all of the samples requested have not yet been acquired'
                )
            return [bool(v) for v in MODULE.di_levels][: len(self.di_channels)]
        if self.timing.hw_timed and self._sampled is not None:
            return list(self._sampled)
        return self._sample()

    def write(self, data: list[float], **kwargs: Any) -> int:
        self.writes.append((list(data), kwargs))
        if self.timing.hw_timed:
            MODULE.ao_pending = list(data)
        else:
            MODULE.ao_output = list(data)
        return 1

    def wait_for_next_sample_clock(self, timeout: float = 10.0) -> bool:
        MODULE.waits += 1
        self._sampled = self._sample()
        if MODULE.ao_pending is not None:
            MODULE.ao_output, MODULE.ao_pending = MODULE.ao_pending, None
        return MODULE.waits in MODULE.late_on

    def _sample(self) -> list[float]:
        count = len(self.ai_channels)
        values = [float(v) for v in MODULE.ai_volts][:count]
        if len(values) < count:
            extra = MODULE.monitor(list(MODULE.ao_output)) if MODULE.monitor else []
            values += [float(v) for v in extra][: count - len(values)]
            values += [0.0] * (count - len(values))
        return values


def amplifiers(
    command_amps: Callable[[list[float]], Any],
    monitor_volts: Callable[[Any], Any],
    open_coils: set[int] | None = None,
    lag_samples: int = 0,
) -> Callable[[list[float]], list[float]]:
    """A ``monitor`` model: amplifiers that drive ``command_amps(ao_volts)`` through their coils
    ``lag_samples`` samples late and output ``monitor_volts(amps)``; a coil in ``open_coils``
    (changeable later) carries 0 A."""
    opened = set() if open_coils is None else open_coils
    held: list[list[float]] = []

    def monitor(ao_volts: list[float]) -> list[float]:
        held.append(list(ao_volts))
        del held[: -1 - lag_samples]
        amps = [float(a) for a in command_amps(held[0])]
        for coil in opened:
            amps[coil] = 0.0
        return [float(v) for v in monitor_volts(amps)]

    return monitor


def install(monkeypatch: Any) -> types.SimpleNamespace:
    """Put a fresh fake ``nidaqmx`` into sys.modules and return its control namespace."""
    global MODULE
    module = types.ModuleType('nidaqmx')
    state = types.SimpleNamespace(
        tasks=[],
        ai_volts=[1.0] * 6,
        driver_missing=False,
        refuse_hwtsp=False,
        read_error=False,
        waits=0,
        late_on=set(),
        monitor=None,
        di_levels=[True] * 8,
        di_error=False,
        ao_output=[0.0] * 8,
        ao_pending=None,
    )
    MODULE = state
    module.Task = Task  # type: ignore[attr-defined]
    module.constants = types.SimpleNamespace(  # type: ignore[attr-defined]
        AcquisitionType=AcquisitionType,
        TerminalConfiguration=TerminalConfiguration,
        TaskMode=TaskMode,
        LineGrouping=LineGrouping,
    )
    module.errors = types.SimpleNamespace(DaqError=DaqError)  # type: ignore[attr-defined]
    monkeypatch.setitem(__import__('sys').modules, 'nidaqmx', module)
    return state


MODULE: Any = None
