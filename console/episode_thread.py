"""The one thread that touches the episode, and the motion progress it reports."""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable

CAMERA_REFRESH_S = 1.0  # wall seconds between camera renders shown while the arm moves
PROGRESS_EVERY_S = 0.1  # at most this often a progress message (a new phase always)


class EpisodeThread:
    """The one thread that touches the episode: construction, plan, step and close.

    The Drake environment renders with VTK/EGL, whose context belongs to the thread that made
    it (rendering from another thread floods stderr with eglMakeCurrent warnings, which would
    also garble the screen), and Drake's Meshcat must be used from the thread that created
    it. So the console builds the episode on this thread and its thread workers hand every
    episode call to it and wait for the answer; the UI thread never blocks on it.
    """

    def __init__(self) -> None:
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dishbot-episode")

    def call(self, fn: Callable, *args, **kwargs):
        return self._pool.submit(fn, *args, **kwargs).result()

    def release(self, episode: Any) -> None:
        """Close the episode and free its environment on this thread (VTK frees its EGL
        context only from the thread that made it; freed elsewhere - at interpreter exit,
        say - it prints hundreds of eglMakeCurrent warnings)."""

        def _release() -> None:
            import gc

            episode.close()
            episode.env = None
            gc.collect()

        self.call(_release)

    def shutdown(self) -> None:
        self._pool.shutdown(wait=True)


class MotionReporter:
    """The `progress` callback given to `Episode.step` (docs/architecture.md, motion progress).

    It runs on the episode thread inside the environment's `execute`: it turns each
    `scene.datatypes.MotionProgress` into a `console.messages.Moving` posted to the app - phase,
    simulated seconds and real-time factor since the first event of the action, at most every
    PROGRESS_EVERY_S wall seconds (every phase change at once) - and renders the camera (on
    this thread, where the renderer lives) every CAMERA_REFRESH_S wall seconds.
    """

    def __init__(self, post: Callable[[Any], Any], camera_every_s: float = CAMERA_REFRESH_S,
                 every_s: float = PROGRESS_EVERY_S, clock: Callable[[], float] = time.monotonic) -> None:
        self.post = post
        self.camera_every_s = camera_every_s
        self.every_s = every_s
        self.clock = clock
        self.events = 0
        self.renders = 0
        self._phase: str | None = None
        self._start: tuple[float, float] | None = None
        self._last = -1e9
        self._last_render = -1e9

    def __call__(self, ev) -> None:
        from console.messages import Moving

        self.events += 1
        now = self.clock()
        if self._start is None:
            self._start = (float(ev.sim_time), float(ev.wall_s))
        new_phase = ev.phase != self._phase
        self._phase = ev.phase
        if not new_phase and now - self._last < self.every_s:
            return
        self._last = now
        sim = float(ev.sim_time) - self._start[0]
        wall = float(ev.wall_s) - self._start[1]
        rtf = sim / wall if wall > 0.05 else None
        rgb = None
        if now - self._last_render >= self.camera_every_s:
            self._last_render = now
            rgb = ev.render()
            self.renders += 1
        self.post(Moving(str(ev.phase), sim, rtf, rgb))
