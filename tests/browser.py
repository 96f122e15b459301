"""A real browser for the tests: Debian's `chromium`, headless, software WebGL.

`find_chromium()` returns the executable, installing the Debian package first when it is
missing and we are root (the set-up the brief asks for); otherwise it raises `Unavailable`
with the reason, which the `chromium` fixture in conftest.py turns into a skip.
`Browser(chromium)` drives it over the DevTools protocol (a pipe, no extra packages): open
a page (a file:// recording or a live http://localhost server), wait until a JavaScript
condition holds, take a screenshot. `load_png(path)` reads a PNG as an (H, W, 3) array.
`TerminalPage(browser, url)` is a page of `dishbot console --web` (textual-serve): the text
its terminal was sent, waiting for a pattern in it, keys typed into it (Ctrl-C too) - what
the web console's tests and `docs/console_screenshot.py --web` use.

Flags: swiftshader renders WebGL without a GPU or display (seen working in
shared/notes/drake.md); the rest keep a test browser off the network and away from the
user's profile (a fresh --user-data-dir each time).
"""

from __future__ import annotations

import base64
import json
import os
import re
import select
import shutil
import subprocess
import socket
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "chromium"
NAMES = ("chromium", "chromium-browser")
INSTALL_TIMEOUT_S = 600
INSTALL_LOCK = os.path.join(tempfile.gettempdir(), "dishbot-chromium-install.lock")   # one installer at a time

FLAGS = (
    "--headless=new", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
    "--disable-quic", "--disable-default-apps", "--disable-extensions", "--mute-audio", "--hide-scrollbars",
)


class Unavailable(RuntimeError):
    """No headless browser here, and none could be installed (the message says why)."""


def _which() -> str | None:
    for name in NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def find_chromium(install: bool = True) -> str:
    """The chromium executable; installs Debian's package when missing and we are root."""
    path = _which()
    if path:
        return path
    if not install:
        raise Unavailable("chromium is not installed")
    if os.name != "posix" or os.geteuid() != 0:
        raise Unavailable("chromium is not installed and installing it needs root: apt-get install chromium")
    if shutil.which("apt-get") is None:
        raise Unavailable("chromium is not installed and this system has no apt-get")
    import fcntl

    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    # The suite's workers ask at the same time; two apt-gets side by side fail on dpkg's lock
    # (seen on a fresh machine: both browser tests skipped). So one installs while the others
    # wait on this lock and then find it installed; apt itself waits for any other dpkg user.
    wait = [f"-oDPkg::Lock::Timeout={INSTALL_TIMEOUT_S}"]
    with open(INSTALL_LOCK, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        path = _which()
        if path:
            return path
        try:
            for cmd in (["apt-get", *wait, "update", "-qq"], ["apt-get", *wait, "install", "-y", "-qq", PACKAGE]):
                r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=INSTALL_TIMEOUT_S)
                if r.returncode != 0:
                    tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or ["no output"]
                    raise Unavailable(f"{' '.join(cmd)} failed (exit {r.returncode}): {tail[0]}")
        except subprocess.TimeoutExpired as exc:
            raise Unavailable(f"installing chromium took over {INSTALL_TIMEOUT_S} s") from exc
    path = _which()
    if not path:
        raise Unavailable("apt-get installed chromium but no chromium executable is on PATH")
    return path


def _pipe_above_4() -> tuple[int, int]:
    """os.pipe() with both ends above fd 4, so that dup2-ing them onto 3 and 4 in the child
    neither clobbers the other end nor is a no-op that keeps the close-on-exec flag."""
    import fcntl

    ends = []
    for fd in os.pipe():
        ends.append(fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10))
        os.close(fd)
    return ends[0], ends[1]


