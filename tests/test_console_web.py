"""`dishbot console --web`: the console served on localhost through textual-serve, used from a
real headless browser (Debian's chromium, driven by tests/browser.py): the page starts a
console and draws it (its text read from the bytes the page's terminal receives), keys typed
in the browser approve a step, and the session file records it. With the Drake world and
`--meshcat`, the console shows the Meshcat URL and a second browser on that page sees the
approved LIFT hold the cup up while the console shows the arm's phases."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

from console.web import child_command
from tests.browser import Browser, TerminalPage, WebConsole, free_port
from sessions.reader import read_session


def test_each_browser_connection_runs_the_same_console_without_the_web_options():
    command = child_command(["console", "dirty-behind-clean", "--web", "--web-port", "8123", "--seed", "3",
                             "--image", "sixel"])
    assert command.endswith("-m console console dirty-behind-clean --seed 3 --image halfblock")


def test_web_port_needs_web(capsys):
    from console.cli import main

    assert main(["console", "--env", "simulated", "--web-port", "8123"]) == 2
    assert "--web-port is an option of --web" in capsys.readouterr().err


@pytest.mark.parametrize("flags, tunnel", [
    ([], None),
    (["--meshcat"], 7000),
    (["--meshcat", "--port", "7123"], 7123),
    (["--meshcat", "--port", "0"], 0),
])
def test_web_prints_the_tunnel_to_the_console_and_its_meshcat(monkeypatch, capsys, flags, tunnel):
    import textual_serve.server

    from console.cli import main

    served = []

    class FakeServer:  # textual-serve's Server, not started: what the command asks of it
        def __init__(self, command, host, port, title):
            served.append((command, host, port))

        def serve(self):
            return None

    monkeypatch.setattr(textual_serve.server, "Server", FakeServer)
    port = free_port()
    assert main(["console", "dirty-behind-clean", "--web", "--web-port", str(port), *flags]) == 0
    err = capsys.readouterr().err
    (command, host, got_port), = served
    assert host == "localhost" and got_port == port and "--web" not in command
    (ssh,) = [line for line in err.splitlines() if "ssh -L" in line]
    expect = f"ssh -L {port}:localhost:{port}" + (f" -L {tunnel}:localhost:{tunnel}" if tunnel else "") + " "
    assert expect in ssh, ssh
    assert ("Meshcat address is in" in err) == (tunnel is not None)


def wait_for_summary(record: Path, timeout_s: float = 60.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            session = read_session(str(record))
            if session.summary is not None:
                return session
        except Exception:
            pass
        time.sleep(0.5)
    raise AssertionError(f"the console did not close its session {record}")


def quit_console(page: TerminalPage) -> None:
    page.key("q")
    time.sleep(0.5)
    page.key("y")


@pytest.mark.slow
def test_the_console_in_a_headless_browser(chromium, tmp_path):
    record = tmp_path / "web.mcap"
    server = WebConsole(["--env", "simulated", "worked-example", "--planner", "heuristic",
                         "--record", str(record)], tmp_path)
    try:
        server.wait_until_serving()
        said = server.output()
        assert f"serving the console at http://localhost:{server.port}" in said
        assert f"ssh -L {server.port}:localhost:{server.port} " in said
        with Browser(chromium, width=1200, height=800) as browser:
            page = TerminalPage(browser, server.url)
            from sessions.safefile import partial_path

            # a console was started for this tab: its session file is open, its panels drawn
            page.wait_for_text(r"waiting for the operator")
            assert partial_path(record).exists(), "no console was started for the browser"
            text = page.text()
            for title in ("status", "plan", "belief", "log", "reward"):
                assert title in text, f"panel {title!r} not drawn in the page"
            shot = browser.screenshot(tmp_path / "web.png")
            assert len({tuple(p) for p in shot.reshape(-1, 3)[::97]}) > 8, "the page stayed blank"
            mark = len(page.text())
            page.key("ctrl+c")  # Ctrl-C in the browser: the console's own quit question
            page.wait_for_text(r"Quit the console\?", after=mark, timeout_s=30)
            assert "ctrl+q" not in page.text()[mark:]
            time.sleep(0.5)
            page.key("n")
            page.wait_for_text(r"quit cancelled", after=mark, timeout_s=30)
            mark = len(page.text())
            page.key("a")  # approve the proposal (FINISH here), typed in the browser
            page.wait_for_text(r"(?i)finish", after=mark, timeout_s=30)
            time.sleep(1.0)
            page.key("y")  # yes, finish (FINISH is always confirmed)
            # the episode's summary in the page (not only in the server's terminal)
            page.wait_for_text(r"The episode is over", after=mark, timeout_s=30)
            summary = page.wait_for_text(r"episode on worked-example: 1 step \(finished\), total reward "
                                         r"[-+]\d+\.\d\d", after=mark, timeout_s=30)
            page.wait_for_text(r"step\s+1: FINISH", after=summary.start(), timeout_s=30)
            quit_console(page)  # q closes the summary and asks
            session = wait_for_summary(record)
        assert [(s.chooser, str(s.action)) for s in session.steps] == [("operator-approve", "FINISH")]
        assert f"{session.steps[0].total_reward:+.2f}" in summary.group(0)
    finally:
        server.stop()


@pytest.mark.slow
def test_the_documented_web_screenshot_waits_for_the_console(chromium, tmp_path):
    """docs/console.md's command for a screenshot of the web console: it waits until the
    console is ready (a plain `chromium --screenshot` captures textual-serve's splash), types
    the keys, and the PNG shows the console after them."""
    import numpy as np

    from docs.console_screenshot import web_screenshot
    from tests.browser import load_png

    out = tmp_path / "web.png"
    console_text = web_screenshot(out, ["--env", "simulated", "eight-cups", "--planner", "heuristic"], ["a"],
                                  r"1 WASH:cup1", (1000, 700))
    shot = load_png(out)
    assert shot.shape == (700, 1000, 3)
    # textual-serve's splash is its two background colours (#0c181f, #12232d: 99.6 % of a
    # plain `chromium --screenshot` of it); the console covers the page with its own
    splash = np.all(shot == (12, 24, 31), axis=-1) | np.all(shot == (18, 35, 45), axis=-1)
    assert splash.mean() < 0.1, f"the screenshot is textual-serve's splash ({splash.mean():.0%} of it)"
    assert "1 WASH:cup1" in console_text and "waiting for the operator" in console_text


def watch_height(viewer, model: str) -> float:
    """Start keeping the highest z (m, Drake's world frame) the Meshcat page has for the first
    body node of `model` (window.dishbotHighest), read after every command the page applies:
    sampling on a timer missed the lift on a loaded machine, where the page applies a burst of
    poses in one go between two timer ticks. Returns z now."""
    return viewer.evaluate(f"""(() => {{
        const node = () => Object.values(viewer.scene_tree.find(['drake', 'visualizer', '{model}']).children)[0].object;
        window.dishbotHighest = node().position.z;
        const apply = viewer.handle_command.bind(viewer);
        viewer.handle_command = (command) => {{
            apply(command);
            window.dishbotHighest = Math.max(window.dishbotHighest, node().position.z);
        }};
        return node().position.z;
    }})()""")


@pytest.mark.slow
def test_the_web_console_beside_its_live_meshcat_page(chromium, tmp_path):
    """The Drake world: the console in one browser, the Meshcat page it names in another;
    approving the planner's LIFT in the console lifts the cup on the Meshcat page, and the
    console's `--html` recording, written when it quits, replays the LIFT."""
    from tests.meshcat_page import MeshcatPage

    record, html = tmp_path / "drake.mcap", tmp_path / "drake.html"
    server = WebConsole(["dirty-behind-clean", "--planner", "pomdp", "--meshcat", "--port", "0",
                         "--record", str(record), "--html", str(html)], tmp_path)
    try:
        server.wait_until_serving()
        said = server.output()
        assert f"ssh -L {server.port}:localhost:{server.port} " in said and "Meshcat address is in" in said
        # The Meshcat page is read through its scene tree, never its pixels, so its browser
        # has a small window: swiftshader draws every frame of the moving arm in software
        # (chromium's GPU process: about 10 s of CPU here at the default 1280 x 800, 5 s so).
        with Browser(chromium, width=1400, height=800) as browser, \
                Browser(chromium, width=320, height=240) as viewer:
            page = TerminalPage(browser, server.url)
            url = page.wait_for_text(r"http://(localhost|127\.0\.0\.1):(\d+)")
            page.wait_for_text(r"waiting for the operator", after=url.end())
            plan = page.wait_for_text(r"LIFT:(obj\d+)", after=url.end(), timeout_s=10)
            viewer.open(url.group(0))
            MeshcatPage(viewer)
            models = viewer.evaluate("Object.keys(viewer.scene_tree.find(['drake', 'visualizer']).children)")
            assert {"front", "back", "table"} <= set(models), models
            rest = watch_height(viewer, "front")
            mark = len(page.text())
            page.key("a")  # approve the planner's LIFT
            deadline = time.monotonic() + 240
            while time.monotonic() < deadline and not partial_steps(record):
                time.sleep(0.2)
            highest = viewer.evaluate("window.dishbotHighest")
            phases = set(re.findall(r"\b(approach|descend|close|lift|observe|place|release|retreat|home)  sim",
                                    page.text()[mark:]))
            quit_console(page)
            session = wait_for_summary(record)
            # The recording the console wrote as it quit: the whole session, the cup held up
            # at the moment the lifted frame was taken.
            deadline = time.monotonic() + 60
            while not html.exists() and time.monotonic() < deadline:
                time.sleep(0.5)  # written as the console's episode closes
            assert html.exists(), server.output()
            outcome = session.steps[0].info["outcome"]
            viewer.open(html.as_uri())
            recording = MeshcatPage(viewer)
            assert recording.duration() >= outcome["lifted_time"]
            recording.seek(outcome["lifted_time"])
            held = viewer.evaluate(f"Object.values(viewer.scene_tree.find(['drake', 'visualizer', 'front'])"
                                   f".children)[0].object.position.z")
        assert held > rest + 0.1, f"the --html recording at the lifted frame has the cup at {held:.3f} m"
        assert [(s.chooser, str(s.action)) for s in session.steps] == [("operator-approve", plan.group(0))]
        assert session.meta["names"][plan.group(1)] == "front"      # the planner lifts the front cup
        step = session.steps[0]
        assert highest > rest + 0.05, (f"the Meshcat page never showed the cup held up ({rest:.3f} -> {highest:.3f} m; "
                                       f"grasp {step.grasp}, {step.info.get('outcome')})")
        from sessions.drake_env import DrakeEnvironment
        from planning.loop import _takes_progress

        if _takes_progress(DrakeEnvironment.execute):  # the motion-progress contract (CONTRACTS 2)
            assert {"approach", "lift"} <= phases, f"the console in the browser showed the phases {phases}"
    finally:
        server.stop()


def partial_steps(record: Path) -> int:
    """Steps finished in the recording so far (its partial file while the console runs)."""
    from sessions.safefile import partial_path

    try:
        return len(read_session(str(partial_path(record))).steps)
    except Exception:
        return 0
