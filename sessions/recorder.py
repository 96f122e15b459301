"""`Recorder`: writes a session as MCAP, one step at a time, flushed, so a killed run replays.

The file is written *unchunked* (the `mcap` Writer with `use_chunking=False`): every
message record goes to the file as soon as it is added, and the recorder flushes the file
after each step. A run that is killed therefore leaves a valid MCAP prefix with every
completed step; `sessions.reader.read_session` replays it with a warning. A clean close
writes a `/summary` message and MCAP's data-end (with a CRC of the whole data section, so
that damage to a finished file is detected), summary and footer. Unchunked files have no
message index; they are small (one PNG a step) and are read sequentially.

Writing is protected against Ctrl-C: a SIGINT that arrives while a step's records are being
written is held back until they are complete, then raised, so that an interrupted run never
leaves half a record before its footer.
"""

from __future__ import annotations

import base64
import contextlib
import datetime as _dt
import json
import signal
import threading
import time
from importlib import metadata as _metadata
from typing import Any

from mcap.writer import CompressionType, Writer

from sessions.errors import SessionError
from sessions.records import StepRecord, to_jsonable
from sessions.schemas import (
    SESSION_FORMAT,
    SESSION_VERSION,
    TOPICS,
    schema_bytes,
)

PROFILE = ""  # no MCAP profile: JSON messages with JSON schemas
LIBRARY = "dishbot-sessions"

_VERSIONED_PACKAGES = ("dishbot", "numpy", "scipy", "drake", "opencv-python-headless",
                       "open3d", "mcap", "textual")


def package_versions() -> dict[str, str]:
    """Installed versions of the packages a session's result may depend on (no imports)."""
    import platform

    out = {"python": platform.python_version()}
    for name in _VERSIONED_PACKAGES:
        try:
            out[name] = _metadata.version(name)
        except _metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def utc_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


@contextlib.contextmanager
def _sigint_deferred():
    """Hold back SIGINT (Ctrl-C) for the duration of the block; re-raise it afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    try:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    except (ValueError, OSError):  # signals unavailable (embedded interpreter)
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            raise KeyboardInterrupt


class Recorder:
    """Writes `/meta` at once, then `/camera` + `/step` per step, `/summary` at close.

    `/camera` messages carry the annotated camera image after n steps as sequence n (0: the
    initial frame, written by `write_initial_frame`); `/camera/lifted` the image a LIFT's
    observation was made in (sequence index + 1); `/step` messages have the step index.

    `meta` must hold at least `env`, `seed`, `steps` and `planner` ({name, params});
    `format`, `version`, `versions` and `created` are filled in. The file is created (or
    truncated) at construction; an unwritable path raises `SessionError`.
    """

    def __init__(self, path: str, meta: dict):
        self.path = str(path)
        self.meta = to_jsonable({
            "format": SESSION_FORMAT,
            "version": SESSION_VERSION,
            "versions": package_versions(),
            "created": utc_now(),
            **meta,
        }, "meta")
        for key in ("env", "seed", "steps", "planner"):
            if key not in self.meta:
                raise ValueError(f"Recorder meta needs {key!r}")
        try:
            self._file = open(self.path, "wb")
        except OSError as exc:
            raise SessionError(self.path, None, f"cannot write the session file: {exc.strerror}") from None
        self._writer = Writer(
            self._file,
            use_chunking=False,
            compression=CompressionType.NONE,
            enable_data_crcs=True,
        )
        self._closed = False
        self._steps = 0
        with _sigint_deferred():
            self._writer.start(profile=PROFILE, library=LIBRARY)
            self._channels: dict[str, int] = {}
            schema_ids: dict[str, int] = {}
            for topic, schema in TOPICS.items():
                sid = schema_ids.get(schema["title"])
                if sid is None:
                    sid = schema_ids[schema["title"]] = self._writer.register_schema(
                        name=schema["title"], encoding="jsonschema", data=schema_bytes(schema))
                self._channels[topic] = self._writer.register_channel(
                    topic=topic, message_encoding="json", schema_id=sid)
            self._add("/meta", self.meta, sequence=0)
            self._file.flush()

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def steps_written(self) -> int:
        return self._steps

    def _add(self, topic: str, message: dict, *, sequence: int, log_time: int | None = None) -> None:
        data = json.dumps(message, separators=(",", ":"), allow_nan=False).encode("utf-8")
        t = time.time_ns() if log_time is None else log_time
        self._writer.add_message(channel_id=self._channels[topic], log_time=t, data=data,
                                 publish_time=t, sequence=sequence)

    @staticmethod
    def _image(png: bytes, t: int) -> dict:
        return {
            "timestamp": {"sec": t // 1_000_000_000, "nsec": t % 1_000_000_000},
            "frame_id": "camera",
            "data": base64.b64encode(png).decode("ascii"),
            "format": "png",
        }

    def write_initial_frame(self, png: bytes) -> None:
        """The annotated camera image before the first step (`/camera`, sequence 0)."""
        if self._closed or self._steps:
            raise RuntimeError("the initial frame goes before the first step")
        t = time.time_ns()
        with _sigint_deferred():
            self._add("/camera", self._image(png, t), sequence=0, log_time=t)
            self._file.flush()

    def write_step(self, record: StepRecord) -> None:
        """Append one finished step and flush: its image on `/camera` (sequence index + 1:
        the frame after that many steps), the rest on `/step` (sequence index)."""
        if self._closed:
            raise RuntimeError("write_step on a closed Recorder")
        step = record.to_json()  # serialise before writing anything: a bad value writes nothing
        t = time.time_ns()
        image = None if record.frame_png is None else self._image(record.frame_png, t)
        lifted = None if record.lifted_png is None else self._image(record.lifted_png, t)
        with _sigint_deferred():
            if lifted is not None:
                self._add("/camera/lifted", lifted, sequence=record.index + 1, log_time=t)
            if image is not None:
                self._add("/camera", image, sequence=record.index + 1, log_time=t)
            self._add("/step", step, sequence=record.index, log_time=t)
            self._file.flush()
        self._steps += 1

    def close(self, summary: dict | None = None) -> None:
        """Write `/summary` (if given), MCAP's end records, and close the file. Idempotent."""
        if self._closed:
            return
        self._closed = True
        with _sigint_deferred():
            try:
                if summary is not None:
                    self._add("/summary", to_jsonable(summary, "summary"), sequence=self._steps)
                self._writer.finish()
            finally:
                self._file.close()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
