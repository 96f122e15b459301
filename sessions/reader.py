"""`read_session(path) -> Session`: a session file's data, its complete prefix if it was cut.

Reading takes data only: JSON messages checked against the session's schemas, PNG bytes
decoded from base64. Nothing in a file is executed or unpickled.

What happens with a bad file:
- not MCAP, or MCAP without a dishbot `/meta` (a foreign file): `SessionError`;
- a finished file (it ends with MCAP's footer and magic) whose records do not parse, whose
  data CRC does not match, or whose messages break their schema: `SessionError` naming the
  offset, step or field - a damaged file is refused, not half-trusted;
- a file that ends in the middle (the run was killed): the steps completed before the cut
  are returned, with a warning in `Session.warnings`.
"""

from __future__ import annotations

import base64
import binascii
import io
import json
import struct
from dataclasses import dataclass, field
from typing import Any

from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import Channel, DataEnd, Footer, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader

from planning.errors import DishbotError
from sessions.errors import SessionError
from sessions.records import StepRecord
from sessions.schemas import SESSION_FORMAT, SESSION_VERSION, TOPICS, check

MAGIC = b"\x89MCAP0\r\n"
_OPCODES = {int(op) for op in Opcode}
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass
class Session:
    """What a session file holds.

    `steps` are the complete steps in order (index 0, 1, ...). `summary` is None when the
    run did not close cleanly. `complete` is True when the file ends with MCAP's footer.
    `steps[i].frame_png` is the annotated camera image after step i + 1; the one the first
    decision was made on is `initial_frame_png` (None in the simulated environment).
    """

    path: str
    meta: dict
    steps: list[StepRecord]
    summary: dict | None
    warnings: list[str] = field(default_factory=list)
    complete: bool = True
    initial_frame_png: bytes | None = None   # the annotated camera image before step 1

    @property
    def total_reward(self) -> float:
        return self.steps[-1].total_reward if self.steps else 0.0


def _complete_prefix(path: str, data: bytes) -> tuple[int, bool]:
    """(end offset of the last whole record, whether the footer was reached).

    Walks MCAP's record framing (opcode byte, little-endian u64 length, body) from the
    magic on, without interpreting bodies.
    """
    n = len(data)
    pos = len(MAGIC)
    while pos + 9 <= n:
        opcode = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if opcode not in _OPCODES:
            raise SessionError(path, None, f"corrupt file: unknown record opcode 0x{opcode:02x} "
                                           f"at byte {pos}")
        end = pos + 9 + length
        if end > n:
            return pos, False
        pos = end
        if opcode == Opcode.FOOTER:
            return pos, True
    return pos, False


