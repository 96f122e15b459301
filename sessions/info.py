"""`session_info(path)`: what a session file holds, like `ros2 bag info` (`dishbot replay FILE
--info`): size, duration and time span of the log times, message counts, and per topic its
schema, encoding, count and rate; plus the session's own view (scenario, seed, planner, the
steps that replay, warnings).

The counts come from the same walk over the file's records that `read_session` makes
(`sessions.mcap_walk.walk`: MCAP messages, also those inside chunks), so a cut
`FILE.partial` is described up to where it ends and a damaged file without the records the
damage cost (the warnings say which); a foreign file is refused with one line.
"""

from __future__ import annotations

import os
from typing import Any

from sessions.reader import read_session_walk


def session_info(path: str | os.PathLike) -> dict[str, Any]:
    path = str(path)
    session, w, size = read_session_walk(path)   # SessionError for what is not a dishbot session
    schemas, channels = w.schemas, w.channels
    stats: dict[int, list] = {}
    for it in w.messages():
        if it.summary:
            continue
        m = it.record
        s = stats.setdefault(m.channel_id, [0, m.log_time, m.log_time])
        s[0] += 1
        s[1] = min(s[1], m.log_time)
        s[2] = max(s[2], m.log_time)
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
        "size_bytes": size,
        "storage": "mcap",
        "chunks": w.chunks,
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
        "lost_steps": [i + 1 for i in session.lost_steps],
        "complete": session.complete,
        "ended": (session.summary or {}).get("ended"),
        "created": meta.get("created"),
        "warnings": list(session.warnings),
    }


CLOCKS = {"simulated": "simulated time", "step": "1 s per step: no simulation clock", "wall": "wall clock"}


def format_info(info: dict) -> str:
    """The `ros2 bag info`-like text."""
    size = info["size_bytes"]
    human = f"{size / 2**20:.1f} MiB" if size >= 2**20 else f"{size / 2**10:.1f} KiB"
    status = "complete" if info["complete"] else "cut or damaged (see the warnings)"
    lines = [
        f"Files:             {os.path.basename(info['file'])}",
        f"File size:         {human} ({size} bytes, {info['chunks']} chunks)",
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
