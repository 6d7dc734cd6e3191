"""Intra-process delivery between the nodes of one process (rclcpp composition, for rclpy).

ROS plumbing (it imports rclpy), hence named like a node module.

rclpy has no intra-process communication: a message published by one node of a process and
taken by another goes through serialization, Fast DDS and the executor. :class:`IntraProcess`
hands it over directly instead (no serialization, no DDS, no executor wake-up), while every
subscriber OUTSIDE the process still receives every message over DDS. Semantics (full
discussion with measurements in docs/realtime.md):

* **Which topics.** A topic is *bypassed* once it has a publisher and a subscription in the
  attached nodes (``/rosout`` and ``/parameter_events`` never are). The DDS subscriptions of the
  process on a bypassed topic are destroyed and replaced by direct calls of their callbacks, so
  a local subscriber never gets a message twice. Consequence: a publisher OUTSIDE the process
  on a bypassed topic (e.g. a user's setpoint publisher while the trajectory node is composed
  in) is not heard by the composed subscribers (:meth:`IntraProcess.external_publishers`
  reports it; the composed runner warns). A subscription stays local once converted.
* **DDS side.** A local publisher publishes to DDS only while its DDS subscription count
  (external subscribers, and raw subscribers kept on DDS) is above zero (checked per message,
  a cheap count); a transient-local publisher always does (DDS keeps its history for late external
  subscribers). ``get_subscription_count()`` of a local publisher and ``get_publisher_count()``
  of a converted subscription keep their meaning (local + DDS).
* **Synchronous, nested.** ``publish()`` calls the local callbacks before it returns, in
  subscription order, the DDS publish first (so external subscribers see the process' order).
  A callback that publishes delivers its message at once (depth-first): the sim's command
  callback runs inside the sim's own sensors ``publish()``. A publish on a topic that is being
  delivered (a callback publishing on the topic it receives) is deferred until that delivery
  ends (a copy is queued), so each subscriber sees every topic in order. Nothing is queued
  otherwise: the QoS depth does not drop anything locally.
* **Borrowed messages.** The callbacks get the publisher's object itself (publishers here
  reuse their message objects): valid only during the callback; a subscriber that keeps data
  copies it (every subscriber of a bypassed topic in this repository does; see
  docs/realtime.md for the audit).
* **QoS matching** as DDS: a reliable subscription hears no best-effort publisher, a
  transient-local one no volatile publisher. A transient-local publisher keeps its last
  ``depth`` messages (serialized) for subscriptions that join later.
* **Raw subscriptions** (``raw=True``, the recorder) get the message serialized once per
  publish (``raw='local'``, default) or stay on DDS (``raw='dds'``).
* **Other threads.** A publish from a thread other than the one that created the manager (the
  driver's loop thread) queues a copy per subscription (KEEP_LAST depth) and wakes the executor
  with a message on a private hidden topic; the callbacks then run in the executor's thread.
* Timers, services and parameter events are still served by the executor: a loop that never
  waits (lockstep) must call ``spin_once(timeout_sec=0)`` now and then (the sim's loops do).

Create the manager before the nodes (it hooks ``Publisher.publish`` class-wide; a bound
method cached before that would skip it) and attach every node before anything is published
(``intra.add_node(node)``); entities created later are handled when they are created.
``POSITIONER_INTRA_PROCESS=0`` in the environment disables it (:func:`enabled`) and
``POSITIONER_INTRA_RAW=dds`` keeps raw subscriptions on DDS (:func:`from_env`), for before /
after measurements.
"""

from __future__ import annotations

import os
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Any

from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.subscription import Subscription

from positioner_bringup.errors import ConfigError

_DDS_PUBLISH = Publisher.publish
_DDS_COUNT = Publisher.get_subscription_count
_DDS_PUBLISHERS = Subscription.get_publisher_count


def _publish(self: Publisher, msg: Any) -> None:
    entry = self.__dict__.get('_intra_entry')
    if entry is None:
        _DDS_PUBLISH(self, msg)
    else:
        entry.manager.publish(entry, msg)