def _decode(path: str, channel: Channel, msg: Message) -> Any:
    try:
        return json.loads(msg.data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SessionError(path, channel.topic,
                           f"corrupt message (sequence {msg.sequence}): not JSON ({exc})") from None


def read_session(path: str) -> Session:
    """Read a session file; see the module docstring for how bad files are treated."""
    path = str(path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise SessionError(path, None, f"cannot read: {exc.strerror}") from None
    if len(data) < len(MAGIC) or data[: len(MAGIC)] != MAGIC:
        raise SessionError(path, None, "not an MCAP file (a dishbot session file is MCAP)")

    end, has_footer = _complete_prefix(path, data)
    warnings: list[str] = []
    finished = data.endswith(MAGIC) and len(data) >= 2 * len(MAGIC)
    cut_in_magic = False
    if has_footer:
        tail = data[end:]
        if tail != MAGIC:
            if len(tail) < len(MAGIC) and MAGIC.startswith(tail):
                cut_in_magic = True
                warnings.append("the file is cut inside its closing magic bytes (it was "
                                "interrupted while being closed); its steps are all there")
            else:
                raise SessionError(path, None, f"corrupt file: {len(tail)} unexpected bytes "
                                               "after the footer")
    if not has_footer and finished:
        # The file was closed (it ends with the magic) but its records do not lead to the
        # footer: a length field is damaged.
        raise SessionError(path, None, "corrupt file: its records do not reach the footer "
                                       f"(framing breaks at byte {end})")
    truncated_note = None
    if not has_footer and not finished:
        truncated_note = (f"the file ends without MCAP's footer (the run was interrupted; "
                          f"{len(data) - end} bytes of an unfinished record dropped)")

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[tuple[Channel, Message]] = []
    reader = StreamReader(io.BytesIO(data[: end] + (MAGIC if has_footer else b"")),
                          validate_crcs=True)
    try:
        for record in reader.records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    raise SessionError(path, None, f"corrupt file: a message on unknown "
                                                   f"channel {record.channel_id}")
                messages.append((channel, record))
            elif isinstance(record, DataEnd) and record.data_section_crc == 0:
                warnings.append("the file has no data CRC; damage cannot be detected")
            elif isinstance(record, Footer):
                break
    except EndOfFile:
        if has_footer:
            raise SessionError(path, None, "corrupt file: it ends inside a record") from None
    except CRCValidationError as exc:
        raise SessionError(path, None, f"corrupt file: CRC mismatch ({exc})") from None
    except (McapError, struct.error, ValueError, UnicodeDecodeError, KeyError) as exc:
        raise SessionError(path, None, f"corrupt file: {type(exc).__name__}: {exc}") from None

    # Foreign or wrong-version files.
    meta_msgs = [(c, m) for c, m in messages if c.topic == "/meta"]
    if not meta_msgs:
        raise SessionError(path, None, "not a dishbot session (an MCAP file without /meta)")
    for channel in channels.values():
        if channel.topic in TOPICS and channel.message_encoding != "json":
            raise SessionError(path, channel.topic,
                               f"message encoding {channel.message_encoding!r}, expected 'json'")
    meta = _decode(path, *meta_msgs[0])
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

    frames: dict[int, bytes] = {}
    lifted_frames: dict[int, bytes] = {}
    raw_steps: list[dict] = []
    summary: dict | None = None
    for channel, msg in messages:
        topic = channel.topic
        if topic == "/meta":
            continue
        if topic not in TOPICS:
            warnings.append(f"ignored messages on foreign topic {topic!r}")
            continue
        value = _decode(path, channel, msg)
        problem = check(value, TOPICS[topic])
        if problem:
            raise SessionError(path, f"{topic} (sequence {msg.sequence})", problem)
        if topic in ("/camera", "/camera/lifted"):
            try:
                png = base64.b64decode(value["data"], validate=True)
            except (binascii.Error, ValueError):
                raise SessionError(path, f"{topic} (sequence {msg.sequence})",
                                   "image data is not base64") from None
            if value["format"] != "png" or not png.startswith(_PNG_SIGNATURE):
                raise SessionError(path, f"{topic} (sequence {msg.sequence})",
                                   "image is not a PNG")
            (frames if topic == "/camera" else lifted_frames)[msg.sequence] = png
        elif topic == "/step":
            raw_steps.append(value)
        elif topic == "/summary":
            summary = value

    steps: list[StepRecord] = []
    initial_frame = frames.pop(0, None)
    for i, raw in enumerate(raw_steps):
        if raw["index"] != i:
            raise SessionError(path, f"/step {i + 1}.index",
                               f"{raw['index']} out of order (expected {i})")
        png = frames.pop(i + 1, None)
        lifted = lifted_frames.pop(i + 1, None)
        if raw.get("has_frame") and png is None:
            raise SessionError(path, f"/step {i + 1}", "its camera frame is missing")
        if raw.get("has_lifted_frame") and lifted is None:
            raise SessionError(path, f"/step {i + 1}", "its lifted camera frame is missing")
        try:
            steps.append(StepRecord.from_json(raw, frame_png=png, lifted_png=lifted))
        except (ValueError, KeyError, TypeError, DishbotError) as exc:
            raise SessionError(path, f"/step {i + 1}", f"unreadable: {exc}") from None
    for topic, left in (("/camera", frames), ("/camera/lifted", lifted_frames)):
        for seq in left:
            if seq == len(steps) + 1 and not has_footer:
                warnings.append(f"dropped the {topic} frame of unfinished step {seq}")
            else:
                raise SessionError(path, topic, f"frame for step {seq} has no /step")
    if truncated_note:
        warnings.insert(0, f"{truncated_note}: replaying its {len(steps)} complete steps")
    if has_footer and summary is None:
        warnings.append("the session was closed without a summary")
    return Session(path=path, meta=meta, steps=steps, summary=summary,
                   warnings=warnings, complete=has_footer and not cut_in_magic,
                   initial_frame_png=initial_frame)
