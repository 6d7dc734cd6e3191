"""Recorder and player nodes over real DDS, each peer in its own process."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from positioner_analysis.completeness import bag_completeness
from positioner_bag import open_bag
from positioner_bag.writer import BagWriter
from positioner_description.topics import SENSORS, matched_log_line

PACKAGE_ROOT = Path(__file__).resolve().parents[1]
N = 200

PUBLISHER = """
import os, sys, time, rclpy
from rclpy.duration import Duration
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('test_publisher')
pub = node.create_publisher(String, '/bagtest/chatter', 100)
end = time.monotonic() + 20
while pub.get_subscription_count() < 1 and time.monotonic() < end:
    time.sleep(0.05)
print('matched', flush=True)
while not os.path.exists(sys.argv[2]) and time.monotonic() < end:
    time.sleep(0.01)
for i in range(int(sys.argv[1])):
    pub.publish(String(data=f'msg {i}'))
    time.sleep(0.002)
print('published' if pub.wait_for_all_acked(Duration(seconds=10)) else 'not acked', flush=True)
node.destroy_node()
rclpy.shutdown()
"""

BURST_PUBLISHER = """
import os, sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('test_burst_publisher')
pub = node.create_publisher(
    String, '/bagtest/burst', QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
)
while pub.get_subscription_count() < 1:
    time.sleep(0.05)
# not a wait for the match (the test waits for the recorder's match line): the reader runs a
# while past it before the test freezes it; frozen right at the match, it can miss the burst
time.sleep(0.5)
print('matched', flush=True)
while not os.path.exists(sys.argv[1]):
    time.sleep(0.01)
for i in range(int(sys.argv[2])):
    pub.publish(String(data=f'msg {i}'))
print('published', flush=True)
time.sleep(60)
"""

LOOP_PUBLISHER = """
import os, sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from positioner_description.topics import SENSORS
from positioner_msgs.msg import SensorReadings
from positioner_runtime.qos_node import qos_from_spec
rclpy.init()
node = rclpy.create_node('test_loop_publisher')
qos = (
    qos_from_spec(SENSORS, 'publisher')
    if sys.argv[3] == 'spec'
    else QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
)
pub = node.create_publisher(SensorReadings, SENSORS.name, qos)
while pub.get_subscription_count() < 1:
    time.sleep(0.05)
print('matched', flush=True)
while not os.path.exists(sys.argv[1]):
    time.sleep(0.01)
msg, t0 = SensorReadings(), time.monotonic()
for k in range(int(sys.argv[2])):  # 1 kHz on an absolute schedule
    msg.sample_index = k
    pub.publish(msg)
    time.sleep(max(0.0, t0 + (k + 1) * 1e-3 - time.monotonic()))
print('published', flush=True)
time.sleep(60)  # alive: its history answers the recorder's requests for what it missed
"""

LATE_PUBLISHER = """
import os, sys, time, rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('test_late_publisher')
# subscribers first: both topics are on the graph before any publisher
for topic in ('/bagtest/late', '/bagtest/never'):
    node.create_subscription(String, topic, lambda m: None, 10)
print('subscribed', flush=True)
while not os.path.exists(sys.argv[1]):
    time.sleep(0.01)
pub = node.create_publisher(
    String, '/bagtest/late', QoSProfile(depth=7, reliability=ReliabilityPolicy.RELIABLE)
)
while pub.get_subscription_count() < 2:
    time.sleep(0.05)
time.sleep(0.5)  # the recorder's side of the match
for i in range(20):
    pub.publish(String(data=f'late {i}'))
