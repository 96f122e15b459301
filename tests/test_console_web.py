"""`dishbot console --web`: the console served on localhost through textual-serve, used from a
real headless browser (Debian's chromium, driven by tests/browser.py): the page starts a
console, a key typed in the browser approves a step, and the session file records it."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from console.web import child_command
from sessions.reader import read_session

ROOT = Path(__file__).resolve().parents[1]


def test_each_browser_connection_runs_the_same_console_without_the_web_options():
    command = child_command(["console", "dirty-behind-clean", "--web", "--web-port", "8123", "--seed", "3",
                             "--image", "sixel"])
    assert command.endswith("-m console console dirty-behind-clean --seed 3 --image halfblock")


def test_web_port_needs_web(capsys):
    from console.cli import main

    assert main(["console", "--env", "simulated", "--web-port", "8123"]) == 2
    assert "--web-port is an option of --web" in capsys.readouterr().err


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def wait_for_http(url: str, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.3)
    raise AssertionError(f"{url} never answered")


def key(browser, text: str) -> None:
    for kind in ("keyDown", "keyUp"):
        params = {"type": kind, "key": text}
        if kind == "keyDown":
            params["text"] = text
        browser.call("Input.dispatchKeyEvent", **params)


@pytest.mark.slow
def test_the_console_in_a_headless_browser(tmp_path):
    browser_module = pytest.importorskip("tests.browser", reason="tests/browser.py (the headless-Chromium "
                                                                 "driver of the Meshcat tests) is not here")
    try:
        chromium = browser_module.find_chromium()
    except browser_module.Unavailable as exc:
        pytest.skip(str(exc))
    port = free_port()
    record = tmp_path / "web.mcap"
    server = subprocess.Popen(
        [sys.executable, "-m", "console", "console", "--env", "simulated", "worked-example",
         "--planner", "heuristic", "--record", str(record), "--web", "--web-port", str(port)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        url = f"http://localhost:{port}/"
        wait_for_http(url)
        with browser_module.Browser(chromium, width=1200, height=800) as browser:
            browser.open(url)
            # the page's terminal connects and the console draws (xterm.js renders into a canvas)
            browser.wait_for("document.querySelector('canvas') !== null", timeout_s=120)
            from sessions.safefile import partial_path

            deadline = time.monotonic() + 120
            while not partial_path(record).exists() and time.monotonic() < deadline:
                time.sleep(0.3)  # the console started for this tab opens its session file
            assert partial_path(record).exists(), "no console was started for the browser"
            deadline = time.monotonic() + 90
            while True:  # until the console has drawn its screen in the page (not a blank page)
                shot = browser.screenshot(tmp_path / "web.png")
                if len({tuple(p) for p in shot.reshape(-1, 3)[::97]}) > 8 or time.monotonic() > deadline:
                    break
                time.sleep(1.0)
            assert len({tuple(p) for p in shot.reshape(-1, 3)[::97]}) > 8, "the page stayed blank"
            time.sleep(1.0)  # the first plan (a heuristic: instant)
            browser.evaluate("document.querySelector('.xterm-helper-textarea').focus(), true")
            key(browser, "a")  # approve the proposal (FINISH here), typed in the browser
            time.sleep(1.0)
            key(browser, "y")  # yes, finish (FINISH is always confirmed)
            time.sleep(2.0)
            key(browser, "q")
            time.sleep(0.5)
            key(browser, "y")
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                try:
                    session = read_session(str(record))
                    if session.summary is not None:
                        break
                except Exception:
                    pass
                time.sleep(0.5)
        session = read_session(str(record))
        assert session.summary is not None, "the console did not close its session"
        assert [(s.chooser, str(s.action)) for s in session.steps] == [("operator-approve", "FINISH")]
    finally:
        server.terminate()
        try:
            server.wait(10)
        except subprocess.TimeoutExpired:
            server.kill()
