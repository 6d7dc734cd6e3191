"""The controller's watch on the ROS graph and its setpoints, reported on ``/diagnostics``.

Two graphs on one ROS domain (two simulators or drivers, two controllers) feed each other's
loops: every controller then sees more than one publisher of ``/positioner/sensors`` or of
``/positioner/coil_currents`` (its own included). :meth:`GraphWatch.check`, called by the
controller every few hundred milliseconds (never per sample), counts them; on a change it logs
an error line naming the topic and the count (``2 publishers on /positioner/coil_currents ...``)
and publishes a ``diagnostic_msgs/DiagnosticArray`` with the status ``controller: graph``
(ERROR while a second publisher is seen, OK otherwise), ``controller: setpoint`` (WARN with
the last rejection or clamping reason of an arriving setpoint, OK while none) and
``controller: coils`` (OK on eight coils, WARN with the reason while coils are left out of the
allocation, ERROR when the failed coils leave a DOF without actuation; published at once on
a change, :meth:`GraphWatch.report_coils`).
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from positioner_description.topics import COIL_CURRENTS, DIAGNOSTICS, SENSORS
from positioner_runtime.qos_node import qos_from_spec

WATCHED = (SENSORS.name, COIL_CURRENTS.name)
"""Topics with exactly one publisher in one graph: the stage's sensors, the controller's
currents."""
GRAPH_STATUS = 'controller: graph'
SETPOINT_STATUS = 'controller: setpoint'
COILS_STATUS = 'controller: coils'


def conflict_line(topic: str, count: int) -> str:
    """The error line for ``count`` (> 1) publishers on ``topic``."""
    return (
        f'{count} publishers on {topic}: another graph on this ROS domain? '
        'Give each graph its own ROS_DOMAIN_ID'
    )


class GraphWatch:
    """Counts the publishers of :data:`WATCHED` and reports conflicts and setpoint reasons."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._publisher = node.create_publisher(
            DiagnosticArray, DIAGNOSTICS.name, qos_from_spec(DIAGNOSTICS, 'publisher')
        )
        self._counts = dict.fromkeys(WATCHED, 1)
        self._setpoint_reason = ''
        self._reported_reason = ''
        self._coils_level = 0
        self._coils_reason = ''
        self.conflict = False
        """True while a watched topic has more than one publisher."""

    def report_setpoint(self, reason: str) -> None:
        """Remember why an arriving setpoint was rejected or clamped (published at the next
        :meth:`check`)."""
        self._setpoint_reason = reason

    def report_coils(self, level: int, reason: str) -> None:
        """Publish the coils' status at once: ``level`` 0 OK (eight coils), 1 WARN (coils left
        out), 2 ERROR (a DOF without actuation); ``reason`` why."""
        self._coils_level, self._coils_reason = level, reason
        self._publish()

    def check(self) -> None:
        """Count the publishers; log a change and publish the diagnostics on any change."""
        changed = False
        for topic in WATCHED:
            count = self._node.count_publishers(topic)
            if count != self._counts[topic]:
                changed = True
                self._counts[topic] = count
                if count > 1:
                    self._node.get_logger().error(conflict_line(topic, count))
                elif self.conflict:
                    self._node.get_logger().info(f'{count} publisher(s) on {topic} again')
        self.conflict = any(count > 1 for count in self._counts.values())
        if changed or self._setpoint_reason != self._reported_reason:
            self._reported_reason = self._setpoint_reason
            self._publish()

    def _publish(self) -> None:
        graph = DiagnosticStatus(name=GRAPH_STATUS, hardware_id='positioner')
        conflicts = [conflict_line(t, c) for t, c in self._counts.items() if c > 1]
        graph.level = DiagnosticStatus.ERROR if conflicts else DiagnosticStatus.OK
        graph.message = '; '.join(conflicts) or 'one graph'
        graph.values = [KeyValue(key=t, value=str(c)) for t, c in self._counts.items()]
        setpoint = DiagnosticStatus(name=SETPOINT_STATUS, hardware_id='positioner')
        setpoint.level = DiagnosticStatus.WARN if self._setpoint_reason else DiagnosticStatus.OK
        setpoint.message = self._setpoint_reason or 'setpoints accepted'
        coils = DiagnosticStatus(name=COILS_STATUS, hardware_id='positioner')
        coils.level = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)[
            self._coils_level
        ]
        coils.message = self._coils_reason or 'all eight coils in the allocation'
        array = DiagnosticArray(status=[graph, setpoint, coils])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)
