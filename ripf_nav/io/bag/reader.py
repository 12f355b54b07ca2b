"""
Read rosbag2 directories over MCAP storage, and bare MCAP files, damaged ones included.

A bag is a directory with ``metadata.yaml`` (rosbag2 version 9, storage ``mcap``) and the MCAP
files it lists (``ros2msg`` schemas, ``cdr`` messages, channel metadata
``offered_qos_profiles`` and ``topic_type_hash``). A file that ends in a footer is read
through ``mcap.reader.make_reader`` (summary, chunk indexes, chunk CRCs checked); any other
through :class:`ripf_nav.io.bag.scan.McapScan`, once, its messages held in memory, its damage
named. Bag-level damage: ``missing_metadata`` (a SIGKILLed recorder leaves none),
``bad_metadata``, ``missing_file``; ``metadata_mismatch`` comes from
:func:`ripf_nav.io.bag.info.bag_info`. Input with nothing to recover raises
:class:`BagReadError`. Messages are deserialised with rosbags' Jazzy type store, else from the
definition stored in the bag.
"""

from __future__ import annotations

import functools
import heapq
from pathlib import Path
import struct
from typing import Iterable, Iterator

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from ripf_nav.io.bag.model import (BagMessage, BagReadError, Connection, Damage, load_yaml,
                                   offered_qos)
from ripf_nav.io.bag.scan import has_footer, McapScan, reason
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
import yaml

__all__ = ['BagMessage', 'BagReadError', 'BagReader', 'Connection', 'Damage', 'jazzy_typestore',
           'load_yaml']


try:                                          # what zstandard raises for a bad frame
    from zstandard import ZstdError as _ZstdError
except ImportError:                           # pragma: no cover (mcap needs zstandard)
    _ZstdError = RuntimeError


@functools.lru_cache(maxsize=1)
def jazzy_typestore():
    """Return rosbags' ROS 2 Jazzy type store, one per process (deserialisers compiled once)."""
    return get_typestore(Stores.ROS2_JAZZY)


