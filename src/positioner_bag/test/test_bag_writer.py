"""BagWriter writes rosbag2 bags that rosbags, the mcap reader and our reader all decode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from positioner_bag import (
    BagCorruptError,
    BagNotFoundError,
    BagWriteError,
    UnknownTopicError,
    open_bag,
)
from positioner_bag.arrays import topic_to_arrays
from positioner_bag.types import make_typestore, msg_dirs
from positioner_bag.writer import BagWriter

N = 500
PARAMS = {'gain_k1': '3.5', 'rate_hz': '1000'}


def write_state_bag(path: Path, compression: str = 'none') -> None:
    with BagWriter(
        path,
        compression=compression,
        description='hold 2 mm',  # type: ignore[arg-type]
        custom_data=PARAMS,
    ) as bag:
        types = bag.typestore.types
        bag.add_topic('/positioner/state', 'positioner_msgs/msg/PlatenState')
        bag.add_topic('/chatter', 'std_msgs/msg/String')
        for i in range(N):
            header = types['std_msgs/msg/Header'](
                stamp=types['builtin_interfaces/msg/Time'](
                    sec=i // 1000, nanosec=(i % 1000) * 1_000_000
                ),
                frame_id='stator',
            )
            state = types['positioner_msgs/msg/PlatenState'](
                header=header,
                pose=np.full(6, 1e-6 * i),
                velocity=np.arange(6.0) * i,
                fit_residual=1e-7,
                valid=True,
                sample_index=i,
                sensor_status=np.zeros(6, np.uint8),
            )
            bag.write('/positioner/state', state, 1_000_000 * i)
            if i % 10 == 0:
                bag.write(
                    '/chatter', types['std_msgs/msg/String'](data=f'n{i}'), 1_000_000 * i + 1
                )


def test_positioner_msgs_are_found_and_every_msg_file_is_registered() -> None:
    dirs = msg_dirs()
    assert dirs, 'positioner_msgs/msg not found'
    store = make_typestore()
    for path in dirs[0].glob('*.msg'):
        assert f'positioner_msgs/msg/{path.stem}' in store.fielddefs


@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_written_bag_decodes_fully_in_our_reader_rosbags_and_mcap(
    tmp_path: Path, compression: str
) -> None:
    path = tmp_path / 'bag'
    write_state_bag(path, compression)
    bag = open_bag(path)
    assert bag.problems == []
    assert bag.message_count == N + N // 10
    assert bag.description == 'hold 2 mm'
    assert {k: bag.custom_data[k] for k in PARAMS} == PARAMS

    with AnyReader([path]) as reader:
        decoded = [reader.deserialize(raw, conn.msgtype) for conn, _, raw in reader.messages()]
    assert len(decoded) == N + N // 10

    with (path / 'bag.mcap').open('rb') as stream:
        mcap = make_reader(stream, decoder_factories=[DecoderFactory()])
        states = [
            m for _, ch, _, m in mcap.iter_decoded_messages() if ch.topic == '/positioner/state'
        ]
        records = {m.name: m.metadata for m in mcap.iter_metadata()}
    assert [s.sample_index for s in states] == list(range(N))
    assert records['positioner_experiment']['description'] == 'hold 2 mm'
    assert records['positioner_experiment']['gain_k1'] == '3.5'

    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert meta['custom_data']['description'] == 'hold 2 mm'


def test_topic_to_arrays_stacks_pose_and_velocity_with_receive_stamps(tmp_path: Path) -> None:
    path = tmp_path / 'bag'
    write_state_bag(path)
    arrays = topic_to_arrays(
        path, '/positioner/state', fields=('pose', 'velocity', 'header.stamp.nanosec')
    )
    assert arrays['pose'].shape == (N, 6) and arrays['velocity'].shape == (N, 6)
    np.testing.assert_allclose(arrays['pose'][:, 0], 1e-6 * np.arange(N))
    np.testing.assert_array_equal(arrays['stamp_ns'], 1_000_000 * np.arange(N))
    assert arrays['header.stamp.nanosec'][7] == 7_000_000
    with pytest.raises(UnknownTopicError, match='/nope'):
        topic_to_arrays(path, '/nope')


def test_writer_refuses_an_existing_path_an_unadded_topic_and_an_unknown_type(
    tmp_path: Path,
) -> None:
    (tmp_path / 'exists').mkdir()
    with pytest.raises(BagWriteError, match='exists already'):
        BagWriter(tmp_path / 'exists')
    with BagWriter(tmp_path / 'b') as bag:
        with pytest.raises(BagWriteError, match='not added'):
            bag.write_serialized('/x', b'\x00\x01\x00\x00', 0)
        with pytest.raises(BagWriteError, match='unknown'):
            bag.add_topic('/x', 'nobody_msgs/msg/Nothing')


def test_missing_path_and_non_mcap_file_raise_clear_bag_errors(tmp_path: Path) -> None:
    with pytest.raises(BagNotFoundError, match='does not exist'):
        open_bag(tmp_path / 'missing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagNotFoundError, match=r'no \.mcap files'):
        open_bag(tmp_path / 'empty')
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'this is not a bag at all' * 10)
    with pytest.raises(BagCorruptError, match=r'junk\.mcap'):
        open_bag(junk)


def test_broken_metadata_yaml_is_reported_and_the_mcap_is_still_read(tmp_path: Path) -> None:
    path = tmp_path / 'bag'
    write_state_bag(path)
    (path / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unclosed')
    bag = open_bag(path)
    assert bag.message_count == N + N // 10
    assert any('metadata.yaml' in str(p) for p in bag.problems)
