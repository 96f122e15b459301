"""`ReplayApp`: a recorded session, step by step - forward and back, jump, a timeline, play /
pause at a rate changed while it plays, loop.

Position p shows the belief after p steps (p = 0 is the start), the camera frame of step p
(after a LIFT first the frame taken while the object was held up; `v` switches), and in the
plan panel the decision recorded for step p + 1 with who took it. The log always holds the
steps 1 .. p in step order, however p was reached. One step count everywhere: p / the steps
recorded.
"""

from __future__ import annotations

from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding

from console.base import ConsoleApp
from console.terminal import check_terminal
from console.widgets.dialogs import JumpDialog
from console.widgets.log import EventLog
from console.widgets.replay_bar import ReplayBar
from console.widgets.timeline import Timeline
from console.widgets.view import PlanView, plan_view, snapshot_at, step_line, world_at
from planning.errors import UsageError
from planning.world import WorldModel

RATES = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)  # steps per second offered by - and +


class ReplayApp(ConsoleApp):
    BINDINGS = ConsoleApp.QUIT_AND_HELP + [
        Binding("right", "replay_forward", "forward", priority=True),
        Binding("left", "replay_back", "back", priority=True),
        Binding("home", "replay_start", "start", show=False),
        Binding("end", "replay_end", "end", show=False),
        Binding("g", "replay_jump", "jump"),
        Binding("space", "replay_toggle_play", "play", priority=True),
        Binding("minus", "replay_slower", "slower", key_display="-"),
        Binding("plus,equals_sign", "replay_faster", "faster", key_display="+"),
        Binding("l", "replay_toggle_loop", "loop"),
    ] + ConsoleApp.CAMERA_BINDINGS

    PALETTE = [
        ("replay_toggle_play", "Play / pause", "play the steps at the current rate, or pause (space)"),
        ("replay_forward", "Forward one step", "(right)"),
        ("replay_back", "Back one step", "(left)"),
        ("replay_start", "Go to the start", "position 0, before the first step (home)"),
        ("replay_end", "Go to the end", "after the last recorded step (end)"),
        ("replay_jump", "Jump to a step", "type a step number (g)"),
        ("replay_faster", "Faster", "double the play rate (+)"),
        ("replay_slower", "Slower", "halve the play rate (-)"),
        ("replay_toggle_loop", "Loop on/off", "start again from 0 after the last step (l)"),
    ] + ConsoleApp.SHARED_PALETTE

    HELP_TEXT = """\
Replay mode: a recorded session, step by step (the buttons run
the same actions).

  right  forward one step      left    back one step
  home   the start             end     the end
  g      jump to a step        space   play / pause
  +  -   faster / slower       l       loop on/off
  z      zoom the camera       v       LIFT frame / after
  s      save the frame        ctrl+p  the command palette
  q      quit (ctrl+c too)     ?       this help

Click a step in the timeline to go there: L LIFT, W WASH,
F FINISH; green earned a reward, red cost more than a LIFT,
yellow underlined the operator overrode the planner, ! a fault.
Position p shows the belief after p steps, the camera frame of
step p, and in the plan panel the decision recorded for the next
step and who took it. The log holds steps 1 .. p in order."""

    def __init__(self, session: Any, *, rate: float = 1.0, start_paused: bool = True,
                 loop: bool = False, pixels: str = "halfblock", frame_dir=None) -> None:
        meta = session.meta
        planner = meta.get("planner", {})
        from pathlib import Path

        super().__init__(planner=planner.get("name", "?"), params=planner.get("params", {}),
                         meshcat_url=None, mode="replay", simulated=meta.get("env") == "simulated",
                         pixels=pixels, frame_stem=f"{Path(str(session.path)).stem}",
                         frame_dir=frame_dir)
        if rate <= 0:
            raise UsageError(f"--rate must be positive, got {rate}")
        self.session = session
        self.rate = float(rate)
        self.loop = bool(loop)
        self.playing = not start_paused
        self.position = 0
        initial = meta.get("initial_world") or (session.steps[0].world_before if session.steps else None)
        if initial is None:
            raise UsageError(f"{session.path}: the session has no steps and no initial world to show")
        self.initial_world = WorldModel.from_json(initial, source=f"{session.path}: initial_world")
        self._timer = None
        self._header: list[tuple[str, str]] = []  # the log's first lines (before the steps)
        self._logged = 0  # steps in the log now
        self._log_built = False

    @property
    def last(self) -> int:
        return len(self.session.steps)

    def compose_controls(self) -> ComposeResult:
        yield ReplayBar(id="replay-bar")

    def on_mount(self) -> None:
        super().on_mount()
        s = self.session
        length = s.meta.get("steps")
        self._header = [(f"replay of {s.path}: {self.last} steps recorded"
                         + (f" (episode length {length})" if length and length != self.last else "")
                         + f", env {s.meta.get('env')}, seed {s.meta.get('seed')}"
                         + ("" if s.complete else " (incomplete file)"), "")]
        params_file, perception_file = s.meta.get("params_file"), s.meta.get("perception_file")
        if isinstance(params_file, dict):
            self._header.append((f"model parameters from {params_file.get('path')} "
                                 f"(sha256 {str(params_file.get('sha256', ''))[:16]})", ""))
        if isinstance(perception_file, dict):
            from console.commands.run import perception_line

            self._header.append((perception_line(perception_file), ""))
        self._header += [(w, "bold yellow") for w in s.warnings]
        for warning in s.warnings:
            self.notify(warning, severity="warning", timeout=3)
        self._start_timer()
        self.show_position(0)

    def _start_timer(self) -> None:
        if self._timer is not None:
            self._timer.stop()
        self._timer = self.set_interval(1.0 / self.rate, self._tick, pause=not self.playing)

    def show_position(self, position: int) -> None:
        self.position = max(0, min(self.last, position))
        steps = self.session.steps
        nxt = steps[self.position] if self.position < self.last else None
        plan = (plan_view(nxt.decision, chooser=nxt.chooser, world=world_at(self.initial_world, steps, self.position))
                if nxt is not None else None)
        if nxt is not None and plan is None:
            plan = PlanView(action=str(nxt.action), value=None, plan_s=None, graph=None, chooser=nxt.chooser)
        snap, previous = snapshot_at(self.initial_world, steps, self.position, plan=plan,
                                     steps=self.last,
                                     done=self.position == self.last and bool(steps and steps[-1].done),
                                     initial_frame=self.session.initial_frame_png,
                                     initial_perception=self.session.meta.get("initial_perception"),
                                     names=self.session.meta.get("names"))
        note = "" if nxt is not None else "end of the recorded session"
        self.show_snapshot(snap, previous, plan_note=note,
                           camera_note="no camera frame recorded for this step")
        self._log_to(self.position, snap.names)
        self._show_bar()

    def _log_to(self, position: int, names: dict) -> None:
        """The log holds the header and steps 1 .. position, in step order (one more step is
        appended; any other move rebuilds it)."""
        log = self.query_one(EventLog)
        steps = self.session.steps
        if self._log_built and position == self._logged + 1:
            log.add(step_line(steps[position - 1], names))
        elif not self._log_built or position != self._logged:
            log.show_lines(self._header + [(step_line(r, names), "") for r in steps[:position]])
            self._log_built = True
        self._logged = position

    def _show_bar(self) -> None:
        self.query_one(ReplayBar).show(self.session.steps, self.position, self.playing, self.rate, self.loop)

    def _tick(self) -> None:
        if self.position < self.last:
            self.show_position(self.position + 1)
        elif self.loop:
            self.show_position(0)
        if self.position >= self.last and not self.loop:
            self._set_playing(False)

    def _set_playing(self, playing: bool) -> None:
        self.playing = playing
        if self._timer is not None:
            self._timer.resume() if playing else self._timer.pause()
        self._show_bar()

    def action_replay_forward(self) -> None:
        if self.position >= self.last:
            self.say("at the last step", "warning")
            return
        self.show_position(self.position + 1)

    def action_replay_back(self) -> None:
        if self.position <= 0:
            self.say("at the start", "warning")
            return
        self.show_position(self.position - 1)

    def action_replay_start(self) -> None:
        self.show_position(0)

    def action_replay_end(self) -> None:
        self.show_position(self.last)

    def action_replay_toggle_play(self) -> None:
        if not self.playing and self.position >= self.last:
            self.show_position(0)
        self._set_playing(not self.playing)

    def _set_rate(self, rate: float) -> None:
        self.rate = rate
        self._start_timer()
        self._show_bar()

    def action_replay_faster(self) -> None:
        faster = [r for r in RATES if r > self.rate]
        if not faster:
            self.say(f"already at the fastest rate ({self.rate:g} steps/s)", "warning")
            return
        self._set_rate(faster[0])

    def action_replay_slower(self) -> None:
        slower = [r for r in RATES if r < self.rate]
        if not slower:
            self.say(f"already at the slowest rate ({self.rate:g} steps/s)", "warning")
            return
        self._set_rate(slower[-1])

    def action_replay_toggle_loop(self) -> None:
        self.loop = not self.loop
        self._show_bar()

    def action_replay_jump(self) -> None:
        self.push_screen(JumpDialog(self.last, self.position), self._jump_to)

    def on_timeline_jump(self, message: Timeline.Jump) -> None:
        self.show_position(message.step)

    def _jump_to(self, step: int | None) -> None:
        if step is not None:
            self.show_position(step)


def run_replay(path: str, rate: float = 1.0, start_paused: bool = True, loop: bool = False,
               pixels: str = "auto") -> int:
    """Open the console on a recorded session (what `dishbot replay FILE` calls)."""
    from console.pixels import choose_mode
    from console.terminal import drawing_on_a_terminal
    from sessions.reader import read_session

    if rate <= 0:
        raise UsageError(f"--rate must be positive, got {rate}")
    session = read_session(path)
    check_terminal("replay")
    app = ReplayApp(session, rate=rate, start_paused=start_paused, loop=loop, pixels=choose_mode(pixels))
    with drawing_on_a_terminal():
        return app.run() or 0
