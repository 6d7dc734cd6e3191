"""Open any MCAP rosbag2 bag and iterate its messages, decoded where possible.

Handles our own bags, rosbag2 split bags, directories without ``metadata.yaml`` (the
``.mcap`` files are read directly), a single ``.mcap`` file, early-format bags and files cut
off by a crash. What cannot be read or decoded is listed in :attr:`Bag.problems`; only a
missing path or a file that is not a bag at all raises.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import yaml
from mcap.records import Message

from .errors import BagCorruptError, BagError, BagNotFoundError, TypeDefinitionError
from .mcapfile import McapScan, iter_records, scan_file
from .types import TypeResolver

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

EXPERIMENT_RECORD = 'positioner_experiment'


@dataclass(frozen=True)
class Problem:
    """Something in a bag that could not be read or decoded."""

    path: Path
    topic: str
    what: str
    count: int = 0

    def __str__(self) -> str:
        where = f'{self.path.name}: {self.topic}' if self.topic else self.path.name
        n = f' ({self.count} messages)' if self.count else ''
        return f'{where}: {self.what}{n}'


@dataclass(frozen=True)
class TopicInfo:
    """A topic of a bag: name, type, readable message count, QoS text, RIHS01 hash."""

    name: str
    msgtype: str
    message_count: int
    qos_profiles: str = ''
    type_hash: str = ''


class BagMessage(NamedTuple):
    """One message: ``data`` is the decoded object, or the raw CDR bytes if undecodable."""

    topic: str
    msgtype: str
    stamp_ns: int
    data: Any


def _natural_key(path: Path) -> list[object]:
    return [int(p) if p.isdigit() else p for p in re.split(r'(\d+)', path.name)]


def _load_metadata(path: Path) -> dict[str, Any]:
    try:
        loaded = yaml.safe_load(path.read_text('utf8'))
        info = loaded['rosbag2_bagfile_information']
        if not isinstance(info, dict):
            raise TypeError('rosbag2_bagfile_information is not a mapping')
        return info
    except Exception as exc:  # yaml, key and type errors all mean the same to the user
        raise BagCorruptError(
            path,
            f'unreadable metadata.yaml ({type(exc).__name__}: {exc})',
            'run "positioner bag reindex" to rebuild it',
        ) from exc


class Bag:
    """An open bag. Use :func:`open_bag`.

    Attributes
    ----------
    path
        What was opened (directory or file).
    files
        MCAP files read, in order.
    metadata
        ``rosbag2_bagfile_information`` of ``metadata.yaml``, or None if there is none.
    custom_data
        Experiment description and parameters.
    scans
        Per-file summaries.
    """

    def __init__(self, path: Path | str, resolver: TypeResolver | None = None) -> None:
        self.path = Path(path)
        self.metadata: dict[str, Any] | None = None
        self._problems: list[Problem] = []
        self._decode_failures: dict[str, list[Any]] = {}
        self._resolver = resolver or TypeResolver()
        self.files = self._find_files()
        scanned = [self._scan(f) for f in self.files]
        self.scans: list[McapScan] = [s for s in scanned if s is not None]
        self._stores: dict[tuple[Path, int], Typestore | None] = {}
        self.topics = self._collect_topics()
        self.custom_data = self._collect_custom_data()

    # ---------------------------------------------------------------- opening
    def _find_files(self) -> list[Path]:
        path = self.path
        if not path.exists():
            raise BagNotFoundError(path, 'the path does not exist')
        if path.is_file():
            if path.name == 'metadata.yaml':
                path = self.path = path.parent
            else:
                return [path]
        meta_path = path / 'metadata.yaml'
        if meta_path.is_file():
            try:
                self.metadata = _load_metadata(meta_path)
            except BagCorruptError as exc:
                self._problems.append(Problem(meta_path, '', f'{exc}; read the .mcap files'))
        if self.metadata is not None:
            storage = self.metadata.get('storage_identifier', '')
            if storage not in ('mcap', ''):
                raise BagError(
                    f'bag {path} uses storage {storage!r}; only MCAP bags are '
                    'supported: convert it with "ros2 bag convert"'
                )
            if str(self.metadata.get('compression_mode', '')).lower() in ('file', 'message'):
                raise BagError(
                    f'bag {path} uses rosbag2 {self.metadata["compression_mode"]} '
                    'compression; decompress it with "ros2 bag convert" first'
                )
            names = [Path(str(p)).name for p in self.metadata.get('relative_file_paths') or []]
            listed = [path / n for n in names]
            for missing in [p for p in listed if not p.is_file()]:
                self._problems.append(Problem(missing, '', 'listed in metadata.yaml but missing'))
            files = [p for p in listed if p.is_file()]
            if files:
                return files
        files = sorted(path.glob('*.mcap'), key=_natural_key)
        if not files:
            raise BagNotFoundError(path, 'the directory holds no .mcap files')
        if self.metadata is None and not meta_path.exists():
            self._problems.append(
                Problem(
                    path,
                    '',
                    'no metadata.yaml (read the .mcap files '
                    'directly; "positioner bag reindex" rebuilds it)',
                )
            )
        return files

    def _scan(self, path: Path) -> McapScan | None:
        try:
            scan = scan_file(path)
        except BagCorruptError as exc:
            if len(self.files) == 1:
                raise
            self._problems.append(Problem(path, '', str(exc)))
            return None
        if not scan.complete:
            self._problems.append(
                Problem(
                    path,
                    '',
                    f'no summary/footer, crashed recording? {scan.error}; read up to '
                    f'the last complete chunk ({scan.message_count} messages); "positioner bag '
                    'reindex --repair" rewrites it',
                )
            )
        return scan

    def _collect_topics(self) -> dict[str, TopicInfo]:
        counts: dict[str, int] = {}
        types: dict[str, str] = {}
        meta: dict[str, tuple[str, str]] = {}
        for scan in self.scans:
            for cid, ch in scan.channels.items():
                schema = scan.schemas.get(ch.schema_id)
                types.setdefault(ch.topic, schema.name if schema else '')
                counts[ch.topic] = counts.get(ch.topic, 0) + scan.counts.get(cid, 0)
                meta.setdefault(
                    ch.topic,
                    (
                        ch.metadata.get('offered_qos_profiles', ''),
                        ch.metadata.get('topic_type_hash', ''),
                    ),
                )
                self._check_schema(scan, cid)
        for entry in (self.metadata or {}).get('topics_with_message_count') or []:
            tm = entry.get('topic_metadata', {}) if isinstance(entry, dict) else {}
            name = tm.get('name')
            qos = tm.get('offered_qos_profiles', '')
            qos_text = qos if isinstance(qos, str) else yaml.safe_dump(qos)
            if name and name not in types:
                types[name] = tm.get('type', '')
                counts[name] = 0
                meta[name] = (qos_text, tm.get('type_description_hash', ''))
            elif name and qos and meta[name][0].strip() in ('', '[]'):
                # filled at close for a publisher that appeared after the channel was made
                meta[name] = (qos_text, meta[name][1])
        return {name: TopicInfo(name, types[name], counts[name], *meta[name]) for name in types}

    def _check_schema(self, scan: McapScan, cid: int) -> Typestore | None:
        key = (scan.path, cid)
        if key in self._stores:
            return self._stores[key]
        ch = scan.channels[cid]
        schema = scan.schemas.get(ch.schema_id)
        store: Typestore | None = None
        if ch.encoding != 'cdr':
            what = f'message encoding {ch.encoding!r} is not CDR; kept raw'
        elif schema is None:
            what = 'channel has no schema; kept raw'
        else:
            try:
                store = self._resolver.for_schema(schema.name, schema.encoding, schema.text)
                what = ''
            except TypeDefinitionError as exc:
                what = f'type {schema.name} cannot be decoded ({exc}); kept raw'
        if what and not any(p.topic == ch.topic and p.what == what for p in self._problems):
            self._problems.append(Problem(scan.path, ch.topic, what, scan.counts.get(cid, 0)))
        self._stores[key] = store
        return store

    def _collect_custom_data(self) -> dict[str, str]:
        found = (self.metadata or {}).get('custom_data')
        if isinstance(found, dict) and found:
            return {str(k): str(v) for k, v in found.items()}
        for scan in self.scans:
            if EXPERIMENT_RECORD in scan.metadata:
                return dict(scan.metadata[EXPERIMENT_RECORD])
        for scan in self.scans:
            text = scan.metadata.get('rosbag2', {}).get('serialized_metadata')
            try:
                data = yaml.safe_load(text or '') or {}
                found = data.get('custom_data') if isinstance(data, dict) else None
            except yaml.YAMLError:
                found = None
            if isinstance(found, dict) and found:
                return {str(k): str(v) for k, v in found.items()}
        return {}

    # ---------------------------------------------------------------- properties
    @property
    def description(self) -> str:
        """The experiment description ('' if none)."""
        return self.custom_data.get('description', '')

    @property
    def problems(self) -> list[Problem]:
        """Everything that could not be read or decoded so far (grows while iterating)."""
        extra = [
            Problem(self.path, topic, f'{n} messages failed to decode: {err}', n)
            for topic, (n, err) in self._decode_failures.items()
        ]
        return [*self._problems, *extra]

    @property
    def message_count(self) -> int:
        """Readable messages in all files."""
        return sum(s.message_count for s in self.scans)

    @property
    def start_ns(self) -> int | None:
        """Earliest message stamp [ns], None if empty."""
        starts = [s.start_ns for s in self.scans if s.start_ns is not None]
        return min(starts) if starts else None

    @property
    def end_ns(self) -> int | None:
        """Latest message stamp [ns], None if empty."""
        ends = [s.end_ns for s in self.scans if s.end_ns is not None]
        return max(ends) if ends else None

    @property
    def duration_ns(self) -> int:
        """End minus start [ns] (0 if empty)."""
        start, end = self.start_ns, self.end_ns
        return 0 if start is None or end is None else end - start

    # ---------------------------------------------------------------- messages
    def messages(
        self,
        topics: Iterable[str] | None = None,
        *,
        decode: bool = True,
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> Iterator[BagMessage]:
        """Iterate messages in file order.

        Parameters
        ----------
        topics
            Only these topics (default all).
        decode
            Decode to message objects; undecodable ones come as raw ``bytes``.
        start_ns, stop_ns
            Only stamps in ``[start_ns, stop_ns)`` [ns].

        Yields
        ------
        BagMessage
            ``(topic, msgtype, stamp_ns, data)``.
        """
        wanted = set(topics) if topics is not None else None
        for scan in self.scans:
            live = McapScan(path=scan.path)
            for record in iter_records(scan.path, live):
                if not isinstance(record, Message):
                    continue
                ch = live.channels.get(record.channel_id)
                if ch is None or (wanted is not None and ch.topic not in wanted):
                    continue
                t = record.log_time
                if (start_ns is not None and t < start_ns) or (
                    stop_ns is not None and t >= stop_ns
                ):
                    continue
                schema = live.schemas.get(ch.schema_id)
                msgtype = (
                    schema.name
                    if schema
                    else self.topics.get(ch.topic, TopicInfo(ch.topic, '', 0)).msgtype
                )
                data: Any = record.data
                if decode:
                    data = self._decode(live, record.channel_id, record.data, msgtype)
                yield BagMessage(ch.topic, msgtype, t, data)

    def _decode(self, scan: McapScan, cid: int, raw: bytes, msgtype: str) -> Any:
        key = (scan.path, cid)
        if key not in self._stores:
            self._check_schema(scan, cid)
        store = self._stores[key]
        if store is None:
            return raw
        try:
            return store.deserialize_cdr(raw, msgtype)
        except Exception as exc:  # the CDR parser raises several unrelated types
            topic = scan.channels[cid].topic
            entry = self._decode_failures.setdefault(topic, [0, f'{type(exc).__name__}: {exc}'])
            entry[0] += 1
            return raw

    def check_decoding(self, per_topic: int = 1) -> None:
        """Decode the first ``per_topic`` messages of every topic; failures join problems."""
        todo = {name: per_topic for name, t in self.topics.items() if t.message_count}
        for item in self.messages(list(todo)):
            if item.topic not in todo:
                continue
            todo[item.topic] -= 1
            if todo[item.topic] <= 0:
                del todo[item.topic]
            if not todo:
                return

    def typestore_for(self, topic: str) -> Typestore:
        """Return the typestore that decodes ``topic`` (to build or serialize messages)."""
        for (path, cid), store in self._stores.items():
            scan = next(s for s in self.scans if s.path == path)
            if store is not None and scan.channels[cid].topic == topic:
                return store
        return self._resolver.store

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


def open_bag(path: Path | str) -> Bag:
    """Open a bag directory, a bag's ``metadata.yaml`` or a single ``.mcap`` file.

    Raises
    ------
    BagNotFoundError
        Nothing there, or a directory without ``.mcap`` files.
    BagCorruptError
        A single file that is not MCAP.
    BagError
        A non-MCAP (sqlite3) or file-compressed bag.
    """
    return Bag(path)
