"""Write rosbag2 bags: a directory with ``metadata.yaml`` and one MCAP file.

rosbags' :class:`~rosbags.rosbag2.Writer` (version 9) does the rosbag2 side: connections,
type hashes, ``metadata.yaml`` with ``custom_data``. The MCAP file is written by the ``mcap``
library through a storage plugin, which lets us flush a chunk every ``flush_interval_s``, so a
SIGKILL loses at most that much recording (then run ``reindex``). Description and parameters
go into ``custom_data`` and into an MCAP metadata record named ``positioner_experiment``
written at the start of the file (it survives a crash).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Literal

from mcap.writer import CompressionType
from mcap.writer import Writer as McapLibWriter
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionMode, StoragePlugin
from rosbags.rosbag2.metadata import parse_qos

from .errors import BagWriteError
from .types import make_typestore

if TYPE_CHECKING:
    from collections.abc import Mapping
    from types import TracebackType

    from rosbags.interfaces import Connection
    from rosbags.rosbag2.writer import StorageWriter
    from rosbags.typesys.store import Typestore

EXPERIMENT_RECORD = 'positioner_experiment'
DESCRIPTION_KEY = 'description'
Compression = Literal['none', 'zstd']


class _FlushingMcapStorage:
    """rosbags storage plugin writing MCAP through the ``mcap`` library, flushed by time."""

    flush_interval_s: ClassVar[float] = 0.25
    chunk_size: ClassVar[int] = 256 * 1024
    pending_metadata: ClassVar[dict[str, str]] = {}

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        self.path = path / f'{path.name}.mcap'
        self._file = self.path.open('xb')
        self._mcap = McapLibWriter(
            self._file,
            chunk_size=self.chunk_size,
            compression=(
                CompressionType.ZSTD
                if compression == CompressionMode.STORAGE
                else CompressionType.NONE
            ),
        )
        self._mcap.start(profile='ros2', library='positioner_bag')
        if self.pending_metadata:
            self._mcap.add_metadata(EXPERIMENT_RECORD, dict(self.pending_metadata))
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, int] = {}
        self._last_flush = time.monotonic()
        self._file.flush()

    def add_msgtype(self, connection: Connection) -> None:
        encoding = 'ros2msg' if connection.msgdef.format.name == 'MSG' else 'ros2idl'
        self._schemas[connection.msgtype] = self._mcap.register_schema(
            connection.msgtype, encoding, connection.msgdef.data.encode()
        )

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        self._channels[connection.id] = self._mcap.register_channel(
            connection.topic,
            'cdr',
            self._schemas[connection.msgtype],
            {'offered_qos_profiles': offered_qos_profiles, 'topic_type_hash': connection.digest},
        )

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        self._mcap.add_message(
            self._channels[connection.id],
            log_time=timestamp,
            data=bytes(data),
            publish_time=timestamp,
        )
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        """Close the pending chunk and hand everything written so far to the OS."""
        self._mcap.flush()
        self._last_flush = time.monotonic()

    def close(self, version: int, metadata: str) -> None:
        del version
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': metadata})
        self._mcap.finish()
        self._file.close()

    def abort(self) -> None:
        self._mcap.flush()
        self._file.close()


class _Rosbag2Writer(Writer):
    STORAGE_PLUGINS: Mapping[StoragePlugin, type[StorageWriter]] = {
        StoragePlugin.MCAP: _FlushingMcapStorage
    }


class BagWriter:
    """Context manager writing one rosbag2 bag (metadata version 9, MCAP storage).

    Parameters
    ----------
    path
        Bag directory to create; must not exist. The MCAP file is ``<path>/<name>.mcap``.
    compression
        ``'zstd'`` compresses MCAP chunks (rosbag2 storage compression), ``'none'`` does not.
    description
        What the experiment is; stored in ``custom_data['description']``.
    custom_data
        Experiment parameters (string to string), stored in ``metadata.yaml`` ``custom_data``
        and in the ``positioner_experiment`` MCAP metadata record.
    typestore
        Types for :meth:`add_topic`; default Jazzy plus ``positioner_msgs``.
    flush_interval_s
        Longest time [s] a written message stays in memory before reaching the file.

    Examples
    --------
    >>> with BagWriter(path, description='step response') as bag:  # doctest: +SKIP
    ...     bag.add_topic('/chatter', 'std_msgs/msg/String')
    ...     bag.write('/chatter', msg, stamp_ns)
    """

    def __init__(
        self,
        path: Path | str,
        *,
        compression: Compression = 'none',
        description: str = '',
        custom_data: dict[str, str] | None = None,
        typestore: Typestore | None = None,
        flush_interval_s: float = 0.25,
    ) -> None:
        self.path = Path(path)
        if compression not in ('none', 'zstd'):
            raise BagWriteError(
                self.path, f'unknown compression {compression!r}', "use 'none' or 'zstd'"
            )
        if self.path.exists():
            raise BagWriteError(
                self.path,
                'the path exists already',
                'choose a new output directory (bags are never overwritten)',
            )
        data = {str(k): v for k, v in (custom_data or {}).items()}
        if bad := [k for k, v in data.items() if not isinstance(v, str)]:
            raise BagWriteError(
                self.path,
                f'custom_data values must be strings: {bad}',
                'convert parameters with str() or json.dumps()',
            )
        if description:
            data[DESCRIPTION_KEY] = description
        self.custom_data = data
        self.typestore = typestore if typestore is not None else make_typestore()
        self._compression = compression
        self._flush_interval_s = flush_interval_s
        self._writer: _Rosbag2Writer | None = None
        self._topics: dict[str, Connection] = {}
        self.message_count = 0

    def open(self) -> BagWriter:
        """Create the directory and the MCAP file (called by ``with``)."""
        writer = _Rosbag2Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if self._compression == 'zstd':
            writer.compression_mode = CompressionMode.STORAGE
        for key, value in self.custom_data.items():
            writer.set_custom_data(key, value)
        _FlushingMcapStorage.pending_metadata = dict(self.custom_data)
        _FlushingMcapStorage.flush_interval_s = self._flush_interval_s
        try:
            writer.open()
        except Exception as exc:
            raise BagWriteError(self.path, str(exc), 'check the directory is writable') from exc
        finally:
            _FlushingMcapStorage.pending_metadata = {}
        self._writer = writer
        return self

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type of the topics added so far."""
        return {name: conn.msgtype for name, conn in self._topics.items()}

    def add_topic(
        self,
        name: str,
        msgtype: str,
        qos_profiles: str = '',
        *,
        msgdef: str | None = None,
        type_hash: str | None = None,
    ) -> None:
        """Add a topic.

        Parameters
        ----------
        name
            Topic name.
        msgtype
            Message type, e.g. ``positioner_msgs/msg/PlatenState``.
        qos_profiles
            Offered QoS profiles as rosbag2 YAML text ('' if unknown).
        msgdef, type_hash
            Definition text (ros2msg) and RIHS01 hash, for types not in the typestore.
        """
        writer = self._open_writer()
        if name in self._topics:
            raise BagWriteError(
                self.path, f'topic {name} was added twice', 'call add_topic once per topic'
            )
        if msgdef is None and msgtype not in self.typestore.fielddefs:
            raise BagWriteError(
                self.path,
                f'message type {msgtype} is unknown',
                'pass msgdef= and type_hash=, or register the type',
            )
        try:
            qos = parse_qos(qos_profiles) if qos_profiles else []
            conn = writer.add_connection(
                name,
                msgtype,
                typestore=self.typestore,
                msgdef=msgdef,
                rihs01=type_hash,
                offered_qos_profiles=qos,
            )
        except Exception as exc:  # rosbags raises several unrelated types
            raise BagWriteError(
                self.path,
                f'cannot add topic {name} ({msgtype}): {exc}',
                'check the QoS text and the message definition',
            ) from exc
        self._topics[name] = conn

    def set_offered_qos(self, topic: str, qos_profiles: str) -> None:
        """Set the offered QoS (rosbag2 YAML text) of a topic added without them.

        For a topic subscribed before its publishers appeared: ``metadata.yaml`` (and the
        rosbag2 metadata record written at close) list these profiles. The MCAP channel keeps
        what it was registered with. A topic that has profiles already keeps them.
        """
        conn = self._topics.get(topic)
        if conn is None:
            raise BagWriteError(
                self.path, f'topic {topic} was not added', 'call add_topic(name, msgtype) first'
            )
        profiles = conn.ext.offered_qos_profiles  # type: ignore[union-attr]
        if profiles or not qos_profiles:
            return
        try:
            profiles.extend(parse_qos(qos_profiles))
        except Exception as exc:  # rosbags raises several unrelated types
            raise BagWriteError(
                self.path, f'bad QoS text for {topic}: {exc}', 'pass rosbag2 QoS YAML'
            ) from exc

    def write_serialized(self, topic: str, cdr_bytes: bytes | memoryview, stamp_ns: int) -> None:
        """Write one CDR-serialized message with timestamp ``stamp_ns`` [ns]."""
        conn = self._topics.get(topic)
        if conn is None:
            raise BagWriteError(
                self.path, f'topic {topic} was not added', 'call add_topic(name, msgtype) first'
            )
        self._open_writer().write(conn, int(stamp_ns), cdr_bytes)
        self.message_count += 1

    def write(self, topic: str, msg: Any, stamp_ns: int) -> None:
        """Serialize ``msg`` (a rosbags message object) and write it at ``stamp_ns`` [ns]."""
        conn = self._topics.get(topic)
        if conn is None:
            raise BagWriteError(
                self.path, f'topic {topic} was not added', 'call add_topic(name, msgtype) first'
            )
        self.write_serialized(topic, self.typestore.serialize_cdr(msg, conn.msgtype), stamp_ns)

    def flush(self) -> None:
        """Push buffered messages to the file now (e.g. from a timer while topics are quiet)."""
        writer = self._open_writer()
        storage = writer.storage
        if isinstance(storage, _FlushingMcapStorage):
            storage.flush()

    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write ``metadata.yaml``."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()

    def _open_writer(self) -> _Rosbag2Writer:
        if self._writer is None:
            raise BagWriteError(
                self.path,
                'the bag is not open',
                'use "with BagWriter(...) as bag:" or call open()',
            )
        return self._writer
