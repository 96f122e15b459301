"""While the arm moves: the phase, the simulated time, the real-time factor and a live camera
view at a low rate - the console against the motion-progress contract (CONTRACTS.md 2), with
a fake environment that emits MotionProgress events and renders a known image."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Callable

import numpy as np

from console.app import MotionReporter, OperatorApp
from console.messages import Moving
from sessions.setup import open_episode

from tests.helpers import run_async

SIZE = (120, 40)


@dataclass
class FakeProgress:
    """What `scene.datatypes.MotionProgress` carries (phase, sim_time, wall_s, render())."""

    phase: str
    sim_time: float
    wall_s: float
    render: Callable[[], np.ndarray]


def test_the_reporter_throttles_and_renders_at_a_low_rate():
    posted = []
    now = [0.0]
    renders = []

    def render():
        renders.append(now[0])
        return np.zeros((4, 4, 3), np.uint8)

    reporter = MotionReporter(posted.append, camera_every_s=1.0, every_s=0.1, clock=lambda: now[0])
    # 3 s of wall time, an event every 0.05 s, 2x real time, a new phase each second
    for i in range(60):
        now[0] = i * 0.05
        reporter(FakeProgress(("approach", "descend", "close")[i // 20], 10.0 + 2 * now[0], now[0], render))
    assert reporter.events == 60
    assert all(isinstance(m, Moving) for m in posted)
    assert 25 <= len(posted) <= 35  # at most every 0.1 s
    assert [m.phase for m in posted].count("descend") >= 1 and posted[0].phase == "approach"
    assert len(renders) == 3 and renders == [0.0, 1.0, 2.0]  # once a second
    last = posted[-1]
    assert 5.5 < last.sim_s <= 5.9 and abs(last.rtf - 2.0) < 1e-9  # since the first event


@run_async
async def test_the_console_shows_the_motion_while_the_arm_moves(tmp_path):
    episode = open_episode(env="simulated", source="eight-cups", planner="heuristic", params={},
                           seed=0, steps=10)
    env = episode.env
    execute = env.execute
    midway, go_on = threading.Event(), threading.Event()
    image = np.zeros((48, 64, 3), np.uint8)
    image[:] = (10, 200, 30)

    def moving_execute(action, progress=None):  # what DrakeEnvironment.execute does with `progress`
        for phase, sim, wall in (("approach", 5.0, 0.0), ("approach", 5.4, 0.1), ("descend", 6.6, 0.4)):
            progress(FakeProgress(phase, sim, wall, lambda: image))
        midway.set()
        assert go_on.wait(10), "test never let the arm go on"
        return execute(action)

    env.execute = moving_execute
    app = OperatorApp(episode, planner="heuristic", params={}, pixels="halfblock")
    async with app.run_test(size=SIZE) as pilot:
        await app.workers.wait_for_complete()
        await pilot.pause()
        await pilot.press("a")
        for _ in range(100):
            await pilot.pause(0.02)
            if midway.is_set() and "descend" in app.query_one("#status").plain:
                break
        status = app.query_one("#status").plain
        assert "arm descend  sim  1.6 s  x4.0 real time" in status, status
        camera = app.query_one("#camera")
        assert camera.live and camera.border_title.startswith("camera: live,")
        go_on.set()
        for _ in range(3):
            await app.workers.wait_for_complete()
            await pilot.pause()
        assert len(app.records) == 1
        assert "arm " not in app.query_one("#status").plain and not camera.live
