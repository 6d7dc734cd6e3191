"""Coil failover in a loop of the cores: a read-back test, then the seven-coil allocation.

:class:`CoilFailover` is what a batch loop (tests, benchmarks, campaigns) calls once per
sample with the commanded and the measured coil currents. The read-back test is passed in
(:class:`ReadbackMonitor`; the driver's ``positioner_driver.coil_monitor.CoilMonitor``), and
optionally the force-residual test
(:class:`~positioner_control.estimation.coil_force_monitor.CoilForceMonitor`: a coil whose
current makes no force, e.g. a short, which no read-back sees); the re-allocation is
:meth:`~positioner_control.control.controller.Controller.exclude_coils` (eq. 6, 9
re-solved). In the graph the driver runs the read-back test and reports the failed coils in
its status, the controller node runs the force test; it excludes both alike.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from positioner_control.control.allocation import BoolArray, excluded_names, parse_coils
from positioner_control.control.config import FloatArray
from positioner_control.control.controller import Controller
from positioner_control.control.lost_impulse import LostImpulse
from positioner_control.errors import CoilFailureError
from positioner_control.estimation.coil_force_monitor import CoilForceMonitor
from positioner_description import coil_wrench_matrix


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
        force_monitor: CoilForceMonitor | None = None,
        lost_impulse: LostImpulse | None = None,
    ) -> None:
        self.controller = controller
        self.monitor = monitor
        self.force_monitor = force_monitor
        """The force-residual test (:meth:`observe`), or None."""
        if lost_impulse is None and force_monitor is not None:
            lost_impulse = LostImpulse(coil_wrench_matrix(controller.stage), controller.dt_s)
        self.lost_impulse = lost_impulse
        """Gives back the impulse a coil the force test found did not deliver, or None."""
        coils = controller.excluded_coils.size
        self._always = (
            np.zeros(coils, dtype=np.bool_)
            if always_excluded is None
            else np.asarray(always_excluded, dtype=np.bool_).copy()
        )
        self.land_reason = ''
        self.detections: list[tuple[int, float]] = []
        """(coil, time_s) of each flagged coil, in order."""
        self.clearances: list[tuple[int, float]] = []
        """(coil, time_s) of each flag the force test took back, in order."""

    @property
    def failed(self) -> BoolArray:
        """Per coil: flagged by the read-back or the force test."""
        failed = self.monitor.failed
        if self.force_monitor is not None:
            failed = failed | self.force_monitor.failed
        return failed

    def observe(self, pose: FloatArray, valid: bool, time_s: float) -> BoolArray:
        """Before the control step: the force test on the sample's estimated ``pose`` (valid:
        the estimator's word); the coils it flagged at this sample (none without one)."""
        if self.force_monitor is None:
            return np.zeros(self._always.shape, dtype=np.bool_)
        force = self.force_monitor
        new = force.update(pose, valid)
        cleared = force.cleared
        if cleared.any():  # its force was not missing: back into the allocation
            self.clearances += [(int(k), float(time_s)) for k in np.flatnonzero(cleared)]
            if not self.land_reason:
                self.controller.exclude_coils(self.failed | self._always)
        self._exclude(new, time_s)
        if self.lost_impulse is not None and not self.land_reason:
            self.lost_impulse.start_after(force, new, self.controller.excluded_coils)
        return new

    def added_currents(self) -> FloatArray | None:
        """After the control step: currents (8,) [A] to add to the command (the lost impulse
        given back, :mod:`~.lost_impulse`; through ``Controller.with_added_currents``), or
        None."""
        return None if self.lost_impulse is None else self.lost_impulse.next_currents()

    def update(self, commanded: FloatArray, measured: FloatArray, time_s: float) -> BoolArray:
        """After the control step: the read-back test on ``commanded`` and the ``measured``
        currents (``time_s`` their sample's time [s]); the coils flagged at this sample."""
        if self.force_monitor is not None:
            self.force_monitor.apply(commanded)
        new = self.monitor.update(commanded, measured)
        self._exclude(new, time_s)
        return new

    def _exclude(self, new: BoolArray, time_s: float) -> None:
        if not new.any():
            return
        self.detections += [(int(k), float(time_s)) for k in np.flatnonzero(new)]
        if self.land_reason:
            return
        try:
            self.controller.exclude_coils(self.failed | self._always)
        except CoilFailureError as error:
            self.land_reason = f'coil failure at {time_s:.4f} s: {error}'


class CoilExclusion:
    """The coils a controller leaves out: the ones listed on purpose and the ones failed.

    The controller node keeps one: ``set_listed`` takes the ``excluded_coils`` parameter
    (refused with the reason when the other coils could not actuate every DOF; nothing
    changes then), ``set_failed`` the failed coils a reporter names (``source``: the driver's
    read-back, the controller's force test). A failure that leaves a DOF without actuation
    keeps the allocation as it was and sets :attr:`land_reason`. :attr:`reason` says what is
    excluded and why.
    """

    def __init__(self, controller: Controller) -> None:
        self.controller = controller
        coils = controller.excluded_coils.size
        self.listed = np.zeros(coils, dtype=np.bool_)
        self.failed = np.zeros(coils, dtype=np.bool_)
        """Per coil: failed by any source's word."""
        self.land_reason = ''
        self._sources: dict[str, tuple[BoolArray, str]] = {}

    @property
    def failure_reason(self) -> str:
        """The sources' words on the failed coils ('' while none failed)."""
        return '; '.join(
            reason or f'coils {excluded_names(failed)} failed ({source})'
            for source, (failed, reason) in self._sources.items()
            if failed.any()
        )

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

    def set_failed(self, failed: BoolArray, reason: str = '', source: str = 'driver') -> bool:
        """Take the coils ``source`` reports failed (``reason``: its words); True if the
        allocation changed. A set that leaves a DOF without actuation sets
        :attr:`land_reason`."""
        failed = np.asarray(failed, dtype=np.bool_).copy()
        known = self._sources.get(source)
        if known is not None and np.array_equal(failed, known[0]) and reason == known[1]:
            return False
        self._sources[source] = (failed, reason)
        union = np.zeros_like(self.failed)
        for flags, _ in self._sources.values():
            union |= flags
        if np.array_equal(union, self.failed):
            return False
        self.failed = union
        try:
            self.controller.exclude_coils(self.listed | union)
        except CoilFailureError as error:
            self.land_reason = f'{error}: the stage must land'
            return False
        return True
