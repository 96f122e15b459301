"""`read_session(path) -> Session`: a session file's data, all of it that is intact.

Reading takes data only: JSON messages checked against the session's schemas, PNG bytes
decoded from base64 and checked (signature and chunk CRCs). Nothing in a file is executed
or unpickled. The records come from the one walk over a session file's MCAP records,
`sessions.mcap_walk.walk`, which also finds and skips damaged ones.

What happens with a bad file:
- not a regular file, not MCAP, or MCAP without a dishbot `/meta` (a foreign file), or a
  damaged `/meta`: `SessionError` (nothing can be replayed without the metadata);
- a file that ends in the middle (the run was killed; `FILE.partial`): the steps
  completed before the cut are returned, with a warning in `Session.warnings`;
- a damaged file (a chunk whose CRC fails, a record that does not parse, the MCAP framing
  broken, a message that is not JSON or breaks its schema, an image whose PNG checksums
  fail): what the damage touched is skipped and everything else is returned - the steps
  after a damaged step too (`Session.lost_steps` names the missing ones) - and
  `Session.damage` (also the first warning) says where the damage is and what was lost.
"""

from __future__ import annotations

import base64
import binascii
import json
import os
import struct
import zlib
from dataclasses import dataclass, field
from typing import Any

from mcap.records import Channel, Message

from planning.errors import DishbotError, InputError
from planning.safeio import read_bytes
from sessions.errors import SessionError
from sessions.mcap_walk import MAGIC, Walk, walk
from sessions.records import StepRecord
from sessions.safefile import partial_path
from sessions.schemas import FOXGLOVE_TOPICS, SESSION_FORMAT, SESSION_VERSION, TOPICS, check

MAX_SESSION_BYTES = 4 * 1024 ** 3  # read whole into memory; a 10-step Drake session is ~5 MB
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
ROBOT_LOG_TOPICS = ("/tf", "/joint_states")


@dataclass
class Session:
    """What a session file holds.

    `steps` are the intact steps in order of their index (0, 1, ...; a damaged file may skip
    some: `lost_steps` are the indices of the steps that were recorded and lost). `summary`
    is None when the run did not close cleanly (or its record was lost). `complete` is True
    when the file ends with MCAP's footer and nothing in it is damaged. `damage` says where a
    damaged file is damaged and what was lost (None for an intact file, also for one that is
    merely cut). `steps[i].frame_png` is the annotated camera image after step
    `steps[i].index + 1`; the one the first decision was made on is `initial_frame_png` (None
    in the simulated environment).
    """

    path: str
    meta: dict
    steps: list[StepRecord]
    summary: dict | None
    warnings: list[str] = field(default_factory=list)
    complete: bool = True
    initial_frame_png: bytes | None = None   # the annotated camera image before step 1
    damage: str | None = None
    lost_steps: list[int] = field(default_factory=list)

    @property
    def total_reward(self) -> float:
        return self.steps[-1].total_reward if self.steps else 0.0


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


def _people_fields(meta: dict) -> str | None:
    """The /meta fields replay shows people (beyond the schema's types): `names` maps robot
    ids to the simulator's names, both text."""
    names = meta.get("names")
    if names is not None:
        if not isinstance(names, dict):
            return f"names: expected an object, got {type(names).__name__}"
        for key, value in names.items():
            if not isinstance(value, str):
                return f"names.{key}: expected the simulator's name (text), got {value!r:.40}"
    return None


def _read_data(path: str) -> bytes:
    try:
        return read_bytes(path, path, limit=MAX_SESSION_BYTES)
    except InputError as exc:
        problem = exc.problem
        if problem == "no such file" and partial_path(path).exists():
            problem += (f"; {partial_path(path)} is the unfinished recording of a run that did "
                        "not end (replay that)")
        raise SessionError(path, None, problem) from None



def step_numbers(indices: list[int]) -> str:
    """Step indices (0-based) as people count them: `2`, `2-4`, `2, 5-6`."""
    runs: list[list[int]] = []
    for i in sorted(indices):
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    return ", ".join(f"{a + 1}" if a == b else f"{a + 1}-{b + 1}" for a, b in runs)


def _steps_word(indices: list[int]) -> str:
    return ("step " if len(indices) == 1 else "steps ") + step_numbers(indices)


def read_session(path: str | os.PathLike) -> Session:
    """Read a session file; see the module docstring for how bad files are treated."""
    return read_session_walk(path)[0]


