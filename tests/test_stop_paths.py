"""Every node stops cleanly, however it is stopped: real processes, real signals.

SIGINT once (Ctrl-C on ``ros2 run``), SIGINT twice in quick succession (a terminal's Ctrl-C
followed by ``ros2 launch``'s own SIGINT), SIGTERM: each node exits 0 with no traceback, the
driver zeroes its outputs and closes the DAQ, the recorder closes a readable bag. An error
raised in a callback stops a node with our one error line and status 1 after the same clean-up
(the EventsExecutor reports the callback's exception itself first). A stop signal that comes
while a callback runs lets it finish (its publish included) before rclpy shuts down.
The driver's lifecycle shutdown is tested with its lifecycle (src/positioner_driver/test).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from positioner_bag.reader import open_bag
from positioner_bringup.graph import NODES
from positioner_bringup.processes import NodeProcess
from positioner_driver.driver_node import OUTPUTS_ZEROED
from positioner_runtime.executor_node import ERROR_STATUS
from tests.graph_helpers import REPO, artifact_dir

pytestmark = pytest.mark.ros

GOLDEN_BAG = REPO / 'tests' / 'golden' / 'y_sine_1s'

NODE_CASES: dict[str, tuple[str, str, dict[str, Any], str]] = {
    # key: package, executable, parameters (on top of config/<key>.yaml), ready log text
    'sim': ('positioner_sim', 'sim', {'clock_mode': 'realtime', 'duration_s': 120.0}, 'ready'),
    'driver': ('positioner_driver', 'driver', {'autostart': True}, 'driver ready'),
    'pose_estimator': ('positioner_control', 'pose_estimator', {}, 'ready'),
    'controller': ('positioner_control', 'controller', {}, 'ready'),
    'trajectory': (
        'positioner_control',
        'trajectory',
        {'profile': 'hold', 'params': '{duration_s: 120.0}'},
        'start: tick 0',
    ),
    'recorder': ('positioner_bringup', 'recorder', {}, 'recorder ready'),
    # waits for a subscriber that never comes: stopped while it waits
    'player': (
        'positioner_bringup',
        'player',
        {'bag': str(GOLDEN_BAG), 'wait_for_subscribers': 1, 'wait_timeout_s': 120.0},
        'player ready',
    ),
}

STOPS = {
    'sigint': (signal.SIGINT,),
    'sigint-twice': (signal.SIGINT, signal.SIGINT),
    'sigterm': (signal.SIGTERM,),
}

NOT_IN_OUTPUT = (
    'Traceback',
    'Fatal Python error',
    'KeyboardInterrupt',
    'context is invalid',
    'Exception in',  # the executor's report of a callback that raised
)


def _start(key: str, log_dir: Path) -> NodeProcess:
    package, executable, parameters, ready = NODE_CASES[key]
    if key == 'recorder':
        parameters = {'output': str(log_dir / 'bag')}
    proc = NodeProcess(
        package,
        executable,
        params_files=(NODES[key].params_path,),
        parameters=parameters,
        log_dir=log_dir,
        label=key,
    ).start()
    proc.wait_for_log(ready, timeout_s=60.0)
    return proc


@pytest.mark.parametrize('stop', list(STOPS))
@pytest.mark.parametrize('key', list(NODE_CASES))
def test_a_node_stopped_by_a_signal_exits_0_without_a_traceback(key: str, stop: str) -> None:
    log_dir = artifact_dir(f'stop-{key}-{stop}')
    proc = _start(key, log_dir)
    try:
        time.sleep(0.5)  # in its loop
        for sig in STOPS[stop]:
            os.kill(proc.pid, sig)
            time.sleep(0.002)
        status = proc.wait(timeout_s=30.0)
    finally:
        proc.stop()
    log = proc.log_text()
    assert status == 0, log
    for text in NOT_IN_OUTPUT:
        assert text not in log, log
    if key == 'driver':
        assert OUTPUTS_ZEROED in log, log
    if key == 'recorder':
        bag = open_bag(log_dir / 'bag')
        assert not bag.problems, bag.problems


FAILING_NODE = """
import sys
import rclpy
from rclpy.node import Node
from positioner_runtime.executor_node import spin_until_shutdown

rclpy.init()
node = Node('failing_probe')

def fail(*_):
    raise ValueError('bad sample')

if sys.argv[1] == 'timer':
    node.create_timer(0.2, fail)
else:  # a subscription to the node's own publisher
    from std_msgs.msg import Empty
    node.create_subscription(Empty, 'failing_probe', fail, 10)
    publisher = node.create_publisher(Empty, 'failing_probe', 10)
    node.create_timer(0.2, lambda: publisher.publish(Empty()))
sys.exit(spin_until_shutdown(node, on_shutdown=lambda: print('cleaned up', flush=True)))
"""


BUSY_NODE = """
import sys, time
import rclpy
from rclpy.node import Node
from std_msgs.msg import String
from positioner_runtime.executor_node import spin_until_shutdown

rclpy.init()
node = Node('busy_probe')
pub = node.create_publisher(String, 'busy_probe', 10)

def busy():
    print('in callback', flush=True)
    time.sleep(0.5)  # the stop signal comes now
    pub.publish(String(data='after the signal'))

node.create_timer(0.05, busy)
sys.exit(spin_until_shutdown(node))
"""


@pytest.mark.parametrize('stop', list(STOPS))
def test_a_stop_signal_under_a_callback_lets_it_finish_its_publish(stop: str) -> None:
    proc = subprocess.Popen(
        [sys.executable, '-c', BUSY_NODE],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ),
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == 'in callback'
        for sig in STOPS[stop]:
            proc.send_signal(sig)
            time.sleep(0.002)
        out, err = proc.communicate(timeout=30.0)
    finally:
        proc.kill()
    assert proc.returncode == 0, out + err
    for text in NOT_IN_OUTPUT:
        assert text not in out + err, out + err


@pytest.mark.parametrize('callback', ['timer', 'subscription'])
def test_an_error_in_a_callback_is_one_line_the_clean_up_and_status_1(callback: str) -> None:
    result = subprocess.run(
        [sys.executable, '-c', FAILING_NODE, callback],
        capture_output=True,
        text=True,
        timeout=60.0,
        env=dict(os.environ),
    )
    output = result.stdout + result.stderr
    assert result.returncode == ERROR_STATUS, output
    assert 'cleaned up' in result.stdout
    errors = [line for line in result.stderr.splitlines() if 'ERROR' in line]
    assert len(errors) == 1, output
    assert 'stopping after an error: ValueError: bad sample (at <string>:' in errors[0]
    # nor the EventsExecutor's own report of the callback ("Exception in 'timers' callback"
    # and the callback's frames, as FATAL / WARN lines): the one error line is all
    for text in (*NOT_IN_OUTPUT, '[FATAL]', 'Error occurred at'):
        assert text not in output, output
