"""The terminal the console runs in: the size check, and which stream the screen is drawn on.

Textual draws on stderr (its Linux driver writes to `sys.__stderr__`), so `dishbot console
2>log` used to leave a blank terminal and the whole screen in the log file. Now, with
stderr redirected, the console draws on stdout (the terminal), and the redirected stderr
keeps receiving what C libraries write to it (VTK's and Drake's messages) - they land in the
log, not in the middle of the screen. stdin and stdout must be the terminal.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys

from planning.errors import UsageError

MIN_WIDTH, MIN_HEIGHT = 80, 24


def terminal_streams() -> tuple[bool, bool, bool]:
    """(stdin, stdout, stderr) are terminals."""
    return os.isatty(0), os.isatty(1), os.isatty(2)


def check_terminal(command: str = "console") -> None:
    """Refuse to start without a terminal on stdin and stdout (stderr may be redirected:
    `drawing_on_a_terminal`), or in a terminal smaller than MIN_WIDTH x MIN_HEIGHT."""
    stdin, stdout, _ = terminal_streams()
    if not (stdin and stdout):
        raise UsageError(f"dishbot {command} needs an interactive terminal "
                         "(for a session without one use `dishbot run` / `dishbot replay --headless`)")
    size = shutil.get_terminal_size((0, 0))
    if size.columns < MIN_WIDTH or size.lines < MIN_HEIGHT:
        raise UsageError(f"terminal too small: {size.columns}x{size.lines}, "
                         f"the console needs at least {MIN_WIDTH}x{MIN_HEIGHT}")


@contextlib.contextmanager
def drawing_on_a_terminal():
    """While the app runs, Textual draws on a terminal: stderr if it is one, else stdout.

    Textual's driver writes to `sys.__stderr__`; when stderr is not a terminal but stdout is,
    `sys.__stderr__` is pointed at a duplicate of stdout for the app's lifetime (the real
    file descriptor 2 is left alone, so C libraries still write to the user's log file)."""
    _, stdout, stderr = terminal_streams()
    if stderr or not stdout:  # nothing to do (or nothing to draw on: check_terminal refused)
        yield
        return
    original = sys.__stderr__
    screen = open(os.dup(1), "w", encoding=getattr(sys.stdout, "encoding", None) or "utf-8",
                  errors="replace", buffering=1)
    sys.__stderr__ = screen
    try:
        yield
    finally:
        sys.__stderr__ = original
        screen.close()