def read_session_walk(path: str | os.PathLike) -> tuple[Session, Walk, int]:
    """(the session, the walk over its records, the file's size): for `--info`, which
    describes the records too, from the same single walk."""
    path = str(path)
    data = _read_data(path)
    if len(data) < len(MAGIC) or data[: len(MAGIC)] != MAGIC:
        raise SessionError(path, None, "not an MCAP file (a dishbot session file is MCAP)")
    w = walk(data)
    return _session(path, data, w), w, len(data)


def _session(path: str, data: bytes, w: Walk) -> Session:
    warnings: list[str] = []
    data_end = w.data_end_offset
    in_data = [loss for loss in w.losses if data_end is None or loss.offset < data_end]
    hurts: list[tuple[int, str]] = [(loss.offset, loss.problem) for loss in in_data]
    if any(data_end is not None and loss.offset >= data_end for loss in w.losses) \
            or w.summary_crc_ok is False:
        warnings.append("the file's summary section (MCAP's index after the data) is damaged; "
                        "the steps themselves are intact")
    cut_note = None
    if w.end == "footer":
        if w.tail != MAGIC:
            if len(w.tail) < len(MAGIC) and MAGIC.startswith(w.tail):
                warnings.append("the file is cut inside its closing magic bytes (it was "
                                "interrupted while being closed); its steps are all there")
            else:
                warnings.append(f"{len(w.tail)} unexpected bytes after the footer ignored")
    elif w.end == "cut":
        cut_note = ("the file ends without MCAP's footer (the run did not end cleanly"
                    + (f"; {w.cut_bytes} bytes of an unfinished record dropped)" if w.cut_bytes else ")"))
    if w.data_crc_expected == 0:
        warnings.append("the file has no data CRC; damage cannot be detected")

    channels = w.channels
    schemas = w.schemas
    messages: list[tuple[Any, Channel]] = []
    for it in w.messages():
        if it.summary:
            continue
        channel = channels.get(it.record.channel_id)
        if channel is None:
            hurts.append((it.offset, f"a message on unknown channel {it.record.channel_id}"))
        else:
            messages.append((it, channel))

    # Foreign or wrong-version files, and the metadata (nothing is usable without it).
    meta_msgs = [(it, c) for it, c in messages if c.topic == "/meta"]
    if not meta_msgs:
        if hurts:
            offset, problem = min(hurts)
            raise SessionError(path, None, f"corrupt file: {problem} at byte {offset}; its /meta "
                                           "record is lost (nothing replays without it)")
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
        meta = _decode(meta_msgs[0][1], meta_msgs[0][0].record)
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
    problem = check(meta, TOPICS["/meta"]) or _people_fields(meta)
    if problem:
        fld, _, what = problem.partition(": ")
        raise SessionError(path, f"/meta.{fld}", what)

    # Every message on its own: one that is damaged costs itself (and a step its frame).
    frames_png: dict[int, bytes] = {}
    lifted_frames: dict[int, bytes] = {}
    raw_steps: dict[int, tuple[int, dict]] = {}    # index -> (offset, step JSON)
    step_seen: set[int] = set()                    # /step sequences, intact or not
    robot: dict[int, int] = {}                     # /tf sequence -> log time
    summary: dict | None = None
    summary_lost = False
    for it, channel in messages:
        topic, msg = channel.topic, it.record
        if topic == "/tf":
            robot[msg.sequence] = msg.log_time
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
                if value["index"] in raw_steps:
                    raise ValueError(f"a second /step {value['index']}")
                raw_steps[value["index"]] = (it.offset, value)
                step_seen.add(value["index"])
                if msg.sequence != value["index"]:   # the record's header damaged, its step intact
                    warnings.append(f"the /step message of step {value['index'] + 1} has sequence "
                                    f"{msg.sequence} (read by its index)")
            elif topic == "/summary":
                summary = value
        except ValueError as exc:
            hurts.append((it.offset, str(exc)))
            summary_lost = summary_lost or topic == "/summary"
            if topic == "/step":             # a step recorded and not read (its sequence: its index)
                step_seen.add(msg.sequence)

    steps: list[StepRecord] = []
    missing_frames: list[int] = []
    initial_frame = frames_png.pop(0, None)
    for n in sorted(raw_steps):
        offset, raw = raw_steps[n]
        png = frames_png.pop(n + 1, None)
        lifted = lifted_frames.pop(n + 1, None)
        try:
            steps.append(StepRecord.from_json(raw, frame_png=png, lifted_png=lifted))
        except (ValueError, KeyError, TypeError, DishbotError) as exc:
            hurts.append((offset, f"step {n + 1}: unreadable ({exc})"))
            continue
        if (raw.get("has_frame") and png is None) or (raw.get("has_lifted_frame") and lifted is None):
            missing_frames.append(n)

    # What the damage cost: the steps recorded (their /step seen in a damaged record, or
    # missing before one that is intact, or counted by the summary) and not read.
    present = {r.index for r in steps}
    # A damaged chunk's sequence numbers are its bytes too (one flipped there said step 35 of
    # 7): the steps it held are counted by where it lies, after the steps before it in the
    # file (the recorder writes one chunk per step, in order).
    order = sorted([(off, 0, i) for i, (off, _) in raw_steps.items()]
                   + [(loss.offset, 1, k) for k, loss in enumerate(in_data)])
    last = -1
    for _off, is_loss, k in order:
        if not is_loss:
            last = max(last, k)
            continue
        for cid, seq, _t in in_data[k].messages:
            topic = channels[cid].topic if cid in channels else None
            if topic == "/step":
                last += 1
                step_seen.add(last)
            elif topic == "/summary":
                summary_lost = True
            elif topic == "/tf":
                robot.setdefault(seq, None)
    top = max(step_seen | present | ({summary["steps"] - 1} if summary else set()), default=-1)
    lost_steps = sorted(set(range(top + 1)) - present)
    if lost_steps and not hurts:
        later = min((raw_steps[i][0] for i in raw_steps if i > lost_steps[0]), default=len(data))
        hurts.append((later, f"{_steps_word(lost_steps)} missing (no record of them)"))
    for topic, left in (("/camera", frames_png), ("/camera/lifted", lifted_frames)):
        for seq in sorted(left):
            if seq - 1 in lost_steps:
                continue   # lost with its step
            if seq == top + 2 and (hurts or w.end != "footer"):
                warnings.append(f"dropped the {topic} frame of unfinished step {seq}")
            else:
                hurts.append((len(data), f"a {topic} frame for step {seq} that has no /step"))
    robot_lost = sorted(s for s, t in robot.items() if t is None)
    known = sorted(s for s, t in robot.items() if t is not None)
    if known:
        robot_lost = sorted(set(robot_lost) | (set(range(known[-1] + 1)) - set(known)))

    damage_text = None
    if hurts:
        parts = []
        if lost_steps:
            parts.append(_steps_word(lost_steps))
        if missing_frames:
            parts.append(f"the camera frame of {_steps_word(missing_frames)}")
        if summary_lost:
            parts.append("the summary")
        if robot_lost:
            before = [robot[s] for s in known if s < robot_lost[0]]
            after = [robot[s] for s in known if s > robot_lost[-1]]
            span = ("" if not before and not after else
                    f" between {(before[-1] if before else 0) / 1e9:.2f} and "
                    f"{(after[0] / 1e9 if after else float('nan')):.2f} s")
            parts.append(f"{len(robot_lost)} robot-log samples{span}".replace(" and nan s", " s and the end"))
        offsets = sorted({o for o, _ in hurts})
        offset, problem = min(hurts)
        where = f"at byte {offset}" if len(offsets) == 1 else \
            f"in {len(offsets)} places (bytes {', '.join(map(str, offsets[:6]))}{', ...' if len(offsets) > 6 else ''})"
        if parts:
            damage_text = (f"damaged {where} ({problem}): lost {', '.join(parts)}; replaying the "
                           f"{len(steps)} intact steps")
        else:
            warnings.append(f"a damaged record {where} ({problem}) was skipped; it held nothing "
                            "the session needs (MCAP's indexes): every step is intact")
    for offset, problem in w.repairs:
        warnings.append(f"{problem} at byte {offset}: read by the record's own fields, which its "
                        "CRC checks; nothing was lost")
    if damage_text is None and w.data_crc_expected not in (None, 0) \
            and w.data_crc_actual != w.data_crc_expected and not w.repairs:
        if w.chunks and not w.chunks_without_crc:
            warnings.append("the data CRC does not match, but every step's own CRC does: the "
                            "damage is in MCAP's message indexes, the steps are intact")
        else:
            damage_text = (f"damaged: its data CRC does not match (the damage is somewhere its "
                           f"records do not show); all {len(steps)} steps are replayed but any "
                           "of them may be wrong")
    if damage_text:
        warnings.insert(0, damage_text)
        if cut_note:
            warnings.insert(1, cut_note)
    elif cut_note:
        warnings.insert(0, f"{cut_note}: replaying its {len(steps)} complete steps")
    if w.end == "footer" and summary is None and damage_text is None:
        warnings.append("the session was closed without a summary")
    return Session(path=path, meta=meta, steps=steps, summary=summary,
                   warnings=warnings, complete=w.end == "footer" and damage_text is None
                   and not any("closing magic" in w_ for w_ in warnings),
                   initial_frame_png=initial_frame, damage=damage_text, lost_steps=lost_steps)
