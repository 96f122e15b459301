"""`read_session(path) -> Session`: a session file's data, every record up to the first bad one.

Reading takes data only: JSON messages checked against the session's schemas, PNG bytes
decoded from base64 and checked (signature and chunk CRCs). Nothing in a file is executed
or unpickled.

What happens with a bad file:
- not a regular file, not MCAP, or MCAP without a dishbot `/meta` (a foreign file), or a
  damaged `/meta`: `SessionError` (nothing can be replayed without the metadata);
- a file that ends in the middle (the run was killed; `FILE.partial`): the steps
  completed before the cut are returned, with a warning in `Session.warnings`;
- a damaged file (a record that does not parse, a message that is not JSON or breaks its
  schema, an image whose PNG checksums fail, the MCAP framing broken, the data CRC of a
  finished file wrong): every step before the first damaged record is returned, and
  `Session.damage` (also the first warning) says where the damage is and what was lost.
"""

from __future__ import annotations

import base64
import binascii
import io
import json
import os
import struct
import zlib
from dataclasses import dataclass, field
from typing import Any

from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import Channel, DataEnd, Footer, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader

from planning.errors import DishbotError, InputError
from planning.safeio import read_bytes
from sessions.errors import SessionError
from sessions.records import StepRecord
from sessions.safefile import partial_path
from sessions.schemas import FOXGLOVE_TOPICS, SESSION_FORMAT, SESSION_VERSION, TOPICS, check

MAGIC = b"\x89MCAP0\r\n"
MAX_SESSION_BYTES = 4 * 1024 ** 3  # read whole into memory; a 10-step Drake session is ~5 MB
_OPCODES = {int(op) for op in Opcode}
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass
class Session:
    """What a session file holds.

    `steps` are the complete steps in order (index 0, 1, ...). `summary` is None when the
    run did not close cleanly. `complete` is True when the file ends with MCAP's footer and
    nothing in it is damaged. `damage` says where a damaged file breaks and what was lost
    (None for an intact file, also for one that is merely cut). `steps[i].frame_png` is the
    annotated camera image after step i + 1; the one the first decision was made on is
    `initial_frame_png` (None in the simulated environment).
    """

    path: str
    meta: dict
    steps: list[StepRecord]
    summary: dict | None
    warnings: list[str] = field(default_factory=list)
    complete: bool = True
    initial_frame_png: bytes | None = None   # the annotated camera image before step 1
    damage: str | None = None

    @property
    def total_reward(self) -> float:
        return self.steps[-1].total_reward if self.steps else 0.0


@dataclass
class _Frame:
    """One record's place in the file (MCAP framing: opcode, u64 length, body)."""

    offset: int
    opcode: int
    end: int

    @property
    def body(self) -> int:
        return self.offset + 9


class _Damage(Exception):
    """The first damaged record: its offset and what is wrong."""

    def __init__(self, offset: int, problem: str):
        super().__init__(problem)
        self.offset = offset
        self.problem = problem


def _frames(data: bytes) -> tuple[list[_Frame], int, str]:
    """The records from the magic on, without interpreting bodies: (frames, where the walk
    stopped, why: 'footer', 'cut' (a record runs past the end), 'opcode' (an unknown one),
    'end' (the data ran out between records))."""
    n = len(data)
    pos = len(MAGIC)
    frames: list[_Frame] = []
    while pos + 9 <= n:
        opcode = data[pos]
        if opcode not in _OPCODES:
            return frames, pos, "opcode"
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        end = pos + 9 + length
        if end > n:
            return frames, pos, "cut"
        frames.append(_Frame(pos, opcode, end))
        pos = end
        if opcode == Opcode.FOOTER:
            return frames, pos, "footer"
    return frames, pos, "end" if pos == n else "cut"


def _parse(data: bytes, frame: _Frame) -> list:
    """One record parsed on its own (a damaged length inside it cannot spill over); a chunk
    gives the records inside it (checked against the chunk's CRC)."""
    reader = StreamReader(io.BytesIO(data[frame.offset: frame.end]), skip_magic=True,
                          validate_crcs=True)
    out = []
    records = reader.records
    try:
        while True:
            out.append(next(records))
    except EndOfFile:
        if not out:
            raise _Damage(frame.offset, "a record shorter than its contents") from None
    except StopIteration:
        pass
    except CRCValidationError:
        raise _Damage(frame.offset, "a record whose CRC does not match its bytes") from None
    except (McapError, struct.error, ValueError, UnicodeDecodeError, KeyError, IndexError,
            OverflowError, MemoryError) as exc:
        raise _Damage(frame.offset, f"a record that does not parse ({type(exc).__name__})") from None
    return out


