"""Reading and writing rosbag2 bags with rosbags, without a ROS graph.

Bags are read in any storage rosbags knows (an MCAP or sqlite3 file, or a rosbag2 directory
with metadata.yaml) and written as rosbag2 version 9 MCAP with every message definition
embedded, so ``ros2 bag``, Foxglove and the mcap readers open them. Times are integer
nanoseconds; bag time is the recorder's receive time (rosbag2's log time).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

__all__ = [
    'BagError',
    'BagTopic',
    'BagPlayback',
    'BagWriter',
    'open_bag',
    'bag_topics',
    'workspace_typestore',
    'sensor_data_qos',
    'reliable_qos',
]


class BagError(ValueError):
    """A bag that cannot be used: missing, corrupt, or with topics or types we cannot serve."""


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag."""

    name: str
    msgtype: str  # ROS 2 type name, e.g. 'sensor_msgs/msg/Image'
    count: int  # messages in the bag
    qos: tuple[Qos, ...]  # offered QoS profiles recorded with the topic (may be empty)
    msgdef: str  # message definition text embedded in the bag ('' if none)


_ZERO = QosTime(0, 0)
_INFINITE = QosTime(0x7FFFFFFF, 0xFFFFFFFF)  # rmw's "infinite" duration as rosbag2 writes it


def _qos(reliability: QosReliability, depth: int, durability: QosDurability = QosDurability.VOLATILE) -> Qos:
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        reliability,
        durability,
        _INFINITE,
        _INFINITE,
        QosLiveliness.AUTOMATIC,
        _INFINITE,
        False,
    )


def sensor_data_qos(depth: int = 5) -> Qos:
    """rclpy's qos_profile_sensor_data: best effort, volatile, keep last ``depth``."""
    return _qos(QosReliability.BEST_EFFORT, depth)


def reliable_qos(depth: int = 10) -> Qos:
    """Reliable, volatile, keep last ``depth``: the profile of the graph's wave outputs."""
    return _qos(QosReliability.RELIABLE, depth)


def open_bag(path: str | os.PathLike[str]) -> Reader:
    """Open a bag for reading; raise BagError with a one-line reason if it cannot be read."""
    bag = Path(path)
    if not bag.exists():
        raise BagError(f'{bag}: no such bag')
    if bag.is_dir() and not (bag / 'metadata.yaml').exists():
        mcaps = sorted(bag.glob('*.mcap')) + sorted(bag.glob('*.db3'))
        if len(mcaps) != 1:
            raise BagError(f'{bag}: not a rosbag2 bag (no metadata.yaml and not exactly one .mcap/.db3 file)')
        bag = mcaps[0]
    try:
        reader = Reader(bag)
        reader.open()
    except Exception as exc:  # rosbags raises several types for corrupt files
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BagError(f'{bag}: cannot read bag: {reason}') from None
    return reader


def bag_topics(reader: Reader) -> dict[str, BagTopic]:
    """The topics of an open bag, keyed by name, in name order."""
    topics: dict[str, BagTopic] = {}
    for conn in sorted(reader.connections, key=lambda c: c.topic):
        qos = tuple(getattr(conn.ext, 'offered_qos_profiles', ()) or ())
        previous = topics.get(conn.topic)
        if previous is not None and previous.msgtype != conn.msgtype:
            raise BagError(f'{reader.path}: topic {conn.topic} has two types ({previous.msgtype}, {conn.msgtype})')
        count = conn.msgcount + (previous.count if previous else 0)
        msgdef = conn.msgdef.data if conn.msgdef else ''
        topics[conn.topic] = BagTopic(
            conn.topic, conn.msgtype, count, qos or (previous.qos if previous else ()), msgdef
        )
    return topics


def _split_type(msgtype: str) -> tuple[str, str]:
    parts = msgtype.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f'malformed message type name {msgtype!r} (want package/msg/Type)')


def _find_msg_file(msgtype: str) -> Path | None:
    pkg, name = _split_type(msgtype)
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidate = Path(prefix) / 'share' / pkg / 'msg' / f'{name}.msg'
            if candidate.is_file():
                return candidate
    return None


