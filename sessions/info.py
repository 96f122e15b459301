"""`session_info(path)`: what a session file holds, like `ros2 bag info` (`dishbot replay FILE
--info`): size, duration and time span of the log times, message counts, and per topic its
schema, encoding, count and rate; plus the session's own view (scenario, seed, planner, the
steps that replay, warnings).

The counts come from walking the file's records (MCAP messages, also those inside chunks),
so a cut `FILE.partial` is described up to where it ends and a damaged file up to its first
bad record; the session itself is read with `sessions.reader.read_session` (which refuses a
foreign file with one line).
"""

from __future__ import annotations

import io
import os
from typing import Any

from sessions.reader import read_session


def _walk(data: bytes):
    """(schemas, channels, per-channel [count, first, last log time], stopped early: str | None)."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas, channels, stats = {}, {}, {}
    reader = StreamReader(io.BytesIO(data), validate_crcs=False)
    try:
        for record in reader.records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                s = stats.setdefault(record.channel_id, [0, record.log_time, record.log_time])
                s[0] += 1
                s[1] = min(s[1], record.log_time)
                s[2] = max(s[2], record.log_time)
    except Exception as exc:  # noqa: BLE001 - a cut or damaged file: describe what came before
        return schemas, channels, stats, type(exc).__name__
    return schemas, channels, stats, None


def session_info(path: str | os.PathLike) -> dict[str, Any]:
    path = str(path)
    session = read_session(path)          # SessionError for what is not a dishbot session
    with open(path, "rb") as f:
        data = f.read()
    schemas, channels, stats, stopped = _walk(data)
    topics = []
    for cid, ch in sorted(channels.items(), key=lambda kv: kv[1].topic):
        count, first, last = stats.get(cid, [0, None, None])
        schema = schemas.get(ch.schema_id)
        span = (last - first) / 1e9 if count > 1 else 0.0
        topics.append({"topic": ch.topic, "type": schema.name if schema else "", "encoding": ch.message_encoding,
                       "count": count, "rate_hz": round((count - 1) / span, 2) if span > 0 else None})
    times = [t for c, f, la in stats.values() for t in (f, la)]
    start = min(times) / 1e9 if times else 0.0
    end = max(times) / 1e9 if times else 0.0
    meta = session.meta
    return {
        "file": path,
        "size_bytes": len(data),
        "storage": "mcap",
        "clock": meta.get("clock", "wall"),
        "start_s": start,
        "end_s": end,
        "duration_s": end - start,
        "messages": sum(s[0] for s in stats.values()),
        "topics": topics,
        "env": meta.get("env"),
        "scenario": meta.get("scenario") or meta.get("world"),
        "seed": meta.get("seed"),
        "planner": meta.get("planner", {}).get("name"),
        "steps": len(session.steps),
        "steps_planned": meta.get("steps"),
        "complete": session.complete,
        "ended": (session.summary or {}).get("ended"),
        "created": meta.get("created"),
        "warnings": list(session.warnings) + ([f"the records end early ({stopped})"] if stopped and session.complete else []),
    }


CLOCKS = {"simulated": "simulated time", "step": "1 s per step: no simulation clock", "wall": "wall clock"}


def format_info(info: dict) -> str:
    """The `ros2 bag info`-like text."""
    size = info["size_bytes"]
    human = f"{size / 2**20:.1f} MiB" if size >= 2**20 else f"{size / 2**10:.1f} KiB"
    status = "complete" if info["complete"] else "cut or damaged (see the warnings)"
    lines = [
        f"Files:             {os.path.basename(info['file'])}",
        f"File size:         {human} ({size} bytes)",
        f"Storage id:        {info['storage']}",
        f"Duration:          {info['duration_s']:.3f} s ({CLOCKS.get(info['clock'], info['clock'])})",
        f"Start:             {info['start_s']:.3f} s",
        f"End:               {info['end_s']:.3f} s",
        f"Messages:          {info['messages']}",
        f"Session:           {info['env']} {info['scenario']}, seed {info['seed']}, planner {info['planner']}, "
        f"{info['steps']}/{info['steps_planned']} steps, {status}"
        + (f", ended {info['ended']}" if info["ended"] else ""),
    ]
    width = max((len(t["topic"]) for t in info["topics"]), default=0)
    twidth = max((len(t["type"]) for t in info["topics"]), default=0)
    for i, t in enumerate(info["topics"]):
        rate = f" | Rate: {t['rate_hz']:.1f} Hz" if t["rate_hz"] and t["count"] > 2 else ""
        lines.append(f"{'Topic information: ' if i == 0 else ' ' * 19}Topic: {t['topic']:<{width}} | "
                     f"Type: {t['type']:<{twidth}} | Count: {t['count']:>5} | "
                     f"Serialization Format: {t['encoding']}{rate}")
    for w in info["warnings"]:
        lines.append(f"warning: {w}")
    return "\n".join(lines)
