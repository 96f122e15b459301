"""One walk over a session file's records (MCAP), for everything that reads session files:
`sessions.reader.read_session` (replay, verify), `sessions.info.session_info` (`replay
--info`) and the recovery of damaged files.

`walk(data) -> Walk` goes through the file record by record, from MCAP's magic to its footer
(or to where a cut file ends), without trusting any length it has not checked:

- every record is parsed on its own, so a damaged length inside it cannot spill over;
- a chunk's records are taken only when the chunk's CRC matches its bytes; a chunk that
  fails is skipped, what it held is listed (read without the CRC, as far as it parses) in a
  `Loss`, and the walk goes on with the next record;
- where the record framing itself breaks (an unknown opcode, a length that runs past the end
  of the file or into the middle of the next record), the walk finds the next intact record
  - the next chunk whose CRC matches, or the end of the data section a finished file's footer
  points to - and goes on from there; the bytes in between are one `Loss`;
- a file that simply ends (a killed run's `FILE.partial`) ends the walk with `end == "cut"`;
  nothing is lost there but the unfinished record.

So a damaged byte costs the chunk it is in - one step's records, or a stretch of the robot
log (sessions/recorder.py keeps both small) - and nothing after it. Nothing is executed or
unpickled: the records are data (mcap's record classes).
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass, field
from typing import Any

from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.data_stream import ReadDataStream
from mcap.records import (Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd, Footer,
                          Header, Message, MessageIndex, Metadata, MetadataIndex, Schema, Statistics,
                          SummaryOffset)
from mcap.stream_reader import breakup_chunk

MAGIC = b"\x89MCAP0\r\n"
_OPCODES = frozenset(int(op) for op in Opcode)
_FOOTER_BYTES = 1 + 8 + 20          # opcode, length, summary_start u64, summary_offset_start u64, crc u32
_DATA_END_BYTES = 1 + 8 + 4
_PARSE_ERRORS = (McapError, struct.error, ValueError, UnicodeDecodeError, KeyError, IndexError,
                 OverflowError, MemoryError, EOFError)


@dataclass
class Item:
    """One record and where it is: `offset` and `end` of the top-level record holding it (the
    chunk's for the records inside a chunk), `chunk` the chunk's number (None outside chunks),
    `summary` True for the records of the summary section (after the data end)."""

    record: Any
    offset: int
    end: int = 0
    chunk: int | None = None
    summary: bool = False


@dataclass
class Loss:
    """Bytes [offset, end) skipped as damaged: `problem` says why; `messages` are the
    (channel id, sequence, log time) of the messages that were in them, as far as they
    could be read without the CRC (empty when nothing could be)."""

    offset: int
    end: int
    problem: str
    messages: list[tuple[int, int, int]] = field(default_factory=list)


@dataclass
class Walk:
    """What `walk` found. `end`: "footer" (a finished file), "cut" (the file ends inside a
    record or between records without a footer: a killed run), "damaged" (a finished file
    whose last records could not be recovered). `cut_bytes`: bytes of the unfinished record
    a cut file ends with. `tail`: bytes after the footer (should be MAGIC)."""

    items: list[Item]
    losses: list[Loss]
    end: str
    cut_bytes: int = 0
    tail: bytes = b""
    chunks: int = 0
    chunks_without_crc: int = 0
    data_end_offset: int | None = None
    data_crc_expected: int | None = None     # the DataEnd's CRC (0: none was written)
    data_crc_actual: int | None = None       # of the bytes before the DataEnd
    summary_crc_ok: bool | None = None       # the footer's CRC of the summary section
    repairs: list[tuple[int, str]] = field(default_factory=list)   # damage that cost nothing

    def _by_id(self, kind) -> dict:
        """The first record of `kind` (Schema, Channel) of each id: the data section's, or the
        summary section's copy where a damaged chunk lost it."""
        out: dict = {}
        for it in self.items:
            if isinstance(it.record, kind):
                out.setdefault(it.record.id, it.record)
        return out

    @property
    def schemas(self) -> dict[int, Schema]:
        return self._by_id(Schema)

    @property
    def channels(self) -> dict[int, Channel]:
        return self._by_id(Channel)

    def messages(self) -> list[Item]:
        return [it for it in self.items if isinstance(it.record, Message)]


def _header(data: bytes, pos: int) -> tuple[int, int] | None:
    """(opcode, end) of the record at `pos` if its framing is plausible: a known opcode and a
    length that ends inside the file."""
    if pos + 9 > len(data):
        return None
    opcode = data[pos]
    if opcode not in _OPCODES:
        return None
    (length,) = struct.unpack_from("<Q", data, pos + 1)
    end = pos + 9 + length
    return (opcode, end) if end <= len(data) else None


_READERS = {
    Opcode.ATTACHMENT: Attachment.read, Opcode.ATTACHMENT_INDEX: AttachmentIndex.read,
    Opcode.CHANNEL: Channel.read, Opcode.CHUNK: Chunk.read, Opcode.CHUNK_INDEX: ChunkIndex.read,
    Opcode.DATA_END: DataEnd.read, Opcode.FOOTER: Footer.read, Opcode.HEADER: Header.read,
    Opcode.MESSAGE_INDEX: MessageIndex.read, Opcode.METADATA: Metadata.read,
    Opcode.METADATA_INDEX: MetadataIndex.read, Opcode.SCHEMA: Schema.read,
    Opcode.STATISTICS: Statistics.read, Opcode.SUMMARY_OFFSET: SummaryOffset.read,
}


def _read(data: bytes, pos: int, end: int):
    """(the record at data[pos:end] parsed alone - a chunk as a Chunk, not opened -, the
    bytes its fields took after the 9-byte opcode and length)."""
    opcode = data[pos]
    stream = ReadDataStream(io.BytesIO(data[pos + 9: end]))
    if opcode == Opcode.MESSAGE:
        record = Message.read(stream, end - pos - 9)
    else:
        record = _READERS[opcode](stream)
    if stream.count > end - pos - 9:
        raise EOFError("a record shorter than its fields")
    return record, stream.count


def _one(data: bytes, pos: int, end: int):
    return _read(data, pos, end)[0]


def _chunk_records(chunk: Chunk, *, check: bool) -> list:
    """The records inside a chunk; with `check`, only if its CRC matches (else ValueError)."""
    if check and chunk.uncompressed_crc != 0:
        if chunk.compression:  # a foreign writer's: mcap decompresses and checks the CRC
            return breakup_chunk(chunk, validate_crc=True)
        if zlib.crc32(chunk.data) != chunk.uncompressed_crc:
            raise ValueError("a chunk whose CRC does not match its bytes")
    return breakup_chunk(chunk, validate_crc=False)


def _messages_in(data: bytes, pos: int, end: int) -> list[tuple[int, int, int]]:
    """The messages a damaged stretch held, read without CRCs as far as the bytes allow."""
    out: list[tuple[int, int, int]] = []
    while pos < end:
        head = _header(data, pos)
        if head is None or head[1] > end:
            break
        opcode, rec_end = head
        try:
            record = _one(data, pos, rec_end)
            inner = _chunk_records(record, check=False) if isinstance(record, Chunk) else [record]
        except _PARSE_ERRORS:
            inner = []
        out += [(r.channel_id, r.sequence, r.log_time) for r in inner if isinstance(r, Message)]
        pos = rec_end
    return out


def _intact_chunk_at(data: bytes, pos: int) -> bool:
    head = _header(data, pos)
    if head is None or head[0] != Opcode.CHUNK:
        return False
    nxt = head[1]
    if nxt < len(data) and data[nxt] not in _OPCODES:
        return False
    try:
        chunk = _one(data, pos, nxt)
        if not isinstance(chunk, Chunk) or chunk.uncompressed_crc == 0:
            return False     # only a CRC says that these bytes really are a chunk
        _chunk_records(chunk, check=True)
    except _PARSE_ERRORS:
        return False
    return True


def _resync(data: bytes, start: int, data_end: int | None) -> int | None:
    """The next place after `start` where intact records begin: a chunk whose CRC matches,
    or the data end a finished file's footer points to. None when there is none."""
    limit = data_end if data_end is not None and data_end >= start else len(data)
    pos = start
    while True:
        pos = data.find(b"\x06", pos, limit)
        if pos < 0:
            break
        if _intact_chunk_at(data, pos):
            return pos
        pos += 1
    return data_end if data_end is not None and data_end >= start else None


def _finished_layout(data: bytes) -> tuple[int | None, Footer | None]:
    """For a file that ends with MCAP's footer and magic: (where its DataEnd record starts,
    the footer), read from the end as indexed readers do; (None, None) otherwise."""
    n = len(data)
    at = n - len(MAGIC) - _FOOTER_BYTES
    if n < 2 * len(MAGIC) + _FOOTER_BYTES or not data.endswith(MAGIC) or data[at] != Opcode.FOOTER:
        return None, None
    try:
        footer = _one(data, at, at + _FOOTER_BYTES)
    except _PARSE_ERRORS:
        return None, None
    start = footer.summary_start or at
    data_end = start - _DATA_END_BYTES
    if data_end < len(MAGIC) or start > at or data[data_end] != Opcode.DATA_END:
        return None, footer     # (a damaged footer may point anywhere, past the file's end too)
    return data_end, footer


def walk(data: bytes) -> Walk:
    """Walk a session file's bytes (which begin with MCAP's magic); see the module docstring."""
    n = len(data)
    items: list[Item] = []
    losses: list[Loss] = []
    data_end_at, _ = _finished_layout(data)
    result = Walk(items=items, losses=losses, end="cut")
    in_summary = False
    pos = len(MAGIC)

    def lose(at: int, problem: str, after: int) -> int | None:
        """Skip from `at`; the next place to go on from (None: nothing intact follows)."""
        nxt = _resync(data, after, data_end_at)
        stop = n if nxt is None else nxt
        if losses and losses[-1].end == at:           # one damage, one loss
            losses[-1].end = stop
            losses[-1].messages += _messages_in(data, at, stop)
        else:
            losses.append(Loss(at, stop, problem, _messages_in(data, at, stop)))
        return nxt

    while pos < n:
        head = _header(data, pos)
        if head is None:
            nxt = _resync(data, pos + 1, data_end_at)
            if nxt is None:
                if data_end_at is None:          # the file ends here: a killed run
                    result.cut_bytes = n - pos
                    result.end = "cut"
                else:
                    losses.append(Loss(pos, n, "the record framing breaks (a damaged record header)",
                                       _messages_in(data, pos, n)))
                    result.end = "damaged"
                break
            lose(pos, "the record framing breaks (a damaged record header)", pos + 1)
            pos = nxt
            continue
        opcode, end = head
        try:
            record, used = _read(data, pos, end)
            inner = [record]
            if isinstance(record, Chunk):
                result.chunks += 1
                result.chunks_without_crc += record.uncompressed_crc == 0
                inner = _chunk_records(record, check=True)
        except _PARSE_ERRORS as exc:
            problem = ("a chunk whose CRC does not match its bytes" if "crc" in str(exc).lower() else
                       f"a record that does not parse ({type(exc).__name__})")
            nxt = lose(pos, problem, pos + 1)
            if nxt is None:
                result.end = "cut" if data_end_at is None else "damaged"
                break
            pos = nxt
            continue
        fields_end = pos + 9 + used
        if end != fields_end and _header(data, end) is None and fields_end <= n \
                and (fields_end == n or _header(data, fields_end) is not None):
            # The length disagrees with the record's own fields and leads nowhere, while the
            # fields lead to the next record: a damaged length, nothing lost.
            result.repairs.append((pos, f"a damaged record length ({end - pos - 9} for a "
                                        f"{used}-byte record)"))
            end = fields_end
        chunk_no = result.chunks - 1 if isinstance(record, Chunk) else None
        for r in inner:
            items.append(Item(r, pos, end, chunk_no, in_summary))
        if isinstance(record, DataEnd):
            in_summary = True
            result.data_end_offset = pos
            result.data_crc_expected = record.data_section_crc
            result.data_crc_actual = zlib.crc32(data[:pos])
        if isinstance(record, Footer):
            result.end = "footer"
            result.tail = data[end:]
            start = record.summary_start or pos
            if record.summary_crc and start <= pos:
                result.summary_crc_ok = zlib.crc32(data[start: pos + 9 + 16]) == record.summary_crc
            elif start > pos:           # a footer pointing past itself is damaged: so is the index it names
                result.summary_crc_ok = False
            break
        pos = end
    else:
        result.end = "cut"
    return result
