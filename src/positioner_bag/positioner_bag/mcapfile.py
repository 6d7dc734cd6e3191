"""Low-level reading of one MCAP file, complete or cut off by a crash.

A complete file is summarised from its summary section (no full scan). A file without a
valid footer (a recording killed mid-write) is read with a streaming, non-seeking reader up to
the last complete record; what came after is reported, never raised.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from .errors import BagCorruptError, BagNotFoundError


@dataclass(frozen=True)
class SchemaInfo:
    """A schema record: type name, encoding (``ros2msg``/``ros2idl``) and text."""

    name: str
    encoding: str
    text: str


@dataclass(frozen=True)
class ChannelInfo:
    """A channel record: topic, schema id, message encoding and channel metadata."""

    topic: str
    schema_id: int
    encoding: str
    metadata: dict[str, str]


@dataclass
class McapScan:
    """What one MCAP file holds.

    Attributes
    ----------
    complete
        True if the file has a valid summary and footer.
    error
        Why reading stopped early ('' if it did not).
    """

    path: Path
    schemas: dict[int, SchemaInfo] = field(default_factory=dict)
    channels: dict[int, ChannelInfo] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = False
    error: str = ''

    @property
    def message_count(self) -> int:
        """Number of readable messages."""
        return sum(self.counts.values())


def _describe(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f'{type(exc).__name__}: {text[0][:160]}' if text else type(exc).__name__


def _check_file(path: Path) -> None:
    if not path.is_file():
        raise BagNotFoundError(path, 'the MCAP file does not exist')
    with path.open('rb') as stream:
        magic = stream.read(8)
    if magic[:5] != b'\x89MCAP':
        raise BagCorruptError(
            path,
            'not an MCAP file (bad magic bytes)',
            'only MCAP storage is supported; is it a sqlite3 .db3 bag?',
        )


def _from_summary(path: Path) -> McapScan | None:
    try:
        with path.open('rb') as stream:
            reader = make_reader(stream)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                return None
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except Exception:  # a torn footer shows up as many different errors
        return None
    stats = summary.statistics
    scan = McapScan(path=path, complete=True, metadata=metadata)
    scan.schemas = {
        k: SchemaInfo(s.name, s.encoding, s.data.decode('utf8', 'replace'))
        for k, s in summary.schemas.items()
    }
    scan.channels = {
        k: ChannelInfo(c.topic, c.schema_id, c.message_encoding, dict(c.metadata))
        for k, c in summary.channels.items()
    }
    scan.counts = {k: stats.channel_message_counts.get(k, 0) for k in scan.channels}
    if stats.message_count:
        scan.start_ns, scan.end_ns = stats.message_start_time, stats.message_end_time
    return scan


def iter_records(path: Path, scan: McapScan | None = None) -> Iterator[object]:
    """Yield the records of ``path`` in file order, chunks opened, stopping at damage.

    Parameters
    ----------
    path
        The MCAP file.
    scan
        If given, its ``error`` is set when reading stops before the footer, and schemas,
        channels and metadata records are filled in as they are met.
    """
    size = path.stat().st_size
    with path.open('rb') as stream:
        reader = StreamReader(stream, record_size_limit=size)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except Exception as exc:  # truncation and damage raise many different errors
                if scan is not None:
                    scan.error = f'stopped at byte {stream.tell()} of {size}: {_describe(exc)}'
                return
            if scan is not None:
                _note(scan, record)
            yield record


def _note(scan: McapScan, record: object) -> None:
    if isinstance(record, Schema):
        scan.schemas[record.id] = SchemaInfo(
            record.name, record.encoding, record.data.decode('utf8', 'replace')
        )
    elif isinstance(record, Channel):
        scan.channels[record.id] = ChannelInfo(
            record.topic, record.schema_id, record.message_encoding, dict(record.metadata)
        )
    elif isinstance(record, Metadata):
        scan.metadata.setdefault(record.name, dict(record.metadata))


def scan_file(path: Path, *, full: bool = False) -> McapScan:
    """Summarise one MCAP file.

    Parameters
    ----------
    path
        The MCAP file.
    full
        Count messages by streaming even if the file has a summary.

    Returns
    -------
    McapScan
        Schemas, channels, message counts, time range, metadata records; ``complete`` is
        False and ``error`` set for a file cut off by a crash.

    Raises
    ------
    BagNotFoundError
        The file does not exist.
    BagCorruptError
        The file is not MCAP at all.
    """
    _check_file(path)
    if not full and (scan := _from_summary(path)) is not None:
        return scan
    scan = McapScan(path=path)
    for record in iter_records(path, scan):
        if isinstance(record, Message):
            scan.counts[record.channel_id] = scan.counts.get(record.channel_id, 0) + 1
            t = record.log_time
            scan.start_ns = t if scan.start_ns is None else min(scan.start_ns, t)
            scan.end_ns = t if scan.end_ns is None else max(scan.end_ns, t)
        elif isinstance(record, Footer):
            scan.complete = True
    if not scan.complete and not scan.error:
        scan.error = 'the file ends without a footer'
    for cid in scan.channels:
        scan.counts.setdefault(cid, 0)
    return scan
