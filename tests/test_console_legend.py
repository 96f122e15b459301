"""Seeing what the robot saw: the legend beside the camera image, a LIFT's observation frame,
saving the frame as PNG, and one name per object (the robot's id, the simulator's name
beside it) - pilot tests on a session shaped as the Drake environment records it, and one
slow test in the Drake world."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from console.app import ReplayApp
from sessions.reader import Session, read_session
from sessions.setup import open_episode

from tests.helpers import run_async

SIZE = (120, 40)
NAMES = {"front": "cup-a", "back": "cup-b"}  # robot id -> the simulator's name


def png(colour) -> bytes:
    image = np.zeros((48, 64, 3), dtype=np.uint8)
    image[:] = colour
    ok, data = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    assert ok
    return data.tobytes()


def perception(ids, objects, lifted=None) -> dict:
    """A recorded perception summary: objects by index, occluders by index."""
    return {"usable": True, "ids": ids, "lifted": lifted, "warnings": [], "objects": [
        {"index": i, "ratio": r, "occluders": {str(k): 50 for k in occ}, "observed": obs,
         "centroid": [0.5, 0.0, 0.05], "pixels": 900, "perimeter": 190, "green_pixels": 0}
        for i, (r, occ, obs) in enumerate(objects)]}


@pytest.fixture(scope="module")
def drake_like(tmp_path_factory):
    """The worked example's session with what the Drake environment adds: frames, a LIFT's
    observation frame, perception summaries with the tracker's ids, the simulator's names."""
    path = str(tmp_path_factory.mktemp("legend") / "worked.mcap")
    episode = open_episode(env="simulated", source="worked-example", planner="pomdp", params={},
                           seed=0, steps=3, record=path)
    with episode:
        episode.plan()
        episode.step(chooser="operator-approve")  # LIFT:front
        episode.step(chooser="planner")
    session = read_session(path)
    assert str(session.steps[0].action) == "LIFT:front"
    first, second = session.steps[0], session.steps[1]
    steps = [
        dataclasses.replace(first, frame_png=png((200, 0, 0)), lifted_png=png((0, 200, 0)), info={
            **first.info, "names": NAMES,
            "perception": [perception(["back"], [(0.0, [], "dirty")], lifted="front"),
                           perception(["front", "back"], [(0.0, [], "clean"), (0.26, [0], "clean")])]}),
        dataclasses.replace(second, frame_png=png((0, 0, 200)), info={
            **second.info, "names": NAMES,
            "perception": [perception(["front", "back"], [(0.0, [], "clean"), (0.25, [0], "dirty")])]}),
        *session.steps[2:],
    ]
    meta = {**session.meta, "env": "drake", "names": NAMES,
            "initial_perception": perception(["front", "back"], [(0.0, [], "clean"), (0.47, [0], "clean")])}
    return dataclasses.replace(session, meta=meta, steps=steps, initial_frame_png=png((90, 90, 90)))


def centre_colour(app) -> tuple[int, int, int]:
    camera = app.query_one("#camera-image")
    strip = camera.render_line(camera.size.height // 2)
    styles = [seg.style for seg in strip if seg.text.strip()]
    return styles[len(styles) // 2].color.triplet


@run_async
async def test_the_legend_lists_what_perception_found_in_the_frame_on_screen(drake_like):
    app = ReplayApp(drake_like)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        legend = app.query_one("#camera-legend")
        assert legend.plain.splitlines() == ["front (cup-a) occl=0.00 by - C",
                                             "back (cup-b) occl=0.47 by front C"]
        assert legend.region.width >= 20 and legend.region.height >= 3  # on screen, beside or below
        await pilot.press("right")  # after the LIFT: its observation frame, the dirt seen
        await pilot.pause()
        camera = app.query_one("#camera")
        assert "held up in LIFT:front" in camera.border_title
        assert legend.plain.splitlines() == ["back (cup-b) occl=0.00 by - D", "front (cup-a) held up"]
        assert centre_colour(app) == (0, 200, 0)
        await pilot.press("v")  # the frame after the step, with its own legend
        await pilot.pause()
        assert camera.border_title.startswith("camera after step 1")
        assert centre_colour(app) == (200, 0, 0)
        assert legend.plain.splitlines()[1] == "back (cup-b) occl=0.26 by front C"
        await pilot.press("right")  # a WASH has no held-up frame
        await pilot.pause()
        assert centre_colour(app) == (0, 0, 200) and "v: held up" not in camera.border_title
        assert "back (cup-b) occl=0.25 by front D" in legend.plain


@run_async
async def test_one_name_per_object_in_the_belief_table_and_the_log(drake_like):
    app = ReplayApp(drake_like)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        table = app.query_one("#belief")
        assert str(table.get_cell("back", "id")) == "back (cup-b)"
        await pilot.press("right")
        await pilot.pause()
        assert "LIFT:front (cup-a)" in app.query_one("#log").lines_text[-1]


@run_async
async def test_saving_the_frame_on_screen_writes_its_png(drake_like, tmp_path):
    app = ReplayApp(drake_like, frame_dir=tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("right")
        await pilot.press("s")
        await pilot.pause()
        saved = sorted(tmp_path.glob("*.png"))
        assert [p.name for p in saved] == ["worked-step1-lifted.png"]
        assert saved[0].read_bytes() == drake_like.steps[0].lifted_png  # the full-resolution image
        await pilot.press("s")  # never overwrites
        await pilot.press("v")
        await pilot.press("s")
        await pilot.pause()
        assert sorted(p.name for p in tmp_path.glob("*.png")) == [
            "worked-step1-lifted-2.png", "worked-step1-lifted.png", "worked-step1.png"]
        assert f"frame saved: {tmp_path / 'worked-step1.png'}" in app.query_one("#log").lines_text[-1]


@pytest.mark.slow
@run_async
async def test_in_the_drake_world_the_console_uses_the_robots_ids_with_the_true_names(tmp_path):
    """After a LIFT in dirty-behind-clean: the held-up frame with its legend, the tracker's
    ids everywhere with the scenario's names beside them."""
    from console.app import EpisodeThread, OperatorApp

    thread = EpisodeThread()
    episode = thread.call(open_episode, env="drake", source="dirty-behind-clean", planner="pomdp",
                          params={}, seed=0, steps=10)
    names = dict(episode.meta["names"])
    assert sorted(names.values()) == ["back", "front"] and all(k.startswith("obj") for k in names)
    front = next(k for k, v in names.items() if v == "front")
    app = OperatorApp(episode, planner="pomdp", params={}, thread=thread, frame_dir=tmp_path)
    try:
        async with app.run_test(size=SIZE) as pilot:
            for _ in range(2):
                await app.workers.wait_for_complete()
                await pilot.pause()
            legend = app.query_one("#camera-legend")
            assert {line.split(" occl=")[0] for line in legend.plain.splitlines()} == {
                f"{k} ({v})" for k, v in names.items()}
            assert str(app.decision.action) == f"LIFT:{front}"
            await pilot.press("a")
            for _ in range(3):
                await app.workers.wait_for_complete()
                await pilot.pause()
            assert app.records[0].lifted_png is not None
            assert "held up in LIFT:" in app.query_one("#camera").border_title
            assert f"{front} (front) held up" in legend.plain
            assert f"LIFT:{front} (front)" in app.query_one("#log").lines_text[-2]
            await pilot.press("s")
            await pilot.pause()
            assert len(list(tmp_path.glob("*-step1-lifted.png"))) == 1
    finally:
        thread.release(episode)
        thread.shutdown()


@run_async
async def test_saving_a_frame_onto_a_full_disk_leaves_no_half_png(drake_like, tmp_path, monkeypatch):
    import errno
    import io

    import console.base as base

    class HalfWritten(io.FileIO):
        def write(self, data):
            super().write(bytes(data)[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(base, "open", lambda path, mode: HalfWritten(path, mode), raising=False)
    app = ReplayApp(drake_like, frame_dir=tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("right")
        await pilot.press("s")
        await pilot.pause()
        assert list(tmp_path.glob("*.png")) == []
        line = app.query_one("#log").lines_text[-1]
        assert "save frame: cannot write" in line and "No space left on device" in line, line
