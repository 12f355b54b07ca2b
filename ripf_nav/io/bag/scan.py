"""
A damaged MCAP file read front to back: mcap's ``StreamReader`` with its damage named.

mcap's :class:`~mcap.stream_reader.StreamReader` parses every record; what it cannot do is say
where and why a file stops being readable (it raises ``EndOfFile`` for a clean cut and a torn
record alike, and a short read inside a record returns fewer bytes without raising).  This
module gives it a file object, :class:`_RecordBounds`, that knows the record boundaries from
each record's 9-byte head (opcode, length) and checks a record fits in the bytes left *before*
the stream reader parses it, so what a crash or a copy cut short leaves behind is recovered up
to the last whole record and the damage is named instead of raised:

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

Chunks come whole (``emit_chunks``) and are opened with mcap's ``get_chunk_data_stream``
(decompression and CRC), then their records are read by a second ``StreamReader`` over the same
kind of bounded stream, so one bad chunk costs its own messages only.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
import struct
from typing import Iterator

from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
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
from mcap.stream_reader import CRCValidationError, get_chunk_data_stream, StreamReader
from ripf_nav.io.bag.model import BagReadError, Damage

#: The 8-byte MCAP magic (start and end of a file).
MCAP_MAGIC = b'\x89MCAP0\r\n'
_RECORD_HEAD = struct.Struct('<BQ')            # opcode, length
_FOOTER_RECORD_SIZE = 9 + 20                   # head + summary_start, summary_offset_start, crc
_KNOWN_OPCODES = {int(op) for op in Opcode}
_PARSE_ERRORS = (McapError, struct.error, UnicodeDecodeError, ValueError)


class _Stop(Exception):
    """Raised by :class:`_RecordBounds` where reading must stop; ``kind`` '' = a clean end."""

    def __init__(self, kind: str, detail: str = ''):
        super().__init__(detail)
        self.kind = kind
        self.detail = detail


class _RecordBounds:
    """
    A read-only stream for ``StreamReader(skip_magic=True)`` that checks record bounds.

    A read at the start of a record peeks at its head: nothing left raises ``_Stop('')`` (a clean
    end), a record longer than the bytes left raises ``_Stop('truncated')``, a zero or unknown
    opcode with an impossible length ``_Stop('corrupt')``.  A read that would cross the end of the
    current record (a length field inside it that lies) raises ``EndOfFile``.
    """

    def __init__(self, raw, size: int, start: int):
        self._raw = raw
        self.size = size
        self.position = start
        self.record_start = start
        self.opcode = 0
        self._end = start                       # end of the current record

    def read(self, count: int) -> bytes:
        if count < 0:
            raise EndOfFile()
        if self.position == self._end:
            self._next_record()
        if self.position + count > self._end:
            raise EndOfFile()
        data = self._raw.read(count)
        self.position += len(data)
        if len(data) != count:
            raise EndOfFile()
        return data

    def _next_record(self) -> None:
        start = self.position
        left = self.size - start
        if left == 0:
            raise _Stop('')
        if left < _RECORD_HEAD.size:
            raise _Stop('truncated', f'the data ends inside a record header at byte {start} '
                                     f'({left} of 9 bytes)')
        head = self._raw.read(_RECORD_HEAD.size)
        self._raw.seek(start)
        opcode, length = _RECORD_HEAD.unpack(head)
        if opcode == 0 or (opcode not in _KNOWN_OPCODES and opcode < 0x80
                           and length > self.size):
            raise _Stop('corrupt', f'invalid record (opcode 0x{opcode:02x}) at byte {start}; '
                                   'the rest is unreadable')
        if length > left - _RECORD_HEAD.size:
            raise _Stop('truncated', f'{opcode_name(opcode)} record at byte {start} needs '
                                     f'{length} bytes, {left - _RECORD_HEAD.size} remain; '
                                     'cut short')
        self.record_start, self.opcode = start, opcode
        self._end = start + _RECORD_HEAD.size + length


class McapScan:
    """
    Every record of one MCAP file, read front to back, surviving damage.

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
        """
        Header, Schema, Channel, Message, Metadata and Attachment records in file order.

        Messages are taken out of their chunks; summary-section duplicates of schemas and
        channels are not yielded again. Messages on undefined channels are counted in
        :attr:`unknown_channel_messages` and not yielded.
        """
        try:
            raw = open(self.path, 'rb')
        except OSError as err:
            raise BagReadError(f'{self.path}: cannot open: {err.strerror or err}') from None
        with raw:
            self.size = os.fstat(raw.fileno()).st_size
            magic = raw.read(len(MCAP_MAGIC))
            if magic != MCAP_MAGIC:
                what = 'empty file' if not magic else 'no MCAP magic at the start'
                raise BagReadError(f'{self.path}: not an MCAP file ({what})')
            bounds = _RecordBounds(raw, self.size, len(MCAP_MAGIC))
            reader = StreamReader(bounds, skip_magic=True, emit_chunks=True,
                                  record_size_limit=None)
            yield from self._top_level(reader, bounds, raw)
        if self.header is None:
            reason = self.damage[-1].detail if self.damage else 'no header record'
            raise BagReadError(f'{self.path}: not a readable MCAP file ({reason})')
        if self.unknown_channel_messages:
            self._damage('unknown_channel', f'{self.unknown_channel_messages} messages refer to '
                                            'channels never defined (lost with their chunk); '
                                            'skipped')

    def _top_level(self, reader: StreamReader, bounds: _RecordBounds, raw) -> Iterator:
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except _Stop as stop:
                if stop.kind:
                    self._damage(stop.kind, stop.detail)
                elif self.header is None:
                    raise BagReadError(f'{self.path}: not an MCAP file (nothing after the '
                                       'magic)') from None
                else:
                    self._missing_footer(bounds.position)
                return
            except _PARSE_ERRORS as err:
                self._damage('corrupt', f'{opcode_name(bounds.opcode)} record at byte '
                                        f'{bounds.record_start} does not parse '
                                        f'({reason(err)}); the rest of the file is skipped')
                return
            if isinstance(record, Chunk):
                yield from self._chunk(record, bounds.record_start)
            else:
                yield from self._accept(record)
            if self.footer is not None:        # the stream reader would read the magic next
                if raw.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                    self._damage('corrupt', 'the footer is not followed by the MCAP magic')
                return

    def _missing_footer(self, offset: int) -> None:
        if self.data_end:
            detail = 'the summary ends without a footer'
        else:
            detail = (f'no summary or footer: the data section ends cleanly at byte {offset} '
                      '(writer killed or not closed); reindex to repair')
        self._damage('missing_footer', detail)

    def _chunk(self, chunk: Chunk, start: int) -> Iterator:
        try:
            stream, length = get_chunk_data_stream(chunk, validate_crc=True)
            data = stream.read(length)
        except CRCValidationError:
            self._damage('crc_mismatch', f'chunk at byte {start} fails its CRC; its '
                                         'messages are skipped')
            return
        except Exception as err:     # zstandard.ZstdError, lz4's RuntimeError, unsupported, ...
            self._damage('corrupt', f'chunk at byte {start} cannot be decompressed '
                                    f'({reason(err)}); skipped')
            return
        records = []
        bounds = _RecordBounds(io.BytesIO(data), len(data), 0)
        try:
            records.extend(StreamReader(bounds, skip_magic=True, record_size_limit=None).records)
        except _Stop as stop:
            if stop.kind:
                self._damage('corrupt', f'chunk at byte {start}: a record overruns the chunk; '
                                        'the rest of that chunk is skipped')
        except _PARSE_ERRORS as err:
            self._damage('corrupt', f'chunk at byte {start}: a record does not parse '
                                    f'({reason(err)}); the rest of that chunk is skipped')
        for record in records:
            yield from self._accept(record)

    def _accept(self, record) -> Iterator:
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


def opcode_name(opcode: int) -> str:
    """``chunk``, ``message``, ... or ``opcode 0x..`` for one mcap does not define."""
    try:
        return Opcode(opcode).name.lower()
    except ValueError:
        return f'opcode 0x{opcode:02x}'


def reason(err: Exception) -> str:
    """Return the first line of an exception's message (its type when it has none)."""
    return (str(err).splitlines() or [type(err).__name__])[0] or type(err).__name__


def has_footer(path: str | Path) -> bool:
    """Check whether the file ends in a Footer record and the MCAP magic (cheap tail check)."""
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
