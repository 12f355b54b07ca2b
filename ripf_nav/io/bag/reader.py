"""Read rosbag2 directories over MCAP storage, and bare MCAP files, damaged ones included.

What a bag is (INTERFACES.md, Files: Bags): a directory with ``metadata.yaml`` (rosbag2 version
9, storage ``mcap``) and the MCAP files it lists; ``ros2msg`` schemas, ``cdr`` messages, and
per-channel metadata ``offered_qos_profiles`` (YAML) and ``topic_type_hash``.

Two ways in
-----------
*Indexed*: a file that ends in a Footer (and magic) is read through ``mcap.reader.make_reader``
(seekable; summary, chunk indexes), lazily and in log-time order.

*Streaming* (:class:`McapScan`): every record from the start of the file, with each record's
length checked against the bytes left before it is parsed, so that what a crash or a copy cut
short leaves behind is recovered up to the last whole record, and the damage is named instead of
raised:

``missing_footer``
    the stream ends cleanly at a record boundary without Data End and Footer (a recorder killed
    after a flush: :mod:`ripf_nav.io.bag.writer`);
``truncated``
    the last record is cut short (file cut, disk full, a chunk being written at the kill);
``corrupt``
    a record that does not parse, a bad opcode or the trailing magic missing; reading stops there
    (records after a corrupt length cannot be found reliably);
``crc_mismatch``
    a chunk whose CRC does not match its content; that chunk is skipped, reading goes on;
``unknown_channel``
    messages that refer to a channel never defined (its chunk was lost); they are skipped.

Bag-level damage (:class:`BagReader`): ``missing_metadata`` (no ``metadata.yaml``, as a SIGKILLed
recorder leaves it), ``bad_metadata`` (unparseable), ``missing_file`` (listed but absent),
``metadata_mismatch`` (counts in ``metadata.yaml`` differ from the file).

A damaged file is scanned once and its messages are held in memory (sorted by log time) for
:meth:`BagReader.messages`; intact files are streamed from their index, with chunk CRCs
checked (a chunk that fails raises ``mcap.stream_reader.CRCValidationError``, a ``ValueError``;
``bag info`` finds such chunks and ``bag reindex`` drops them).

Input that holds nothing to recover raises :class:`BagReadError` (a one-line reason): a missing
path, a directory without MCAP files, a file without the MCAP magic, another storage plugin.

No rclpy here: messages are deserialised with rosbags' ROS 2 Jazzy type store, falling back to
the definition stored in the bag for types the store does not know.
"""

from __future__ import annotations

import functools
import heapq
import io
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.stream_reader import CRCValidationError
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
    Statistics,
)
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

#: The 8-byte MCAP magic (start and end of a file).
MCAP_MAGIC = b'\x89MCAP0\r\n'
_RECORD_HEAD = struct.Struct('<BQ')            # opcode, length
_FOOTER_RECORD_SIZE = 9 + 20                   # head + summary_start, summary_offset_start, crc
_MESSAGE_HEAD = 22                             # channel_id 2, sequence 4, log_time 8, publish 8
_MESSAGE_FIELDS = struct.Struct('<HIQQ')
_KNOWN_OPCODES = {int(op) for op in Opcode}

