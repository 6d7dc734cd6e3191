"""Coil failover in a loop of the cores: a read-back test, then the seven-coil allocation.

:class:`CoilFailover` is what a batch loop (tests, benchmarks, campaigns) calls once per
sample with the commanded and the measured coil currents. The read-back test is passed in
(:class:`ReadbackMonitor`; the driver's ``positioner_driver.coil_monitor.CoilMonitor``), the
re-allocation is :meth:`~positioner_control.control.controller.Controller.exclude_coils`
(eq. 6, 9 re-solved). In the graph the driver runs the test on its read-back and reports the
failed coils in its status; the controller node excludes them alike.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from positioner_control.control.allocation import BoolArray
from positioner_control.control.config import FloatArray
from positioner_control.control.controller import Controller
from positioner_control.errors import CoilFailureError


class ReadbackMonitor(Protocol):
    """A per-coil read-back test: :meth:`update` once per sample, :attr:`failed` flags."""

    @property
    def failed(self) -> BoolArray:
        """Per coil: flagged as not following its command."""
        ...

    def update(self, commanded: FloatArray, measured: FloatArray) -> BoolArray:
        """Take one sample's commanded and measured currents [A]; the newly flagged coils."""
        ...


class CoilFailover:
    """The read-back test and the re-allocation together (module docstring).

    A newly flagged coil is excluded from the controller's allocation at once, together with
    the coils ``always_excluded``. When the remaining coils can no longer actuate every DOF (a
    second failure in the horizontal or the vertical group) the allocation is left as it was
    and :attr:`land_reason` says why: the stage must land.
    """

    def __init__(
        self,
        controller: Controller,
        monitor: ReadbackMonitor,
        always_excluded: BoolArray | None = None,
    ) -> None:
        self.controller = controller
        self.monitor = monitor
        coils = controller.excluded_coils.size
        self._always = (
            np.zeros(coils, dtype=np.bool_)
            if always_excluded is None
            else np.asarray(always_excluded, dtype=np.bool_).copy()
        )
        self.land_reason = ''
        self.detections: list[tuple[int, float]] = []
        """(coil, time_s) of each flagged coil, in order."""

    def update(self, commanded: FloatArray, measured: FloatArray, time_s: float) -> BoolArray:
        """One sample (``time_s`` its time [s]); the coils flagged at this sample."""
        new = self.monitor.update(commanded, measured)
        if not new.any():
            return new
        self.detections += [(int(k), float(time_s)) for k in np.flatnonzero(new)]
        if self.land_reason:
            return new
        try:
            self.controller.exclude_coils(self.monitor.failed | self._always)
        except CoilFailureError as error:
            self.land_reason = f'coil failure at {time_s:.4f} s: {error}'
        return new
