"""The CLI path on bags we did not record: ``positioner bag info``, ``positioner analyze``,
``positioner replay`` and the ``player`` executable, as the user runs them (subprocesses).

Bags: each bag of ``shared/testdata/rosbag2-made`` (made by the real rosbag2), and variants
of a golden bag with missing topics, an extra topic and out-of-order stamps. Each command
must end (timeout), exit with a documented code, print no traceback, and say what it could
not do. The in-process reader/analysis cases live in ``src/positioner_bringup/test``.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from positioner_bag import open_bag
from positioner_bag.writer import BagWriter
from positioner_bringup.processes import find_executable

REPO = Path(__file__).resolve().parents[1]
SHARED_BAGS = (
    'bag_with_topics_and_service_events',
    'cdr_test',
    'multiple_files',
    'talker',
    'wbag',
)
"""The bags of ``rosbag2-made`` (fixture ``rosbag2_made``); a test checks that none is missing
or new."""
GOLDEN = REPO / 'tests' / 'golden' / 'y_sine_1s'
TIMEOUT_S = 120.0
NOT_INSTALLED = {'cdr_test', 'bag_with_topics_and_service_events'}
"""Their types (test_msgs) are not installed here: the player refuses with one line."""


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ['positioner', *args],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        cwd=REPO,
        env=dict(os.environ),
    )


def player(bag: Path, *params: str) -> subprocess.CompletedProcess[str]:
    command = [
        str(find_executable('positioner_bringup', 'player')),
        '--ros-args',
        '-p',
        f'bag:={bag}',
        '-p',
        'mode:=fast',
    ]
    for param in params:
        command += ['-p', param]
    return subprocess.run(
        command, capture_output=True, text=True, timeout=TIMEOUT_S, env=dict(os.environ)
    )


def assert_no_traceback(result: subprocess.CompletedProcess[str]) -> None:
    assert 'Traceback' not in result.stdout + result.stderr, result.stdout + result.stderr


def variant(
    tmp_path: Path,
    name: str,
    *,
    drop: tuple[str, ...] = (),
    extra: bool = False,
    reverse_every: int = 0,
) -> Path:
    """A copy of the golden bag: ``drop`` topics, an extra ``/chatter``, swapped pairs."""
    source = open_bag(GOLDEN)
    items = [m for m in source.messages(decode=False) if m.topic not in drop]
    if reverse_every:  # swap neighbours every n messages: stamps go backwards in the file
        for i in range(0, len(items) - 1, reverse_every):
            items[i], items[i + 1] = items[i + 1], items[i]
    schemas = {
        ch.topic: scan.schemas[ch.schema_id].text
        for scan in source.scans
        for ch in scan.channels.values()
        if ch.schema_id in scan.schemas
    }
    target = tmp_path / name
    with BagWriter(
        target,
        compression='zstd',
        description=f'{name} of {GOLDEN.name}',
        custom_data={k: v for k, v in source.custom_data.items() if k != 'description'},
    ) as out:
        for topic, info in source.topics.items():
            if topic not in drop:  # the golden bag's own definitions: the raw data is theirs
                out.add_topic(
                    topic,
                    info.msgtype,
                    info.qos_profiles,
                    msgdef=schemas.get(topic),
                    type_hash=info.type_hash or None,
                )
        if extra:
            out.add_topic('/chatter', 'std_msgs/msg/String')
        for i, m in enumerate(items):
            out.write_serialized(m.topic, bytes(m.data), m.stamp_ns)
            if extra and i % 10 == 0:
                out.write_serialized(
                    '/chatter', b'\x00\x01\x00\x00\x03\x00\x00\x00hi\x00', m.stamp_ns
                )
    return target


def test_the_rosbag2_made_folder_holds_exactly_the_bags_tested_here(rosbag2_made: Path) -> None:
    assert tuple(sorted(p.name for p in rosbag2_made.iterdir() if p.is_dir())) == SHARED_BAGS


@pytest.mark.timeout(300)
@pytest.mark.parametrize('name', SHARED_BAGS)
def test_bag_info_on_a_rosbag2_made_bag_lists_its_topics(name: str, rosbag2_made: Path) -> None:
    result = cli('bag', 'info', str(rosbag2_made / name))
    assert_no_traceback(result)
    assert result.returncode == 0, result.stderr
    assert 'Topics:' in result.stdout and 'Messages:' in result.stdout
    if name == 'multiple_files':  # no metadata.yaml: said, with the fix
        assert 'positioner bag reindex' in result.stdout + result.stderr


@pytest.mark.timeout(300)
@pytest.mark.parametrize('name', SHARED_BAGS)
def test_analyze_on_a_bag_without_positioner_topics_says_so_in_one_line(
    name: str, tmp_path: Path, rosbag2_made: Path
) -> None:
    result = cli('analyze', str(rosbag2_made / name), '--out', str(tmp_path / 'out'))
    assert_no_traceback(result)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'error:' in lines[0], result.stderr
    assert '/positioner/state is not in the bag' in lines[0]


@pytest.mark.timeout(300)
@pytest.mark.parametrize('name', SHARED_BAGS)
def test_player_plays_a_rosbag2_made_bag_or_refuses_in_one_line(
    name: str, rosbag2_made: Path
) -> None:
    result = player(rosbag2_made / name)
    assert_no_traceback(result)
    output = result.stdout + result.stderr
    if name in NOT_INSTALLED:
        assert result.returncode == 1, output
        assert 'player: error:' in output and 'test_msgs' in output, output
    else:
        assert result.returncode == 0, output
        count = open_bag(rosbag2_made / name).message_count
        assert f'player: done, {count} messages sent' in output, output


@pytest.mark.timeout(300)
def test_player_plays_only_the_chosen_topics_of_a_bag(rosbag2_made: Path) -> None:
    bag = rosbag2_made / 'talker'
    topics = {t.name: t.message_count for t in open_bag(bag).topics.values()}
    result = player(bag, 'topics:=["/topic"]')
    assert_no_traceback(result)
    assert result.returncode == 0, result.stdout + result.stderr
    assert f'player: done, {topics["/topic"]} messages sent' in result.stdout + result.stderr


@pytest.mark.timeout(300)
def test_analyze_without_currents_and_status_still_reports_the_pose_metrics(
    tmp_path: Path,
) -> None:
    bag = variant(
        tmp_path, 'no_outputs', drop=('/positioner/coil_currents', '/positioner/controller/status')
    )
    result = cli('analyze', str(bag), '--out', str(tmp_path / 'out'))
    assert_no_traceback(result)
    assert result.returncode == 0, result.stderr
    metrics = json.loads((tmp_path / 'out' / 'metrics.json').read_text('utf8'))
    assert metrics, 'no metrics'
    assert (tmp_path / 'out' / 'report.md').is_file()


@pytest.mark.timeout(300)
def test_analyze_and_info_agree_on_the_golden_bag_with_an_extra_topic_and_swapped_stamps(
    tmp_path: Path,
) -> None:
    plain = cli('analyze', str(GOLDEN), '--out', str(tmp_path / 'plain'))
    odd = variant(tmp_path, 'odd', extra=True, reverse_every=7)
    other = cli('analyze', str(odd), '--out', str(tmp_path / 'odd_out'))
    info = cli('bag', 'info', str(odd))
    for result in (plain, other, info):
        assert_no_traceback(result)
        assert result.returncode == 0, result.stderr
    assert '/chatter' in info.stdout
    a = json.loads((tmp_path / 'plain' / 'metrics.json').read_text('utf8'))
    b = json.loads((tmp_path / 'odd_out' / 'metrics.json').read_text('utf8'))
    assert a.pop('run') != b.pop('run')  # the bag's path; everything else is the same
    assert a == b


@pytest.mark.timeout(300)
def test_replay_of_a_bag_without_sensors_refuses_in_one_line(tmp_path: Path) -> None:
    bag = variant(tmp_path, 'no_sensors', drop=('/positioner/sensors',))
    result = cli('replay', str(bag), '--runs-dir', str(tmp_path / 'runs'))
    assert_no_traceback(result)
    assert result.returncode == 2
    assert 'no /positioner/sensors messages' in result.stderr
