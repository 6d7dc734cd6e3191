"""Topic names and QoS profiles of the positioner graph, as plain data (no rclpy).

Every node builds its rclpy ``QoSProfile`` from these specs (depth, KEEP_LAST history,
reliability and durability by name), e.g. with ``positioner_runtime.qos_node.qos_from_spec``;
this module itself stays free of rclpy so that pure tools (bag analysis, docs) can read it.

QoS choices (see docs/topics.md):

* Control-loop topics (sensors, state, coil currents) are RELIABLE; their subscribers in the
  loop keep KEEP_LAST depth 1 (``depth``): a controller must act on the newest sample only, a
  loop reader that falls behind skips to the newest instead of queueing latency. Their
  publishers keep a deep history (``publisher_depth``, :data:`RECORDING_CATCH_UP_S` at the
  rate): a reliable writer re-sends only what is still in its history, so a depth-1 writer
  loses every sample a stalled reader (the recorder, starved of CPU for a moment, its
  transport buffer overrun) was behind on; with the deep history the recorder gets them
  re-sent and the bag holds every sample. Loop readers are reliable in lockstep, so that the
  simulation (one sample in flight) never loses a sample to the transport and stalls, and best
  effort in real time (role ``'newest'``), so that they never wait for a re-sent old sample.
* The setpoint is published RELIABLE + TRANSIENT_LOCAL depth 1 (:data:`SETPOINT`: a late
  joiner that asks for it gets the last setpoint); the controller subscribes RELIABLE +
  VOLATILE (:data:`SETPOINT_SUBSCRIPTION`), which matches every reliable publisher, volatile
  (rclpy's default QoS, ``ros2 topic pub``) or transient local. A controller that joins late
  therefore gets no latched sample: it holds the platen's pose until a setpoint arrives.
* Status / truth topics meant for recording are RELIABLE with a deeper queue (50), their
  publishers with the loop topics' deep history.
* The recorder subscribes every topic with :data:`RECORDER_DEPTH` (``qos_depth('recorder')``).
* The recorder's readiness (:data:`RECORDER_READY`) is RELIABLE + TRANSIENT_LOCAL depth 1: a
  loop that subscribes after the recorder announced it still gets the announcement.
* ``/clock`` is published RELIABLE depth 1, which matches rclpy's best-effort clock subscriber.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Final

from positioner_description.errors import ConfigError, UnknownTopicError

RELIABILITIES: Final = ('reliable', 'best_effort')
DURABILITIES: Final = ('volatile', 'transient_local')
ROLES: Final = ('subscriber', 'newest', 'publisher', 'recorder')
"""Who an endpoint's QoS is for: a loop subscriber in lockstep, a loop subscriber in real time
(best effort: the newest sample, never a re-sent old one), a publisher, the recorder."""
RECORDING_CATCH_UP_S: Final = 5.0
"""How long [s] at 1 kHz the loop publishers' history lasts for a reliable reader to get back
what it missed: a reader whose transport buffer overran while it stalled asks for the lost
samples on the writer's next heartbeat (Fast DDS: every 3 s), so 3 s plus a 2 s stall."""
LOOP_PUBLISHER_DEPTH: Final = 5000
"""History [messages] of the 1 kHz publishers: :data:`RECORDING_CATCH_UP_S` at 1 kHz."""
RECORDER_DEPTH: Final = 10000
"""The recorder's reader queue [messages] per topic: 10 s at 1 kHz of a slow write."""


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
    publisher_depth: int | None = None
    """History a publisher keeps [messages], for reliable readers to catch up; None = depth."""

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
        if self.publisher_depth is not None and self.publisher_depth < self.depth:
            raise ConfigError(
                f'{self.name}: publisher_depth must be >= depth ({self.depth}), '
                f'got {self.publisher_depth}'
            )

    def qos_depth(self, role: str = 'subscriber') -> int:
        """KEEP_LAST depth of an endpoint of this topic for ``role`` (one of :data:`ROLES`).

        ``'subscriber'`` and ``'newest'``: :attr:`depth` (the loop's readers act on the newest
        sample); ``'publisher'``: :attr:`publisher_depth` (default :attr:`depth`);
        ``'recorder'``: :data:`RECORDER_DEPTH`, at least the publishers' history.
        """
        if role in ('subscriber', 'newest'):
            return self.depth
        published = self.depth if self.publisher_depth is None else self.publisher_depth
        if role == 'publisher':
            return published
        if role == 'recorder':
            return max(RECORDER_DEPTH, published)
        raise ConfigError(f'{self.name}: role must be one of {ROLES}, got {role!r}')

    def qos_reliability(self, role: str = 'subscriber') -> str:
        """Reliability of an endpoint for ``role``: :attr:`reliability`, best effort for
        ``'newest'``.

        A reliable reader delivers in order: once its transport buffer overran (the process
        starved of CPU), it holds every newer sample until the writer re-sends the lost ones
        from its deep history, on the writer's next heartbeat. A real-time loop reader must
        not wait for old samples, so it reads best effort (it matches the reliable writers).
        """
        self.qos_depth(role)  # checks the role
        return 'best_effort' if role == 'newest' else self.reliability


