"""The Meshcat options of `act`, `run` and `console`: one set of flags, one port rule
(scene/meshcat_server.py), one way to announce the server and to save the recording."""

from __future__ import annotations

import os
import sys
import time


def add_meshcat_arguments(parser, *, serve: bool = True) -> None:
    g = parser.add_argument_group("Meshcat (the Drake world in a web browser)")
    g.add_argument("--meshcat", action="store_true",
                   help="serve the Drake world live in Meshcat (on localhost; prints the URL and the "
                        "ssh -L line that reaches it from another machine)")
    g.add_argument("--html", metavar="FILE", default=None,
                   help="save the whole run as one standalone Meshcat recording (HTML: opens in a browser "
                        "with no server and no network; implies --meshcat)")
    from console.options import int_in

    g.add_argument("--port", type=int_in(0, 65535), default=None, metavar="N",
                   help="Meshcat's port: N in 1..65535, or 0 for any free port (default: the first free port from 7000 to 7099)")
    g.add_argument("--host", default=None, metavar="ADDR",
                   help="the address Meshcat listens on (default localhost; any other address shows the "
                        "page to the network)")
    if serve:
        g.add_argument("--serve", action="store_true",
                       help="after the run, keep serving Meshcat (with the run's animation) until Ctrl-C")


def validate_meshcat(args, *, inputs: tuple[str | None, ...] = ()) -> None:
    """Check the Meshcat flags before anything runs (UsageError, one line). `--html` turns
    on `--meshcat`. `inputs` are files the command reads or writes otherwise (never
    overwritten by the HTML)."""
    from planning.errors import UsageError
    from scene.meshcat_server import check_host, check_port

    if args.html is not None:
        args.meshcat = True
    for flag, given in (("--port", args.port is not None), ("--host", args.host is not None),
                        ("--serve", getattr(args, "serve", False))):
        if given and not args.meshcat:
            raise UsageError(f"{flag} is a Meshcat option: add --meshcat")
    check_port(args.port)
    if args.host is not None:
        check_host(args.host)
    if args.html is not None:
        from planning.safeio import check_output

        check_output(args.html, option="--html", force=bool(getattr(args, "force", False)), inputs=inputs)
        for other in inputs:  # also a file the run has yet to write (--record)
            if other and os.path.abspath(other) == os.path.abspath(args.html):
                raise UsageError(f"--html {args.html}: that is another file of this run ({other}); "
                                 "choose another name")


def start(args, command: str):
    """The Meshcat server the flags ask for (None without --meshcat); prints how to reach it
    on stderr."""
    if not args.meshcat:
        return None
    from scene.meshcat_server import DEFAULT_HOST, start_meshcat

    host = args.host or DEFAULT_HOST
    meshcat = start_meshcat(host, args.port)
    announce(meshcat, host, command)
    return meshcat


def announce(meshcat, host: str | None, command: str) -> None:
    from scene.meshcat_server import DEFAULT_HOST, reach_lines

    for line in reach_lines(meshcat, host or DEFAULT_HOST):
        print(f"dishbot {command}: {line}", file=sys.stderr)


def finish(meshcat, world, args, command: str) -> None:
    """After the run: publish the recording to the live page and save `--html`."""
    if meshcat is None or world is None:
        return
    from scene.meshcat_server import save_html

    world.publish_recording()
    if args.html:
        size = save_html(meshcat, args.html)
        print(f"dishbot {command}: wrote {args.html} ({size / 1e6:.1f} MB, the whole run; "
              "opens in a browser without a server)", file=sys.stderr)


def linger(meshcat, args, command: str) -> int:
    """At the end of a command whose run is complete: with --serve keep the server (and its
    page, with the run's animation) up until Ctrl-C or SIGTERM; otherwise say that it closes.
    The exit status, 0 either way: the signal that ends the wait is the only way out of
    --serve, and the run it follows was complete (an interrupt during the run itself is the
    command's 130 / 143, and it does not linger)."""
    if meshcat is None:
        return 0
    if not getattr(args, "serve", False):
        print(f"dishbot {command}: Meshcat closes now (--serve keeps it open)", file=sys.stderr)
        return 0
    sys.stdout.flush()
    print(f"dishbot {command}: serving Meshcat at {meshcat.web_url()} until Ctrl-C "
          "(replay the run under Animations in the page's controls)", file=sys.stderr, flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP (planning.errors.Terminated)
        from planning.errors import describe_interrupt

        print(f"dishbot {command}: Meshcat closed ({describe_interrupt(exc)}; the run was "
              "complete: exit status 0)", file=sys.stderr)
    return 0
