"""Progress of an experiment on stderr: a bar with the time left on a terminal, and one
line every `every` tasks otherwise (a log file, nohup, CI); nothing when `every` is None
and stderr is not a terminal.

The time left is estimated from the tasks finished by this process (`skip` counts the
tasks a resumed experiment found already done, without making the estimate optimistic).
"""

from __future__ import annotations

import sys
import time


def _clock(s: float) -> str:
    s = max(0, int(round(s)))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


class Progress:
    def __init__(self, total: int, label: str = "", *, stream=None, every: int | None = None,
                 tty: bool | None = None):
        self.total, self.label = int(total), label
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.every = every
        self.done = 0
        self.skipped = 0
        self.t0 = time.perf_counter()
        self._last_line = 0

    def skip(self, n: int) -> None:
        """Tasks that were already done (resume): counted, but not in the rate."""
        self.done += n
        self.skipped += n

    def eta_s(self) -> float | None:
        ran = self.done - self.skipped
        if ran <= 0:
            return None
        return (time.perf_counter() - self.t0) / ran * max(self.total - self.done, 0)

    def text(self) -> str:
        el = time.perf_counter() - self.t0
        eta = self.eta_s()
        left = "?" if eta is None else _clock(eta)
        pct = 100.0 * self.done / self.total if self.total else 100.0
        return f"{self.label} {self.done}/{self.total} ({pct:.0f}%), {_clock(el)} elapsed, {left} left"

    def advance(self, n: int = 1, note: str | None = None) -> None:
        self.done += n
        if self.tty:
            width = 30
            fill = int(width * self.done / max(self.total, 1))
            bar = f"[{'#' * fill}{'.' * (width - fill)}]"
            self.stream.write(f"\r{bar} {self.text()} ")
            self.stream.flush()
        elif self.every and (self.done - self._last_line >= self.every or self.done >= self.total):
            self._last_line = self.done
            self.stream.write(self.text() + (f"; {note}" if note else "") + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