# rosbag2 before version 9 (and some tools) wrote QoS enums as numbers (rmw's values).
_QOS_ENUMS = {
    'history': {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'},
    'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                    4: 'best_available'},
    'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                   4: 'best_available'},
    'liveliness': {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
                   5: 'best_available'},
}


class BagReadError(ValueError):
    """The input holds no readable bag (missing, not MCAP, unsupported); one-line reason."""


@dataclass(frozen=True)
class Damage:
    """One problem found while reading, and what it cost.

    Attributes
    ----------
    kind : str
        ``missing_metadata``, ``bad_metadata``, ``missing_file``, ``metadata_mismatch``,
        ``missing_footer``, ``truncated``, ``corrupt``, ``crc_mismatch``, ``unknown_channel``.
    file : str
        The file concerned (relative to the bag directory where it is in one).
    detail : str
        One line for a human.
    """

    kind: str
    file: str
    detail: str

    def as_dict(self) -> dict:
        """``{kind, file, detail}``."""
        return {'kind': self.kind, 'file': self.file, 'detail': self.detail}


@dataclass(frozen=True)
class Connection:
    """One topic of the bag (one MCAP channel, merged across files by name and type).

    Attributes
    ----------
    id : int
        Index in :attr:`BagReader.connections`.
    topic : str
        Topic name, e.g. ``/pose``.
    msgtype : str
        ``pkg/msg/Name``.
    definition : str
        ``ros2msg`` definition text with dependencies ('' if the bag has none).
    serialization_format : str
        ``cdr``.
    type_hash : str
        ``RIHS01_...`` or ''.
    offered_qos : tuple of dict
        The recorded publishers' offered profiles, rosbag2 version-9 layout
        (:func:`ripf_nav.io.bag.writer.qos_to_dict`): ``history``, ``depth``, ``reliability``,
        ``durability``, ``deadline``, ``lifespan``, ``liveliness``, ...
    """

    id: int
    topic: str
    msgtype: str
    definition: str = ''
    serialization_format: str = 'cdr'
    type_hash: str = ''
    offered_qos: tuple = field(default=())


@dataclass(frozen=True)
class BagMessage:
    """One recorded message.

    Attributes
    ----------
    connection : Connection
        Its topic.
    log_time : int
        Receipt time on the recorder's clock [ns].
    publish_time : int
        Send time as recorded [ns].
    sequence : int
        Per-channel sequence number as recorded.
    data : bytes
        The serialised (CDR) message.
    """

    connection: Connection
    log_time: int
    publish_time: int
    sequence: int
    data: bytes = field(repr=False)


# --- QoS and channel metadata --------------------------------------------------------------------
def normalise_qos(profile: dict) -> dict:
    """A QoS profile dict with policy names (not numbers) and int depth.

    Parameters
    ----------
    profile : dict
        As found in ``metadata.yaml`` or channel metadata (version 9 names or older numbers).

    Returns
    -------
    dict
        The same keys, enums as lower-case names.
    """
    out = dict(profile)
    for key, names in _QOS_ENUMS.items():
        value = out.get(key)
        if isinstance(value, int):
            out[key] = names.get(value, 'unknown')
        elif isinstance(value, str):
            out[key] = value.lower()
    if 'depth' in out:
        out['depth'] = int(out['depth'] or 0)
    return out


def parse_qos_profiles(value) -> tuple:
    """Offered QoS profiles from a YAML string (channel metadata, rosbag2 < 9) or a list.

    Returns
    -------
    tuple of dict
        :func:`normalise_qos` of each; empty for '' or an unparseable value.
    """
    if isinstance(value, str):
        if not value.strip():
            return ()
        try:
            value = load_yaml(value)
        except yaml.YAMLError:
            return ()
    if not isinstance(value, list):
        return ()
    return tuple(normalise_qos(p) for p in value if isinstance(p, dict))


def qos_summary(profiles: Iterable[dict]) -> str:
    """``reliable, transient_local, depth 1`` for each profile, joined by ``; ``."""
    return '; '.join(f"{p.get('reliability', '?')}, {p.get('durability', '?')}, "
                     f"depth {p.get('depth', '?')}" for p in profiles) or 'none recorded'


# --- streaming scan of one MCAP file -------------------------------------------------------------
class McapScan:
    """Every record of one MCAP file, read front to back, surviving damage.

    Iterate :meth:`records` once; afterwards :attr:`damage`, :attr:`header`, :attr:`schemas`,
    :attr:`channels`, :attr:`statistics`, :attr:`footer`, :attr:`data_end` describe the file.

    Parameters
    ----------
    path : str or Path
        The MCAP file.
    name : str, optional
        How damage names the file (default: the file name).

    Raises
    ------
    BagReadError
        From :meth:`records`: the file cannot be opened or does not start with the MCAP magic.
    """

    def __init__(self, path: str | Path, name: str | None = None):
        self.path = Path(path)
        self.name = name or self.path.name
        self.damage: list[Damage] = []
        self.header: Header | None = None
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.statistics: Statistics | None = None
        self.data_end = False
        self.footer: Footer | None = None
        self.size = 0
        self.unknown_channel_messages = 0

    def _damage(self, kind: str, detail: str) -> None:
        self.damage.append(Damage(kind, self.name, detail))

    def records(self) -> Iterator:
        """Header, Schema, Channel, Message, Metadata and Attachment records in file order.

        Messages are taken out of their chunks; summary-section duplicates of schemas and
        channels are not yielded again. Messages on undefined channels are counted in
        :attr:`unknown_channel_messages` and not yielded.
        """
        try:
            stream = open(self.path, 'rb')
        except OSError as err:
            raise BagReadError(f'{self.path}: cannot open: {err.strerror or err}') from None
        with stream:
            self.size = os.fstat(stream.fileno()).st_size
            magic = stream.read(len(MCAP_MAGIC))
            if magic != MCAP_MAGIC:
                what = 'empty file' if not magic else 'no MCAP magic at the start'
                raise BagReadError(f'{self.path}: not an MCAP file ({what})')
            offset = len(MCAP_MAGIC)
            while True:
                head = stream.read(_RECORD_HEAD.size)
                if not head:
                    if self.header is None:
                        raise BagReadError(f'{self.path}: not an MCAP file (nothing after the '
                                           'magic)')
                    if self.footer is None:
                        self._missing_footer(offset)
                    break
                if len(head) < _RECORD_HEAD.size:
                    self._damage('truncated', f'file ends inside a record header at byte '
                                              f'{offset} ({len(head)} of 9 bytes)')
                    break
                opcode, length = _RECORD_HEAD.unpack(head)
                if opcode == 0 or (opcode not in _KNOWN_OPCODES and opcode < 0x80
                                   and length > self.size):
                    self._damage('corrupt', f'invalid record (opcode 0x{opcode:02x}) at byte '
                                            f'{offset}; the rest of the file is unreadable')
                    break
                remaining = self.size - offset - _RECORD_HEAD.size
                if length > remaining:
                    what = _opcode_name(opcode)
                    self._damage('truncated', f'{what} record at byte {offset} needs {length} '
                                              f'bytes, {remaining} remain; cut short')
                    break
                body = stream.read(length)
                start, offset = offset, offset + _RECORD_HEAD.size + length
                try:
                    yield from self._handle(opcode, body, start)
                except _StopScan:
                    break
                if self.footer is not None:
                    tail = stream.read(len(MCAP_MAGIC) + 1)
                    if tail[:len(MCAP_MAGIC)] != MCAP_MAGIC:
                        self._damage('corrupt', 'the footer is not followed by the MCAP magic')
                    break
        if self.header is None:
            reason = self.damage[-1].detail if self.damage else 'no header record'
            raise BagReadError(f'{self.path}: not a readable MCAP file ({reason})')
        if self.unknown_channel_messages:
            self._damage('unknown_channel', f'{self.unknown_channel_messages} messages refer to '
                                            'channels never defined (lost with their chunk); '
                                            'skipped')

    def _missing_footer(self, offset: int) -> None:
        if self.data_end:
            detail = 'the summary ends without a footer'
        else:
            detail = (f'no summary or footer: the data section ends cleanly at byte {offset} '
                      '(writer killed or not closed); reindex to repair')
        self._damage('missing_footer', detail)

    def _handle(self, opcode: int, body: bytes, start: int) -> Iterator:
        try:
            record = _parse(opcode, body)
        except (McapError, struct.error, UnicodeDecodeError, ValueError) as err:
            self._damage('corrupt', f'{_opcode_name(opcode)} record at byte {start} does not '
                                    f'parse ({_reason(err)}); the rest of the file is skipped')
            raise _StopScan() from None
        if isinstance(record, Chunk):
            yield from self._chunk(record, start)
        else:
            yield from self._accept(record)

    def _chunk(self, chunk: Chunk, start: int) -> Iterator:
        try:
            data = _decompress(chunk)
        except (McapError, ValueError, RuntimeError) as err:
            self._damage('corrupt', f'chunk at byte {start} cannot be decompressed '
                                    f'({_reason(err)}); skipped')
            return
        if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
            self._damage('crc_mismatch', f'chunk at byte {start} fails its CRC; its '
                                         'messages are skipped')
            return
        records, offset = [], 0
        while offset < len(data):
            if len(data) - offset < _RECORD_HEAD.size:
                break
            opcode, length = _RECORD_HEAD.unpack_from(data, offset)
            body_start = offset + _RECORD_HEAD.size
            if body_start + length > len(data):
                self._damage('corrupt', f'chunk at byte {start}: a record overruns the chunk; '
                                        'the rest of that chunk is skipped')
                break
            try:
                records.append(_parse(opcode, data[body_start:body_start + length]))
            except (McapError, struct.error, UnicodeDecodeError, ValueError) as err:
                self._damage('corrupt', f'chunk at byte {start}: a record does not parse '
                                        f'({_reason(err)}); the rest of that chunk is skipped')
                break
            offset = body_start + length
        for record in records:
            yield from self._accept(record)

    def _accept(self, record) -> Iterator:
        if record is None:
            return
        if self.header is None and not isinstance(record, Header):
            raise BagReadError(f'{self.path}: not an MCAP file (no header record after the '
                               'magic)')
        if isinstance(record, Header):
            self.header = record
            yield record
        elif isinstance(record, Schema):
            if record.id not in self.schemas:
                self.schemas[record.id] = record
                yield record
        elif isinstance(record, Channel):
            if record.id not in self.channels:
                self.channels[record.id] = record
                yield record
        elif isinstance(record, Message):
            if record.channel_id in self.channels:
                yield record
            else:
                self.unknown_channel_messages += 1
        elif isinstance(record, (Metadata, Attachment)):
            yield record
        elif isinstance(record, Statistics):
            self.statistics = record
        elif isinstance(record, DataEnd):
            self.data_end = True
        elif isinstance(record, Footer):
            self.footer = record

    def messages(self) -> Iterator[Message]:
        """Only the Message records of :meth:`records`."""
        return (r for r in self.records() if isinstance(r, Message))


class _StopScan(Exception):
    pass


class _ExactStream(ReadDataStream):
    """mcap's ReadDataStream, but a short read raises (it returns fewer bytes otherwise)."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise EndOfFile()
        return data


def _parse(opcode: int, body: bytes):
    """One record from its body; None for opcodes that carry nothing we need."""
    cls = _RECORD_CLASSES.get(opcode)
    if cls is None:
        return None
    stream = _ExactStream(io.BytesIO(body))
    if cls is Message:
        if len(body) < _MESSAGE_HEAD:
            raise ValueError('message record shorter than its header')
        return Message.read(stream, len(body))
    return cls.read(stream)


_RECORD_CLASSES = {
    Opcode.HEADER: Header, Opcode.FOOTER: Footer, Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel, Opcode.MESSAGE: Message, Opcode.CHUNK: Chunk,
    Opcode.METADATA: Metadata, Opcode.ATTACHMENT: Attachment, Opcode.STATISTICS: Statistics,
    Opcode.DATA_END: DataEnd,
}


def _decompress(chunk: Chunk) -> bytes:
    """The chunk's records; a chunk that does not decompress raises McapError (zstandard and
    lz4 raise their own types)."""
    if chunk.compression == '':
        return chunk.data
    try:
        if chunk.compression == 'zstd':
            import zstandard
            return zstandard.decompress(chunk.data, chunk.uncompressed_size)
        if chunk.compression == 'lz4':
            import lz4.frame
            return lz4.frame.decompress(chunk.data)
    except ImportError:
        raise
    except Exception as error:    # zstandard.ZstdError, lz4's RuntimeError, ...
        raise McapError(f'{chunk.compression} chunk does not decompress: {error}') from None
    raise ValueError(f'unsupported chunk compression {chunk.compression!r}')


def _chunk_messages(stream, chunk_index, keep: dict) -> list:
    """The messages of one chunk on the channels in ``keep`` (channel id -> Connection), in
    log-time order (stable), each parsed with one ``struct`` call; a chunk whose CRC fails
    raises ``mcap.stream_reader.CRCValidationError`` as mcap's reader does."""
    stream.seek(chunk_index.chunk_start_offset)
    head = stream.read(_RECORD_HEAD.size)
    opcode, length = _RECORD_HEAD.unpack(head)
    if opcode != Opcode.CHUNK or length + _RECORD_HEAD.size != chunk_index.chunk_length:
        raise McapError(f'no chunk at byte {chunk_index.chunk_start_offset} as the index says')
    chunk = _parse(opcode, stream.read(length))
    data = _decompress(chunk)
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise CRCValidationError(chunk.uncompressed_crc, zlib.crc32(data), chunk)
    messages, offset, end = [], 0, len(data)
    unpack_head, unpack_message = _RECORD_HEAD.unpack_from, _MESSAGE_FIELDS.unpack_from
    message_opcode = int(Opcode.MESSAGE)
    while offset + _RECORD_HEAD.size <= end:
        opcode, length = unpack_head(data, offset)
        body = offset + _RECORD_HEAD.size
        offset = body + length
        if opcode != message_opcode:
            continue
        if offset > end or length < _MESSAGE_HEAD:
            raise McapError(f'chunk at byte {chunk_index.chunk_start_offset}: a message '
                            'record overruns the chunk')
        connection = keep.get(data[body] | data[body + 1] << 8)   # uint16 LE channel id
        if connection is not None:
            _, sequence, log_time, publish_time = unpack_message(data, body)
            messages.append(BagMessage(connection, log_time, publish_time, sequence,
                                       data[body + _MESSAGE_HEAD:offset]))
    messages.sort(key=_log_time)
    return messages


