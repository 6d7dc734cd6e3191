"""The controller node's coil bookkeeping: the failed coils the driver reports, the coils the
force test finds, the re-allocation and its report.

ROS plumbing (a mixin of :class:`~positioner_control.controller_node.ControllerNode`, hence
named like a node module). The force test is the pure
:class:`~positioner_control.estimation.coil_force_monitor.CoilForceMonitor`, fed each state
before the control step and each command after it (parameter ``coil_force_check``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from std_srvs.srv import Trigger

from positioner_control.control.allocation import excluded_names
from positioner_control.control.coil_failover import CoilExclusion
from positioner_control.control.lost_impulse import LostImpulse
from positioner_control.estimation.coil_force_monitor import (
    CoilForceMonitor,
    CoilForceMonitorConfig,
)
from positioner_control.graph_watch_node import GraphWatch
from positioner_description import COIL_NAMES, Stage, coil_wrench_matrix
from positioner_msgs.msg import PlatenState

DRIVER_LAND_SERVICE = '/driver/land'
"""The driver node's landing service (``std_srvs/Trigger``; the node is named ``driver``)."""


class ControllerCoils:
    """Which coils the allocation leaves out, and why (docs/control.md, coil failure)."""

    _coils: CoilExclusion
    _coil_excluded: list[bool]
    _coil_reason: str
    _graph: GraphWatch
    _applied: bool

    # provided by rclpy's Node
    create_client: Any
    get_logger: Any

    def _create_force_check(self, stage: Stage, dt_s: float, enabled: bool) -> None:
        # made now, not when needed: by then discovery has found the driver's service
        self._land_client = self.create_client(Trigger, DRIVER_LAND_SERVICE)
        self._landing: Any = None
        """The landing request's future, once asked."""
        self._force = CoilForceMonitor(stage, CoilForceMonitorConfig(dt_s=dt_s))
        self._lost_impulse = LostImpulse(coil_wrench_matrix(stage), dt_s)
        self._force.warm_up()  # not on the first state (~0.1 s from numba's cache)
        self._force_check = enabled
        # logging, /diagnostics and the landing request cost milliseconds: not before the
        # command of the sample that finds a failure goes out, but after it
        # (:meth:`flush_coil_reports`: the state callback after publishing, the loop host
        # between samples; no timer: its thread would inherit the real-time priority)
        self._coil_notes: list[tuple[bool, str]] = []
        self._coils_to_report = False
        self._landing_wanted = False

    def _note(self, error: bool, text: str) -> None:
        self._coil_notes.append((error, text))

    def flush_coil_reports(self) -> None:
        """After a sample's command is out: the log lines, /diagnostics and the landing
        request queued by it (nothing to do most samples)."""
        if self._coil_notes or self._coils_to_report or self._landing_wanted:
            self._flush_coil_reports()

    def _flush_coil_reports(self) -> None:
        notes, self._coil_notes = self._coil_notes, []
        logger = self.get_logger()
        for error, text in notes:  # rclpy: one severity per call site
            if error:
                logger.error(text)
            else:
                logger.warning(text)
        if self._coils_to_report:
            self._coils_to_report = False
            coils = self._coils
            self._graph.report_coils(
                2 if coils.land_reason else 1 if coils.excluded.any() else 0, coils.reason
            )
        if self._landing_wanted:
            self._landing_wanted = False
            self._request_landing()

    def set_force_check(self, enabled: bool) -> None:
        """Run the force test or not. Turned off, the coils only it found are taken back into
        the allocation (the operator's word: it was not the coil); turned on, it learns anew."""
        if not enabled and self._force_check:
            self._force.reset()
            if self._coils.failed.any():
                self.set_failed_coils(
                    np.zeros(len(self._coil_excluded), dtype=np.bool_), '', 'force'
                )
        self._force_check = bool(enabled)

    def _check_coil_forces(self, msg: PlatenState) -> None:
        """Before the control step: the force test on this state."""
        if not self._force_check:
            return
        new = self._force.update(msg.pose, msg.valid, self._applied)
        force = self._force
        cleared = force.cleared
        if cleared.any():
            names = ', '.join(COIL_NAMES[k] for k in np.flatnonzero(cleared))
            self._note(
                False,
                f'coils {names} taken back: their force is still missing with them left out '
                '(an outside force, not the coils)',
            )
            failed = force.failed
            reason = f'coils {excluded_names(failed)} make no force' if failed.any() else ''
            self.set_failed_coils(failed, reason, 'force')
        if not new.any():
            return
        failed = force.failed
        shares = ', '.join(
            f'{COIL_NAMES[k]} {force.missing[k]:.2f}' for k in np.flatnonzero(failed)
        )
        reason = (
            f'coils {excluded_names(failed)} make no force (force residual; share of the '
            f'force missing: {shares})'
        )
        self.set_failed_coils(failed, reason, 'force')
        if not self._coils.land_reason:
            self._lost_impulse.start_after(force, new, self._coils.excluded)

    def _lost_impulse_currents(self) -> Any:
        """After the control step: the lost impulse's currents to add (8,) [A], or None."""
        return self._lost_impulse.next_currents()

    def _apply_coil_forces(self, currents: Any) -> None:
        """After the control step: the currents commanded (the force test's input)."""
        if self._force_check:
            self._force.apply(currents)

    def _on_failed_coils_reported(self, failed: Any, reason: str) -> None:
        """The driver's status: the coils its current read-back found failed."""
        failed = np.asarray(failed, dtype=np.bool_)
        if failed.any() or self._coils.failed.any():
            self.set_failed_coils(failed, reason, 'driver')
            self.flush_coil_reports()  # an executor callback, not a sample

    def set_failed_coils(self, failed: Any, reason: str = '', source: str = 'driver') -> None:
        """Leave the coils ``failed`` (8,) out of the allocation from the next state on.

        ``source`` names the reporter: ``'driver'`` (its current read-back, ``reason`` its
        words) or ``'force'`` (the force test); the allocation is solved again over the other
        coils (eq. 6, 9). A set that leaves a DOF without actuation keeps the allocation and
        reports why the stage must land (the driver lands on its own read-back test; for a coil
        only the force test found the controller asks it to). Logged and reported on
        ``/diagnostics`` on a change, after the sample's command (:meth:`flush_coil_reports`).
        """
        if self._coils.set_failed(np.asarray(failed, dtype=np.bool_), reason, source):
            self._note(False, f'coils re-allocated: {self._coils.reason or "all eight in use"}')
        elif self._coils.land_reason and self._coils.land_reason != self._coil_reason:
            self._note(True, self._coils.land_reason)
            self._landing_wanted = self._landing_wanted or source == 'force'
        coils = self._coils
        if coils.reason != self._coil_reason or coils.excluded.tolist() != self._coil_excluded:
            self._report_coils()  # a change only: the driver's status repeats its word

    def _request_landing(self) -> None:
        """A DOF lost to a coil only the force test found: ask the driver to land (its read-back
        test does not know of it); without a driver (the sim stage) say so."""
        client = self._land_client
        if not client.service_is_ready():
            self.get_logger().error(
                f'no {DRIVER_LAND_SERVICE} service (no driver in the graph): land by hand'
            )
            return
        self.get_logger().error(f'asking the driver to land ({DRIVER_LAND_SERVICE})')
        self._landing = future = client.call_async(Trigger.Request())
        future.add_done_callback(self._on_landing_answer)

    def _on_landing_answer(self, future: Any) -> None:
        answer = future.result()
        words = 'landing' if answer is not None and answer.success else 'landing refused'
        message = '' if answer is None else answer.message
        self.get_logger().error(f'driver {words}: {message}')

    def _report_coils(self, at_once: bool = False) -> None:
        """Cache the exclusions for the status; ``/diagnostics`` after the sample, or
        ``at_once`` (at start: a first publish may start a DDS thread, which must not inherit
        the spinning thread's real-time priority)."""
        coils = self._coils
        self._coil_excluded, self._coil_reason = coils.excluded.tolist(), coils.reason
        self._coils_to_report = True
        if at_once:
            self._flush_coil_reports()