@dataclass
class _ChunkHeader:
    crc: int


def _chunk_header(data: bytes, frame: _Frame) -> _ChunkHeader:
    """A chunk's CRC field (start time u64, end time u64, uncompressed size u64, CRC u32)."""
    (crc,) = struct.unpack_from("<I", data, frame.body + 24)
    return _ChunkHeader(crc)


def _drain(records) -> list:
    out = []
    try:
        for r in records:
            out.append(r)
    except EndOfFile:
        pass
    return out


def _png_ok(png: bytes) -> bool:
    """PNG signature and every chunk's CRC (a flipped byte in an image is found here)."""
    if not png.startswith(_PNG_SIGNATURE):
        return False
    pos, n = len(_PNG_SIGNATURE), len(png)
    while pos + 12 <= n:
        (length,) = struct.unpack_from(">I", png, pos)
        tag_end = pos + 8 + length
        if tag_end + 4 > n:
            return False
        (crc,) = struct.unpack_from(">I", png, tag_end)
        if zlib.crc32(png[pos + 4: tag_end]) != crc:
            return False
        if png[pos + 4: pos + 8] == b"IEND":
            return True
        pos = tag_end + 4
    return False


def _decode(channel: Channel, msg: Message) -> Any:
    try:
        return json.loads(msg.data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"a {channel.topic} message (sequence {msg.sequence}) that is not "
                         f"JSON ({exc})") from None


def _read_data(path: str) -> bytes:
    try:
        return read_bytes(path, path, limit=MAX_SESSION_BYTES)
    except InputError as exc:
        problem = exc.problem
        if problem == "no such file" and partial_path(path).exists():
            problem += (f"; {partial_path(path)} is the unfinished recording of a run that did "
                        "not end (replay that)")
        raise SessionError(path, None, problem) from None


def _lost(data: bytes, frames: list[_Frame], first_bad: int, step_channels: set[int],
          summary_channels: set[int], walk_end: int, reason: str, recovered: int) -> str:
    """What a damaged file lost from record `first_bad` on, as far as the framing shows."""
    after = frames[first_bad:]
    n_steps = 0
    summary = False
    for f in after:
        ids = []
        if f.opcode == Opcode.MESSAGE and f.end - f.body >= 2:
            ids = [struct.unpack_from("<H", data, f.body)[0]]
        elif f.opcode == Opcode.CHUNK:  # look inside, CRC or not: only to count what is lost
            try:
                reader = StreamReader(io.BytesIO(data[f.offset: f.end]), skip_magic=True,
                                      validate_crcs=False)
                records = reader.records
                ids = [r.channel_id for r in _drain(records) if isinstance(r, Message)]
            except Exception:  # noqa: BLE001 - a damaged chunk: nothing to count
                ids = []
        n_steps += sum(i in step_channels for i in ids)
        summary = summary or any(i in summary_channels for i in ids)
    if reason in ("opcode", "cut") and walk_end < len(data):
        tail = len(data) - (after[0].offset if after else walk_end)
        return (f"step {recovered + 1} and everything after it (the last {tail} bytes of "
                "the file)")
    if n_steps == 0:
        return "the summary" if summary else f"the records after step {recovered}"
    what = f"step {recovered + 1}" if n_steps == 1 else f"steps {recovered + 1}-{recovered + n_steps}"
    return what + (" and the summary" if summary else "")


def _take(record, i: int, schemas: dict, channels: dict, messages: list, warnings: list) -> bool:
    """File one parsed record; True at the footer."""
    if isinstance(record, Schema):
        schemas[record.id] = record
    elif isinstance(record, Channel):
        channels[record.id] = record
    elif isinstance(record, Message):
        messages.append((i, channels[record.channel_id], record))
    elif isinstance(record, DataEnd) and record.data_section_crc == 0:
        warnings.append("the file has no data CRC; damage cannot be detected")
    return isinstance(record, Footer)


