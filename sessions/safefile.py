"""The file-safety layer under the session recorder: what is written where, and when.

`SessionFile(path, force=..., inputs=...)` is the byte sink the MCAP writer writes into.
It knows nothing about what is recorded (the recorder decides that); it guarantees:

- **Nothing saved is destroyed.** An existing `path` is refused unless `force` (and then
  only a regular file is replaced); a path that is one of the run's inputs (the scenario,
  the world model) is refused even with `force`.
- **A temporary name, renamed at the end.** Bytes go to `PATH.partial`; `commit()` syncs
  it and renames it to `PATH` (without `force` a link-then-unlink that never replaces a
  file created meanwhile). Until then `PATH` does not exist, so a reader never mistakes an
  unfinished recording for a finished one.
- **Crash-safe prefix.** `checkpoint()` (after each step) writes the step's bytes in one go
  and the partial file holds whole steps; a run that is killed leaves `PATH.partial`, which
  `dishbot replay` reads up to its last complete step.
- **One writer.** The partial file is locked (`flock`) while a run writes it: a second run
  recording to the same path is refused at once, naming the other run's file. A partial
  file left by a killed run (not locked) is refused too unless `force` (it holds that run's
  steps).
- **A full disk or an I/O error** while writing a step truncates the partial file back to
  the last complete step and raises `SessionWriteError` (exit status 1) saying how many
  steps are kept and where; nothing more is written.

`deferred_signals()` holds SIGINT, SIGTERM and SIGHUP back while a step's records are being
written and delivers them afterwards, so an interrupted run never leaves half a record.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import signal
import threading
from pathlib import Path
from typing import Iterable

from planning.safeio import check_output
from sessions.errors import SessionError

PARTIAL_SUFFIX = ".partial"
DEFERRED_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                         if hasattr(signal, name))


class SessionWriteError(SessionError):
    """Writing the session failed (full disk, I/O error): the steps so far are kept."""

    exit_code = 1


def partial_path(path: str | os.PathLike) -> Path:
    """Where the recording of `path` lives until it is finished (and stays if the run dies)."""
    p = Path(path)
    return p.with_name(p.name + PARTIAL_SUFFIX)


@contextlib.contextmanager
def deferred_signals(signums: Iterable[int] = DEFERRED_SIGNALS):
    """Hold back the given signals for the duration of the block; deliver them afterwards.

    A held signal is delivered after the block to the handler that was installed before it
    (SIGINT's default raises KeyboardInterrupt; the CLI turns SIGTERM and SIGHUP into an
    exception too); with the default disposition the signal is raised again, so the process
    ends as it would have. Outside the main thread (where Python has no signal handlers) the
    block runs as is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous: dict[int, object] = {}
    try:
        for signum in signums:
            previous[signum] = signal.signal(signum, lambda s, frame: caught.append(s))
    except (ValueError, OSError):  # signals unavailable (embedded interpreter)
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        yield
        return
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(caught):  # each once, in arrival order
            handler = previous[signum]
            if callable(handler):
                handler(signum, None)  # raises (KeyboardInterrupt, Terminated)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)