def _log_time(message) -> int:
    return message.log_time


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower()
    except ValueError:
        return f'opcode 0x{opcode:02x}'


def _reason(err: Exception) -> str:
    return (str(err).splitlines() or [type(err).__name__])[0] or type(err).__name__


def has_footer(path: str | Path) -> bool:
    """True when the file ends in a Footer record and the MCAP magic (cheap tail check)."""
    try:
        with open(path, 'rb') as stream:
            size = os.fstat(stream.fileno()).st_size
            tail_size = _FOOTER_RECORD_SIZE + len(MCAP_MAGIC)
            if size < len(MCAP_MAGIC) + tail_size:
                return False
            stream.seek(size - tail_size)
            tail = stream.read(tail_size)
    except OSError:
        return False
    opcode, length = _RECORD_HEAD.unpack_from(tail, 0)
    return (tail.endswith(MCAP_MAGIC) and opcode == Opcode.FOOTER
            and length == _FOOTER_RECORD_SIZE - _RECORD_HEAD.size)


# --- deserialisation -----------------------------------------------------------------------------
@functools.lru_cache(maxsize=1)
def jazzy_typestore():
    """rosbags' ROS 2 Jazzy type store, one per process: its compiled deserialisers are cached
    in the store, so sharing it saves ~0.1 s per bag opened.  Never registered into."""
    return get_typestore(Stores.ROS2_JAZZY)