def workspace_typestore(msgtypes: Iterable[str] = ()):
    """A rosbags typestore with ROS 2 Jazzy's types plus ``msgtypes`` and what they use.

    Types unknown to rosbags (ours, wave_stereo_msgs) are read from the ``.msg`` files the
    built workspace installs under ``share/<pkg>/msg`` on AMENT_PREFIX_PATH.
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    for msgtype in msgtypes:
        _register_from_workspace(store, '/msg/'.join(_split_type(msgtype)), set())
    return store


def _register_from_workspace(store, msgtype: str, visiting: set[str]) -> None:
    """Register ``msgtype`` and, first, the types it refers to, from installed .msg files."""
    if msgtype in store.fielddefs:
        return
    if msgtype in visiting:
        raise BagError(f'cyclic message definition involving {msgtype}')
    path = _find_msg_file(msgtype)
    if path is None:
        pkg, name = _split_type(msgtype)
        raise BagError(
            f'no message definition for {msgtype}: not a ROS 2 Jazzy type and no '
            f'share/{pkg}/msg/{name}.msg on AMENT_PREFIX_PATH'
        )
    visiting.add(msgtype)
    types = get_types_from_msg(path.read_text(), msgtype)
    for _, fields in types.values():
        for _, desc in fields:
            for dep in _referenced_types(desc) - {msgtype}:
                _register_from_workspace(store, dep, visiting)
    store.register(types)
    visiting.discard(msgtype)


def _referenced_types(desc) -> set[str]:
    """Names of message types a rosbags field description refers to."""
    found: set[str] = set()
    stack = [desc]
    while stack:
        item = stack.pop()
        if isinstance(item, tuple):
            stack.extend(item)
        elif isinstance(item, str) and '/msg/' in item:
            found.add(item)
    return found


@dataclass
class PlaybackItem:
    """One message to publish: ``wall_offset_s`` after playback started (rate applied)."""

    topic: str
    bag_time_ns: int
    data: bytes
    wall_offset_s: float
    loop_index: int


@dataclass
class BagPlayback:
    """The timed message stream of a bag, for a player.

    ``start_s`` skips that many seconds from the bag's first message; ``duration_s`` (if
    given) stops that many bag seconds later; ``rate`` scales time (2 = twice as fast);
    ``loop`` repeats forever, each pass shifted by the played span; with ``restamp_loops``
    the header stamps of later passes move forward by the same amount (as if the recording
    went on), so that nodes which drop out-of-order frames keep working in a soak.
    """

    reader: Reader
    topics: Sequence[str]
    rate: float = 1.0
    start_s: float = 0.0
    duration_s: float | None = None
    loop: bool = False
    restamp_loops: bool = False
    _span_ns: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        if not self.rate > 0:
            raise BagError(f'rate must be > 0, got {self.rate}')
        if self.start_s < 0:
            raise BagError(f'start must be >= 0 s, got {self.start_s}')
        if self.duration_s is not None and not self.duration_s > 0:
            raise BagError(f'duration must be > 0 s, got {self.duration_s}')

    @property
    def window_ns(self) -> tuple[int, int]:
        """Bag-time window [begin, end) that is played."""
        begin = self.reader.start_time + round(self.start_s * 1e9)
        end = self.reader.end_time + 1
        if self.duration_s is not None:
            end = min(end, begin + round(self.duration_s * 1e9))
        return begin, end

    def __iter__(self) -> Iterator[PlaybackItem]:
        begin, end = self.window_ns
        conns = [c for c in self.reader.connections if c.topic in set(self.topics)]
        header_first = {c.topic for c in conns if _header_first(c.msgtype)} if self.restamp_loops else set()
        loop_index = 0
        offset_s = 0.0
        shift_ns = 0
        while True:
            last_ns = begin
            any_message = False
            for conn, stamp, data in self.reader.messages(connections=conns, start=begin, stop=end):
                any_message = True
                last_ns = stamp
                payload = bytes(data)
                if shift_ns and conn.topic in header_first:
                    payload = shift_header_stamp(payload, shift_ns)
                yield PlaybackItem(
                    conn.topic, stamp + shift_ns, payload, offset_s + (stamp - begin) / 1e9 / self.rate, loop_index
                )
            if not self.loop or not any_message:
                return
            # the next pass starts one mean message gap after this one ended
            gap_ns = round(0.05 * 1e9)  # one camera period at 20 Hz between passes
            offset_s += max((last_ns - begin) / 1e9 / self.rate, 1e-3) + gap_ns / 1e9 / self.rate
            if self.restamp_loops:
                shift_ns += (last_ns - begin) + gap_ns
            loop_index += 1


def _header_first(msgtype: str) -> bool:
    """True if the message's first field is a std_msgs/Header (its stamp leads the CDR body)."""
    if msgtype == 'std_msgs/msg/Header':
        return True
    try:
        store = workspace_typestore([msgtype])
        fields = store.fielddefs[msgtype][1]
    except (BagError, KeyError):
        return False
    return bool(fields) and 'std_msgs/msg/Header' in repr(fields[0][1])


