"""`Recorder`: writes a session as MCAP, one step at a time, so a killed run replays.

What is recorded is decided here; where and how safely the bytes land is the job of
`sessions.safefile.SessionFile` (the file-safety layer): the file is written as
`FILE.partial` and renamed to `FILE` at a clean close, an existing file is refused unless
`force`, an input of the run is never written onto, a second run recording to the same
path is refused, and a full disk stops the recording with the finished steps kept.

Chunks are small, so that a damaged byte costs little (uncompressed MCAP chunks, each with
its CRC and message index): the first holds the schemas, channels and `/meta`; each step's
own records (`/belief`, `/camera`, `/camera/lifted`, `/step`) are one chunk; `/scene` is one;
the robot log the step took (`/tf`, `/joint_states`) goes before it in chunks of at most
ROBOT_CHUNK_BYTES (about 1.4 s of simulated motion). A step's chunks are put in the file
together at the end of the step (`SessionFile.checkpoint`), so a killed run leaves a valid
MCAP prefix with every completed step; `sessions.reader.read_session` replays it with a
warning. A damaged byte breaks the CRC of the one chunk it is in: the reader skips that
chunk (one step, or a stretch of the robot log) and reads on. A clean close writes a
`/summary` message and MCAP's data-end (with a CRC of the whole data section), summary
(chunk indexes, so indexed readers such as Foxglove seek by time) and footer.

Writing is protected against signals: a SIGINT, SIGTERM or SIGHUP that arrives while a
step's records are being written is held back until they are complete, then delivered, so
that an interrupted run never leaves half a record before its footer.
"""

from __future__ import annotations

import base64
import datetime as _dt
import json
from importlib import metadata as _metadata
from typing import Any

from mcap.writer import CompressionType, Writer

from sessions.safefile import SessionFile, SessionWriteError, deferred_signals
from sessions.records import StepRecord, to_jsonable
from sessions.schemas import (
    FOXGLOVE_TOPICS,
    SESSION_FORMAT,
    SESSION_VERSION,
    TOPICS,
    schema_bytes,
)

STEP_CLOCK_S = 1.0   # without a simulation clock (the simulated dynamics): step n logs at n s

PROFILE = ""  # no MCAP profile: JSON messages with JSON schemas
LIBRARY = "dishbot-sessions"

ROBOT_CHUNK_BYTES = 64 * 1024   # the robot log's chunks: a damaged byte loses at most this much
ROBOT_TOPICS = ("/tf", "/joint_states")

_VERSIONED_PACKAGES = ("dishbot", "numpy", "scipy", "drake", "opencv-python-headless",
                       "open3d", "mcap", "textual")


def package_versions(names=_VERSIONED_PACKAGES) -> dict[str, str]:
    """Installed versions of `names` (default: the packages a session's result may depend
    on), from their metadata (no imports); `python` first."""
    import platform

    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = _metadata.version(name)
        except _metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def utc_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _sigint_deferred():
    """Hold back SIGINT, SIGTERM and SIGHUP for the block (`sessions.safefile.deferred_signals`)."""
    return deferred_signals()