# --- a bag ---------------------------------------------------------------------------------------
class BagReader:
    """
    A rosbag2 directory (or one bare ``.mcap`` file), read as far as it can be.

    Parameters
    ----------
    path : str or Path
        Bag directory, or an MCAP file.

    Raises
    ------
    BagReadError
        ``path`` is missing, holds no MCAP file, or ``metadata.yaml`` names another storage.

    Attributes
    ----------
    path : Path
        As given.
    directory : Path
        The bag directory (the file's parent for a bare file).
    metadata : dict or None
        ``rosbag2_bagfile_information`` from ``metadata.yaml``; None if missing or unreadable.
    files : list of Path
        The MCAP files, in bag order.
    damage : list of Damage
        Bag-level damage found on opening; file damage is added when a file is scanned.

    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.metadata: dict | None = None
        self.damage: list[Damage] = []
        self._own_types = None                                     # types defined by the bag
        self._connections: list[Connection] = []
        self._loaded = False
        self._by_channel: dict[tuple[int, int], Connection] = {}   # (file index, channel id)
        self._scanned: dict[int, list[BagMessage]] = {}            # damaged files, in memory
        self._listed_topics: dict[str, dict] = {}                   # metadata.yaml, by name
        if self.path.is_file():
            self.directory = self.path.parent
            self.files = [self.path]
            return
        if not self.path.exists():
            raise BagReadError(f'{self.path}: no such bag directory or file')
        if not self.path.is_dir():
            raise BagReadError(f'{self.path}: not a bag directory or MCAP file')
        self.directory = self.path
        self.files = self._find_files()

    def _find_files(self) -> list[Path]:
        yaml_path = self.path / 'metadata.yaml'
        listed = None
        if not yaml_path.exists():
            self.damage.append(Damage('missing_metadata', 'metadata.yaml',
                                      'metadata.yaml is missing (recorder killed or not '
                                      'closed); reading the MCAP files found'))
        else:
            try:
                document = load_yaml(yaml_path.read_text(encoding='utf-8'))
                info = document['rosbag2_bagfile_information']
                if not isinstance(info, dict):
                    raise TypeError('not a mapping')
                listed = [str(p) for p in info.get('relative_file_paths') or []]
                self._listed_topics = {
                    meta.get('name'): meta for meta in (
                        (entry or {}).get('topic_metadata') or {}
                        for entry in info.get('topics_with_message_count') or [])}
                self.metadata = info
            except (OSError, yaml.YAMLError, AttributeError, KeyError, TypeError,
                    UnicodeDecodeError) as err:
                self.damage.append(Damage('bad_metadata', 'metadata.yaml',
                                          f'metadata.yaml is unreadable ({reason(err)}); '
                                          'reading the MCAP files found'))
        if self.metadata is not None:
            storage = self.metadata.get('storage_identifier', 'mcap')
            if storage != 'mcap':
                raise BagReadError(f'{self.path}: storage {storage!r} is not supported '
                                   '(only mcap)')
        files = []
        for name in listed or []:
            candidate = self.path / name
            if candidate.is_file():
                files.append(candidate)
            else:
                self.damage.append(Damage('missing_file', name,
                                          f'{name} is listed in metadata.yaml but missing'))
        if not files:
            files = sorted(p for p in self.path.glob('*.mcap') if p.is_file())
        if not files:
            raise BagReadError(f'{self.path}: no MCAP file in the bag directory')
        return files

    def relative(self, path: Path) -> str:
        """``path`` relative to the bag directory (for messages and reports)."""
        try:
            return str(path.relative_to(self.directory))
        except ValueError:
            return str(path)

    # connections -----------------------------------------------------------------------------
    @property
    def connections(self) -> list[Connection]:
        """Every topic in the bag (damaged files are scanned, and their messages kept)."""
        if not self._loaded:
            for index, path in enumerate(self.files):
                if not self._open_indexed(index, path):
                    self._scan_into_memory(index, path)
            self._loaded = True
        return list(self._connections)

    @property
    def known_connections(self) -> list[Connection]:
        """Return the connections met so far (by :meth:`scan` or :attr:`connections`); no I/O."""
        return list(self._connections)

    def _connection(self, index: int, channel: Channel, schema: Schema | None) -> Connection:
        key = (index, channel.id)
        if key in self._by_channel:
            return self._by_channel[key]
        msgtype = schema.name if schema is not None else ''
        for existing in self._connections:
            if existing.topic == channel.topic and existing.msgtype == msgtype:
                self._by_channel[key] = existing
                return existing
        listed = self._listed_topics.get(channel.topic, {})    # metadata.yaml's entry
        connection = Connection(
            id=len(self._connections), topic=channel.topic, msgtype=msgtype,
            definition=(schema.data.decode('utf-8', 'replace') if schema is not None else ''),
            serialization_format=channel.message_encoding,
            type_hash=str(channel.metadata.get('topic_type_hash', '')
                          or listed.get('type_description_hash', '') or ''),
            offered_qos=offered_qos(channel.metadata.get('offered_qos_profiles', ''))
            or offered_qos(listed.get('offered_qos_profiles', '')))
        self._connections.append(connection)
        self._by_channel[key] = connection
        return connection

    def _open_indexed(self, index: int, path: Path) -> bool:
        """Read connections from the summary of an intact file; False if it has to be scanned."""
        if not has_footer(path):
            return False
        try:
            with open(path, 'rb') as stream:
                summary = make_reader(stream).get_summary()
        except (McapError, OSError, struct.error, ValueError, UnicodeDecodeError):
            return False
        if summary is None:
            return False
        for channel in summary.channels.values():
            self._connection(index, channel, summary.schemas.get(channel.schema_id))
        return True

    def scan(self, index: int) -> tuple[McapScan, Iterator]:
        """
        Stream file ``index`` (into :attr:`files`) front to back, whatever its state.

        Returns ``(scan, records)``: the :class:`McapScan` (its damage complete once the
        iterator is exhausted) and an iterator of ``(record, Connection or None)`` in file
        order, Channel and Message records with their bag connection (registered as they
        appear). Iterating raises :class:`BagReadError` for a file that is not MCAP.
        """
        path = self.files[index]
        scan = McapScan(path, self.relative(path))

        def records():
            for record in scan.records():
                if isinstance(record, Channel):
                    yield record, self._connection(index, record,
                                                   scan.schemas.get(record.schema_id))
                elif isinstance(record, Message):
                    yield record, self._by_channel[(index, record.channel_id)]
                else:
                    yield record, None
        return scan, records()

    def _scan_into_memory(self, index: int, path: Path) -> None:
        scan, records = self.scan(index)
        messages = [BagMessage(connection, record.log_time, record.publish_time,
                               record.sequence, record.data)
                    for record, connection in records if isinstance(record, Message)]
        messages.sort(key=lambda m: m.log_time)   # stable: file order among equal times
        self._scanned[index] = messages
        self.damage.extend(scan.damage)

    # messages --------------------------------------------------------------------------------
    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """
        Every readable message, in log-time order (files merged), optionally some topics.

        Parameters
        ----------
        topics : iterable of str, optional
            Topic names to keep; all when None.

        """
        self.connections                     # open every file (scan the damaged ones)
        wanted = None if topics is None else set(topics)
        iterators = []
        for index, path in enumerate(self.files):
            if index in self._scanned:
                iterators.append(m for m in self._scanned[index]
                                 if wanted is None or m.connection.topic in wanted)
            else:
                iterators.append(self._indexed_messages(index, path, wanted))
        return heapq.merge(*iterators, key=lambda m: m.log_time)

    def _indexed_messages(self, index: int, path: Path, wanted) -> Iterator[BagMessage]:
        """
        Read an intact file through mcap's indexed reader in log-time order, lazily.

        ``iter_messages(log_time_order=True)`` (a heap over chunk indexes and messages; per-chunk
        windows were measured against it: BENCHMARKS.md, ``benchmarks/bag_read_order.py``).
        Chunk CRCs are checked; a chunk written without one is trusted, so each channel's count
        is checked against the summary's statistics at the end (a damaged length inside such a
        chunk swallows the records after it): a difference raises McapError.
        """
        name = self.relative(path)
        with open(path, 'rb') as stream:
            reader = make_reader(stream, validate_crcs=True)   # a bad chunk raises, not lies
            summary = reader.get_summary()
            connections, counts = {}, {}
            try:
                for schema, channel, record in reader.iter_messages(
                        topics=None if wanted is None else sorted(wanted), log_time_order=True):
                    connection = connections.get(channel.id)
                    if connection is None:
                        connection = connections[channel.id] = self._connection(
                            index, channel, schema)
                    counts[channel.id] = counts.get(channel.id, 0) + 1
                    yield BagMessage(connection, record.log_time, record.publish_time,
                                     record.sequence, record.data)
            except (RuntimeError, _ZstdError) as error:        # lz4's, zstandard's
                kinds = sorted({c.compression for c in summary.chunk_indexes})
                raise McapError(f'{name}: {"/".join(kinds) or "a"} chunk does not decompress: '
                                f'{reason(error)}') from None
        said = summary.statistics.channel_message_counts if summary.statistics else {}
        for channel_id, channel in summary.channels.items():
            if said and (wanted is None or channel.topic in wanted) and \
                    counts.get(channel_id, 0) != said.get(channel_id, 0):
                raise McapError(f'{name}: {counts.get(channel_id, 0)} messages read on '
                                f'{channel.topic}, the summary counts {said.get(channel_id, 0)}; '
                                'the file is damaged (ripf-nav bag info names the damage)')

    def deserialize(self, message: BagMessage):
        """
        Return ``message`` as a rosbags object: Jazzy type store, else the bag's definition.

        The bag's own types go into a store of this reader's, so bags cannot redefine each
        other's types.

        Raises
        ------
        KeyError
            Its type is neither in the store nor defined in the bag.

        """
        store, msgtype = jazzy_typestore(), message.connection.msgtype
        if msgtype not in store.types:
            if self._own_types is None:
                self._own_types = get_typestore(Stores.ROS2_JAZZY)
            store = self._own_types
            if msgtype not in store.types:
                if not message.connection.definition:
                    raise KeyError(f'no definition for message type {msgtype!r}')
                types = get_types_from_msg(message.connection.definition, msgtype)
                store.register({k: v for k, v in types.items() if k not in store.fielddefs})
        return store.deserialize_cdr(message.data, msgtype)
