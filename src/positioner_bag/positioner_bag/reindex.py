"""Rebuild ``metadata.yaml`` of a bag directory from its MCAP files (``ros2 bag reindex``).

Files cut off by a crash (no summary, no footer) are read with a streaming reader up to the
last complete chunk. With ``repair=True`` such a file is rewritten complete (the original is
kept as ``<name>.mcap.truncated``), so every MCAP tool can open it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Channel, Message, Metadata, Schema
from mcap.writer import CompressionType
from mcap.writer import Writer as McapLibWriter
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos

from .errors import BagError, BagNotFoundError
from .mcapfile import McapScan, iter_records, scan_file
from .reader import EXPERIMENT_RECORD, _natural_key

TRUNCATED_SUFFIX = '.truncated'


@dataclass
class ReindexResult:
    """Outcome of :func:`reindex_bag`."""

    path: Path
    files: list[Path]
    message_count: int
    topics: dict[str, int]
    repaired: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def repair_file(path: Path) -> int:
    """Rewrite a cut-off MCAP file complete; keep the original as ``*.mcap.truncated``.

    Parameters
    ----------
    path
        The damaged MCAP file.

    Returns
    -------
    int
        Messages kept.
    """
    tmp = path.with_name(path.name + '.repairing')
    kept = 0
    with tmp.open('wb') as stream:
        writer = McapLibWriter(stream, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library='positioner_bag.reindex')
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for record in iter_records(path):
            if isinstance(record, Schema) and record.id not in schema_ids:
                schema_ids[record.id] = writer.register_schema(
                    record.name, record.encoding, record.data
                )
            elif isinstance(record, Channel) and record.id not in channel_ids:
                channel_ids[record.id] = writer.register_channel(
                    record.topic,
                    record.message_encoding,
                    schema_ids.get(record.schema_id, 0),
                    dict(record.metadata),
                )
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
            elif isinstance(record, Message) and record.channel_id in channel_ids:
                writer.add_message(
                    channel_ids[record.channel_id],
                    record.log_time,
                    record.data,
                    record.publish_time,
                    record.sequence,
                )
                kept += 1
        writer.finish()
    os.replace(path, path.with_name(path.name + TRUNCATED_SUFFIX))
    os.replace(tmp, path)
    return kept


def _qos_v9(text: str) -> list[Any]:
    try:
        return list(dump_qos_v9(parse_qos(text)))
    except Exception:  # unparseable QoS text: record none rather than fail the reindex
        return []


def _custom_data(scans: list[McapScan]) -> dict[str, str] | None:
    for scan in scans:
        if EXPERIMENT_RECORD in scan.metadata:
            return dict(scan.metadata[EXPERIMENT_RECORD])
    for scan in scans:
        text = scan.metadata.get('rosbag2', {}).get('serialized_metadata', '')
        try:
            found = (yaml.safe_load(text) or {}).get('custom_data')
        except (yaml.YAMLError, AttributeError):
            found = None
        if isinstance(found, dict) and found:
            return {str(k): str(v) for k, v in found.items()}
    return None


def build_metadata(scans: list[McapScan]) -> dict[str, Any]:
    """Return rosbag2 metadata (version 9) describing ``scans``."""
    topics: dict[tuple[str, str], dict[str, Any]] = {}
    for scan in scans:
        for cid, ch in scan.channels.items():
            schema = scan.schemas.get(ch.schema_id)
            msgtype = schema.name if schema else ''
            entry = topics.setdefault(
                (ch.topic, msgtype),
                {
                    'topic_metadata': {
                        'name': ch.topic,
                        'type': msgtype,
                        'serialization_format': ch.encoding,
                        'offered_qos_profiles': _qos_v9(
                            ch.metadata.get('offered_qos_profiles', '')
                        ),
                        'type_description_hash': ch.metadata.get('topic_type_hash', ''),
                    },
                    'message_count': 0,
                },
            )
            entry['message_count'] += scan.counts.get(cid, 0)
    starts = [s.start_ns for s in scans if s.start_ns is not None]
    ends = [s.end_ns for s in scans if s.end_ns is not None]
    start = min(starts) if starts else 0
    files = [
        {
            'path': s.path.name,
            'starting_time': {'nanoseconds_since_epoch': s.start_ns or 0},
            'duration': {'nanoseconds': (s.end_ns or 0) - (s.start_ns or 0)},
            'message_count': s.message_count,
        }
        for s in scans
    ]
    return {
        'rosbag2_bagfile_information': {
            'version': 9,
            'storage_identifier': 'mcap',
            'relative_file_paths': [s.path.name for s in scans],
            'duration': {'nanoseconds': (max(ends) - start) if ends else 0},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(s.message_count for s in scans),
            'topics_with_message_count': list(topics.values()),
            'compression_format': '',
            'compression_mode': '',
            'files': files,
            'custom_data': _custom_data(scans),
            'ros_distro': 'jazzy',
        }
    }


def reindex_bag(path: Path | str, *, repair: bool = False) -> ReindexResult:
    """Write ``<path>/metadata.yaml`` from the ``.mcap`` files in ``path``.

    Parameters
    ----------
    path
        Bag directory.
    repair
        Also rewrite files that have no footer (crashed recordings), see :func:`repair_file`.

    Returns
    -------
    ReindexResult
        Files, message counts per topic, repaired files, notes on damaged files.

    Raises
    ------
    BagNotFoundError
        Not a directory, or no ``.mcap`` files in it.
    BagError
        The directory is not writable.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagNotFoundError(
            path, 'reindex needs a bag directory' if path.exists() else 'the path does not exist'
        )
    files = sorted(path.glob('*.mcap'), key=_natural_key)
    if not files:
        raise BagNotFoundError(path, 'the directory holds no .mcap files')
    scans = [scan_file(f) for f in files]
    result = ReindexResult(path=path, files=files, message_count=0, topics={})
    try:
        for i, scan in enumerate(scans):
            if scan.complete:
                continue
            result.notes.append(
                f'{scan.path.name}: cut off ({scan.error}); '
                f'{scan.message_count} messages up to the last complete chunk'
            )
            if repair:
                repair_file(scan.path)
                result.repaired.append(scan.path)
                scans[i] = scan_file(scan.path)
        text = yaml.safe_dump(build_metadata(scans), sort_keys=False)
        tmp = path / 'metadata.yaml.tmp'
        tmp.write_text(text, 'utf8')
        os.replace(tmp, path / 'metadata.yaml')
    except OSError as exc:
        raise BagError(
            f'cannot write into bag directory {path}: {exc}; copy the bag to a '
            'writable place and reindex the copy'
        ) from exc
    result.message_count = sum(s.message_count for s in scans)
    for scan in scans:
        for cid, ch in scan.channels.items():
            result.topics[ch.topic] = result.topics.get(ch.topic, 0) + scan.counts.get(cid, 0)
    return result