print('published' if pub.wait_for_all_acked(Duration(seconds=10)) else 'not acked', flush=True)
time.sleep(60)
"""

SUBSCRIBER = """
import sys, time, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('test_subscriber')
got = []
node.create_subscription(String, '/bagtest/chatter', lambda m: got.append(m.data), 1000)
print('ready', flush=True)
end = time.monotonic() + 30
while len(got) < int(sys.argv[2]) and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
open(sys.argv[1], 'w').write('\\n'.join(got))
node.destroy_node()
rclpy.shutdown()
"""


@pytest.fixture()
def ros_env() -> Iterator[dict[str, str]]:
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(100 + os.getpid() % 100)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONPATH'] = os.pathsep.join([str(PACKAGE_ROOT), env.get('PYTHONPATH', '')])
    yield env


def start(args: list[str], env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, *args],
        env=env,
        stdout=log.open('wb'),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def wait_for(log: Path, text: str, timeout_s: float = 20.0) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if log.exists() and text in log.read_text(errors='replace'):
            return
        time.sleep(0.05)
    raise AssertionError(f'{text!r} not in {log}:\n{log.read_text(errors="replace")}')


def stop(proc: subprocess.Popen[bytes], sig: int = signal.SIGINT) -> int:
    if proc.poll() is None:
        os.killpg(proc.pid, sig)
    try:
        return proc.wait(15)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        return proc.wait(5)


@pytest.mark.timeout(90)
def test_recorder_records_another_process_and_the_bag_decodes_in_rosbags_and_mcap(
    tmp_path: Path, ros_env: dict[str, str]
) -> None:
    out = tmp_path / 'recorded'
    recorder = start(
        [
            '-m',
            'positioner_bringup.recorder_node',
            '--ros-args',
            '-p',
            'topics:=[/bagtest/chatter, /bagtest/late]',
            '-p',
            f'output:={out}',
            '-p',
            'description:=recorder test',
        ],
        ros_env,
        tmp_path / 'recorder.log',
    )
    try:
        wait_for(tmp_path / 'recorder.log', 'recorder ready')
        go = tmp_path / 'go'
        publisher = start(['-c', PUBLISHER, str(N), str(go)], ros_env, tmp_path / 'publisher.log')
        wait_for(tmp_path / 'publisher.log', 'matched', 60)  # its writer, then the reader:
        wait_for(tmp_path / 'recorder.log', matched_log_line('/bagtest/chatter', 'publisher', 1))
        go.touch()
        wait_for(tmp_path / 'publisher.log', 'published', 60)
        publisher.wait(15)
    finally:
        assert stop(recorder) == 0, (tmp_path / 'recorder.log').read_text()
    bag = open_bag(out)
    assert bag.problems == []
    assert [m.data.data for m in bag.messages()] == [f'msg {i}' for i in range(N)]
    assert bag.description == 'recorder test'
    with AnyReader([out]) as reader:
        texts = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()]
    assert texts == [f'msg {i}' for i in range(N)]
    with (out / 'recorded.mcap').open('rb') as stream:
        decoded = [
            m.data
            for _, _, _, m in make_reader(
                stream, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages()
        ]
    assert decoded == [f'msg {i}' for i in range(N)]
    stamps = [m.stamp_ns for m in bag.messages()]
    assert stamps == sorted(stamps) and abs(stamps[0] / 1e9 - time.time()) < 120


@pytest.mark.timeout(90)
def test_messages_queued_when_the_recorder_is_stopped_are_still_written(
    tmp_path: Path, ros_env: dict[str, str]
) -> None:
    """The recorder is frozen (SIGSTOP) while a burst is published, then told to stop: the
    whole burst is waiting in its reader and must reach the bag before it closes."""
    out, go, burst = tmp_path / 'recorded', tmp_path / 'go', 200
    recorder = start(
        [
            '-m',
            'positioner_bringup.recorder_node',
            '--ros-args',
            '-p',
            'topics:=[/bagtest/burst]',
            '-p',
            f'output:={out}',
        ],
        ros_env,
        tmp_path / 'recorder.log',
    )
    publisher = start(['-c', BURST_PUBLISHER, str(go), str(burst)], ros_env, tmp_path / 'pub.log')
    try:
        wait_for(tmp_path / 'pub.log', 'matched', 60)  # its writer, then the reader:
        wait_for(tmp_path / 'recorder.log', matched_log_line('/bagtest/burst', 'publisher', 1))
        os.kill(recorder.pid, signal.SIGSTOP)
        go.touch()
        wait_for(tmp_path / 'pub.log', 'published')
        time.sleep(0.5)
        os.kill(recorder.pid, signal.SIGINT)
        os.kill(recorder.pid, signal.SIGCONT)
        assert recorder.wait(15) == 0, (tmp_path / 'recorder.log').read_text()
    finally:
        stop(publisher, signal.SIGKILL)
        stop(recorder)
    assert [m.data.data for m in open_bag(out).messages()] == [f'msg {i}' for i in range(burst)]
    # written by the drain after the stop signal, or by the executor's first pass after SIGCONT
    assert f"{{'/bagtest/burst': {burst}}}" in (tmp_path / 'recorder.log').read_text()


def _wait_for_messages(bag: Path, count: int, timeout_s: float) -> int:
    """Messages in the bag being written, polled until ``count`` or ``timeout_s``."""
    end, found = time.monotonic() + timeout_s, 0
    while time.monotonic() < end and found < count:
        time.sleep(0.25)
        found = open_bag(bag).message_count
    return found


@pytest.mark.timeout(120)
@pytest.mark.parametrize(('publisher_qos', 'lossless'), [('depth1', False), ('spec', True)])
def test_a_recorder_stalled_for_1_5_s_at_1_khz_loses_nothing_with_the_loop_publisher_qos(
    tmp_path: Path, ros_env: dict[str, str], publisher_qos: str, lossless: bool
) -> None:
    """The recorder is frozen (SIGSTOP) for 1.5 s while sensor samples stream at 1 kHz, longer
    than the transport buffers on the way: with a depth-1 publisher the reliable writer has
    dropped what the reader was behind on; with the loop topics' publisher QoS (topics.py) the
    recorder catches up and the bag holds every sample."""
    out, go, count = tmp_path / 'recorded', tmp_path / 'go', 3000
    recorder = start(
        [
            '-m',
            'positioner_bringup.recorder_node',
            '--ros-args',
            '-p',
            f'topics:=[{SENSORS.name}]',
            '-p',
            f'output:={out}',
        ],
        ros_env,
        tmp_path / 'recorder.log',
    )
    publisher = start(
        ['-c', LOOP_PUBLISHER, str(go), str(count), publisher_qos], ros_env, tmp_path / 'pub.log'
    )
    try:
        wait_for(tmp_path / 'pub.log', 'matched', 60)
        wait_for(tmp_path / 'recorder.log', matched_log_line(SENSORS.name, 'publisher', 1))
        go.touch()
        time.sleep(0.2)
        os.kill(recorder.pid, signal.SIGSTOP)
        time.sleep(1.5)
        os.kill(recorder.pid, signal.SIGCONT)
        wait_for(tmp_path / 'pub.log', 'published', 60)
        # the samples lost while frozen come again on the writer's next heartbeat: wait for
        # them in the bag being written (flushed every flush_period_s), the publisher alive
        recorded = _wait_for_messages(out, count, timeout_s=10.0 if lossless else 5.0)
        assert recorded == count or not lossless, f'{recorded} of {count} recorded'
    finally:
        os.kill(recorder.pid, signal.SIGCONT)
        assert stop(recorder) == 0, (tmp_path / 'recorder.log').read_text()
        stop(publisher, signal.SIGKILL)
    (row,) = bag_completeness(open_bag(out))
    if lossless:
        assert (row.messages, row.first, row.last, row.gaps) == (count, 0, count - 1, 0)
    else:
        assert row.gaps > 100, row  # most of the 1500 samples published while it was frozen


@pytest.mark.timeout(90)
@pytest.mark.parametrize('mode', ['fast', 'realtime'])
def test_player_republishes_a_bag_and_another_process_receives_all_in_order(
    tmp_path: Path, ros_env: dict[str, str], mode: str
) -> None:
    path = tmp_path / 'source'
    with BagWriter(path, description='player source') as bag:
        string = bag.typestore.types['std_msgs/msg/String']
        bag.add_topic('/bagtest/chatter', 'std_msgs/msg/String')
        for i in range(N):
            bag.write('/bagtest/chatter', string(data=f'msg {i}'), 1_000_000_000 + i * 2_000_000)
    received = tmp_path / 'received.txt'
    subscriber = start(['-c', SUBSCRIBER, str(received), str(N)], ros_env, tmp_path / 'sub.log')
    try:
        wait_for(tmp_path / 'sub.log', 'ready')
        t0 = time.monotonic()
        player = start(
            [
                '-m',
                'positioner_bringup.player_node',
                '--ros-args',
                '-p',
                f'bag:={path}',
                '-p',
                f'mode:={mode}',
                '-p',
                'wait_for_subscribers:=1',
            ],
            ros_env,
            tmp_path / 'player.log',
        )
        assert player.wait(60) == 0, (tmp_path / 'player.log').read_text()
        elapsed = time.monotonic() - t0
        assert subscriber.wait(30) == 0
    finally:
        stop(subscriber)
    assert received.read_text().split('\n') == [f'msg {i}' for i in range(N)]
    if mode == 'realtime':
        assert elapsed > (N - 1) * 0.002


@pytest.mark.timeout(90)
def test_metadata_lists_each_channel_and_the_qos_of_a_publisher_that_appeared_late(
    tmp_path: Path, ros_env: dict[str, str]
) -> None:
    """Both topics are on the graph through a subscriber only when the recorder subscribes:
    the one that never gets a publisher is listed with 0 messages and has its MCAP channel;
    the one whose publisher comes later lists that publisher's QoS."""
    out, go = tmp_path / 'recorded', tmp_path / 'go'
    peer = start(['-c', LATE_PUBLISHER, str(go)], ros_env, tmp_path / 'peer.log')
    recorder = start(
        [
            '-m',
            'positioner_bringup.recorder_node',
            '--ros-args',
            '-p',
            'topics:=[/bagtest/late, /bagtest/never]',
            '-p',
            f'output:={out}',
        ],
        ros_env,
        tmp_path / 'recorder.log',
    )
    try:
        wait_for(tmp_path / 'peer.log', 'subscribed', 60)
        wait_for(tmp_path / 'recorder.log', 'recording /bagtest/never', 60)
        wait_for(tmp_path / 'recorder.log', 'recording /bagtest/late', 60)
        go.touch()
        wait_for(tmp_path / 'peer.log', 'published', 60)
        wait_for(tmp_path / 'recorder.log', matched_log_line('/bagtest/late', 'publisher', 1))
        time.sleep(0.5)  # the recorder's next discovery pass (discovery_period_s) sees its QoS
    finally:
        assert stop(recorder) == 0, (tmp_path / 'recorder.log').read_text()
        stop(peer, signal.SIGKILL)
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    listed = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    with (out / 'recorded.mcap').open('rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    assert set(listed) == {c.topic for c in summary.channels.values()}
    assert listed['/bagtest/never']['message_count'] == 0
    assert listed['/bagtest/late']['message_count'] == 20
    (offered,) = listed['/bagtest/late']['topic_metadata']['offered_qos_profiles']
    assert offered['reliability'] == 'reliable'
    assert '/bagtest/late' in open_bag(out).topics
    assert 'reliable' in open_bag(out).topics['/bagtest/late'].qos_profiles