def _subscription_count(self: Publisher) -> int:
    entry = self.__dict__.get('_intra_entry')
    return int(_DDS_COUNT(self)) + (len(entry.targets) if entry is not None else 0)


def _publisher_count(self: Subscription) -> int:
    count = self.__dict__.get('_intra_count')
    return int(count() if count is not None else _DDS_PUBLISHERS(self))


def _install_hooks() -> None:
    """Route ``Publisher.publish`` (and the two counts) through the manager, class-wide.

    Class level, so that bound methods a node cached (``self._publish = pub.publish``) take
    the local path too; an instance without a manager entry costs one dict lookup.
    """
    Publisher.publish = _publish  # type: ignore[method-assign]
    Publisher.get_subscription_count = _subscription_count  # type: ignore[method-assign]
    Subscription.get_publisher_count = _publisher_count  # type: ignore[method-assign]


NEVER_BYPASSED = frozenset({'/rosout', '/parameter_events'})
ENV_SWITCH = 'POSITIONER_INTRA_PROCESS'
ENV_RAW = 'POSITIONER_INTRA_RAW'
RAW_MODES = ('local', 'dds')


def enabled() -> bool:
    """False when ``POSITIONER_INTRA_PROCESS`` is ``0`` / ``off`` / ``false``."""
    return os.environ.get(ENV_SWITCH, '1').strip().lower() not in ('0', 'off', 'false', 'no')


def from_env() -> IntraProcess | None:
    """A manager as the environment asks (None when switched off); create before the nodes."""
    return IntraProcess(os.environ.get(ENV_RAW, 'local')) if enabled() else None


def _reliable(qos: QoSProfile) -> bool:
    return bool(qos.reliability == ReliabilityPolicy.RELIABLE)