class SessionFile:
    """An append-only byte sink for one recording (see the module docstring).

    `write`/`tell` are what the MCAP writer needs; bytes are held in memory until
    `checkpoint()` writes them to the partial file. `commit()` finishes, `abandon()` keeps
    the partial file as it is (the steps checkpointed so far) and closes it.
    """

    def __init__(self, path: str | os.PathLike, *, force: bool = False,
                 inputs: Iterable[str | os.PathLike | None] = (), option: str = "--record"):
        self._fd: int | None = None
        self.closed = False
        self.path = Path(os.fspath(path))
        self.force = bool(force)
        check_output(self.path, option=option, force=force, inputs=inputs)  # UsageError: exit 2
        self.partial = partial_path(self.path)
        self._pending: list[bytes] = []
        self._pending_bytes = 0
        self._written = 0        # bytes in the partial file: whole steps only
        self.checkpoints = 0     # how many checkpoints reached the file
        self._open_partial()

    # ---- opening --------------------------------------------------------------------------
    def _refuse(self, problem: str):
        raise SessionError(str(self.path), None, problem)

    def _open_partial(self) -> None:
        existed = True
        try:
            fd = os.open(self.partial, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o644)
            existed = False
        except FileExistsError:
            try:
                fd = os.open(self.partial, os.O_WRONLY | os.O_CLOEXEC | os.O_NOFOLLOW)
            except OSError as exc:
                self._refuse(f"cannot open {self.partial}: {exc.strerror}")
        except OSError as exc:
            self._refuse(f"cannot write the session file: {exc.strerror}")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                self._refuse(f"another dishbot run is recording to this file now "
                             f"(its unfinished recording {self.partial} is locked)")
            self._refuse(f"cannot lock {self.partial}: {exc.strerror}")
        if existed:
            if not self.force:
                os.close(fd)
                self._refuse(f"{self.partial} exists: the unfinished recording of a run that "
                             "was killed (replay it with `dishbot replay "
                             f"{self.partial}`); move it away or pass --force to replace it")
            os.ftruncate(fd, 0)
        self._fd = fd

    # ---- the writer's interface -----------------------------------------------------------
    def write(self, data) -> int:
        if self.closed:
            raise ValueError("write to a closed SessionFile")
        b = bytes(data)
        self._pending.append(b)
        self._pending_bytes += len(b)
        return len(b)

    def tell(self) -> int:
        return self._written + self._pending_bytes

    def flush(self) -> None:
        """The MCAP writer's flush: nothing (bytes reach the file at `checkpoint()`)."""

    # ---- safety ---------------------------------------------------------------------------
    def checkpoint(self, steps_done: int | None = None) -> None:
        """Write the bytes added since the last checkpoint; on failure keep the file at the
        last checkpoint and raise `SessionWriteError`."""
        if self.closed or not self._pending:
            return
        data = b"".join(self._pending)
        self._pending.clear()
        self._pending_bytes = 0
        view = memoryview(data)
        try:
            while view:
                view = view[os.write(self._fd, view):]
        except OSError as exc:
            self._fail(exc, steps_done)
        self._written += len(data)
        self.checkpoints += 1

    def _fail(self, exc: OSError, steps_done: int | None) -> None:
        try:
            os.ftruncate(self._fd, self._written)  # only whole steps stay
        except OSError:
            pass
        self._close_fd()
        kept = ("what was recorded so far is" if steps_done is None else
                f"the {steps_done} finished step{' is' if steps_done == 1 else 's are'}")
        raise SessionWriteError(str(self.path), None,
                                f"cannot write the session file ({exc.strerror or exc}): "
                                f"recording stopped; {kept} in {self.partial} "
                                f"(replay it with `dishbot replay {self.partial}`)") from None

    def commit(self, steps_done: int | None = None) -> Path:
        """Write what is pending, sync, and rename the partial file to the final name."""
        if self.closed:
            return self.path
        self.checkpoint(steps_done)
        try:
            os.fsync(self._fd)
        except OSError as exc:
            self._fail(exc, steps_done)
        try:
            if self.force:
                os.replace(self.partial, self.path)
            else:
                try:
                    os.link(self.partial, self.path)   # never replaces a file made meanwhile
                    os.unlink(self.partial)
                except FileExistsError:
                    self._close_fd()
                    raise SessionError(str(self.path), None,
                                       f"a file of that name appeared while recording; the "
                                       f"recording is kept in {self.partial}") from None
                except OSError as exc:
                    if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EXDEV, errno.EMLINK):
                        raise
                    if self.path.exists():
                        self._close_fd()
                        raise SessionError(str(self.path), None,
                                           f"a file of that name appeared while recording; "
                                           f"the recording is kept in {self.partial}") from None
                    os.replace(self.partial, self.path)  # a filesystem without hard links
        except OSError as exc:
            self._close_fd()
            raise SessionWriteError(str(self.path), None,
                                    f"cannot rename {self.partial} to the final name "
                                    f"({exc.strerror}); the recording is kept there") from None
        self._close_fd()
        return self.path

    def abandon(self) -> Path:
        """Stop without finishing: drop what is pending, keep the partial file (whole steps)."""
        self._pending.clear()
        self._pending_bytes = 0
        self._close_fd()
        return self.partial

    def discard(self) -> None:
        """Stop and remove the partial file (a run that failed before recording anything)."""
        self.abandon()
        try:
            self.partial.unlink()
        except OSError:
            pass

    def _close_fd(self) -> None:
        self.closed = True
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                os.close(fd)  # releases the lock
            except OSError:
                pass

    def __del__(self) -> None:  # a forgotten recorder must not keep the lock
        self._close_fd()
