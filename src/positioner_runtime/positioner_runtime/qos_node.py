"""The rclpy side of the topic table: QoS profiles and match events.

ROS plumbing (it imports rclpy), hence named like a node module. The topics and their QoS are
plain data in :mod:`positioner_description.topics`; this is the ONE conversion of a spec to an
rclpy ``QoSProfile``, shared by the sim, driver, control and bringup nodes. The match
events log every change of an endpoint's matched peers (``matched_log_line``), which is how a
supervisor knows that both sides of every connection are up before data flows. The executor
and the spin loops are :mod:`positioner_runtime.executor_node`'s.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from positioner_description.topics import (
    RECORDER_READY,
    TopicSpec,
    matched_log_line,
    ready_topics,
)


def qos_from_spec(spec: TopicSpec, role: str = 'subscriber') -> QoSProfile:
    """The rclpy QoS of a topic spec (positioner_description.topics) for an endpoint's ``role``.

    ``role`` is ``'subscriber'`` (a loop reader in lockstep: depth 1, reliable), ``'newest'``
    (a loop reader in real time: depth 1, best effort, never waiting for a re-sent sample),
    ``'publisher'`` (the deep history a stalled reliable recorder catches up from) or
    ``'recorder'`` (its deep reader queue); see ``TopicSpec.qos_depth`` / ``qos_reliability``.
    """
    profile: QoSProfile = QoSProfile(
        depth=spec.qos_depth(role),
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy[spec.qos_reliability(role).upper()],
        durability=DurabilityPolicy[spec.durability.upper()],
    )
    return profile


class RecorderReady:
    """A node's subscription to the recorder's latched readiness (:data:`RECORDER_READY`).

    ``msg_class`` is ``std_msgs.msg.String`` (the caller's import: this package has no
    message dependency). :meth:`lists` says whether the recorder's readers have matched
    every publisher it expects on each of the topics: a loop that starts after that has every
    sample of those topics in the bag.
    """

    def __init__(self, node: Node, msg_class: Any) -> None:
        self.topics: set[str] = set()
        self.subscription = node.create_subscription(
            msg_class, RECORDER_READY.name, self._on_ready, qos_from_spec(RECORDER_READY)
        )

    def _on_ready(self, msg: Any) -> None:
        self.topics = ready_topics(str(msg.data))

    def lists(self, topics: Iterable[str]) -> bool:
        """Whether the newest readiness message lists every one of ``topics``."""
        return set(topics) <= self.topics


def publisher_match_events(node: Node, topic: str) -> PublisherEventCallbacks:
    """Event callbacks for a publisher on ``topic``: log each change of matched subscribers.

    DDS matches the two sides of a connection separately; a publisher's count says that it
    sends to a subscriber, not that the subscriber accepts its data yet.
    """
    return PublisherEventCallbacks(matched=_match_logger(node, topic, 'subscriber'))


def subscription_match_events(
    node: Node, topic: str, on_count: Callable[[int], None] | None = None
) -> SubscriptionEventCallbacks:
    """Event callbacks for a subscription on ``topic``: log each change of matched publishers
    and hand the new count to ``on_count``.

    This is the reader's side of each match: a volatile reliable reader gets what a writer
    sends from the moment the reader has matched that writer, nothing sent before.
    """
    return SubscriptionEventCallbacks(matched=_match_logger(node, topic, 'publisher', on_count))


def _match_logger(
    node: Node, topic: str, kind: str, on_count: Callable[[int], None] | None = None
) -> Any:
    logger = node.get_logger()  # type: ignore[no-untyped-call]

    def on_matched(status: Any) -> None:
        logger.info(matched_log_line(topic, kind, int(status.current_count)))
        if on_count is not None:
            on_count(int(status.current_count))

    return on_matched
