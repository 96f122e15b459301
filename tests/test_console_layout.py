"""The console's layout at the smallest supported terminal (80x24) and a large one (160x45),
through Textual's pilot: the footer shows every key that matters (quit and help first), the
camera image is usable and zoom shows it on the whole screen, centred, with its legend, the
help text never re-wraps, every panel title fits, and Ctrl-C opens the console's own quit
dialog (not Textual's "press ctrl+q" notice)."""

from __future__ import annotations

import numpy as np
import pytest

from console.app import OperatorApp, ReplayApp
from console.widgets.camera import CameraView
from console.widgets.dialogs import Confirm, HelpScreen
from sessions.reader import read_session
from sessions.setup import open_episode

from tests.helpers import run_async
from tests.test_console_small import screen_rows, settle

SIZES = [(80, 24), (160, 45)]


def camera_png() -> bytes:
    """A 640x480 camera-like frame (the Drake world's size): a gradient with two 'cups'."""
    import cv2

    h, w = 480, 640
    y, x = np.mgrid[0:h, 0:w]
    rgb = np.stack([(x * 255 // w), (y * 255 // h), np.full_like(x, 90)], axis=-1).astype(np.uint8)
    rgb[200:330, 200:280] = (240, 240, 240)
    rgb[180:300, 380:460] = (60, 160, 60)
    ok, data = cv2.imencode(".png", rgb[:, :, ::-1])
    assert ok
    return data.tobytes()


PERCEPTION = {"ids": ["front", "back"], "lifted": None,
              "objects": [{"index": 0, "ratio": 0.0, "occluders": {}, "observed": "clean"},
                          {"index": 1, "ratio": 0.62, "occluders": {"0": 90}, "observed": "dirty"}]}


def camera_app(planner: str = "heuristic") -> OperatorApp:
    """The operator console with a camera frame and its legend (two objects), on the simulated
    dynamics (fast): the layout is the Drake world's."""
    episode = open_episode(env="simulated", source="worked-example", planner=planner, params={},
                           seed=0, steps=10)
    episode.frame_png = camera_png()
    episode.meta["initial_perception"] = PERCEPTION
    return OperatorApp(episode, planner=planner, params={})


def footer_row(app) -> str:
    """The footer's text, its spacing made single (wide terminals space the keys out)."""
    return " ".join(screen_rows(app)[-1].split())


def drawn_image(view: CameraView) -> tuple[int, int, int, int]:
    """(left pad, top pad, width, height) in cells of the image the half-block view draws."""
    lines = view._ensure_lines()
    rows = [i for i, line in enumerate(lines) if any(seg.style is not None for seg in line)]
    assert rows, "no image drawn"
    first = lines[rows[0]]
    pad = sum(len(seg.text) for seg in first if seg.style is None and not seg.text.strip())
    width = sum(seg.cell_length for seg in first) - pad
    return pad, rows[0], width, len(rows)


@pytest.mark.parametrize("size", SIZES)
@run_async
async def test_the_footer_shows_every_key_quit_and_help_first(size, tmp_path):
    app = camera_app()
    async with app.run_test(size=size) as pilot:
        await settle(app, pilot)
        footer = footer_row(app)
        assert footer.startswith("q quit ? help"), footer
        shown = [b for b in app.BINDINGS if b.show]
        for b in shown:
            assert f"{b.key_display or b.key} {b.description}" in footer, (b, footer)
        assert footer.index("? help") < footer.index("a approve")
        await pilot.press("tab")  # a focused widget's own keys do not push ours off the footer
        await pilot.pause()
        assert all(f"{b.key_display or b.key} {b.description}" in footer_row(app) for b in shown), footer_row(app)
    session = recorded_session(tmp_path)
    replay = ReplayApp(session)
    async with replay.run_test(size=size) as pilot:
        for _ in range(20):  # the footer is drawn once the bindings are known
            await pilot.pause()
            if footer_row(replay):
                break
        footer = footer_row(replay)
        assert footer.startswith("q quit ? help"), footer
        for b in [b for b in replay.BINDINGS if b.show]:
            display = replay.get_key_display(b)
            assert f"{display} {b.description}" in footer, (b, footer)


def recorded_session(tmp_path):
    path = str(tmp_path / "s.mcap")
    episode = open_episode(env="simulated", source="worked-example", planner="heuristic", params={},
                           seed=0, steps=10, record=path)
    with episode:
        episode.step()
    return read_session(path)


@pytest.mark.parametrize("size", SIZES)
@run_async
async def test_the_camera_is_usable_and_every_title_fits(size):
    app = camera_app()
    async with app.run_test(size=size) as pilot:
        await settle(app, pilot)
        camera = app.query_one("#camera")
        pad, top, width, height = drawn_image(app.query_one("#camera-image"))
        if size == (80, 24):
            # the 16x6 cells: now about twice that each way; the legend is left to zoom
            # (the belief table has the same observations) and the title says so
            assert width >= 28 and height >= 10, (width, height)
            assert not camera.legend_shown and "z: legend" in camera.border_title
        else:
            assert width >= 60 and height >= 22, (width, height)
            assert camera.legend_shown and app.query_one("#camera-legend").region.height >= 3
        rows = screen_rows(app)
        for panel in app.query("#camera, #status, #plan, #belief, #log, #reward"):
            title = str(panel.border_title)
            top_row = rows[panel.region.y][panel.region.x:panel.region.right]
            assert title in top_row and "…" not in top_row, (panel.id, title, top_row)


@pytest.mark.parametrize("size", SIZES)
@run_async
async def test_zoom_fills_the_screen_centred_with_its_legend(size):
    app = camera_app()
    async with app.run_test(size=size) as pilot:
        await settle(app, pilot)
        await pilot.press("z")
        await settle(app, pilot)
        camera = app.query_one("#camera")
        width, height = size
        assert (camera.region.x, camera.region.y, camera.region.width) == (0, 0, width)
        assert camera.region.height == height - 1  # all but the footer
        legend = app.query_one("#camera-legend")
        assert camera.legend_shown and legend.region.height >= 3
        assert legend.region.right <= width and legend.region.bottom <= height - 1
        text = "\n".join(screen_rows(app))
        assert "front" in text and "back" in text and "0.62" in text  # the legend's rows
        view = app.query_one("#camera-image")
        assert view.region.right <= width and view.region.bottom <= height - 1
        pad, top, w, h = drawn_image(view)
        # centred in its part of the screen, nothing cut: the margins differ by one cell at most
        assert abs(pad - (view.size.width - pad - w)) <= 1 and abs(top - (view.size.height - top - h)) <= 1
        assert w <= view.size.width and h <= view.size.height
        assert w >= 0.9 * view.size.width or h >= 0.9 * view.size.height  # it fills one way
        await pilot.press("z")
        await settle(app, pilot)
        assert camera.region.width < width


@pytest.mark.parametrize("size", SIZES)
@run_async
async def test_the_help_is_written_for_the_width(size, tmp_path):
    for app in (camera_app(), ReplayApp(recorded_session(tmp_path))):
        async with app.run_test(size=size) as pilot:
            await settle(app, pilot)
            await pilot.press("question_mark")
            await pilot.pause()
            assert isinstance(app.screen, HelpScreen)
            text = app.help_text()
            body = app.screen.query_one(".question")
            assert body.size.height == len(text.splitlines()), "the help text re-wrapped"
            rows = screen_rows(app)
            box = app.screen.query_one(".dialog").region
            visible = [line for line in text.splitlines()[: box.height - 4] if line.strip()]
            for line in visible:  # each line whole on one row of the screen
                assert any(line in row for row in rows), (line, "\n".join(rows))


@run_async
async def test_ctrl_c_opens_the_consoles_quit_dialog():
    """Keys, not layout: at the smallest size only (160x45 ran here too, the same keys)."""
    app = camera_app()
    async with app.run_test(size=SIZES[0]) as pilot:
        await settle(app, pilot)
        await pilot.press("ctrl+c")
        await pilot.pause()
        assert isinstance(app.screen, Confirm) and app.screen.role == "quit"
        assert "Quit the console?" in app.screen.question
        assert not any("ctrl+q" in str(n.message) for n in app._notifications)  # not Textual's notice
        await pilot.press("n")
        await pilot.pause()
        assert not isinstance(app.screen, Confirm)
        await pilot.press("question_mark")  # from another dialog: it closes, the question opens
        await pilot.pause()
        await pilot.press("ctrl+c")
        await pilot.pause()
        assert isinstance(app.screen, Confirm) and app.screen.role == "quit"
        await pilot.press("ctrl+c")  # twice: quit
        await pilot.pause()
    assert app.return_code == 0


@run_async
async def test_ctrl_c_quits_a_replay_as_q_does(tmp_path):
    app = ReplayApp(recorded_session(tmp_path))
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        await pilot.press("ctrl+c")
        await pilot.pause()
    assert app.return_code == 0


@run_async
async def test_the_summary_at_the_end_fits_each_line_on_one_row():
    episode = open_episode(env="simulated", source="eight-cups", planner="heuristic", params={},
                           seed=0, steps=10)
    app = OperatorApp(episode, planner="heuristic", params={})
    async with app.run_test(size=SIZES[0]) as pilot:
        await settle(app, pilot)
        await pilot.press("space")
        for _ in range(40):
            await settle(app, pilot)
            if app.done:
                break
        await pilot.pause()
        from console.widgets.dialogs import SummaryScreen

        assert isinstance(app.screen, SummaryScreen) and app.screen.text == app.summary_text()
        for size in SIZES:
            await pilot.resize_terminal(*size)
            await pilot.pause()
            await pilot.pause()
            body = app.screen.query_one("#summary-text")
            shown = app.screen.fitted(body.size.width).splitlines()
            assert len(shown) == len(app.screen.text.splitlines()) == body.size.height  # no re-wrap
            rows = screen_rows(app)
            for line in shown[: app.screen.query_one(".dialog").region.height - 6]:
                assert any(line in row for row in rows), (line, "\n".join(rows))
