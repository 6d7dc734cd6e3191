"""Topic names and QoS profiles of the positioner graph, as plain data (no rclpy).

Every node builds its rclpy ``QoSProfile`` from these specs (depth, KEEP_LAST history,
reliability and durability by name), e.g. with ``positioner_runtime.qos_node.qos_from_spec``;
this module itself stays free of rclpy so that pure tools (bag analysis, docs) can read it.

QoS choices (see docs/topics.md):

* Control-loop topics (sensors, state, coil currents) are RELIABLE, KEEP_LAST depth 1. A
  controller must act on the newest sample only; a reader that falls behind loses the older
  samples (visible as gaps in ``sample_index``) instead of queueing latency. Reliable rather
  than best effort so that the lockstep simulation (one sample in flight) never loses a sample
  to the transport and stalls.
* The setpoint is RELIABLE + TRANSIENT_LOCAL depth 1: a late-joining controller gets the current
  setpoint.
* Status / truth topics meant for recording are RELIABLE with a deeper queue (50) so a
  recorder can absorb short hiccups at 1 kHz.
* ``/clock`` is published RELIABLE depth 1, which matches rclpy's best-effort clock subscriber.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Final

from positioner_description.errors import ConfigError, UnknownTopicError

RELIABILITIES: Final = ('reliable', 'best_effort')
DURABILITIES: Final = ('volatile', 'transient_local')


@dataclass(frozen=True)
class TopicSpec:
    """One topic: name, ROS type and QoS (history is always KEEP_LAST)."""

    name: str
    msg_type: str
    depth: int
    reliability: str = 'reliable'
    durability: str = 'volatile'
    rate_hz: float | None = None
    description: str = ''

    def __post_init__(self) -> None:
        if not self.name.startswith('/'):
            raise ConfigError(f'topic name must be absolute, got {self.name!r}')
        if self.msg_type.count('/') != 2:
            raise ConfigError(f'msg_type must look like pkg/msg/Type, got {self.msg_type!r}')
        if self.depth < 1:
            raise ConfigError(f'{self.name}: depth must be >= 1, got {self.depth}')
        if self.reliability not in RELIABILITIES:
            raise ConfigError(f'{self.name}: reliability must be one of {RELIABILITIES}')
        if self.durability not in DURABILITIES:
            raise ConfigError(f'{self.name}: durability must be one of {DURABILITIES}')
        if self.rate_hz is not None and self.rate_hz <= 0.0:
            raise ConfigError(f'{self.name}: rate_hz must be positive')


SENSORS: Final = TopicSpec(
    '/positioner/sensors',
    'positioner_msgs/msg/SensorReadings',
    depth=1,
    rate_hz=1000.0,
    description='raw distances of sensors s1..s6 [m]',
)
STATE: Final = TopicSpec(
    '/positioner/state',
    'positioner_msgs/msg/PlatenState',
    depth=1,
    rate_hz=1000.0,
    description='estimated platen pose and velocity',
)
SETPOINT: Final = TopicSpec(
    '/positioner/setpoint',
    'positioner_msgs/msg/Setpoint',
    depth=1,
    durability='transient_local',
    description='desired pose, velocity, acceleration',
)
COIL_CURRENTS: Final = TopicSpec(
    '/positioner/coil_currents',
    'positioner_msgs/msg/CoilCurrents',
    depth=1,
    rate_hz=1000.0,
    description='commanded coil currents x1 x2 y1 y2 z1 z2 z3 z4 [A]',
)
CONTROLLER_STATUS: Final = TopicSpec(
    '/positioner/controller/status',
    'positioner_msgs/msg/ControllerStatus',
    depth=50,
    rate_hz=1000.0,
    description='controller internals per step',
)
SIM_TRUE_STATE: Final = TopicSpec(
    '/positioner/sim/true_state',
    'positioner_msgs/msg/PlatenState',
    depth=50,
    rate_hz=1000.0,
    description='true platen state of the simulator',
)
DRIVER_STATUS: Final = TopicSpec(
    '/positioner/driver/status',
    'positioner_msgs/msg/DriverStatus',
    depth=10,
    rate_hz=10.0,
    description='driver state machine, timing and command statistics',
)
DIAGNOSTICS: Final = TopicSpec(
    '/diagnostics',
    'diagnostic_msgs/msg/DiagnosticArray',
    depth=10,
    rate_hz=1.0,
    description='standard ROS diagnostics',
)
CLOCK: Final = TopicSpec(
    '/clock',
    'rosgraph_msgs/msg/Clock',
    depth=1,
    description='simulation clock (lockstep mode, use_sim_time)',
)

ALL_TOPICS: Final[tuple[TopicSpec, ...]] = (
    SENSORS,
    STATE,
    SETPOINT,
    COIL_CURRENTS,
    CONTROLLER_STATUS,
    SIM_TRUE_STATE,
    DRIVER_STATUS,
    DIAGNOSTICS,
    CLOCK,
)


def topic_by_name(name: str) -> TopicSpec:
    """Return the spec of topic ``name``.

    Raises
    ------
    UnknownTopicError
        ``name`` is not in :data:`ALL_TOPICS` (a ``KeyError``).
    """
    for spec in ALL_TOPICS:
        if spec.name == name:
            return spec
    raise UnknownTopicError(f'unknown topic {name!r}; known: {[s.name for s in ALL_TOPICS]}')


def matched_log_line(topic: str, kind: str, count: int) -> str:
    """The log line a node writes when the endpoints matched to one of its own change.

    ``kind`` is what is counted: ``'publisher'`` (for a subscription) or ``'subscriber'`` (for
    a publisher). :func:`matched_counts` reads these lines back (the bringup waits on them).
    """
    return f'matched {topic}: {count} {kind}(s)'


def matched_counts(log: str, topic: str, kind: str) -> list[int]:
    """Every count :func:`matched_log_line` logged for ``topic`` and ``kind``, in order."""
    before, after = matched_log_line(topic, kind, 0).split(' 0 ')
    pattern = re.escape(before) + r' (\d+) ' + re.escape(after)
    return [int(m) for m in re.findall(pattern, log)]
