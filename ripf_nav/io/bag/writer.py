"""
Write rosbag2 bag directories as ``ros2 bag record -s mcap`` (Jazzy) does.

``<bag>/metadata.yaml`` (version 9, storage ``mcap``) and ``<bag>/<bag>_0.mcap``: profile
``ros2``, ``ros2msg`` schemas, ``cdr`` channels with ``offered_qos_profiles`` and
``topic_type_hash`` metadata, zstd chunks. The compression is MCAP's own: ``metadata.yaml``'s
``compression_format`` / ``compression_mode`` stay empty (set, rosbag2 would decompress the file).

Durability is why this is ``mcap.writer.Writer`` and not ``rosbags.rosbag2.Writer``: rosbags
writes its in-memory chunk only past 1 MiB or on ``close()`` and has no flush (killed after
5,250 messages it left a 0-byte file). :meth:`BagWriter.flush` is mcap's ``flush()`` (the chunk
in progress, with its indexes) and ``os.fsync``; after a kill the file is a data section of whole
chunks without summary and footer, which :mod:`ripf_nav.io.bag.scan` reads and ``ripf-nav bag
reindex`` repairs. ``metadata.yaml`` is written, atomically, by :meth:`BagWriter.close` only.
rosbags supplies message definitions, RIHS01 hashes and the version-9 QoS layout.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import os
from pathlib import Path
from typing import Iterable

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from ripf_nav._version import __version__
from rosbags.interfaces import Nodetype
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
import yaml


class BagExistsError(FileExistsError):
    """The bag directory exists already; bags are never overwritten."""


def bag_metadata(topics: Iterable[dict], files: Iterable[dict], ros_distro: str,
                 custom_data: dict | None = None) -> dict:
    """
    Return the ``metadata.yaml`` document (rosbag2 version 9, storage ``mcap``, key order kept).

    Parameters
    ----------
    topics : iterable of dict
        ``{name, type, serialization_format, offered_qos, type_hash, count}`` per topic
        (``offered_qos``: version-9 dicts), as :func:`ripf_nav.io.bag.info.bag_info` has them.
    files : iterable of dict
        ``{path, start_ns, end_ns, messages}`` per MCAP file; times None without messages.
    ros_distro, custom_data
        Written as given.

    """
    def span(first, last):
        return {'starting_time': {'nanoseconds_since_epoch': int(first or 0)},
                'duration': {'nanoseconds': int(last - first) if first is not None else 0}}

    files = list(files)
    starts = [f['start_ns'] for f in files if f['start_ns'] is not None]
    whole = span(min(starts), max(f['end_ns'] for f in files if f['end_ns'] is not None)) \
        if starts else span(None, None)
    return {'rosbag2_bagfile_information': {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': whole['duration'],
        'starting_time': whole['starting_time'],
        'message_count': sum(f['messages'] for f in files),
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': t['name'],
                'type': t['type'],
                'serialization_format': t['serialization_format'],
                'offered_qos_profiles': list(t['offered_qos']),
                'type_description_hash': t['type_hash'],
            },
             'message_count': t['count']}
            for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f['path'] for f in files],
        'files': [{'path': f['path'], **span(f['start_ns'], f['end_ns']),
                   'message_count': f['messages']} for f in files],
        'custom_data': custom_data,
        'ros_distro': ros_distro,
    }}


@dataclass(frozen=True)
class TopicDefinition:
    """
    What a bag stores about one topic.

    Attributes
    ----------
    name : str
        Fully qualified topic name, e.g. ``/pose``.
    msgtype : str
        ROS 2 type name, e.g. ``geometry_msgs/msg/PoseStamped``.
    definition : str
        Message definition text with its dependencies (``ros2msg`` concatenated format).
    type_hash : str
        ``RIHS01_<sha256 hex>``.
    offered_qos : tuple of rosbags.interfaces.Qos
        The publishers' offered QoS profiles at subscription time.

    """

    name: str
    msgtype: str
    definition: str
    type_hash: str
    offered_qos: tuple = field(default=())


class MessageDefinitions:
    """
    Message definitions and RIHS01 hashes for message types, by name.

    Types come from the installed interface files (``<prefix>/share/<pkg>/msg/<Name>.msg``, what
    is actually on the wire, as rosbag2 does) when ``prefixes`` are given and the file exists,
    else from rosbags' ROS 2 Jazzy type store.

    Parameters
    ----------
    prefixes : iterable of str or Path
        Install prefixes to search (e.g. the entries of ``AMENT_PREFIX_PATH``).

    """

    def __init__(self, prefixes: Iterable[str | Path] = ()):
        self._prefixes = [Path(p) for p in prefixes if p]
        self._known = get_typestore(Stores.ROS2_JAZZY)
        self._local = None
        self._cache: dict[str, tuple[str, str]] = {}

    def _find_msg_file(self, msgtype: str) -> Path | None:
        package, kind, name = msgtype.split('/')
        for prefix in self._prefixes:
            candidate = prefix / 'share' / package / kind / f'{name}.msg'
            if candidate.is_file():
                return candidate
        return None

    def _load_local(self, msgtype: str) -> bool:
        """Register ``msgtype`` and its dependencies from .msg files; False if it has none."""
        if self._find_msg_file(msgtype) is None:
            return False
        if self._local is None:
            self._local = get_typestore(Stores.EMPTY)
        pending, types = [msgtype], {}
        while pending:
            name = pending.pop()
            if name in types or name in self._local.fielddefs:
                continue
            path = self._find_msg_file(name)
            if path is not None:
                types.update(get_types_from_msg(path.read_text(encoding='utf-8'), name))
            elif name in self._known.fielddefs:
                types[name] = self._known.fielddefs[name]
            else:
                raise KeyError(f'no definition found for message type {name!r}')
            pending.extend(_dependencies(types[name]))
        self._local.register(types)
        return True

    def lookup(self, msgtype: str) -> tuple[str, str]:
        """
        Return ``(definition, 'RIHS01_...')`` of ``msgtype`` (``pkg/msg/Name``).

        Raises KeyError when neither an installed file nor the type store defines it.
        """
        if msgtype not in self._cache:
            if self._load_local(msgtype):
                store = self._local
            elif msgtype in self._known.fielddefs:
                store = self._known
            else:
                raise KeyError(f'no definition found for message type {msgtype!r}')
            definition, _ = store.generate_msgdef(msgtype, ros_version=2)
            self._cache[msgtype] = (definition, store.hash_rihs01(msgtype))
        return self._cache[msgtype]


def _dependencies(fielddef) -> list[str]:
    """Message type names a rosbags field definition ``(consts, fields)`` refers to."""
    names = []
    for _, (nodetype, detail) in fielddef[1]:
        if nodetype in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            nodetype, detail = detail[0]
        if nodetype == Nodetype.NAME:
            names.append(detail)
    return names


@dataclass
class _TopicState:
    definition: TopicDefinition
    channel_id: int
    count: int = 0


class BagWriter:
    """
    A rosbag2 directory being written: MCAP storage, metadata.yaml version 9.

    Use as a context manager or call :meth:`open` / :meth:`close`. Not thread-safe.

    Parameters
    ----------
    path : str or Path
        Bag directory to create; it must not exist.
    ros_distro : str
        Written to ``metadata.yaml``.
    chunk_size : int
        A chunk is written once it exceeds this many bytes [B], and at every :meth:`flush`.
    compression : str
        Chunk compression: ``zstd`` (mcap's default), ``lz4`` or ``none``.

    Raises
    ------
    BagExistsError
        ``path`` exists (raised by :meth:`open`).

    """

    def __init__(self, path: str | Path, *, ros_distro: str = 'jazzy',
                 chunk_size: int = 1024 * 1024, compression: str = 'zstd'):
        self.path = Path(path)
        self.mcap_path = self.path / f'{self.path.name}_0.mcap'
        self.ros_distro = ros_distro
        self._chunk_size = chunk_size
        self._compression = CompressionType[compression.upper()]
        self._file = None
        self._mcap = None
        self._schemas: dict[str, int] = {}
        self._topics: list[_TopicState] = []
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._dirty = False

    # lifecycle -------------------------------------------------------------------------------
    def open(self) -> 'BagWriter':  # noqa: A003 (rosbags' Writer.open; public API)
        """Create the directory and start the MCAP file; return ``self``."""
        try:
            self.path.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            message = f'{str(self.path)!r} exists already; refusing to overwrite it'
            raise BagExistsError(message) from None
        self._file = open(self.mcap_path, 'xb')
        self._mcap = McapWriter(self._file, chunk_size=self._chunk_size,
                                compression=self._compression)
        self._mcap.start(profile='ros2', library=f'ripf_nav {__version__} (mcap python)')
        self._durable_flush()
        return self

    @property
    def is_open(self) -> bool:
        """Return True between :meth:`open` and :meth:`close`."""
        return self._mcap is not None

    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write ``metadata.yaml``; idempotent."""
        if self._mcap is None:
            return
        document = self.metadata()
        self._mcap.add_metadata('rosbag2', {
            'serialized_metadata': dump_yaml(document['rosbag2_bagfile_information'])})
        self._mcap.finish()
        self._mcap = None
        self._durable_flush()
        self._file.close()
        self._file = None
        write_atomically(self.path / 'metadata.yaml', dump_yaml(document))

    def __enter__(self) -> 'BagWriter':
        return self.open()

    def __exit__(self, *exc_info) -> None:
        self.close()

    # writing ---------------------------------------------------------------------------------
    def add_topic(self, topic: TopicDefinition) -> int:
        """Register a topic (schema and channel); return the id to pass to :meth:`write`."""
        self._require_open()
        if any(t.definition.name == topic.name for t in self._topics):
            raise ValueError(f'topic {topic.name!r} is in the bag already')
        schema_id = self._schemas.get(topic.msgtype)
        if schema_id is None:
            schema_id = self._mcap.register_schema(
                name=topic.msgtype, encoding='ros2msg', data=topic.definition.encode('utf-8'))
            self._schemas[topic.msgtype] = schema_id
        qos_yaml = dump_yaml(dump_qos_v9(list(topic.offered_qos))).strip() \
            if topic.offered_qos else ''
        channel_id = self._mcap.register_channel(
            topic=topic.name, message_encoding='cdr', schema_id=schema_id,
            metadata={'offered_qos_profiles': qos_yaml, 'topic_type_hash': topic.type_hash})
        self._topics.append(_TopicState(topic, channel_id))
        self._dirty = True
        return len(self._topics) - 1

    def write(self, topic_id: int, data: bytes, log_time: int,
              publish_time: int | None = None) -> None:
        """
        Append one serialised (CDR) message to topic ``topic_id`` (from :meth:`add_topic`).

        ``log_time``: receipt time [ns] on the recorder's clock; ``publish_time``: send time
        [ns] as the publisher stamped it (``log_time`` if unknown).
        """
        self._require_open()
        state = self._topics[topic_id]
        state.count += 1
        self._mcap.add_message(
            channel_id=state.channel_id, log_time=int(log_time), data=bytes(data),
            publish_time=int(log_time if publish_time is None else publish_time),
            sequence=state.count & 0xFFFFFFFF)
        self._start_ns = log_time if self._start_ns is None else min(self._start_ns, log_time)
        self._end_ns = log_time if self._end_ns is None else max(self._end_ns, log_time)
        self._dirty = True

    def flush(self) -> bool:
        """
        Write the chunk in progress and fsync the file: what is written survives a kill.

        Returns False, without I/O, when nothing was written since the last flush.
        """
        self._require_open()
        if not self._dirty:
            return False
        self._mcap.flush()
        self._durable_flush()
        return True

    # bookkeeping -----------------------------------------------------------------------------
    def counts(self) -> dict[str, int]:
        """Messages written so far, by topic name."""
        return {t.definition.name: t.count for t in self._topics}

    def metadata(self) -> dict:
        """Return the ``metadata.yaml`` document (:func:`bag_metadata`) of what is written."""
        topics = [{'name': t.definition.name, 'type': t.definition.msgtype,
                   'serialization_format': 'cdr', 'type_hash': t.definition.type_hash,
                   'offered_qos': dump_qos_v9(list(t.definition.offered_qos)),
                   'count': t.count} for t in self._topics]
        files = [{'path': self.mcap_path.name, 'start_ns': self._start_ns,
                  'end_ns': self._end_ns, 'messages': sum(t.count for t in self._topics)}]
        return bag_metadata(topics, files, self.ros_distro)

    def _require_open(self) -> None:
        if self._mcap is None:
            raise RuntimeError(f'bag {str(self.path)!r} is not open')

    def _durable_flush(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())
        self._dirty = False


def dump_yaml(document) -> str:
    """Block-style YAML in the document's key order (as rosbag2 writes ``metadata.yaml``)."""
    return yaml.safe_dump(document, default_flow_style=False, sort_keys=False)


def write_atomically(path: Path, text: str) -> None:
    """Write ``text`` beside ``path``, fsync it, rename it over ``path``, fsync the directory."""
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w', encoding='utf-8') as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(tmp, path)
    _fsync_directory(path.parent)


def _fsync_directory(path: Path) -> None:
    """Make a rename inside ``path`` durable (POSIX); a no-op where directories can't be opened."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
