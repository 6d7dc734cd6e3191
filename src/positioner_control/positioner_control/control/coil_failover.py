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

from positioner_control.control.allocation import BoolArray, excluded_names, parse_coils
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


class CoilExclusion:
    """The coils a controller leaves out: the ones listed on purpose and the ones failed.

    The controller node keeps one: ``set_listed`` takes the ``excluded_coils`` parameter
    (refused with the reason when the other coils could not actuate every DOF; nothing
    changes then), ``set_failed`` the failed coils the driver reports. A failure that leaves a
    DOF without actuation keeps the allocation as it was and sets :attr:`land_reason` (the
    driver lands on its own test). :attr:`reason` says what is excluded and why.
    """

    def __init__(self, controller: Controller) -> None:
        self.controller = controller
        coils = controller.excluded_coils.size
        self.listed = np.zeros(coils, dtype=np.bool_)
        self.failed = np.zeros(coils, dtype=np.bool_)
        self.land_reason = ''
        self.failure_reason = ''

    @property
    def excluded(self) -> BoolArray:
        """Per coil: left out of the allocation now."""
        return self.controller.excluded_coils

    @property
    def reason(self) -> str:
        """Why coils are excluded, or why the stage must land; '' while all are in use."""
        if self.land_reason:
            return self.land_reason
        parts = []
        if self.listed.any():
            parts.append(f'coils {excluded_names(self.listed)} excluded by excluded_coils')
        if self.failed.any():
            parts.append(self.failure_reason or f'coils {excluded_names(self.failed)} failed')
        return '; '.join(parts)

    def set_listed(self, text: str) -> None:
        """Exclude the coils named in ``text`` (:func:`~.allocation.parse_coils`) besides the
        failed ones; raises CoilFailureError with the reason (and changes nothing) if refused."""
        listed = parse_coils(text)
        self.controller.exclude_coils(listed | self.failed)
        self.listed = listed

    def check_on(self, controller: Controller, text: str | None = None) -> BoolArray:
        """Apply the coils listed in ``text`` (None: the present list) and the failed ones to
        ``controller`` (the running one, or a law being switched to) and return the list;
        raises CoilFailureError with the reason, nothing changed, if refused. The caller
        keeps the list (:attr:`listed`) once everything else it changes has passed."""
        listed = self.listed if text is None else parse_coils(text)
        controller.exclude_coils(listed | self.failed)
        return listed

    def set_failed(self, failed: BoolArray, reason: str = '') -> bool:
        """Take the failed coils (``reason``: the reporter's words); True if the allocation
        changed. A set that leaves a DOF without actuation sets :attr:`land_reason`."""
        failed = np.asarray(failed, dtype=np.bool_)
        if np.array_equal(failed, self.failed):
            return False
        self.failed = failed.copy()
        self.failure_reason = reason
        try:
            self.controller.exclude_coils(self.listed | failed)
        except CoilFailureError as error:
            self.land_reason = f'{error}: the stage must land'
            return False
        return True