class Browser:
    """One headless chromium driven over the DevTools protocol on a pipe (stdlib only).

    `open(url)` loads a page, `wait_for(js)` polls a JavaScript expression until it is
    truthy (so a test waits for what it needs, not for a fixed time), `evaluate(js)` returns
    a value, `screenshot(png)` saves the page as PNG and returns it as an (H, W, 3) array.
    Use as a context manager; the browser and its fresh profile are gone on exit."""

    def __init__(self, chromium: str, *, width: int = 1280, height: int = 800) -> None:
        self.width, self.height = width, height
        self._profile = tempfile.TemporaryDirectory(prefix="dishbot-chromium-")
        to_child_r, self._to_child = _pipe_above_4()
        self._from_child, from_child_w = _pipe_above_4()

        def fds() -> None:  # the protocol's pipe: the browser reads fd 3 and writes fd 4
            os.dup2(to_child_r, 3)
            os.dup2(from_child_w, 4)

        cmd = [chromium, *FLAGS, "--remote-debugging-pipe", f"--user-data-dir={self._profile.name}",
               f"--window-size={width},{height}", "about:blank"]
        self._proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, preexec_fn=fds, close_fds=False)
        # (close_fds=False: Python's own descriptors are not inherited anyway (PEP 446); the
        # dup2'ed 3 and 4 are, which close_fds would shut before the exec.)
        os.close(to_child_r)
        os.close(from_child_w)
        self._buf = b""
        self._next_id = 0
        self.events: list[dict] = []          # the protocol events named in `watch`
        self.watch: set[str] = set()
        self._session = None
        try:
            target = self._call("Target.createTarget", url="about:blank")["targetId"]
            self._session = self._call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
            self.call("Page.enable")
            self.call("Emulation.setDeviceMetricsOverride", width=width, height=height,
                      deviceScaleFactor=1, mobile=False)
        except BaseException:
            self.close()
            raise

    # -- protocol
    def _send(self, msg: dict) -> None:
        data = json.dumps(msg).encode() + b"\0"
        while data:
            data = data[os.write(self._to_child, data):]

    def _receive(self, deadline: float) -> dict:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._from_child], [], [], left)[0]:
                raise TimeoutError("chromium did not answer in time")
            chunk = os.read(self._from_child, 1 << 20)
            if not chunk:
                raise RuntimeError(f"chromium exited (status {self._proc.poll()})")
            self._buf += chunk
        raw, _, self._buf = self._buf.partition(b"\0")
        return json.loads(raw)

    def _call(self, method: str, timeout_s: float = 60.0, session: str | None = None, **params):
        self._next_id += 1
        msg = {"id": self._next_id, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        self._send(msg)
        deadline = time.monotonic() + timeout_s
        while True:
            reply = self._receive(deadline)
            if reply.get("method") in self.watch:
                self.events.append(reply)
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error'].get('message')}")
                return reply.get("result", {})

    def call(self, method: str, timeout_s: float = 60.0, **params):
        """A DevTools command on the page."""
        return self._call(method, timeout_s, self._session, **params)

    # -- pages
    def record_requests(self) -> None:
        """From now on keep every request the page makes (see `requested_urls`)."""
        self.watch.add("Network.requestWillBeSent")
        self.call("Network.enable")

    def requested_urls(self) -> list[str]:
        return [e["params"]["request"]["url"] for e in self.events if e["method"] == "Network.requestWillBeSent"]

    def open(self, url: str, timeout_s: float = 60.0) -> None:
        self.call("Page.navigate", timeout_s, url=url)
        self.wait_for("document.readyState === 'complete'", timeout_s)

    def evaluate(self, js: str, timeout_s: float = 60.0):
        r = self.call("Runtime.evaluate", timeout_s, expression=js, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in r:
            raise RuntimeError(f"{js[:60]}...: {r['exceptionDetails'].get('text')}")
        return r.get("result", {}).get("value")

    def wait_for(self, js: str, timeout_s: float = 60.0, poll_s: float = 0.25):
        """Poll `js` until it gives a truthy value (returned); TimeoutError naming it otherwise."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                value = self.evaluate(js, max(1.0, deadline - time.monotonic()))
            except RuntimeError:  # e.g. the page is (re)loading and its scripts are not there yet
                value = None
            if value:
                return value
            if time.monotonic() > deadline:
                raise TimeoutError(f"waited {timeout_s:.0f} s for: {js}")
            time.sleep(poll_s)

    def screenshot(self, png: str | Path | None = None):
        """The page as an (H, W, 3) uint8 RGB array; also saved to `png` when given."""
        import cv2
        import numpy as np

        data = base64.b64decode(self.call("Page.captureScreenshot", 120.0, format="png")["data"])
        if png is not None:
            Path(png).write_bytes(data)
        bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        return bgr[:, :, ::-1].copy()

    def close(self) -> None:
        if self._proc.poll() is None:
            try:
                self._call("Browser.close", 10.0)
            except Exception:
                pass
            try:
                self._proc.wait(10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        for fd in (self._to_child, self._from_child):
            try:
                os.close(fd)
            except OSError:
                pass
        self._profile.cleanup()

    def __enter__(self) -> "Browser":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def load_png(path: str | Path):
    """(H, W, 3) uint8 RGB of a PNG file."""
    import cv2

    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise RuntimeError(f"{path}: not a readable PNG")
    return bgr[:, :, ::-1].copy()


# Kept before the page's own scripts run: every byte the page's terminal (xterm.js) receives
# on textual-serve's websocket, decoded, in window.dishbotTerminal.
CAPTURE_TERMINAL = """(() => {
    const Base = window.WebSocket, decoder = new TextDecoder();
    window.dishbotTerminal = '';
    window.WebSocket = class extends Base {
        constructor(...args) {
            super(...args);
            this.addEventListener('message', e => {
                if (typeof e.data !== 'string')
                    window.dishbotTerminal += decoder.decode(new Uint8Array(e.data), {stream: true});
            });
        }
    };
})()"""
ESCAPES = re.compile(r"\x1b(\[[0-9;?<>=]*[ -/]*[@-~]|\][^\x07\x1b]*(\x07|\x1b\\)|[PX^_][^\x1b]*\x1b\\|[@-Z\\-_])")


class TerminalPage:
    """The console's page in the browser: what its terminal shows, and keys typed into it."""

    def __init__(self, browser, url: str) -> None:
        self.b = browser
        browser.call("Page.addScriptToEvaluateOnNewDocument", source=CAPTURE_TERMINAL)
        browser.open(url)
        # the page's terminal connects and the console draws (xterm.js renders into a canvas)
        browser.wait_for("document.querySelector('canvas') !== null", timeout_s=120)

    def text(self) -> str:
        """Everything the terminal was sent so far, without the escape sequences."""
        return ESCAPES.sub(" ", self.b.evaluate("window.dishbotTerminal") or "")

    def wait_for_text(self, pattern: str, after: int = 0, timeout_s: float = 180.0) -> re.Match:
        """The first match of `pattern` in the terminal's text from offset `after` on."""
        deadline = time.monotonic() + timeout_s
        rx = re.compile(pattern)
        while True:
            m = rx.search(self.text(), after)
            if m:
                return m
            if time.monotonic() > deadline:
                raise AssertionError(f"the console in the browser never showed {pattern!r}; "
                                     f"its last text: {self.text()[-800:]!r}")
            time.sleep(0.3)

    def key(self, text: str) -> None:
        """Type one key: a character (`a`), or `ctrl+X` for a control key (`ctrl+c`)."""
        self.b.evaluate("document.querySelector('.xterm-helper-textarea').focus(), true")
        ctrl = text.startswith("ctrl+")
        char = text.removeprefix("ctrl+")
        for kind in ("keyDown", "keyUp"):
            params = {"type": kind, "key": char}
            if ctrl:  # as a keyboard sends it: xterm.js turns ctrl+c into ^C (\x03) for the console
                params.update(modifiers=2, code=f"Key{char.upper()}", windowsVirtualKeyCode=ord(char.upper()))
            elif kind == "keyDown":
                params["text"] = text
            self.b.call("Input.dispatchKeyEvent", **params)

    def wait_until_ready(self, pattern: str = r"waiting for the operator", timeout_s: float = 180.0) -> None:
        """Until the console in the page has drawn `pattern` (by default its status panel's
        "waiting for the operator": the first plan is on screen) and then a moment for the
        page to paint it (xterm.js draws on its next animation frame)."""
        self.wait_for_text(pattern, timeout_s=timeout_s)
        time.sleep(1.0)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


class WebConsole:
    """`dishbot console ... --web` on a free port, its output in a file (read on failure)."""

    def __init__(self, args: list[str], folder: Path) -> None:
        self.port = free_port()
        self.url = f"http://localhost:{self.port}/"
        self.log = Path(folder) / "server.log"
        self._out = self.log.open("w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "console", "console", *args, "--web", "--web-port", str(self.port)],
            cwd=ROOT, stdout=self._out, stderr=subprocess.STDOUT, text=True)

    def output(self) -> str:
        return self.log.read_text()

    def wait_until_serving(self, timeout: float = 120.0) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise AssertionError(f"console --web exited ({self.proc.returncode}): {self.output()}")
            try:
                with urllib.request.urlopen(self.url, timeout=2) as r:
                    if r.status == 200:
                        return
            except OSError:
                time.sleep(0.3)
        raise AssertionError(f"{self.url} never answered; console --web said: {self.output()}")

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._out.close()