def _latched(qos: QoSProfile) -> bool:
    return bool(qos.durability == DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass(eq=False)
class LocalSubscription:
    """A subscription of an attached node served by direct calls (its DDS side destroyed)."""

    node: Node
    subscription: Any
    topic: str
    msg_type: Any
    raw: bool
    reliable: bool
    latched: bool
    depth: int
    callback: Callable[[Any], None]
    pending: deque[Any] = field(default_factory=deque)  # copies from other threads


@dataclass(eq=False)
class LocalPublisher:
    """A publisher of an attached node, with its original DDS ``publish`` / count."""

    node: Node
    publisher: Any
    topic: str
    msg_type: Any
    reliable: bool
    latched: bool
    dds_publish: Callable[[Any], None]
    dds_count: Callable[[], int]
    history: deque[bytes] | None
    manager: IntraProcess
    targets: list[LocalSubscription] = field(default_factory=list)
    needs_bytes: bool = False
    wrapped: bool = False

    def matches(self, sub: LocalSubscription) -> bool:
        """DDS matching rules: same type, reliability and durability compatible."""
        return (
            sub.msg_type is self.msg_type
            and (self.reliable or not sub.reliable)
            and (self.latched or not sub.latched)
        )


@dataclass(eq=False)
class _Topic:
    publishers: list[LocalPublisher] = field(default_factory=list)
    local: list[LocalSubscription] = field(default_factory=list)
    dds: list[tuple[Node, Any]] = field(default_factory=list)  # attached, still on DDS
    delivering: bool = False
    deferred: deque[tuple[LocalPublisher, bytes]] = field(default_factory=deque)


class IntraProcess:
    """Direct delivery among the attached nodes of this process (see the module docstring)."""

    def __init__(self, raw: str = 'local') -> None:
        if raw not in RAW_MODES:
            raise ConfigError(f'{ENV_RAW}: raw must be one of {RAW_MODES}, got {raw!r}')
        _install_hooks()
        self.raw = raw
        self._topics: dict[str, _Topic] = {}
        self._owner = threading.get_ident()
        self._lock = threading.Lock()
        self._waiting: list[LocalSubscription] = []  # subscriptions with pending copies
        self._wake_pub: Any = None
        self.delivered = 0
        """Messages handed to local callbacks (counted per callback)."""

    # -- attaching ---------------------------------------------------------------------------
    def add_node(self, node: Node) -> None:
        """Serve ``node``'s publishers and subscriptions; hook its later create / destroy."""
        if self._wake_pub is None:
            self._make_wake(node)
        self._hook(node)
        topics = set()
        for pub in list(node.publishers):
            topics.add(self._add_publisher(node, pub))
        for sub in list(node.subscriptions):
            topics.add(self._add_subscription(node, sub))
        for name in topics:
            self._update(name)

    def _make_wake(self, node: Node) -> None:
        from std_msgs.msg import Empty

        name = f'/_intra_process/wake_{os.getpid()}_{id(self):x}'
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        self._wake_msg = Empty()
        self._wake_pub = node.create_publisher(Empty, name, qos)
        self._wake_sub = node.create_subscription(Empty, name, self._drain, qos)

    def _hook(self, node: Node) -> None:
        create_pub, create_sub = node.create_publisher, node.create_subscription
        destroy_pub, destroy_sub = node.destroy_publisher, node.destroy_subscription

        def create_publisher(*args: Any, **kwargs: Any) -> Any:
            pub = create_pub(*args, **kwargs)
            self._update(self._add_publisher(node, pub))
            return pub

        def create_subscription(*args: Any, **kwargs: Any) -> Any:
            sub = create_sub(*args, **kwargs)
            self._update(self._add_subscription(node, sub))
            return sub

        def destroy_publisher(pub: Any) -> bool:
            self._forget(pub)
            return bool(destroy_pub(pub))

        def destroy_subscription(sub: Any) -> bool:
            self._forget(sub)
            return bool(destroy_sub(sub))

        setattr(node, 'create_publisher', create_publisher)  # noqa: B010 - instance hooks
        setattr(node, 'create_subscription', create_subscription)  # noqa: B010
        setattr(node, 'destroy_publisher', destroy_publisher)  # noqa: B010
        setattr(node, 'destroy_subscription', destroy_subscription)  # noqa: B010

    def _topic(self, name: str) -> _Topic:
        return self._topics.setdefault(name, _Topic())

    def _add_publisher(self, node: Node, pub: Any) -> str:
        name = str(pub.topic_name)
        if name in NEVER_BYPASSED or pub is self._wake_pub:
            return name
        qos = pub.qos_profile
        entry = LocalPublisher(
            node,
            pub,
            name,
            pub.msg_type,
            _reliable(qos),
            _latched(qos),
            partial(_DDS_PUBLISH, pub),
            partial(_DDS_COUNT, pub),
            deque(maxlen=max(1, int(qos.depth))) if _latched(qos) else None,
            self,
        )
        self._topic(name).publishers.append(entry)
        return name

    def _add_subscription(self, node: Node, sub: Any) -> str:
        name = str(sub.topic_name)
        if name not in NEVER_BYPASSED and sub is not getattr(self, '_wake_sub', None):
            self._topic(name).dds.append((node, sub))
        return name

    def _forget(self, entity: Any) -> None:
        for topic in self._topics.values():
            topic.publishers = [p for p in topic.publishers if p.publisher is not entity]
            topic.local = [s for s in topic.local if s.subscription is not entity]
            topic.dds = [(n, s) for n, s in topic.dds if s is not entity]
            self._retarget(topic)

    # -- converting --------------------------------------------------------------------------
    def _update(self, name: str) -> None:
        topic = self._topics.get(name)
        if topic is None or not topic.publishers:
            return
        keep: list[tuple[Node, Any]] = []
        joined: list[LocalSubscription] = []
        for node, sub in topic.dds:
            if sub.raw and self.raw == 'dds':
                keep.append((node, sub))
                continue
            local = self._convert(node, sub, name)
            topic.local.append(local)
            joined.append(local)
        topic.dds = keep
        for entry in topic.publishers:
            if not entry.wrapped:
                self._wrap(entry)
        self._retarget(topic)
        for local in [s for s in joined if s.latched]:  # the history for late joiners
            for entry in topic.publishers:
                if entry.history and entry.matches(local):
                    for data in list(entry.history):
                        self._call(local, data if local.raw else self._copy(entry, data))

    def _convert(self, node: Node, sub: Any, name: str) -> LocalSubscription:
        qos = sub.qos_profile
        local = LocalSubscription(
            node,
            sub,
            name,
            sub.msg_type,
            bool(sub.raw),
            _reliable(qos),
            _latched(qos),
            max(1, int(qos.depth)),
            sub.callback,
        )
        Node.destroy_subscription(node, sub)  # the original: no local unregistering here
        sub._intra_count = lambda: node.count_publishers(name)
        return local

    def _retarget(self, topic: _Topic) -> None:
        for entry in topic.publishers:
            entry.targets = [s for s in topic.local if entry.matches(s)]
            entry.needs_bytes = entry.history is not None or any(s.raw for s in entry.targets)

    def _wrap(self, entry: LocalPublisher) -> None:
        entry.wrapped = True
        entry.publisher._intra_entry = entry

    # -- delivering --------------------------------------------------------------------------
    def publish(self, entry: LocalPublisher, msg: Any) -> None:
        """``entry.publisher.publish(msg)``: DDS if subscribed there, then the local callbacks."""
        if entry.latched or entry.dds_count() > 0:  # latched: DDS keeps it for late joiners
            entry.dds_publish(msg)
        if not entry.targets and entry.history is None:
            return
        if isinstance(msg, bytes):
            data: bytes | None = msg
            msg = deserialize_message(msg, entry.msg_type)
        else:
            data = serialize_message(msg) if entry.needs_bytes else None
        if data is not None and entry.history is not None:
            entry.history.append(data)
        if threading.get_ident() != self._owner:
            self._hand_over(entry, msg, data)
            return
        topic = self._topics[entry.topic]
        if topic.delivering:  # a callback publishing on the topic it receives: after it
            topic.deferred.append((entry, data if data is not None else serialize_message(msg)))
            return
        topic.delivering = True
        try:
            for sub in entry.targets:
                self._call(sub, data if sub.raw else msg)
            while topic.deferred:
                later, raw = topic.deferred.popleft()
                copy = self._copy(later, raw)
                for sub in later.targets:
                    self._call(sub, raw if sub.raw else copy)
        finally:
            topic.delivering = False
            topic.deferred.clear()

    def _call(self, sub: LocalSubscription, msg: Any) -> None:
        self.delivered += 1
        sub.callback(msg)

    @staticmethod
    def _copy(entry: LocalPublisher, data: bytes) -> Any:
        return deserialize_message(data, entry.msg_type)

    def _hand_over(self, entry: LocalPublisher, msg: Any, data: bytes | None) -> None:
        raw = data if data is not None else serialize_message(msg)
        copy = self._copy(entry, raw)
        with self._lock:
            for sub in entry.targets:
                if len(sub.pending) >= sub.depth:  # KEEP_LAST depth, as DDS would
                    sub.pending.popleft()
                sub.pending.append(raw if sub.raw else copy)
                if sub not in self._waiting:
                    self._waiting.append(sub)
        self._wake_pub.publish(self._wake_msg)

    def _drain(self, _: Any = None) -> None:
        """Executor thread: deliver what other threads published."""
        while True:
            with self._lock:
                if not self._waiting:
                    return
                sub = self._waiting[0]
                msg = sub.pending.popleft()
                if not sub.pending:
                    self._waiting.pop(0)
            self._call(sub, msg)

    # -- graph -------------------------------------------------------------------------------
    def bypassed(self) -> list[str]:
        """The topics delivered locally (publisher and local subscription in the process)."""
        return sorted(n for n, t in self._topics.items() if t.publishers and t.local)

    def external_publishers(self) -> dict[str, int]:
        """Publishers outside the process on bypassed topics (not heard locally), by topic."""
        found: dict[str, int] = {}
        for name in self.bypassed():
            topic = self._topics[name]
            count = topic.publishers[0].node.count_publishers(name) - len(topic.publishers)
            if count > 0:
                found[name] = count
        return found
