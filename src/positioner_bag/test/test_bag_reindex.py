"""Reindex rebuilds metadata.yaml, also for MCAP files cut off by a crash."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from positioner_bag import open_bag
from positioner_bag.reindex import reindex_bag
from positioner_bag.writer import BagWriter

PACKAGE_ROOT = Path(__file__).resolve().parents[1]


def write_chunked_bag(path: Path, n: int = 1000, per_chunk: int = 100) -> None:
    with BagWriter(path, description='chunks', flush_interval_s=3600.0) as bag:
        string = bag.typestore.types['std_msgs/msg/String']
        bag.add_topic('/chatter', 'std_msgs/msg/String')
        for i in range(n):
            bag.write('/chatter', string(data=str(i)), 1000 + i)
            if (i + 1) % per_chunk == 0:
                bag.flush()


def chunk_offsets(mcap: Path) -> list[tuple[int, int]]:
    with mcap.open('rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    return [(c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes]


@pytest.mark.parametrize('repair', [False, True])
@pytest.mark.parametrize('cut_chunk', [3, 9])
def test_bag_truncated_mid_chunk_reindexes_to_every_message_of_complete_chunks(
    tmp_path: Path, cut_chunk: int, repair: bool
) -> None:
    path = tmp_path / 'bag'
    write_chunked_bag(path)
    mcap = path / 'bag.mcap'
    chunks = chunk_offsets(mcap)
    assert len(chunks) == 10
    start, length = chunks[cut_chunk]
    with mcap.open('r+b') as stream:
        stream.truncate(start + length // 2)
    (path / 'metadata.yaml').unlink()

    result = reindex_bag(path, repair=repair)
    expected = [str(i) for i in range(100 * cut_chunk)]
    assert result.message_count == len(expected)
    assert len(result.notes) == 1 and 'cut off' in result.notes[0]
    bag = open_bag(path)
    assert [m.data.data for m in bag.messages()] == expected
    assert bag.description == 'chunks'
    if repair:
        assert (path / 'bag.mcap.truncated').is_file()
        assert bag.problems == []
        with AnyReader([path]) as reader:
            assert sum(1 for _ in reader.messages()) == len(expected)
    else:
        assert any('no summary/footer' in str(p) for p in bag.problems)


CHILD = """
import sys, time
from positioner_bag.writer import BagWriter
with BagWriter(sys.argv[1], description='killed') as bag:
    types = bag.typestore.types
    topics = ['/a', '/b', '/c']
    for t in topics:
        bag.add_topic(t, 'std_msgs/msg/UInt64')
    t0 = time.monotonic()
    i = 0
    while True:
        for t in topics:
            bag.write(t, types['std_msgs/msg/UInt64'](data=i), time.time_ns())
        i += 1
        if i % 100 == 0:
            print(i, flush=True)
        while time.monotonic() < t0 + i / 1000:
            time.sleep(0.0002)
"""


@pytest.mark.timeout(60)
def test_sigkilled_recording_loses_under_a_second_at_1khz_on_three_topics(tmp_path: Path) -> None:
    path = tmp_path / 'bag'
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join([str(PACKAGE_ROOT), os.environ.get('PYTHONPATH', '')]),
    )
    child = subprocess.Popen(
        [sys.executable, '-c', CHILD, str(path)], stdout=subprocess.PIPE, env=env, text=True
    )
    assert child.stdout is not None
    last = 0
    deadline = time.monotonic() + 30
    try:
        while last < 2000 and time.monotonic() < deadline:
            line = child.stdout.readline()
            assert line, 'writer child ended early'
            last = int(line)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(10)
    assert last >= 2000
    assert not (path / 'metadata.yaml').exists()
    result = reindex_bag(path)
    values = {t: [m.data.data for m in open_bag(path).messages([t])] for t in ('/a', '/b', '/c')}
    for topic, got in values.items():
        assert got == list(range(len(got))), f'{topic} is not a gap-free prefix'
        assert len(got) >= last - 1000, f'{topic}: lost more than 1 s ({len(got)} of {last})'
    assert result.message_count == sum(len(v) for v in values.values())
