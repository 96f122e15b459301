"""The console in a real terminal (tmux) at the documented minimum, 80x24: every panel's
title on screen, a step approved, the summary printed after quitting an unrecorded console,
the screen drawn even when stderr is redirected (`dishbot console 2>log`), and a recording
console in the Drake world that quits with the summary as the last thing it prints (no VTK
warnings after it)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DISHBOT = [sys.executable, "-m", "console"]

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")


class Tmux:
    def __init__(self, command: str, width: int = 80, height: int = 24) -> None:
        self.name = f"dishbot-test-{uuid.uuid4().hex[:8]}"
        subprocess.run(["tmux", "new-session", "-d", "-s", self.name, "-x", str(width), "-y", str(height),
                        command], check=True, cwd=ROOT)

    def screen(self, history: bool = False) -> str:
        """The pane as text; with `history` also every line scrolled off its top."""
        start = ["-S", "-"] if history else []
        out = subprocess.run(["tmux", "capture-pane", "-p", *start, "-t", self.name], capture_output=True, text=True)
        return out.stdout

    def keys(self, *keys: str) -> None:
        subprocess.run(["tmux", "send-keys", "-t", self.name, *keys], check=True)

    def wait_for(self, text: str, timeout: float = 90.0) -> str:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            screen = self.screen()
            if text in screen:
                return screen
            time.sleep(0.3)
        raise AssertionError(f"{text!r} never appeared; the screen:\n{self.screen()}")

    def close(self) -> None:
        subprocess.run(["tmux", "kill-session", "-t", self.name], capture_output=True)


def console_command(tmp_path: Path, redirect: str = "") -> str:
    # `; sleep` keeps the pane open after dishbot exits, so what it printed can be read
    return (f"{' '.join(DISHBOT)} console --env simulated eight-cups --planner heuristic "
            f"{redirect}; echo EXIT=$?; sleep 30")


def test_the_console_at_80x24_in_a_real_terminal(tmp_path):
    term = Tmux(console_command(tmp_path))
    try:
        term.wait_for("plan: WASH:")
        screen = term.wait_for("z zoom")
        for title in ("scene (world model)", "status", "plan", "belief", "log", "reward"):
            assert f" {title} " in screen, (title, screen)
        footer = screen.rstrip("\n").splitlines()[-1]
        assert footer.startswith("q quit ? help a approve"), footer  # quit and help first, all of it
        term.keys("a")
        screen = term.wait_for(" 1 WASH:")
        term.keys("q")
        term.wait_for("Quit the console?")
        term.keys("y")
        screen = term.wait_for("EXIT=0")
        # printed after quitting, although nothing was recorded
        assert "episode on eight-cups: 1 step (not finished), total reward +5.00" in screen, screen
        assert "step  1: WASH:" in screen
    finally:
        term.close()


def test_ctrl_c_in_a_real_terminal_asks_to_quit(tmp_path):
    """Ctrl-C, as a terminal sends it (the byte 0x03 in raw mode), opens the console's own quit
    question - not Textual's "press ctrl+q" notice; a second Ctrl-C answers yes."""
    term = Tmux(console_command(tmp_path))
    try:
        term.wait_for("plan: WASH:")
        term.keys("C-c")
        screen = term.wait_for("Quit the console?")
        assert "ctrl+q" not in screen.lower(), screen
        term.keys("n")
        term.wait_for("quit cancelled")
        term.keys("C-c")
        term.wait_for("Quit the console?")
        term.keys("C-c")
        screen = term.wait_for("EXIT=0")
        assert "episode on eight-cups: 0 steps (not finished)" in screen, screen
    finally:
        term.close()


def test_the_screen_is_drawn_with_stderr_redirected(tmp_path):
    log = tmp_path / "stderr.log"
    term = Tmux(console_command(tmp_path, redirect=f"2>{log}"))
    try:
        screen = term.wait_for("plan: WASH:")
        assert " belief " in screen
        term.keys("q")
        term.wait_for("Quit the console?")
        term.keys("y")
        term.wait_for("EXIT=0")
        assert "\x1b[" not in log.read_text(errors="replace")  # the screen did not go to the log
    finally:
        term.close()


@pytest.mark.slow
def test_a_recording_drake_console_quits_with_the_summary_last(tmp_path):
    """Quitting `dishbot console --record FILE` in the Drake world: the summary is the last
    thing printed - no VTK or EGL line after it (a closed recorder used to keep the world
    alive until the interpreter exited, when VTK freed its EGL context from the wrong thread
    and printed a hundred `Unable to eglMakeCurrent` pairs)."""
    record = tmp_path / "quit.mcap"
    term = Tmux(f"{' '.join(DISHBOT)} console dirty-behind-clean --planner heuristic --record {record}; "
                "echo EXIT=$?; sleep 60", width=120, height=40)
    try:
        term.wait_for("waiting for the operator", timeout=240)
        term.keys("q")
        term.wait_for("Quit the console?")
        term.keys("y")
        term.wait_for("EXIT=", timeout=120)
        time.sleep(1.0)  # anything printed late by a destructor would land before EXIT= anyway
        printed = term.screen(history=True)
        after = printed[printed.rindex("episode on dirty-behind-clean"):]
        lines = [line for line in after.splitlines() if line.strip()]
        assert lines[0].startswith("episode on dirty-behind-clean: 0 steps (not finished)"), after
        assert lines[-2:] == [f"session recorded to {record} (0 steps)", "EXIT=0"], after
        assert not any(word in printed for word in ("vtk", "VTK", "eglMakeCurrent")), printed
        assert record.exists()
    finally:
        term.close()
