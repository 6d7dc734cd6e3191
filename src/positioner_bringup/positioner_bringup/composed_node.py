"""Composed topology: every node of a run in ONE process on ONE executor.

``python -m positioner_bringup.composed_node PLAN.json`` (written by
:class:`positioner_bringup.graph_run.ProcessGraph`; also the ``composed`` executable). The node
classes are instantiated as they are (``SimNode()``, ``PoseEstimatorNode()``, ...) and get
their parameters exactly as separate processes do: the same params files, passed as the
context's ``--params-file`` arguments (each file is keyed by node name). Messages between the
nodes are delivered in-process (:mod:`positioner_bringup.intra_process_node`: direct callback
calls, no serialization, no DDS; subscribers outside the process still get every message over
DDS),
attached before anything is published. One EventsExecutor (spun with finite timeouts only)
serves all nodes' timers, services and external messages; the simulator's own lockstep /
realtime loop drives it.
All nodes share that one thread (spun by
:func:`positioner_runtime.executor_node.spin_until_shutdown`), so it runs at the highest
``realtime_priority`` any node asks for, once; the driver's sample loop keeps its own thread
and applies its own. The process is pinned to every CPU any node's ``cpu_affinity`` names and
its Fast DDS threads get the highest ``dds_priority``
(:func:`positioner_runtime.executor_node.apply_scheduling`).

Prints ``composed ready`` once every node is constructed, ``PROGRESS t=<sim s>`` twice a
second (wall), and closes the recorder's bag on SIGINT / SIGTERM or at the end.
"""

from __future__ import annotations

import importlib
import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

from positioner_bringup.intra_process_node import IntraProcess, from_env
from positioner_runtime.executor_node import (
    make_executor,
    spin_for,
    spin_until,
    spin_until_shutdown,
)

PROGRESS_PERIOD_S = 0.5


def _node_class(module: str, class_name: str) -> Any:
    return getattr(importlib.import_module(module), class_name)


def _ros_args(plan: dict[str, Any]) -> list[str]:
    """Every node's params file, then the run's overrides file (so that it wins)."""
    files = list(dict.fromkeys(p for key in plan['nodes'] for p in plan['params_files'][key]))
    last = [p for p in files if p.endswith(OVERRIDES_NAME)]
    args = ['--ros-args']
    for path in [p for p in files if p not in last] + last:
        args += ['--params-file', path]
    return args


OVERRIDES_NAME = 'parameters.yaml'


def _raise_interrupt(*_: object) -> None:
    raise KeyboardInterrupt


def build_nodes(plan: dict[str, Any], intra: IntraProcess | None = None) -> dict[str, Any]:
    """Construct every node of the plan (their own classes, no arguments), attach to ``intra``."""
    from positioner_bringup.graph import NODES

    nodes: dict[str, Any] = {}
    # the recorder last: it then finds every topic of the graph when it is constructed
    order = [k for k in plan['nodes'] if k != 'recorder'] + [
        k for k in plan['nodes'] if k == 'recorder'
    ]
    for key in order:
        spec = NODES[key]
        nodes[key] = _node_class(spec.module, spec.class_name)()
        if intra is not None:  # before anything is published (the latched start setpoint)
            intra.add_node(nodes[key])
    if 'trajectory' in nodes:
        nodes['trajectory'].prepare()
    driver = nodes.get('driver')
    if driver is not None and driver.get_parameter('autostart').value:
        driver.trigger_configure()
        driver.trigger_activate()
    return nodes