class Recorder:
    """Writes `/meta` at once, then `/camera` + `/belief` + `/step` per step, `/summary` at
    close; with a `robot_log` (the Drake world's `scene.pose_log.PoseLog`) also `/scene` at
    the start and `/tf` + `/joint_states` for every sample the step took.

    `/camera` messages carry the annotated camera image after n steps as sequence n (0: the
    initial frame, written by `write_initial_frame`); `/camera/lifted` the image a LIFT's
    observation was made in (sequence index + 1); `/belief` the belief after n steps as
    sequence n; `/step` messages have the step index. Log times are simulated time (the
    robot log's clock; without one, STEP_CLOCK_S per step), so that a Foxglove user scrubs
    the images, the belief and the 3-D scene on one time line.

    `meta` must hold at least `env`, `seed`, `steps` and `planner` ({name, params});
    `format`, `version`, `versions` and `created` are filled in. The partial file is
    claimed at construction (`SessionFile`: an existing `path` needs `force`, `inputs` -
    the run's scenario or world-model files - are never written onto); an unusable path
    raises `SessionError` or `UsageError`. `close()` renames it to `path`.
    """

    def __init__(self, path: str, meta: dict, *, force: bool = False, inputs=(), robot_log=None):
        self.path = str(path)
        self.meta = to_jsonable({
            "format": SESSION_FORMAT,
            "version": SESSION_VERSION,
            "versions": package_versions(),
            "created": utc_now(),
            # log times: "simulated" (the Drake world's clock) or "step" (STEP_CLOCK_S per step)
            "clock": "simulated" if robot_log is not None else "step",
            **meta,
        }, "meta")
        for key in ("env", "seed", "steps", "planner"):
            if key not in self.meta:
                raise ValueError(f"Recorder meta needs {key!r}")
        self._file = SessionFile(self.path, force=force, inputs=inputs)
        # Chunks are closed by this recorder (`_close_chunk`), never by size: see the module
        # docstring. Each carries its CRC, so the reader finds a damaged byte in its chunk.
        self._writer = Writer(
            self._file,
            use_chunking=True,
            chunk_size=1 << 40,
            compression=CompressionType.NONE,
            enable_crcs=True,
            enable_data_crcs=True,
        )
        self._closed = False
        self._steps = 0
        self._robot_log = robot_log
        self._chunk_bytes = 0          # robot-log bytes in the chunk being built
        self._t_start = self._now()        # log time of the start (and of the initial belief)
        self._belief_written = False
        try:
            self._start()
        except BaseException:
            self._closed = True
            self._file.discard()  # nothing of value was written
            raise

    def _start(self) -> None:
        with deferred_signals():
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
            self._robot = None
            if self._robot_log is not None:
                from sessions.robot_log import RobotLogWriter, foxglove_schema

                for topic in FOXGLOVE_TOPICS:
                    name, encoding, data = foxglove_schema(topic)
                    sid = self._writer.register_schema(name=name, encoding=encoding, data=data)
                    self._channels[topic] = self._writer.register_channel(
                        topic=topic, message_encoding=encoding, schema_id=sid)
                self._robot = RobotLogWriter(self._robot_log, self._add_bytes)
            self._add("/meta", self.meta, sequence=0, log_time=0)
            self._close_chunk()               # the metadata alone: nothing replays without it
            if self._robot is not None:
                self._robot.start()
            self._end_step(0)

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def steps_written(self) -> int:
        return self._steps

    @property
    def partial_path(self) -> str:
        """Where the recording is until it is closed (and stays if the run is killed)."""
        return str(self._file.partial)

    def _now(self, steps_done: int | None = None) -> int:
        """Log time now (ns): simulated time when the environment has a clock (the Drake
        world), else STEP_CLOCK_S per finished step (`steps_done`, default the steps written).
        Wall-clock times stay in each step's `timing` and the meta's `created`."""
        if self._robot_log is not None:
            return int(round(self._robot_log.time * 1e9))
        return int(round((self._steps if steps_done is None else steps_done) * STEP_CLOCK_S * 1e9))

    def _add(self, topic: str, message: dict, *, sequence: int, log_time: int | None = None) -> None:
        data = json.dumps(message, separators=(",", ":"), allow_nan=False).encode("utf-8")
        self._add_bytes(topic, data, sequence, self._now() if log_time is None else log_time)

    def _add_bytes(self, topic: str, data: bytes, sequence: int, log_time: int) -> None:
        self._writer.add_message(channel_id=self._channels[topic], log_time=log_time, data=data,
                                 publish_time=log_time, sequence=sequence)
        if topic == "/scene":
            self._close_chunk()           # the scene's entities (meshes): a chunk of their own
        elif topic in ROBOT_TOPICS:
            self._chunk_bytes += len(data)
            if self._chunk_bytes >= ROBOT_CHUNK_BYTES and topic == ROBOT_TOPICS[-1]:
                self._close_chunk()       # after a whole sample (its /tf and /joint_states)

    def _close_chunk(self) -> None:
        """End the chunk being built (its bytes stay pending until the step's checkpoint)."""
        self._writer.flush()
        self._chunk_bytes = 0

    def _end_step(self, steps_done: int) -> None:
        """Close the step's chunk and put it in the file (the crash-safe prefix grows by
        whole steps; a write failure keeps the `steps_done` steps before it)."""
        self._close_chunk()
        self._file.checkpoint(steps_done)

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
        t = self._now()
        with deferred_signals():
            self._add("/camera", self._image(png, t), sequence=0, log_time=t)
            self._end_step(0)

    def write_step(self, record: StepRecord) -> None:
        """Append one finished step and flush: its image on `/camera` (sequence index + 1:
        the frame after that many steps), the rest on `/step` (sequence index)."""
        if self._closed:
            raise RuntimeError("write_step on a closed Recorder")
        if self._file.closed:  # an earlier write failed and said where the steps are
            raise SessionWriteError(self.path, None, f"recording stopped after an earlier write "
                                    f"failure; the {self._steps} finished steps are in "
                                    f"{self._file.partial}")
        step = record.to_json()  # serialise before writing anything: a bad value writes nothing
        from sessions.robot_log import belief_message

        first = None if self._belief_written else belief_message(step["world_before"], record.index,
                                                                  self._t_start)
        t = self._now(self._steps + 1)
        belief = belief_message(step["world_after"], record.index + 1, t)
        image = None if record.frame_png is None else self._image(record.frame_png, t)
        # The lifted image at the moment it was taken (simulated time), when the world says.
        held = (record.info.get("outcome") or {}).get("lifted_time") if isinstance(record.info, dict) else None
        t_lifted = t if self._robot_log is None or not isinstance(held, (int, float)) else int(round(held * 1e9))
        lifted = None if record.lifted_png is None else self._image(record.lifted_png, t_lifted)
        with deferred_signals():
            if self._robot is not None:
                self._robot.write_motion()   # the poses and joints while the step moved the arm
                self._close_chunk()          # the step's own records: a chunk of their own
            if first is not None:
                self._add("/belief", first, sequence=record.index, log_time=self._t_start)
                self._belief_written = True
            self._add("/belief", belief, sequence=record.index + 1, log_time=t)
            if lifted is not None:
                self._add("/camera/lifted", lifted, sequence=record.index + 1, log_time=t_lifted)
            if image is not None:
                self._add("/camera", image, sequence=record.index + 1, log_time=t)
            self._add("/step", step, sequence=record.index, log_time=t)
            self._end_step(self._steps)  # a failure keeps the steps before this one
        self._steps += 1

    def close(self, summary: dict | None = None) -> None:
        """Write `/summary` (if given) and MCAP's end records, and rename the file to its
        final name. Idempotent; after a write failure it does nothing (the partial file
        keeps the finished steps)."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._file.closed:  # a write failed: SessionWriteError said where the steps are
                return
            with deferred_signals():
                try:
                    if summary is not None:
                        self._add("/summary", to_jsonable(summary, "summary"), sequence=self._steps)
                    self._writer.finish()
                except BaseException:
                    self._file.abandon()
                    raise
                self._file.commit(self._steps)
        finally:
            self._let_go_of_the_world()

    def _let_go_of_the_world(self) -> None:
        """A stopped recorder keeps no reference to the Drake world (its robot log holds the
        world): the world is then freed when its owner lets go of it, on the owner's thread -
        VTK frees its EGL context only from the thread that made it (kept alive by a closed
        recorder until the interpreter exits, it printed a hundred eglMakeCurrent warnings)."""
        self._robot_log = None
        self._robot = None

    def abandon(self) -> str:
        """Stop without closing (the partial file keeps the finished steps); its path."""
        self._closed = True
        self._let_go_of_the_world()
        return str(self._file.abandon())

    def discard(self) -> None:
        """Stop and remove the partial file (the run failed before its first step)."""
        self._closed = True
        self._let_go_of_the_world()
        self._file.discard()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