SENSORS: Final = TopicSpec(
    '/positioner/sensors',
    'positioner_msgs/msg/SensorReadings',
    depth=1,
    rate_hz=1000.0,
    publisher_depth=LOOP_PUBLISHER_DEPTH,
    description='raw distances of sensors s1..s6 [m]',
)
STATE: Final = TopicSpec(
    '/positioner/state',
    'positioner_msgs/msg/PlatenState',
    depth=1,
    rate_hz=1000.0,
    publisher_depth=LOOP_PUBLISHER_DEPTH,
    description='estimated platen pose and velocity',
)
SETPOINT: Final = TopicSpec(
    '/positioner/setpoint',
    'positioner_msgs/msg/Setpoint',
    depth=1,
    durability='transient_local',
    description='desired pose, velocity, acceleration',
)
SETPOINT_SUBSCRIPTION: Final = TopicSpec(
    SETPOINT.name,
    SETPOINT.msg_type,
    depth=64,
    durability='volatile',
    description="the controller's setpoint subscription: matches volatile and transient-local "
    'reliable publishers; depth = its setpoint buffer',
)
COIL_CURRENTS: Final = TopicSpec(
    '/positioner/coil_currents',
    'positioner_msgs/msg/CoilCurrents',
    depth=1,
    rate_hz=1000.0,
    publisher_depth=LOOP_PUBLISHER_DEPTH,
    description='commanded coil currents x1 x2 y1 y2 z1 z2 z3 z4 [A]',
)
CONTROLLER_STATUS: Final = TopicSpec(
    '/positioner/controller/status',
    'positioner_msgs/msg/ControllerStatus',
    depth=50,
    rate_hz=1000.0,
    publisher_depth=LOOP_PUBLISHER_DEPTH,
    description='controller internals per step',
)
SIM_TRUE_STATE: Final = TopicSpec(
    '/positioner/sim/true_state',
    'positioner_msgs/msg/PlatenState',
    depth=50,
    rate_hz=1000.0,
    publisher_depth=LOOP_PUBLISHER_DEPTH,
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
RECORDER_READY: Final = TopicSpec(
    '/positioner/recorder/ready',
    'std_msgs/msg/String',
    depth=1,
    durability='transient_local',
    description="the recorder's readiness (latched): the comma-separated topics whose "
    'subscription has matched every publisher it expects (expect_publishers); a lockstep '
    'loop starts its first sample once every recorded loop topic is listed',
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
    RECORDER_READY,
    CLOCK,
)

SAMPLE_INDEXED: Final[tuple[TopicSpec, ...]] = (
    SENSORS,
    STATE,
    COIL_CURRENTS,
    CONTROLLER_STATUS,
    SIM_TRUE_STATE,
)
"""The loop topics whose messages carry the ``sample_index`` of the sensor sample they answer
(a bag holds every sample when none of these misses an index)."""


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


def ready_topics(data: str) -> set[str]:
    """The topics a :data:`RECORDER_READY` message (its ``data``) lists."""
    return {topic for topic in data.split(',') if topic}