def run(plan: dict[str, Any]) -> int:
    """Build, run until the stage is done (or interrupted), close the bag. Exit code."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=_ros_args(plan), signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    nodes: dict[str, Any] = {}
    intra = from_env()  # before the nodes: it hooks Publisher.publish
    try:
        nodes = build_nodes(plan, intra)
        clock_node = rclpy.create_node('composed_progress')
    except BaseException as exc:
        _close(nodes)
        return _report_failure(exc)
    stage = nodes[plan['stage_node']]
    warned: set[str] = set()
    clock_node.create_timer(PROGRESS_PERIOD_S, lambda: _progress(stage, intra, warned))
    if intra is not None:
        print('composed: in-process delivery on ' + ', '.join(intra.bypassed()), flush=True)
    print('composed ready: ' + ', '.join(nodes), flush=True)

    def run_stage(executor: Any) -> int:
        try:
            wall, cpu = time.monotonic(), time.process_time()
            _run_stage(plan, stage, executor)
            wall, cpu = time.monotonic() - wall, time.process_time() - cpu
            _progress(stage, intra, warned)
            if plan['stage_node'] == 'sim':
                samples = stage.sim.sample_index
                print(
                    f'sim done: {samples} samples, {stage.sim.time_s:.3f} s simulated in '
                    f'{wall:.3f} s wall ({samples / wall if wall > 0 else 0.0:.1f} samples/s), '
                    f'process CPU {cpu / max(samples, 1) * 1e6:.0f} us/sample, '
                    f'stats {stage.stats}',
                    flush=True,
                )
        except BaseException as exc:
            return _report_failure(exc)
        return 0

    # the stage first: it logs the process-wide scheduling lines
    spun = [stage, *(node for node in nodes.values() if node is not stage), clock_node]
    try:
        return spin_until_shutdown(
            spun,
            executor=make_executor(),
            work=run_stage,
            on_shutdown=lambda: _stop(nodes),
            thread_name='composed spin thread',
        )
    except Exception as exc:  # noqa: BLE001 - the scheduling refused: one line
        return _report_failure(exc)


def _report_failure(exc: BaseException) -> int:
    """One line for what ended the run early; the exit code (0 interrupted, 1 an error)."""
    if isinstance(exc, KeyboardInterrupt):
        print('composed: interrupted', flush=True)
        return 0
    if not isinstance(exc, Exception):
        raise exc
    print(f'composed: error: {type(exc).__name__}: {exc}', flush=True)
    return 1


def _progress(stage: Any, intra: IntraProcess | None, warned: set[str]) -> None:
    t = stage.sim.time_s if hasattr(stage, 'sim') else time.monotonic() - _T0
    print(f'PROGRESS t={t:.3f}', flush=True)
    for topic, count in (intra.external_publishers() if intra is not None else {}).items():
        if topic not in warned:
            warned.add(topic)
            print(
                f'composed: warning: {count} publisher(s) outside the process on {topic} are '
                'not heard by the composed nodes (in-process delivery, docs/realtime.md)',
                flush=True,
            )


_T0 = time.monotonic()


def _run_stage(plan: dict[str, Any], stage: Any, executor: Any) -> None:
    from rclpy.utilities import ok

    if plan['stage_node'] == 'sim':
        from positioner_sim.sim_node import run_lockstep, run_realtime

        (run_lockstep if stage.clock_mode == 'lockstep' else run_realtime)(stage, executor)
        spin_for(executor, 0.2, poll_s=0.05)  # let reliable deliveries finish
        return
    spin_until(executor, lambda: not ok(), float(plan['duration_s']) + 0.3, poll_s=0.05)


def _stop(nodes: dict[str, Any]) -> None:
    """Ignore further stop signals, close the recorder's bag, zero the driver's outputs."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    recorder = nodes.get('recorder')
    if recorder is not None:
        recorder.close()
    driver = nodes.get('driver')
    if driver is not None and hasattr(driver, '_stop'):
        driver._stop()  # zero the outputs (what the driver's own main does)


def _close(nodes: dict[str, Any]) -> None:
    """:func:`_stop`, then destroy the nodes and shut rclpy down (before anything spun)."""
    from rclpy.utilities import try_shutdown

    try:
        _stop(nodes)
    finally:
        for node in nodes.values():
            node.destroy_node()
        try_shutdown()


def main(argv: list[str] | None = None) -> int:
    """``composed PLAN.json``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    plan_args = [a for a in argv if a.endswith('.json')]
    if len(plan_args) != 1:
        print(
            'usage: composed PLAN.json (written by positioner run --topology composed)',
            file=sys.stderr,
        )
        return 2
    plan = json.loads(Path(plan_args[0]).read_text('utf8'))
    return run(plan)


if __name__ == '__main__':
    sys.exit(main())
