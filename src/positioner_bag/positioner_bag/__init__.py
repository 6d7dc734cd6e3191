"""Bag tools: write, read, reindex and inspect rosbag2 MCAP bags (pure core, no rclpy)."""

from .errors import (
    BagCorruptError,
    BagError,
    BagNotFoundError,
    BagWriteError,
    TypeDefinitionError,
    UndecodableTopicError,
    UnknownTopicError,
)
from .reader import Bag, BagMessage, Problem, TopicInfo, open_bag

__all__ = [
    'Bag',
    'BagCorruptError',
    'BagError',
    'BagMessage',
    'BagNotFoundError',
    'BagWriteError',
    'Problem',
    'TopicInfo',
    'TypeDefinitionError',
    'UndecodableTopicError',
    'UnknownTopicError',
    'open_bag',
]
