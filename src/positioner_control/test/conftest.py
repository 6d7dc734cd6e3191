"""Fixtures shared by the positioner_control node tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest


@pytest.fixture
def probe(request: pytest.FixtureRequest) -> Iterator[object]:
    """An rclpy node of this test process (named after the test module), shut down after."""
    import rclpy
    from rclpy.node import Node

    rclpy.init()
    name = request.module.__name__.rsplit('.', 1)[-1].removeprefix('test_')
    node = Node(f'{name}_probe')
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
