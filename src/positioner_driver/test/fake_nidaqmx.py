"""A stand-in for NI's ``nidaqmx`` package (the vendor API, not our code), for tests.

Implements the part of the API the backend uses: ``Task`` with ``ai_channels`` /
``ao_channels`` (``add_ai_voltage_chan`` / ``add_ao_voltage_chan``), ``timing
.cfg_samp_clk_timing``, ``control``, ``start``/``stop``/``close``, ``read``, ``write``,
``wait_for_next_sample_clock``; ``constants`` and ``errors.DaqError``. Every call is recorded.
"""

from __future__ import annotations

import enum
import types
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


class Timing:
    def __init__(self, task: Task) -> None:
        self.task = task
        self.calls: list[tuple[float, dict[str, Any]]] = []

    def cfg_samp_clk_timing(self, rate: float, **kwargs: Any) -> None:
        if self.task.module.refuse_hwtsp:
            raise DaqError('-200077: Requested value is not a supported value (HWTSP)')
        self.calls.append((rate, kwargs))


class Task:
    def __init__(self, name: str = '') -> None:
        self.module = MODULE
        if MODULE.driver_missing:
            raise DaqError('DAQmx not found: could not load nicaiu / libnidaqmx.so')
        self.name = name
        self.ai_channels = Collection()
        self.ao_channels = Collection()
        self.timing = Timing(self)
        self.started = self.closed = False
        self.writes: list[tuple[list[float], dict[str, Any]]] = []
        self.controls: list[TaskMode] = []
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
        return list(MODULE.ai_volts)

    def write(self, data: list[float], **kwargs: Any) -> int:
        self.writes.append((list(data), kwargs))
        return 1

    def wait_for_next_sample_clock(self, timeout: float = 10.0) -> bool:
        MODULE.waits += 1
        return MODULE.waits in MODULE.late_on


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
    )
    MODULE = state
    module.Task = Task  # type: ignore[attr-defined]
    module.constants = types.SimpleNamespace(  # type: ignore[attr-defined]
        AcquisitionType=AcquisitionType,
        TerminalConfiguration=TerminalConfiguration,
        TaskMode=TaskMode,
    )
    module.errors = types.SimpleNamespace(DaqError=DaqError)  # type: ignore[attr-defined]
    monkeypatch.setitem(__import__('sys').modules, 'nidaqmx', module)
    return state


MODULE: Any = None