def shift_header_stamp(cdr: bytes, shift_ns: int) -> bytes:
    """A little-endian CDR message whose leading header stamp is moved by ``shift_ns``."""
    if len(cdr) < 12 or cdr[1] != 1:  # encapsulation CDR_LE
        return cdr
    sec = int.from_bytes(cdr[4:8], 'little', signed=True)
    nsec = int.from_bytes(cdr[8:12], 'little')
    sec, nsec = divmod(sec * 1_000_000_000 + nsec + shift_ns, 1_000_000_000)
    return cdr[:4] + sec.to_bytes(4, 'little', signed=True) + nsec.to_bytes(4, 'little') + cdr[12:]


#: chunk size and zstd settings of ``BagWriter(large_chunks=True)``
LARGE_CHUNK_BYTES = 64 * 2**20
LARGE_CHUNK_ZSTD_LEVEL = 3
LARGE_CHUNK_WINDOW_LOG = 25  # a 32 MB match window: longer than one full-HD stereo frame


class _LargeChunkMcapWriter(McapWriter):
    """rosbags' MCAP storage with chunks of ``LARGE_CHUNK_BYTES`` and a long-window zstd.

    rosbags closes a chunk every ~1 MB, so a camera whose background does not change (a wave
    tank) stores it again in every frame. A chunk of several frames compressed with long-distance
    matching over a window longer than a frame keeps only what changed, in one pass and with
    memory bounded by one chunk (docs/tank.md#streaming-tank-simulator).
    """

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        super().__init__(path, compression)
        self._closing = False
        if compression == CompressionMode.STORAGE:
            import zstandard

            params = zstandard.ZstdCompressionParameters.from_level(
                LARGE_CHUNK_ZSTD_LEVEL, window_log=LARGE_CHUNK_WINDOW_LOG, enable_ldm=True
            )
            self.compressor = zstandard.ZstdCompressor(compression_params=params).compress

    def close_chunk(self) -> None:
        if self._closing or self.chunk.bio.tell() >= LARGE_CHUNK_BYTES:
            super().close_chunk()

    def close(self, version: int, metadata: str) -> None:
        self._closing = True
        super().close(version, metadata)


class _LargeChunkWriter(Writer):
    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _LargeChunkMcapWriter}


class BagWriter:
    """Write a rosbag2 v9 MCAP bag (zstd-compressed chunks) with message definitions embedded.

    ``large_chunks``: 64 MB chunks with a long-window zstd instead of rosbags' ~1 MB ones, for
    camera streams with a static background (the tank simulator); a reader then holds up to a
    chunk in memory, and a crashed writer loses up to a chunk, so live recordings keep the default.
    """

    def __init__(self, path: str | os.PathLike[str], *, compress: bool = True, large_chunks: bool = False) -> None:
        self.path = Path(path)
        if self.path.suffix == '.mcap':
            # rosbag2 bags are directories (metadata.yaml + the .mcap); name it without the suffix
            self.path = self.path.with_suffix('')
        if self.path.exists():
            raise BagError(f'{self.path}: exists already, not overwriting')
        if not self.path.parent.exists():
            self.path.parent.mkdir(parents=True)
        writer = _LargeChunkWriter if large_chunks else Writer
        self._writer = writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._connections: dict[str, object] = {}
        self._typestore = workspace_typestore()
        self.counts: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Declare a topic before writing to it. Raises BagError for a type with no definition."""
        if topic in self._connections:
            return
        if msgtype not in self._typestore.fielddefs:
            extra = workspace_typestore([msgtype])
            self._typestore.register({k: v for k, v in extra.fielddefs.items() if k not in self._typestore.fielddefs})
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._typestore, offered_qos_profiles=list(qos)
        )
        self.counts[topic] = 0

    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    def write(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Write one serialized (CDR) message at bag time ``stamp_ns``."""
        self._writer.write(self._connections[topic], stamp_ns, data)
        self.counts[topic] += 1

    def write_message(self, topic: str, stamp_ns: int, message: object) -> None:
        """Serialize a rosbags message object (from :attr:`typestore`) and write it."""
        conn = self._connections[topic]
        self.write(topic, stamp_ns, self._typestore.serialize_cdr(message, conn.msgtype))

    @property
    def typestore(self):
        return self._typestore

    def close(self) -> None:
        self._writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
