"""Meshcat for dishbot: one rule for host and port, the default view, standalone recordings.

The rule, the same for `act`, `run` and `console`:
- The server listens on localhost unless `--host` asks for another address.
- No `--port`: Drake's rule, the first free port from 7000 to 7099 (a stable address to
  bookmark or tunnel). `--port 0`: any free port the system picks. `--port N` (1-65535):
  exactly N, or a one-line error if N is taken. Anything else is an error (exit 2) -
  never silently another port, never Drake's assertion.
- The live page shows the scene as it moves (MeshcatVisualizer publishes the poses while it
  records, scene/world.py); `save_html` writes the recorded animation as one standalone
  HTML file that needs no server and no network.
"""

from __future__ import annotations

import getpass
import socket

from planning.errors import UsageError

DEFAULT_HOST = "localhost"
LOCAL_HOSTS = ("localhost", "127.0.0.1", "::1")
DRAKE_PORTS = (7000, 7099)          # what Drake tries when no port is given
MAX_PORT = 65535

# The default view: from the front right of the table and well above it (about 45 degrees
# down, so the inside of the dishwasher shows), the arm on the left, the cups in the middle.
VIEW_CAMERA = (1.05, -0.95, 1.0)
VIEW_TARGET = (0.3, -0.22, 0.05)


def check_port(port: int | None) -> None:
    """None (Drake's 7000-7099), 0 (any free port) or 1..65535; UsageError otherwise."""
    if port is None:
        return
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= MAX_PORT:
        raise UsageError(f"--port {port}: a port is 0 (any free port) or 1 to {MAX_PORT}")


def check_host(host: str) -> None:
    if not host or any(c.isspace() for c in host):
        raise UsageError(f"--host {host!r}: give an address or a host name, e.g. localhost")


def start_meshcat(host: str = DEFAULT_HOST, port: int | None = None):
    """A Meshcat server on `host`:`port` (rule in the module docstring). UsageError (one
    line) when the address cannot be served. The world sets the default view on it."""
    check_port(port)
    check_host(host)
    from pydrake.geometry import Meshcat, MeshcatParams

    params = MeshcatParams(host=host) if port is None else MeshcatParams(host=host, port=port)
    try:
        meshcat = Meshcat(params)
    except RuntimeError as exc:  # Drake: "Meshcat failed to open a websocket port."
        if port is None:
            raise UsageError(f"Meshcat: no free port from {DRAKE_PORTS[0]} to {DRAKE_PORTS[1]} on {host} "
                             "(--port 0 takes any free port)") from exc
        why = "in use by another program" if port else "no free port"
        if 0 < port < 1024:
            why += ", or needs privileges"
        raise UsageError(f"--port {port}: Meshcat cannot listen on {host}:{port} ({why}; "
                         "--port 0 takes any free port)") from exc
    return meshcat


def set_default_view(meshcat) -> None:
    meshcat.SetCameraPose(list(VIEW_CAMERA), list(VIEW_TARGET))


def is_local(host: str) -> bool:
    return host in LOCAL_HOSTS


def reach_lines(meshcat, host: str = DEFAULT_HOST) -> list[str]:
    """What to print so a user can open the page: the URL and, for a localhost server, the
    `ssh -L` tunnel that reaches it from another machine."""
    port = meshcat.port()
    if not is_local(host):
        return [f"Meshcat at http://{socket.gethostname()}:{port} (listening on {host}: "
                "anyone who can reach this machine's port sees the scene)"]
    return [f"Meshcat at {meshcat.web_url()}", f"from another machine: {ssh_hint([port])}"]


def ssh_hint(ports, open_port: int | None = None) -> str:
    """The one `ssh -L` line of every dishbot server on localhost (Meshcat, `console --web`):
    `ssh -L P:localhost:P ... USER@HOST  then open http://localhost:P`, with this machine's
    real user and host names where they are known (`$USER`/`$LOGNAME` or the password
    database; the FQDN when the host has one)."""
    ports = [int(p) for p in ports if p]
    tunnels = " ".join(f"-L {p}:localhost:{p}" for p in ports)
    shown = ports[0] if open_port is None else open_port
    return f"ssh {tunnels} {user_name()}@{_machine_name()}  then open http://localhost:{shown}"


def user_name() -> str:
    """This process's user name as ssh wants it (`USER` when nothing knows it)."""
    try:
        return getpass.getuser()
    except Exception:  # noqa: BLE001 - no name in the environment nor in the password database
        return "USER"


def _machine_name() -> str:
    """This machine's name as another machine would use it (the FQDN when it has one)."""
    name = socket.gethostname() or "THIS-MACHINE"
    fqdn = socket.getfqdn(name)
    return fqdn if "." in fqdn and not fqdn.startswith("localhost") else name


def save_html(meshcat, path: str) -> int:
    """Write Meshcat's standalone HTML (scene + published recording) to `path` atomically
    (planning.safeio.write_atomic); returns its size in bytes."""
    from planning.safeio import write_atomic

    html = meshcat.StaticHtml().encode("utf-8")
    write_atomic(path, html, what="the Meshcat recording")
    return len(html)
