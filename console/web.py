"""`dishbot console --web`: the same console served to a web browser on localhost, through
textual-serve (https://github.com/Textualize/textual-serve).

textual-serve serves a page with a terminal (xterm.js) and, for every browser connection,
starts the console command as a child process with Textual's web driver; the page and the
child talk over a websocket. So each browser tab is its own console and its own episode
(with `--record FILE`, the second tab finds the file taken). The server listens on
localhost only; from another machine use the printed `ssh -L` line.
"""

from __future__ import annotations

import os
import shlex
import socket
import sys

DEFAULT_PORT = 8000
WEB_DRIVER = "textual.drivers.web_driver:WebDriver"


def under_web_driver() -> bool:
    """This process is a console that textual-serve started for a browser."""
    return os.environ.get("TEXTUAL_DRIVER", "") == WEB_DRIVER


def child_command(argv: list[str]) -> str:
    """The console command each browser connection runs: the same arguments without the web
    options (and half-block images: the browser's terminal speaks no image protocol)."""
    out, skip = [], False
    for arg in argv:
        if skip:
            skip = False
            continue
        if arg == "--web":
            continue
        if arg == "--web-port":
            skip = True
            continue
        if arg.startswith("--web-port=") or arg.startswith("--image"):
            skip = arg == "--image"
            continue
        out.append(arg)
    return shlex.join([sys.executable, "-m", "console", *out, "--image", "halfblock"])


def check_port(port: int) -> None:
    from planning.errors import UsageError

    if not 1 <= port <= 65535:
        raise UsageError(f"--web-port must be between 1 and 65535, got {port}")
    with socket.socket() as s:
        try:
            s.bind(("localhost", port))
        except OSError as exc:
            raise UsageError(f"--web-port {port}: cannot listen on localhost:{port} "
                             f"({exc.strerror or exc}); choose another port") from None


def serve(argv: list[str], port: int, meshcat_port: int | None = None) -> int:
    """Serve the console on http://localhost:PORT until Ctrl-C. `meshcat_port`: the port the
    first tab's Meshcat (on localhost) takes, 0 when it is any free port, None without one."""
    from textual_serve.server import Server

    check_port(port)
    command = child_command(argv)
    url = f"http://localhost:{port}"
    print(f"dishbot console: serving the console at {url} (each browser tab is its own episode); "
          "Ctrl-C stops", file=sys.stderr)
    from scene.meshcat_server import ssh_hint

    # each tab's Meshcat is a localhost server too: the first tab's takes meshcat_port
    print(f"dishbot console: from another machine: {ssh_hint([port, meshcat_port])}", file=sys.stderr)
    if meshcat_port is not None:
        print("dishbot console: each tab's Meshcat address is in its console's status panel"
              + ("" if meshcat_port else " (--port 0: tunnel the port shown there)"), file=sys.stderr)
    sys.stderr.flush()
    server = Server(command, host="localhost", port=port, title="dishbot console")
    try:
        server.serve()
    except KeyboardInterrupt:
        pass
    return 0
