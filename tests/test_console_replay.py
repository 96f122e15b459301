"""Pilot tests of the replay mode on a session recorded with the simulated environment."""

from __future__ import annotations

import asyncio

import pytest

from console.app import ReplayApp
from sessions.reader import read_session
from sessions.setup import open_episode

from tests.helpers import run_async

SIZE = (120, 40)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("replay") / "eight.mcap")
    episode = open_episode(env="simulated", source="eight-cups", planner="heuristic", params={},
                           seed=0, steps=10, record=path)
    with episode:
        episode.run_auto()
    return path


def location(app, object_id: str) -> str:
    return str(app.query_one("#belief").get_cell(object_id, "location"))


@run_async
async def test_replay_steps_forward_and_back(recorded):
    session = read_session(recorded)
    first = session.steps[0]
    target = first.action.target
    app = ReplayApp(session, rate=1.0, start_paused=True)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert app.position == 0 and not app.playing
        assert location(app, target) == "table"
        assert f"next {first.action}" in str(app.query_one("#plan-head").render())
        await pilot.press("right")
        await pilot.pause()
        assert app.position == 1 and location(app, target) == "dishwasher"
        assert (target, "location") in app.query_one("#belief").changed
        await pilot.press("left")
        await pilot.pause()
        assert app.position == 0 and location(app, target) == "table"
        await pilot.press("left")  # at the start: refused with a message
        await pilot.pause()
        assert app.position == 0 and "at the start" in app.query_one("#log").lines_text[-1]
        # the button runs the same action as the key
        await pilot.click("#replay-forward")
        await pilot.pause()
        assert app.position == 1


@run_async
async def test_replay_jump_and_play_to_the_end(recorded):
    session = read_session(recorded)
    last = len(session.steps)
    app = ReplayApp(session, rate=50.0, start_paused=True)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("g")
        await pilot.pause()
        await pilot.press(*str(last - 1), "enter")
        await pilot.pause()
        assert app.position == last - 1
        rewards = app.query_one("#reward-bars").values
        assert len(rewards) == last - 1  # one cumulative value per step shown
        assert rewards[-1] == pytest.approx(sum(s.reward for s in session.steps[: last - 1]))
        await pilot.press("g")
        await pilot.pause()
        await pilot.press("9", "9", "enter")  # not a step: stays open
        await pilot.pause()
        assert "not a step" in str(app.screen.query_one("#jump-error").render())
        await pilot.press("escape")
        await pilot.press("left", "left")
        await pilot.press("space")
        for _ in range(100):
            await asyncio.sleep(0.02)
            if app.position == last and not app.playing:
                break
        assert app.position == last and not app.playing
        assert "end of the recorded session" in str(app.query_one("#plan-head").render())


@run_async
async def test_replay_shows_the_recorded_camera_frame(recorded):
    """A session with camera frames (as the Drake environment records them) shows the image."""
    import dataclasses

    import cv2
    import numpy as np

    from sessions.reader import Session

    session = read_session(recorded)
    image = np.zeros((48, 64, 3), dtype=np.uint8)
    image[:, :32] = (255, 0, 0)  # left half red (RGB)
    ok, png = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    assert ok
    steps = [dataclasses.replace(session.steps[0], frame_png=png.tobytes()), *session.steps[1:]]
    with_frames = Session(path=session.path, meta={**session.meta, "env": "drake"}, steps=steps,
                          summary=session.summary)
    app = ReplayApp(with_frames)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        camera = app.query_one("#camera-image")
        assert camera.display and not camera.has_image  # no frame before the first step
        await pilot.press("right")
        await pilot.pause()
        assert camera.has_image
        strip = camera.render_line(camera.size.height // 2)
        styles = [seg.style for seg in strip if seg.text.strip()]
        assert styles[0].color.triplet == (255, 0, 0)
        assert styles[-1].color.triplet == (0, 0, 0)
        panel = camera.size
        await pilot.press("z")  # zoom: the camera takes the screen
        await pilot.pause()
        assert app.screen.maximized is app.query_one("#camera") and camera.size.width > panel.width
        await pilot.press("z")
        await pilot.pause()
        assert app.screen.maximized is None and camera.size == panel


@run_async
async def test_replay_of_a_cut_file_says_so(recorded):
    import dataclasses

    session = dataclasses.replace(read_session(recorded), warnings=["the file ends in the middle"],
                                  complete=False, summary=None)
    app = ReplayApp(session)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        log = app.query_one("#log").lines_text
        assert "(incomplete file)" in log[0] and "the file ends in the middle" in log[1]


@run_async
async def test_replay_shows_the_initial_frame_at_step_0(recorded):
    """The camera image the first decision was made on is shown before step 1."""
    import cv2
    import numpy as np

    from sessions.reader import Session

    session = read_session(recorded)
    image = np.zeros((48, 64, 3), dtype=np.uint8)
    image[:, :] = (0, 255, 0)
    ok, png = cv2.imencode(".png", image)
    assert ok
    with_initial = Session(path=session.path, meta={**session.meta, "env": "drake"}, steps=session.steps,
                           summary=session.summary, initial_frame_png=png.tobytes())
    app = ReplayApp(with_initial)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        camera = app.query_one("#camera-image")
        assert camera.has_image


@run_async
async def test_replay_rate_loop_timeline_and_one_step_count(recorded):
    from console.widgets.timeline import CELL
    from console.widgets.view import step_line

    session = read_session(recorded)
    last = len(session.steps)
    app = ReplayApp(session, rate=1.0, start_paused=True)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        bar = app.query_one("#replay-position")
        await pilot.press("plus", "plus")
        assert app.rate == 4.0
        await pilot.press("minus")
        assert app.rate == 2.0 and "2 steps/s" in str(bar.render())
        # the timeline: a click on step 3's cell goes there; the log holds steps 1 .. 3 in order
        timeline = app.query_one("#replay-timeline")
        await pilot.click("#replay-timeline", offset=(3 * CELL + 1, 0))
        await pilot.pause()
        assert app.position == 3
        log = app.query_one("#log").lines_text
        assert log[1:] == [step_line(r) for r in session.steps[:3]]
        await pilot.press("left", "left")  # back: the log is rebuilt, still in step order
        await pilot.pause()
        assert app.query_one("#log").lines_text[1:] == [step_line(session.steps[0])]
        await pilot.press("g")
        await pilot.pause()
        await pilot.press(*str(last), "enter")
        await pilot.pause()
        assert app.query_one("#log").lines_text[1:] == [step_line(r) for r in session.steps]
        # one step count: the status panel and the bar say the same
        assert f"step {last}/{last} " in app.query_one("#status").plain
        assert f"step {last} / {last}" in str(bar.render())
        assert len(timeline.records) == last
        # loop: playing past the last step starts again at 0 instead of stopping there
        await pilot.press("l")
        assert app.loop and "loop on" in str(bar.render())
        for _ in range(5):
            await pilot.press("plus")  # 16 steps/s, changed while paused or playing
        await pilot.press("left")
        await pilot.press("space")
        wrapped = False
        for _ in range(200):
            await asyncio.sleep(0.02)
            if app.position < last - 1:
                wrapped = True
                break
        assert wrapped and app.playing
        await pilot.press("space")
        assert not app.playing
