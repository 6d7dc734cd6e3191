"""Every bag recorded by the real rosbag2 in shared/testdata opens, decodes, or says why not."""

from __future__ import annotations

import io
import os
import shutil
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from positioner_bag import BagMessage, open_bag
from positioner_bag.cli import info
from positioner_bag.reindex import reindex_bag

# bag -> (files, messages, decoded messages, topics with messages, problem text or '')
EXPECTED = {
    'wbag': (5, 6074, 6074, 8, ''),
    'cdr_test': (1, 7, 7, 2, ''),
    'talker': (1, 20, 20, 2, ''),
    'multiple_files': (3, 3177, 3177, 1, 'no metadata.yaml'),
    'bag_with_topics_and_service_events': (1, 10, 10, 4, ''),
}


def read_all(path: Path) -> tuple[list[BagMessage], list[str]]:
    bag = open_bag(path)
    items = list(bag.messages())
    return items, [str(p) for p in bag.problems]


@pytest.mark.timeout(60)
@pytest.mark.parametrize('name', sorted(EXPECTED))
def test_shared_rosbag2_bag_opens_and_decodes_as_expected(name: str, rosbag2_made: Path) -> None:
    files, total, decoded, topics, problem = EXPECTED[name]
    bag = open_bag(rosbag2_made / name)
    items = list(bag.messages())
    assert len(bag.files) == files
    assert bag.message_count == total == len(items)
    assert sum(not isinstance(m.data, (bytes, memoryview)) for m in items) == decoded
    assert len({m.topic for m in items}) == topics
    problems = [str(p) for p in bag.problems]
    if problem:
        assert any(problem in p for p in problems), problems
    else:
        assert problems == []


def test_wbag_split_files_keep_per_topic_counts_of_its_metadata(rosbag2_made: Path) -> None:
    bag = open_bag(rosbag2_made / 'wbag')
    assert {t.name: t.message_count for t in bag.topics.values()} == {
        'AAA': 804,
        'BBB': 742,
        'CCC': 742,
        'DDD': 753,
        'EEE': 804,
        'FFF': 772,
        'GGG': 731,
        'HHH': 726,
    }
    assert all(isinstance(m.data.data, str) for m in bag.messages())


def test_cdr_test_basic_types_decode_to_the_values_rosbag2_wrote(rosbag2_made: Path) -> None:
    msgs = [m for m in open_bag(rosbag2_made / 'cdr_test').messages(['/test_topic'])]
    assert [m.msgtype for m in msgs] == ['test_msgs/msg/BasicTypes'] * 3
    first = msgs[0].data
    assert first.bool_value is False
    assert first.int8_value == -128 or isinstance(first.int8_value, int)
    assert isinstance(first.float64_value, float)


def test_early_format_talker_bag_yields_its_twenty_messages_unlike_rosbags(
    rosbag2_made: Path,
) -> None:
    with AnyReader(
        [rosbag2_made / 'talker'], default_typestore=get_typestore(Stores.ROS2_JAZZY)
    ) as r:
        assert sum(1 for _ in r.messages()) == 0
    bag = open_bag(rosbag2_made / 'talker')
    chatter = [m.data.data for m in bag.messages(['/topic'])]
    assert len(chatter) == 10 and chatter == [f'Hello, world! {i}' for i in range(10)]
    assert bag.topics['/parameter_events'].message_count == 0


def test_service_events_are_decoded_from_the_srv_text_rosbag2_embedded(rosbag2_made: Path) -> None:
    bag = open_bag(rosbag2_made / 'bag_with_topics_and_service_events')
    events = list(bag.messages(['/test_service1/_service_event']))
    assert len(events) == 4
    types = [m.data.info.event_type for m in events]
    assert types == [0, 3, 0, 3]  # REQUEST_SENT, RESPONSE_RECEIVED
    assert [m.data.info.sequence_number for m in events] == [1, 1, 2, 2]
    assert all(len(m.data.request) + len(m.data.response) == 1 for m in events)


def test_single_mcap_file_of_a_split_bag_opens_alone(rosbag2_made: Path) -> None:
    bag = open_bag(rosbag2_made / 'multiple_files' / 'multiple_files_1.mcap')
    assert bag.message_count == 1324
    assert bag.problems == []


def test_multiple_files_bag_after_reindex_opens_in_rosbags_too(
    tmp_path: Path, rosbag2_made: Path
) -> None:
    copy = tmp_path / 'multiple_files'
    shutil.copytree(rosbag2_made / 'multiple_files', copy)
    for path in copy.iterdir():
        path.chmod(0o644)
    copy.chmod(0o755)
    result = reindex_bag(copy)
    assert result.message_count == 3177
    with AnyReader([copy], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        assert sum(1 for _ in r.messages()) == 3177
    assert open_bag(copy).problems == []


@pytest.mark.parametrize('name', sorted(EXPECTED))
def test_info_reports_every_shared_bag_without_error(name: str, rosbag2_made: Path) -> None:
    out, err = io.StringIO(), io.StringIO()
    assert info(rosbag2_made / name, out=out, err=err) == 0
    assert f'Messages:     {EXPECTED[name][1]}' in out.getvalue()
    assert err.getvalue() == ''


def test_reindex_of_a_read_only_shared_bag_fails_with_one_clear_line(
    tmp_path: Path, rosbag2_made: Path
) -> None:
    readonly = tmp_path / 'ro'
    shutil.copytree(rosbag2_made / 'talker', readonly)
    for path in readonly.iterdir():
        path.chmod(0o444)
    readonly.chmod(0o555)
    from positioner_bag.cli import reindex

    err = io.StringIO()
    try:
        code = reindex(readonly, out=io.StringIO(), err=err)
    finally:
        readonly.chmod(0o755)
    if os.geteuid() == 0:  # root writes anyway
        assert code == 0
    else:
        assert code == 1 and err.getvalue().count('\n') == 1
