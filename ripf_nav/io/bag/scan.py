"""
A damaged MCAP file read front to back: mcap's ``StreamReader`` with its damage named.

The file, and each chunk's records, go through ``StreamReader(record_size_limit=<bytes there>)``;
where it stops, the position after the last whole record against the size says why:

``missing_footer``
    the data ends at a record boundary without a footer (a recorder killed after a flush);
``truncated``
    the last record is cut short (file cut, disk full, a chunk being written at the kill);
``corrupt``
    a record that does not parse or claims more bytes than the file holds (reading stops), a
    chunk that does not decompress or whose records overrun it (that chunk's rest is skipped),
    or the trailing magic missing;
``crc_mismatch``
    a chunk whose CRC does not match its content; that chunk is skipped, reading goes on;
``unknown_channel``
    messages that refer to a channel never defined (its chunk was lost); they are skipped.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
import struct

from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import (Attachment, Channel, Chunk, DataEnd, Footer, Header, Message, Metadata,
                          Schema, Statistics)
from mcap.stream_reader import CRCValidationError, get_chunk_data_stream, StreamReader
from ripf_nav.io.bag.model import BagReadError, Damage

#: The 8-byte MCAP magic (start and end of a file).
MCAP_MAGIC = b'\x89MCAP0\r\n'
_HEAD = struct.Struct('<BQ')                   # a record's opcode and length
_OPCODES = {int(op) for op in Opcode}


def _records(stream, size: int, ending: list, emit_chunks: bool = False):
    """Yield ``(offset, record)`` of each whole record, then append (kind, offset) to ending."""
    end, record = stream.tell(), None
    try:
        for record in StreamReader(stream, skip_magic=True, emit_chunks=emit_chunks,
                                   record_size_limit=size).records:
            start, end = end, stream.tell()
            yield start, record
    except (EndOfFile, struct.error):          # a short read: the bytes ran out
        clean = end == size and not isinstance(record, Footer)     # the magic follows a footer
        ending.append(('' if clean else 'truncated', end, ''))
    except (McapError, UnicodeDecodeError, ValueError) as err:
        ending.append(('corrupt', end, reason(err)))
    else:
        ending.append(('', end, ''))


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

    def records(self):
        """
        Yield Header, Schema, Channel, Message, Metadata and Attachment records in file order.

        Messages come out of their chunks; schemas and channels once each; messages on
        undefined channels are counted in :attr:`unknown_channel_messages`, not yielded.

        Raises
        ------
        BagReadError
            The file cannot be opened, or holds no MCAP magic and header.

        """
        try:
            raw = open(self.path, 'rb')
        except OSError as err:
            raise BagReadError(f'{self.path}: cannot open: {err.strerror or err}') from None
        ending = []
        with raw:
            self.size = os.fstat(raw.fileno()).st_size
            if raw.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                raise BagReadError(f'{self.path}: not an MCAP file (no MCAP magic at the start)')
            for start, record in _records(raw, self.size, ending, emit_chunks=True):
                yield from (self._chunk(record, start) if isinstance(record, Chunk)
                            else self._accept(record))
            kind, offset, detail = ending[0]
            raw.seek(offset)
            head = raw.read(_HEAD.size)
        opcode, length = _HEAD.unpack(head) if len(head) == _HEAD.size else (0, None)
        what = (f'{Opcode(opcode).name.lower()} record' if opcode in _OPCODES
                else f'record (opcode 0x{opcode:02x})') + f' at byte {offset}'
        if self.footer is not None and kind:     # StreamReader reads the magic after it
            self._damage('corrupt', 'the footer is not followed by the MCAP magic')
        elif kind == 'truncated':
            self._damage(kind, f'{what} needs {length} bytes, {self.size - offset - 9} remain; '
                               'cut short' if length is not None else
                         f'the data ends inside a record header at byte {offset}')
        elif kind == 'corrupt':
            self._damage(kind, f'{what} does not parse ({detail}); the rest of the file is '
                               'skipped')
        elif self.footer is None and self.header is not None:
            self._damage('missing_footer', 'the summary ends without a footer' if self.data_end
                         else f'no summary or footer: the data section ends cleanly at byte '
                         f'{offset} (writer killed or not closed); reindex to repair')
        if self.header is None:
            raise BagReadError(f'{self.path}: not a readable MCAP file (no header record)')
        if self.unknown_channel_messages:
            self._damage('unknown_channel', f'{self.unknown_channel_messages} messages refer to '
                                            'channels never defined (lost with their chunk); '
                                            'skipped')

    def _chunk(self, chunk: Chunk, start: int):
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
        ending = []
        for _, record in _records(io.BytesIO(data), len(data), ending):
            yield from self._accept(record)
        if ending[0][0]:
            self._damage('corrupt', f'chunk at byte {start}: a record overruns the chunk; '
                                    'the rest of that chunk is skipped')

    def _accept(self, record):
        if self.header is None and not isinstance(record, Header):
            raise BagReadError(f'{self.path}: not an MCAP file (no header record after the '
                               'magic)')
        if isinstance(record, (Schema, Channel)):
            known = self.schemas if isinstance(record, Schema) else self.channels
            if record.id not in known:
                known[record.id] = record
                yield record
        elif isinstance(record, Message):
            if record.channel_id in self.channels:
                yield record
            else:
                self.unknown_channel_messages += 1
        elif isinstance(record, (Header, Metadata, Attachment)):
            self.header = record if isinstance(record, Header) else self.header
            yield record
        elif isinstance(record, Statistics):
            self.statistics = record
        elif isinstance(record, DataEnd):
            self.data_end = True
        elif isinstance(record, Footer):
            self.footer = record


def reason(err: Exception) -> str:
    """Return the first line of an exception's message (its type when it has none)."""
    return (str(err).splitlines() or [type(err).__name__])[0] or type(err).__name__


def has_footer(path: str | Path) -> bool:
    """Check whether the file ends in a Footer record and the MCAP magic (cheap tail check)."""
    try:
        with open(path, 'rb') as stream:
            stream.seek(-(_HEAD.size + 20 + len(MCAP_MAGIC)), os.SEEK_END)
            tail = stream.read()
    except OSError:                           # missing, or shorter than a footer
        return False
    return tail[-8:] == MCAP_MAGIC and _HEAD.unpack_from(tail) == (Opcode.FOOTER, 20)