def load_yaml(text: str):
    """``yaml.safe_load`` through libyaml when PyYAML has it (about 10x faster)."""
    return yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))


class Deserializer:
    """CDR -> rosbags message objects: Jazzy type store, else the bag's own definitions (in a
    store of this reader's, so bags cannot redefine each other's types)."""

    def __init__(self):
        self._store = jazzy_typestore()
        self._own = None

    def __call__(self, message: BagMessage):
        """The message as a rosbags dataclass instance.

        Raises
        ------
        KeyError
            Its type is neither in the store nor defined in the bag.
        """
        msgtype = message.connection.msgtype
        if msgtype in self._store.types:
            return self._store.deserialize_cdr(message.data, msgtype)
        if self._own is None:
            self._own = get_typestore(Stores.ROS2_JAZZY)
        if msgtype not in self._own.types:
            definition = message.connection.definition
            if not definition:
                raise KeyError(f'no definition for message type {msgtype!r}')
            types = get_types_from_msg(definition, msgtype)
            self._own.register({k: v for k, v in types.items()
                                if k not in self._own.fielddefs})
        return self._own.deserialize_cdr(message.data, msgtype)


# --- a bag ---------------------------------------------------------------------------------------
class BagReader:
    """A rosbag2 directory (or one bare ``.mcap`` file), read as far as it can be.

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
        self._deserializer = None
        self._connections: list[Connection] = []
        self._loaded = False
        self._by_channel: dict[tuple[int, int], Connection] = {}   # (file index, channel id)
        self._scanned: dict[int, list[BagMessage]] = {}            # damaged files, in memory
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
                self.metadata = info
            except (OSError, yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError) as err:
                self.damage.append(Damage('bad_metadata', 'metadata.yaml',
                                          f'metadata.yaml is unreadable ({_reason(err)}); '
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
        """The connections met so far (by :meth:`scan` or :attr:`connections`), reading nothing."""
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
        offered = parse_qos_profiles(channel.metadata.get('offered_qos_profiles', ''))
        if not offered:
            offered = self._metadata_qos(channel.topic)
        connection = Connection(
            id=len(self._connections), topic=channel.topic, msgtype=msgtype,
            definition=(schema.data.decode('utf-8', 'replace') if schema is not None else ''),
            serialization_format=channel.message_encoding,
            type_hash=channel.metadata.get('topic_type_hash', '') or self._metadata_hash(
                channel.topic),
            offered_qos=offered)
        self._connections.append(connection)
        self._by_channel[key] = connection
        return connection

    def _metadata_topic(self, topic: str) -> dict:
        for entry in (self.metadata or {}).get('topics_with_message_count') or []:
            meta = (entry or {}).get('topic_metadata') or {}
            if meta.get('name') == topic:
                return meta
        return {}

    def _metadata_qos(self, topic: str) -> tuple:
        return parse_qos_profiles(self._metadata_topic(topic).get('offered_qos_profiles', ''))

    def _metadata_hash(self, topic: str) -> str:
        return str(self._metadata_topic(topic).get('type_description_hash', '') or '')

    def _open_indexed(self, index: int, path: Path) -> bool:
        """Connections from the summary of an intact file; False if it has to be scanned."""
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
        """Stream file ``index`` front to back, whatever its state.

        Parameters
        ----------
        index : int
            Into :attr:`files`.

        Returns
        -------
        scan : McapScan
            Its :attr:`McapScan.damage` etc. are complete once the iterator is exhausted.
        records : iterator of (record, Connection or None)
            :meth:`McapScan.records` in file order; Channel and Message records come with the
            bag connection they belong to (registered in :attr:`connections` as they appear).

        Raises
        ------
        BagReadError
            When iterated: the file cannot be opened or is not MCAP.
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
        """Every readable message, in log-time order (files merged), optionally some topics.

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
        with open(path, 'rb') as stream:
            summary = make_reader(stream).get_summary()
            chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset) \
                if summary is not None else []
            ordered = all(a.message_end_time <= b.message_start_time
                          for a, b in zip(chunks, chunks[1:]))
            if not chunks or not ordered:
                yield from self._mcap_messages(index, stream, wanted)
                return
            keep = {channel.id: self._connection(index, channel,
                                                 summary.schemas.get(channel.schema_id))
                    for channel in summary.channels.values()
                    if wanted is None or channel.topic in wanted}
            for chunk_index in chunks:
                yield from _chunk_messages(stream, chunk_index, keep)

    def _mcap_messages(self, index: int, stream, wanted) -> Iterator[BagMessage]:
        """mcap's own indexed reader: files whose chunks overlap in time, or without chunks."""
        stream.seek(0)
        reader = make_reader(stream, validate_crcs=True)   # a bad chunk raises, not lies
        for schema, channel, record in reader.iter_messages(
                topics=None if wanted is None else sorted(wanted), log_time_order=True):
            connection = self._connection(index, channel, schema)
            yield BagMessage(connection, record.log_time, record.publish_time,
                             record.sequence, record.data)

    def deserialize(self, message: BagMessage):
        """``message`` as a rosbags object (Jazzy type store, else the bag's definition)."""
        if self._deserializer is None:
            self._deserializer = Deserializer()
        return self._deserializer(message)
