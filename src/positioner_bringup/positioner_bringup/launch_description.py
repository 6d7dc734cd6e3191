"""The launch files' mapping of :mod:`positioner_bringup.launch_plan` onto launch / launch_ros.

Used by ``launch/sim_graph.launch.py`` and ``launch/driver_graph.launch.py`` only. ``launch``
and ``launch_ros`` come with a system ROS 2 (they are not on PyPI): they are imported when a
description is built, never when this module is imported. Each :class:`LaunchEntry` becomes
one launch_ros ``Node``; an entry with start conditions is started by an ``OnProcessIO``
handler on the nodes it waits for, once their output meets every condition
(:class:`~positioner_bringup.launch_plan.StartGate`). No node, parameter or order is decided
here.
"""

from __future__ import annotations

from typing import Any

from positioner_bringup.launch_plan import LaunchEntry, StartGate, launch_arguments, launch_graph


def graph_launch_description(stage: str) -> Any:
    """The ``LaunchDescription`` of the ``stage``'s graph: its arguments, then its nodes."""
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    return LaunchDescription(
        [
            *(
                DeclareLaunchArgument(a.name, default_value=a.default, description=a.description)
                for a in launch_arguments(stage)
            ),
            OpaqueFunction(function=graph_actions, args=[stage]),
        ]
    )


def graph_actions(context: Any, stage: str) -> list[Any]:
    """Plan the graph from the launch arguments' values; one ``Node`` per entry.

    Event handlers come first, so that they are registered before any node writes output.
    """
    entries = launch_graph(stage, dict(context.launch_configurations))
    nodes = {entry.name: node_action(entry) for entry in entries}
    handlers: list[Any] = []
    started: list[Any] = []
    for entry in entries:
        if entry.start_after:
            handlers += _start_when_met(entry, nodes)
        else:
            started.append(nodes[entry.name])
    return [*handlers, *started]


def node_action(entry: LaunchEntry) -> Any:
    """The launch_ros ``Node`` of one entry."""
    from launch.actions import Shutdown
    from launch_ros.actions import Node

    extra: dict[str, Any] = {}
    if entry.node_name is not None:
        extra['name'] = entry.node_name
    if entry.ends_launch:
        extra['on_exit'] = [Shutdown(reason=f'{entry.name} finished')]
    return Node(
        package=entry.package,
        executable=entry.executable,
        output='screen',
        parameters=[str(path) for path in entry.params_files],
        remappings=list(entry.remappings),
        **extra,
    )


def _start_when_met(entry: LaunchEntry, nodes: dict[str, Any]) -> list[Any]:
    from launch.actions import RegisterEventHandler
    from launch.event_handlers import OnProcessIO

    gate = StartGate(entry.start_after)
    action = nodes[entry.name]

    def watcher(name: str) -> Any:
        def on_output(event: Any) -> list[Any] | None:
            text = event.text.decode(errors='replace')
            return [action] if gate.feed(name, text) else None

        return on_output

    return [
        RegisterEventHandler(
            OnProcessIO(
                target_action=nodes[name], on_stdout=watcher(name), on_stderr=watcher(name)
            )
        )
        for name in gate.nodes
    ]
