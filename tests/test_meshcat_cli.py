"""The Meshcat options of `act`, `run` and `console`: one port rule, one-line errors (exit 2),
localhost by default with the ssh -L line, `--html` checked before the run, `run --serve`."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from console.cli import main

ROOT = Path(__file__).resolve().parents[1]


def err_of(capsys, *argv) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


@pytest.fixture
def busy_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen()
    yield s.getsockname()[1]
    s.close()


@pytest.mark.parametrize("command", [
    ["act", "isolated-cup", "FINISH"],
    ["run", "isolated-cup", "--auto"],
    ["console", "isolated-cup"],
])
@pytest.mark.parametrize("flags,needle", [
    (["--meshcat", "--port", "-1"], "--port: must be a whole number in 0..65535, got '-1'"),
    (["--meshcat", "--port", "65536"], "--port: must be a whole number in 0..65535, got '65536'"),
    (["--meshcat", "--port", "70000"], "--port: must be a whole number in 0..65535, got '70000'"),
    (["--port", "7001"], "--port is a Meshcat option: add --meshcat"),
    (["--host", "0.0.0.0"], "--host is a Meshcat option: add --meshcat"),
    (["--meshcat", "--host", ""], "--host ''"),
])
def test_bad_meshcat_flags_are_one_line_errors(capsys, command, flags, needle):
    code, err = err_of(capsys, *command, *flags)
    assert code == 2
    assert err.startswith(f"dishbot {command[0]}: error: ") and needle in err, err
    assert err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize("command", [["act", "isolated-cup", "FINISH"], ["run", "isolated-cup", "--auto"]])
def test_a_port_in_use_is_a_one_line_error(capsys, busy_port, command):
    code, err = err_of(capsys, *command, "--meshcat", "--port", str(busy_port))
    assert code == 2
    line = [x for x in err.splitlines() if "error" in x]
    assert line == [f"dishbot {command[0]}: error: --port {busy_port}: Meshcat cannot listen on "
                    f"localhost:{busy_port} (in use by another program; --port 0 takes any free port)"]


def test_html_is_checked_before_the_run(capsys, tmp_path):
    existing = tmp_path / "old.html"
    existing.write_text("mine")
    record = tmp_path / "run.mcap"
    cases = [
        (["--html", str(existing)], "the file exists; pass --force to overwrite it"),
        (["--html", str(tmp_path)], "is a directory"),
        (["--html", str(tmp_path / "no" / "x.html")], "does not exist"),
        (["--html", str(record), "--record", str(record)], "that is another file of this run"),
    ]
    for flags, needle in cases:
        code, err = err_of(capsys, "run", "isolated-cup", "--auto", *flags)
        assert code == 2 and f"--html {flags[1]}: " in err and needle in err, err
    assert existing.read_text() == "mine" and not record.exists()
    code, err = err_of(capsys, "run", "eight-cups", "--auto", "--env", "simulated", "--html",
                       str(tmp_path / "x.html"))
    assert code == 2 and "--html needs the Drake world" in err
    code, err = err_of(capsys, "run", "eight-cups", "--auto", "--env", "simulated", "--serve")
    assert code == 2 and "--serve is a Meshcat option" in err


def test_reach_lines_name_the_url_and_the_tunnel():
    from scene.meshcat_server import reach_lines, start_meshcat

    meshcat = start_meshcat("localhost", 0)
    port = meshcat.port()
    url, tunnel = reach_lines(meshcat, "localhost")
    assert url == f"Meshcat at http://localhost:{port}"
    assert re.search(rf"ssh -L {port}:localhost:{port} \S+@\S+ +then open http://localhost:{port}$", tunnel), tunnel
    with urllib.request.urlopen(meshcat.web_url(), timeout=10) as page:
        assert page.status == 200 and b"meshcat" in page.read().lower()


def _sigint_as_in_a_terminal() -> None:
    """In the child: SIGINT at its default, as in a user's terminal. A test run started in the
    background (CI under nohup) inherits SIGINT ignored, and Python then never raises
    KeyboardInterrupt: the served page would stay up and this test would time out."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_run_records_html_and_serves_until_ctrl_c(tmp_path):
    """`run --meshcat --html F --serve`: the episode runs, F is written, the server stays up
    (its page answers) until SIGINT, and the run then exits 0."""
    html = tmp_path / "episode.html"
    cmd = [sys.executable, "-m", "console", "run", "isolated-cup", "--auto", "--planner", "heuristic",
           "--steps", "1", "--port", "0", "--html", str(html), "--serve"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"}, preexec_fn=_sigint_as_in_a_terminal)
    lines = []
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            if not line:
                break
            lines.append(line)
            if "until Ctrl-C" in line:
                break
        text = "".join(lines)
        assert "until Ctrl-C" in text, text
        url = re.search(r"Meshcat at (http://localhost:\d+)", text).group(1)
        assert re.search(r"ssh -L (\d+):localhost:\1 ", text)
        assert f"wrote {html}" in text and html.stat().st_size > 1_000_000
        time.sleep(1.0)
        assert proc.poll() is None  # still serving after the episode
        with urllib.request.urlopen(url, timeout=10) as page:
            assert page.status == 200
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "total reward" in out and "Meshcat closed" in err


def test_one_ssh_hint_for_meshcat_and_the_web_console(monkeypatch, capsys):
    """Meshcat and `console --web` print the same `ssh -L` line, from one function, with the
    real user name even where $USER is not set (a root shell without a login)."""
    import pwd

    import textual_serve.server

    from scene import meshcat_server
    from scene.meshcat_server import reach_lines, ssh_hint

    for name in ("USER", "LOGNAME", "LNAME", "USERNAME"):
        monkeypatch.delenv(name, raising=False)
    user = pwd.getpwuid(os.getuid()).pw_name
    host = meshcat_server._machine_name()
    assert ssh_hint([8000, 7000]) == (f"ssh -L 8000:localhost:8000 -L 7000:localhost:7000 "
                                      f"{user}@{host}  then open http://localhost:8000")

    class FakeMeshcat:
        def port(self):
            return 7001

        def web_url(self):
            return "http://localhost:7001"

    assert reach_lines(FakeMeshcat())[1] == f"from another machine: {ssh_hint([7001])}"

    class FakeServer:  # textual-serve's Server, not started
        def __init__(self, command, host, port, title):
            pass

        def serve(self):
            return None

    monkeypatch.setattr(textual_serve.server, "Server", FakeServer)
    with socket.socket() as s:
        s.bind(("localhost", 0))
        port = s.getsockname()[1]
    assert main(["console", "dirty-behind-clean", "--web", "--web-port", str(port)]) == 0
    err = capsys.readouterr().err
    assert f"dishbot console: from another machine: {ssh_hint([port])}\n" in err, err


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_the_signal_that_ends_a_serve_wait_after_a_complete_run_exits_0(signame, capsys):
    """`--serve` has no way out but Ctrl-C (or SIGTERM): ending its wait after a complete run
    is exit status 0, not 130 / 143 (a script must not read it as a failure). The run itself
    interrupted keeps 130 / 143: `run` returns before it lingers (tests/test_adversarial.py)."""
    import argparse
    import threading

    from console import cli, meshcat_cli

    class FakeMeshcat:
        def web_url(self):
            return "http://localhost:7001"

    signum = getattr(signal, signame)
    before = signal.signal(signum, signal.default_int_handler if signame == "SIGINT" else cli._raise_terminated)
    timer = threading.Timer(0.3, signal.pthread_kill, (threading.main_thread().ident, signum))
    try:
        timer.start()
        code = meshcat_cli.linger(FakeMeshcat(), argparse.Namespace(serve=True), "run")
    finally:
        timer.cancel()
        signal.signal(signum, before)
    assert code == 0
    err = capsys.readouterr().err
    assert "Meshcat closed" in err and "exit status 0" in err, err