def read_session(path: str | os.PathLike) -> Session:
    """Read a session file; see the module docstring for how bad files are treated."""
    path = str(path)
    data = _read_data(path)
    if len(data) < len(MAGIC) or data[: len(MAGIC)] != MAGIC:
        raise SessionError(path, None, "not an MCAP file (a dishbot session file is MCAP)")

    frames, walk_end, reason = _frames(data)
    finished = data.endswith(MAGIC) and len(data) >= 2 * len(MAGIC)
    has_footer = reason == "footer"
    warnings: list[str] = []
    damage: _Damage | None = None
    cut_note = None
    if has_footer:
        tail = data[walk_end:]
        if tail != MAGIC:
            if len(tail) < len(MAGIC) and MAGIC.startswith(tail):
                warnings.append("the file is cut inside its closing magic bytes (it was "
                                "interrupted while being closed); its steps are all there")
            else:
                warnings.append(f"{len(tail)} unexpected bytes after the footer ignored")
    elif reason == "opcode" or (finished and reason in ("cut", "end")):
        # An unknown record type, or a closed file whose records do not lead to its footer:
        # the framing is damaged here.
        damage = _Damage(walk_end, "the record framing breaks (a damaged record header)")
    else:
        dropped = len(data) - walk_end
        cut_note = ("the file ends without MCAP's footer (the run did not end cleanly"
                    + (f"; {dropped} bytes of an unfinished record dropped)" if dropped else ")"))

    # Parse the records one by one up to the first that does not parse.
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[tuple[int, Channel, Message]] = []   # (frame index, channel, message)
    crc_problem = None
    chunk_records: list[Any] = []
    parsed = len(frames)
    for i, frame in enumerate(frames):
        try:
            records = _parse(data, frame)
            for record in records:
                if isinstance(record, Channel):
                    channels.setdefault(record.id, record)
                elif isinstance(record, Message) and record.channel_id not in channels:
                    raise _Damage(frame.offset, f"a message on unknown channel {record.channel_id}")
        except _Damage as exc:
            if damage is None or exc.offset < damage.offset:
                damage = exc
            parsed = i
            break
        footer = False
        if frame.opcode == Opcode.CHUNK:
            chunk_records.append(_chunk_header(data, frame))
        for record in records:
            footer = _take(record, i, schemas, channels, messages, warnings) or footer
            if isinstance(record, DataEnd) and record.data_section_crc != 0 \
                    and zlib.crc32(data[: frame.offset]) != record.data_section_crc:
                crc_problem = frame.offset
        if footer:
            footer_record = next(r for r in records if isinstance(r, Footer))
            start = footer_record.summary_start or frame.offset
            if footer_record.summary_crc and start <= frame.offset and zlib.crc32(
                    data[start: frame.offset + 9 + 16]) != footer_record.summary_crc:
                warnings.append("the file's summary section (MCAP's index after the data) is "
                                "damaged; the steps themselves are intact")
            break

    # Foreign or wrong-version files, and the metadata (nothing is usable without it).
    meta_msgs = [(c, m) for _, c, m in messages if c.topic == "/meta"]
    if not meta_msgs:
        if damage is not None:
            raise SessionError(path, None, f"corrupt file: {damage.problem} at byte "
                                           f"{damage.offset}, before its /meta record")
        raise SessionError(path, None, "not a dishbot session (an MCAP file without /meta)")
    for channel in channels.values():
        if channel.topic in TOPICS and channel.message_encoding != "json":
            raise SessionError(path, channel.topic,
                               f"message encoding {channel.message_encoding!r}, expected 'json'")
        if channel.topic in FOXGLOVE_TOPICS:  # the robot log: not needed for replay, only named
            schema = schemas.get(channel.schema_id)
            expected = FOXGLOVE_TOPICS[channel.topic]
            if channel.message_encoding != "protobuf" or schema is None or schema.name != expected:
                warnings.append(f"the robot log's {channel.topic} is not {expected} in protobuf "
                                "(Foxglove may not show it)")
    try:
        meta = _decode(*meta_msgs[0])
    except ValueError as exc:
        raise SessionError(path, "/meta", f"corrupt: {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != SESSION_FORMAT:
        raise SessionError(path, "/meta.format",
                           f"{meta.get('format') if isinstance(meta, dict) else meta!r} "
                           f"is not {SESSION_FORMAT!r} (not a dishbot session)")
    if meta.get("version") != SESSION_VERSION:
        raise SessionError(path, "/meta.version",
                           f"version {meta.get('version')!r} is not supported "
                           f"(this dishbot reads version {SESSION_VERSION})")
    problem = check(meta, TOPICS["/meta"])
    if problem:
        raise SessionError(path, "/meta", problem)

    # The messages, up to the first damaged one.
    frames_png: dict[int, bytes] = {}
    lifted_frames: dict[int, bytes] = {}
    raw_steps: list[tuple[int, dict]] = []   # (frame index, step JSON)
    summary: dict | None = None
    for i, channel, msg in messages:
        topic = channel.topic
        if topic == "/meta" or topic in FOXGLOVE_TOPICS:
            continue
        if topic not in TOPICS:
            note = f"ignored messages on foreign topic {topic!r}"
            if note not in warnings:
                warnings.append(note)
            continue
        where = f"{topic} (sequence {msg.sequence})"
        try:
            value = _decode(channel, msg)
            problem = check(value, TOPICS[topic])
            if problem:
                raise ValueError(f"a {where} message that breaks its schema ({problem})")
            if topic in ("/camera", "/camera/lifted"):
                try:
                    png = base64.b64decode(value["data"], validate=True)
                except (binascii.Error, ValueError):
                    raise ValueError(f"a {where} image that is not base64") from None
                if value["format"] != "png" or not _png_ok(png):
                    raise ValueError(f"a {where} image that is not an intact PNG")
                (frames_png if topic == "/camera" else lifted_frames)[msg.sequence] = png
            elif topic == "/step":
                if value["index"] != len(raw_steps):
                    raise ValueError(f"/step {value['index']} where step {len(raw_steps)} "
                                     "was expected")
                raw_steps.append((i, value))
            elif topic == "/summary":
                summary = value
        except ValueError as exc:
            if damage is None or frames[i].offset < damage.offset:
                damage = _Damage(frames[i].offset, str(exc))
            parsed = min(parsed, i)
            break

    steps: list[StepRecord] = []
    initial_frame = frames_png.pop(0, None)
    for i, raw in raw_steps:
        if i >= parsed:
            break
        n = raw["index"]
        png = frames_png.pop(n + 1, None)
        lifted = lifted_frames.pop(n + 1, None)
        problem = None
        if raw.get("has_frame") and png is None:
            problem = "its camera frame is missing"
        elif raw.get("has_lifted_frame") and lifted is None:
            problem = "its lifted camera frame is missing"
        else:
            try:
                steps.append(StepRecord.from_json(raw, frame_png=png, lifted_png=lifted))
                continue
            except (ValueError, KeyError, TypeError, DishbotError) as exc:
                problem = f"unreadable ({exc})"
        if damage is None or frames[i].offset < damage.offset:
            damage = _Damage(frames[i].offset, f"step {n + 1}: {problem}")
        parsed = min(parsed, i)
        break
    if damage is not None and summary is not None:
        # the summary (if read) came after the damage point only if it was parsed after it
        summary_frames = [i for i, c, _ in messages if c.topic == "/summary"]
        if summary_frames and summary_frames[0] >= parsed:
            summary = None
    for topic, left in (("/camera", frames_png), ("/camera/lifted", lifted_frames)):
        for seq in sorted(left):
            if seq == len(steps) + 1 and (damage is not None or not has_footer):
                warnings.append(f"dropped the {topic} frame of unfinished step {seq}")
            elif damage is None:
                damage = _Damage(walk_end, f"a {topic} frame for step {seq} that has no /step")

    damage_text = None
    chunks_checked = all(r.crc != 0 for r in chunk_records) and chunk_records
    if damage is None and crc_problem is not None and chunks_checked:
        warnings.append("the data CRC does not match, but every step's own CRC does: the "
                        "damage is in MCAP's message indexes, the steps are intact")
    elif damage is None and crc_problem is not None:
        damage_text = (f"damaged: its data CRC does not match (the damage is somewhere its "
                       f"records do not show); all {len(steps)} steps are replayed but any "
                       "of them may be wrong")
    elif damage is not None:
        step_ids = {cid for cid, c in channels.items() if c.topic == "/step"}
        summary_ids = {cid for cid, c in channels.items() if c.topic == "/summary"}
        first_bad = next((k for k, f in enumerate(frames) if f.offset >= damage.offset), len(frames))
        lost = _lost(data, frames, first_bad, step_ids, summary_ids, walk_end, reason, len(steps))
        damage_text = (f"damaged at byte {damage.offset} ({damage.problem}): replaying the "
                       f"{len(steps)} complete steps before it; lost: {lost}")
    if damage_text:
        warnings.insert(0, damage_text)
    elif cut_note:
        warnings.insert(0, f"{cut_note}: replaying its {len(steps)} complete steps")
    if has_footer and summary is None and damage_text is None:
        warnings.append("the session was closed without a summary")
    return Session(path=path, meta=meta, steps=steps, summary=summary,
                   warnings=warnings, complete=has_footer and damage_text is None
                   and not any("closing magic" in w for w in warnings),
                   initial_frame_png=initial_frame, damage=damage_text)
