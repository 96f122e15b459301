"""The operator console (Textual): watch, approve and override the planner; replay sessions.

The app is thin: the panels live in `console/widgets/` (one module each), what they show is
computed in `console/widgets/view.py` from the domain objects, styles are in
`console/console.tcss`, and worker messages in `console/messages.py`.

- `OperatorApp` drives a `sessions.episode.Episode`. Planning and acting run in one thread
  worker at a time (the episode is not thread-safe); keys that need the episode while the
  worker runs are queued (one command) or refused, always with a visible message.
- `ReplayApp` shows a recorded `sessions.reader.Session` step by step; its buttons and its
  keys call the same `action_replay_*` methods.
"""

from __future__ import annotations

import os
import shutil
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable

import numpy as np
from textual import work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Footer, Static

from console.messages import PlanReady, StepDone, WorkFailed, WorkFinished, WorkStarted
from console.widgets.belief import BeliefTable
from console.widgets.camera import CameraView
from console.widgets.dialogs import Confirm, HelpScreen, JumpDialog, OverrideDialog
from console.widgets.log import EventLog
from console.widgets.plan import PlanPanel
from console.widgets.replay_bar import ReplayBar
from console.widgets.reward import RewardPlot
from console.widgets.scene_map import SceneMap
from console.widgets.status import StatusPanel
from console.widgets.view import BeliefRow, PlanView, Snapshot, plan_view, snapshot_at, step_line
from planning.errors import DishbotError, UsageError
from planning.world import WorldModel

MIN_WIDTH, MIN_HEIGHT = 80, 24
COMPACT_HEIGHT = 34  # below this many lines the log and reward rows shrink
NARROW_WIDTH = 100  # below this many columns the plan panel takes more of the width


def decode_png(data: bytes) -> np.ndarray:
    """PNG bytes -> RGB (H, W, 3) uint8."""
    import cv2

    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError("the camera frame is not a readable PNG")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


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


def check_terminal(command: str = "console") -> None:
    """Refuse to start in a terminal smaller than MIN_WIDTH x MIN_HEIGHT (or no terminal)."""
    if not (os.isatty(0) and os.isatty(1)):
        raise UsageError(f"dishbot {command} needs an interactive terminal "
                         "(for a session without one use `dishbot run` / `dishbot replay --headless`)")
    size = shutil.get_terminal_size((0, 0))
    if size.columns < MIN_WIDTH or size.lines < MIN_HEIGHT:
        raise UsageError(f"terminal too small: {size.columns}x{size.lines}, "
                         f"the console needs at least {MIN_WIDTH}x{MIN_HEIGHT}")


class ConsoleApp(App[int]):
    """The screen both modes share: camera, status, plan, belief table, log, reward."""

    CSS_PATH = "console.tcss"
    TITLE = "dishbot console"
    ENABLE_COMMAND_PALETTE = False  # every command has its key in the footer
    HELP_TEXT = ""

    def __init__(self, *, planner: str, params: dict, meshcat_url: str | None, mode: str,
                 simulated: bool) -> None:
        super().__init__()
        self.simulated = simulated  # no camera: the camera panel shows the scene map
        self._status_args = dict(planner=planner, params=params, meshcat_url=meshcat_url, mode=mode)
        self._camera_png: bytes | None = None  # the frame on screen (decoded once)

    # ---- layout ---------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        with Horizontal(id="top"):
            with Vertical(id="camera"):
                yield CameraView(id="camera-image")
                yield SceneMap(id="scene-map")
            with Vertical(id="right"):
                yield StatusPanel(id="status", **self._status_args)
                yield PlanPanel(id="plan")
        yield BeliefTable(id="belief")
        with Horizontal(id="bottom"):
            yield EventLog(id="log")
            yield RewardPlot(id="reward")
        yield from self.compose_controls()
        yield Static("", id="too-small")
        yield Footer()

    def compose_controls(self) -> ComposeResult:
        yield from ()

    def on_mount(self) -> None:
        titles = {"camera": "camera", "status": "status", "plan": "plan",
                  "belief": "belief", "log": "log", "reward": "reward"}
        for wid, title in titles.items():
            self.query_one(f"#{wid}").border_title = title
        self._fit(self.size.width, self.size.height)

    def on_resize(self, event) -> None:
        self._fit(event.size.width, event.size.height)

    def _fit(self, width: int, height: int) -> None:
        small = width < MIN_WIDTH or height < MIN_HEIGHT
        self.screen.set_class(small, "-too-small")
        self.screen.set_class(height < COMPACT_HEIGHT, "-compact")
        self.screen.set_class(width < NARROW_WIDTH, "-narrow")
        if small:
            self.query_one("#too-small", Static).update(
                f"terminal too small: {width}x{height}\n"
                f"the console needs at least {MIN_WIDTH}x{MIN_HEIGHT}; enlarge the window (q quits)"
            )

    # ---- showing a moment of the episode ----------------------------------------------------
    def show_snapshot(self, snap: Snapshot, previous: list[BeliefRow] | None, *,
                      plan_note: str = "", camera_note: str = "") -> None:
        self.query_one(BeliefTable).show(snap.rows, previous)
        self.query_one(PlanPanel).show(snap.plan, note=plan_note)
        self.query_one(StatusPanel).show(snap)
        self.query_one(RewardPlot).show(snap.rewards)
        camera = self.query_one(CameraView)
        scene = self.query_one(SceneMap)
        use_map = self.simulated and snap.frame_png is None and snap.world is not None
        camera.display = not use_map
        scene.display = use_map
        if use_map:
            self.query_one("#camera").border_title = "scene (world model)"
            scene.show_map(snap.rows, {o.id: o.centroid for o in snap.world.objects})
            return
        self.query_one("#camera").border_title = "camera"
        if snap.frame_png is None:
            self._camera_png = None
            camera.show_image(None, camera_note or "no camera image")
        elif snap.frame_png is not self._camera_png:
            self._camera_png = snap.frame_png
            try:
                camera.show_image(decode_png(snap.frame_png))
            except ValueError as exc:
                camera.show_image(None, str(exc))

    def log_line(self, text: str, style: str = "") -> None:
        self.query_one(EventLog).add(text, style)

    def say(self, text: str, severity: str = "information") -> None:
        """A message the operator must see: in the log and as a notification."""
        self.log_line(text, "bold yellow" if severity != "information" else "")
        self.notify(text, severity=severity, timeout=3)

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        # While a dialog is open only the dialog's own keys work.
        return not isinstance(self.screen, ModalScreen)

    def action_help(self) -> None:
        self.push_screen(HelpScreen(self.HELP_TEXT))

    def action_zoom_camera(self) -> None:
        """Show the camera (or the scene map) on the whole screen, or back in its panel."""
        if self.screen.maximized is not None:
            self.screen.minimize()
            return
        shown = self.query_one(CameraView) if self.query_one(CameraView).display else self.query_one(SceneMap)
        self.screen.maximize(shown, container=False)


class OperatorApp(ConsoleApp):
    """Operator mode: nothing moves without the operator (or auto, which the operator turns on).

    Keys while the worker runs: while the planner thinks, one of `a`, `o`, `r`, `f` is queued
    (it runs when the plan is ready) and a further key is refused with a message; while the
    robot moves they are refused (the plan they would act on does not exist yet, and a
    double-tapped `a` must not approve an unseen plan); `space` takes effect at once (auto
    stops after the current step); `q` asks, and if the robot is moving the app quits as soon
    as the step has been recorded.
    """

    BINDINGS = [
        Binding("a", "approve", "approve"),
        Binding("o", "override", "override"),
        Binding("r", "replan", "replan"),
        Binding("space", "toggle_auto", "auto", priority=True),
        Binding("f", "finish", "finish"),
        Binding("z", "zoom_camera", "zoom"),
        Binding("q", "quit", "quit"),
        Binding("question_mark", "help", "help", key_display="?"),
    ]

    HELP_TEXT = """\
Operator mode: the planner proposes, you decide. Every decision is recorded.

  a      approve: execute the planned action
  o      override: choose another legal action from a list
  r      replan: ask the planner again for the current belief
  space  auto on/off: the planner acts step after step until paused
  f      finish: end the episode now (FINISH; asks first)
  z      zoom: the camera on the whole screen (z again to go back)
  q      quit (asks; the session file is closed either way)
  ?      this help

While the planner thinks, one command key is queued and runs when the plan is
ready; further keys are refused with a message. While the robot moves, command
keys are refused (wait for the next plan). The plan panel's
policy graph is a tree: arrow keys move, enter/space expand a node, each child
is an observation edge leading to the next layer's node."""

    def __init__(self, episode: Any, *, planner: str, params: dict,
                 meshcat_url: str | None = None, record_path: str | None = None,
                 thread: EpisodeThread | None = None) -> None:
        super().__init__(planner=planner, params=params, meshcat_url=meshcat_url, mode="operator",
                         simulated=getattr(episode, "meta", {}).get("env") == "simulated")
        self.episode = episode
        # The thread the episode was built on (a new one if the caller built it elsewhere,
        # which is fine for the simulated environment).
        self._owns_thread = thread is None
        self.thread = thread or EpisodeThread()
        self.record_path = record_path
        self.initial_world: WorldModel = episode.world
        self.initial_frame: bytes | None = getattr(episode, "frame_png", None)
        self.records: list = list(episode.records)
        self.decision = None
        self.busy: str | None = None
        self.queued: str | None = None
        self.auto = False
        self.quit_pending = False
        self.closed = False

    # ---- lifecycle --------------------------------------------------------------------------
    def on_mount(self) -> None:
        super().on_mount()
        env = {"simulated": "the simulated dynamics", "drake": "the Drake world"}.get(
            getattr(self.episode, "meta", {}).get("env"), "an environment")
        self.log_line(f"episode on {self.initial_world.name} in {env}: "
                      f"{len(self.initial_world.objects)} objects, {self._steps} steps"
                      + (f"; recording to {self.record_path}" if self.record_path else ""))
        self._refresh(plan_note="planning...")
        self._start("planning", self._plan_worker)

    def on_unmount(self) -> None:
        self._close()
        if self._owns_thread and self.busy is None:
            self.thread.release(self.episode)
            self.thread.shutdown()

    @property
    def _steps(self) -> int:
        return int(getattr(self.episode, "steps", self.initial_world.episode_steps))

    @property
    def done(self) -> bool:
        return bool(self.records and self.records[-1].done) or bool(self.episode.done)

    def _close(self) -> None:
        """Close the session file (idempotent; never while the worker uses the episode)."""
        if not self.closed and self.busy is None:
            self.thread.call(self.episode.close)
            self.closed = True

    def _refresh(self, plan_note: str = "") -> None:
        snap, previous = snapshot_at(
            self.initial_world, self.records, len(self.records),
            plan=plan_view(self.decision), steps=self._steps, done=self.done,
            initial_frame=self.initial_frame,
        )
        self.show_snapshot(snap, previous, plan_note=plan_note, camera_note="no image yet")

    # ---- workers (thread) -------------------------------------------------------------------
    def _start(self, label: str, worker, *args) -> None:
        self.busy = label
        self.query_one(StatusPanel).busy(label)
        worker(*args)

    @work(thread=True, group="episode")
    def _plan_worker(self) -> None:
        try:
            self.post_message(PlanReady(self.thread.call(self.episode.plan)))
        except DishbotError as exc:
            self.post_message(WorkFailed("planning", str(exc)))
        finally:
            self.post_message(WorkFinished())

    @work(thread=True, group="episode")
    def _step_worker(self, action, chooser: str) -> None:
        try:
            record = self.thread.call(self.episode.step, action, chooser=chooser)
            self.post_message(StepDone(record))
            if not record.done and not self.quit_pending:
                self.post_message(WorkStarted("planning"))
                self.post_message(PlanReady(self.thread.call(self.episode.plan)))
        except DishbotError as exc:
            self.post_message(WorkFailed("the step", str(exc)))
        finally:
            self.post_message(WorkFinished())

    # ---- worker messages --------------------------------------------------------------------
    def on_work_started(self, message: WorkStarted) -> None:
        self.busy = message.label
        self.query_one(StatusPanel).busy(message.label)
        if message.label == "planning":
            self.query_one(PlanPanel).show(None, note="planning...")

    def on_plan_ready(self, message: PlanReady) -> None:
        self.decision = message.decision
        d = message.decision
        value = "-" if d.value is None else f"{d.value:+.2f}"
        self.log_line(f"plan: {d.action} (value {value}, {d.plan_s:.2f} s)", "dim")
        self._refresh()

    def on_step_done(self, message: StepDone) -> None:
        record = message.record
        self.records.append(record)
        self.decision = None
        style = "bold red" if record.fault else ("green" if record.reward > 0 else "")
        self.log_line(step_line(record), style)
        self._refresh(plan_note="" if record.done else "planning...")
        if record.done:
            self.auto = False
            self.query_one(StatusPanel).auto = False
            self.log_line(f"episode finished after {len(self.records)} steps: total reward "
                          f"{record.total_reward:+.2f}" + self._final_text(), "bold")

    def _final_text(self) -> str:
        env = getattr(self.episode, "env", None)
        if env is None or not hasattr(env, "final_summary"):
            return ""
        try:
            summary = env.final_summary()
        except DishbotError:
            return ""
        keys = [k for k in ("in_dishwasher", "dirty_on_table", "clean_in_dishwasher") if k in summary]

        def text(value) -> str:
            if isinstance(value, (list, tuple)):
                return ", ".join(map(str, value)) or "none"
            return str(value)

        return "".join(f"; {k.replace('_', ' ')}: {text(summary[k])}" for k in keys)

    def on_work_failed(self, message: WorkFailed) -> None:
        self.auto = False
        self.query_one(StatusPanel).auto = False
        self.say(f"{message.what} failed: {message.error}", "error")

    def on_work_finished(self, message: WorkFinished) -> None:
        self.busy = None
        self.query_one(StatusPanel).idle()
        if self.quit_pending:
            self._close()
            self.exit(0)
            return
        if self.queued is not None:
            command, self.queued = self.queued, None
            self.log_line(f"running queued command: {command}", "dim")
            self._run(command)
        elif self.auto and not self.done:
            self._run("auto")

    # ---- commands ---------------------------------------------------------------------------
    def _submit(self, command: str) -> None:
        """Run `command` now, queue it while the worker runs, or refuse it - always visibly."""
        if self.done:
            self.say(f"{command}: the episode is over (q quits)", "warning")
            return
        if self.busy is not None:
            if self.busy.startswith("acting"):
                # The robot is moving: the next proposal does not exist yet, so nothing is
                # queued that would act on a plan the operator has not seen.
                self.say(f"{command} refused: the robot is moving ({self.busy}); "
                         "wait for the next plan", "warning")
            elif self.queued is None and not self.quit_pending:
                self.queued = command
                self.say(f"{command} queued: runs after {self.busy}")
            else:
                self.say(f"{command} refused: busy with {self.busy}"
                         + (f", {self.queued} already queued" if self.queued else ""), "warning")
            return
        self._run(command)

    def _run(self, command: str) -> None:
        if self.done:
            return
        if command == "replan":
            self.decision = None
            self._refresh(plan_note="planning...")
            self._start("planning", self._plan_worker)
        elif command in ("approve", "auto"):
            if self.decision is None:
                self.say("no plan to approve: press r to replan", "warning")
                self.auto = False
                self.query_one(StatusPanel).auto = False
                return
            chooser = "planner" if command == "auto" else "operator-approve"
            self._start(f"acting: {self.decision.action}", self._step_worker, None, chooser)
        elif command == "finish":
            self.push_screen(Confirm("Finish the episode now (FINISH)? Objects left on the table "
                                     "are scored as they are.", yes="Finish", no="Cancel"),
                             self._finish_answered)
        elif command == "override":
            actions = [str(a) for a in self.episode.legal_actions()]
            planned = None if self.decision is None else str(self.decision.action)
            self.push_screen(OverrideDialog(actions, planned), self._override_chosen)

    def _finish_answered(self, yes: bool | None) -> None:
        if not yes:
            self.log_line("finish cancelled", "dim")
            return
        if self.busy is not None or self.done:
            self.say(f"finish refused: busy with {self.busy}", "warning")
            return
        from planning.actions import FINISH

        if self.decision is not None and self.decision.action == FINISH:
            self._start("acting: FINISH", self._step_worker, None, "operator-approve")
        else:
            self._start("acting: FINISH (override)", self._step_worker, FINISH, "operator-override")

    def _override_chosen(self, choice: str | None) -> None:
        if choice is None:
            self.log_line("override cancelled", "dim")
            return
        if self.busy is not None or self.done:
            self.say(f"override {choice} refused: busy with {self.busy}", "warning")
            return
        from planning.actions import Action

        action = Action.parse(choice)
        if self.decision is not None and action == self.decision.action:
            self._start(f"acting: {action}", self._step_worker, None, "operator-approve")
        else:
            self._start(f"acting: {action} (override)", self._step_worker, action, "operator-override")

    def action_approve(self) -> None:
        self._submit("approve")

    def action_override(self) -> None:
        self._submit("override")

    def action_replan(self) -> None:
        self._submit("replan")

    def action_finish(self) -> None:
        self._submit("finish")

    def action_toggle_auto(self) -> None:
        if self.done:
            self.say("auto: the episode is over (q quits)", "warning")
            return
        self.auto = not self.auto
        self.query_one(StatusPanel).auto = self.auto
        if self.auto:
            self.log_line("auto on: the planner acts until paused (space)", "bold")
            if self.busy is None:
                self._run("auto")
        else:
            self.log_line("auto off" + (f": stops after {self.busy}" if self.busy else ""), "bold")

    async def action_quit(self) -> None:
        moving = self.busy is not None
        question = ("The robot is busy: quit when the current step is recorded?" if moving
                    else "Quit the console?")
        if self.record_path:
            question += f"\nThe session file {self.record_path} is closed either way."
        self.push_screen(Confirm(question), self._quit_answered)

    def _quit_answered(self, yes: bool | None) -> None:
        if not yes:
            self.log_line("quit cancelled", "dim")
            return
        if self.busy is not None:
            self.quit_pending = True
            self.auto = False
            self.queued = None
            self.say(f"quitting after {self.busy} finishes")
            return
        self._close()
        self.exit(0)


class ReplayApp(ConsoleApp):
    """Replay mode: the recorded steps, forward and back, jump, play/pause at `rate` steps/s.

    Position p shows the belief after p steps (p = 0 is the start), the camera frame of step
    p, and in the plan panel the decision recorded for step p + 1 with who took it.
    """

    BINDINGS = [
        Binding("right", "replay_forward", "forward", priority=True),
        Binding("left", "replay_back", "back", priority=True),
        Binding("g", "replay_jump", "jump"),
        Binding("space", "replay_toggle_play", "play/pause", priority=True),
        Binding("z", "zoom_camera", "zoom"),
        Binding("q", "quit", "quit"),
        Binding("question_mark", "help", "help", key_display="?"),
    ]

    HELP_TEXT = """\
Replay mode: a recorded session, step by step (the buttons run the same actions).

  right  forward one step         left   back one step
  g      jump to a step           space  play / pause
  z      zoom the camera          q      quit
  ?      this help

Position p shows the belief after p steps, the camera frame of step p, and in
the plan panel the decision recorded for the next step and who took it."""

    def __init__(self, session: Any, *, rate: float = 1.0, start_paused: bool = True) -> None:
        meta = session.meta
        planner = meta.get("planner", {})
        super().__init__(planner=planner.get("name", "?"), params=planner.get("params", {}),
                         meshcat_url=None, mode="replay", simulated=meta.get("env") == "simulated")
        if rate <= 0:
            raise UsageError(f"--rate must be positive, got {rate}")
        self.session = session
        self.rate = float(rate)
        self.playing = not start_paused
        self.position = 0
        initial = meta.get("initial_world") or (session.steps[0].world_before if session.steps else None)
        if initial is None:
            raise UsageError(f"{session.path}: the session has no steps and no initial world to show")
        self.initial_world = WorldModel.from_json(initial, source=f"{session.path}: initial_world")
        self._timer = None

    @property
    def last(self) -> int:
        return len(self.session.steps)

    def compose_controls(self) -> ComposeResult:
        yield ReplayBar(id="replay-bar")

    def on_mount(self) -> None:
        super().on_mount()
        s = self.session
        self.log_line(f"replay of {s.path}: {self.last} steps, env {s.meta.get('env')}, "
                      f"seed {s.meta.get('seed')}" + ("" if s.complete else " (incomplete file)"))
        for warning in s.warnings:
            self.say(warning, "warning")
        self._timer = self.set_interval(1.0 / self.rate, self._tick, pause=not self.playing)
        self.show_position(0)

    def show_position(self, position: int) -> None:
        self.position = max(0, min(self.last, position))
        steps = self.session.steps
        nxt = steps[self.position] if self.position < self.last else None
        plan = plan_view(nxt.decision, chooser=nxt.chooser) if nxt is not None else None
        if nxt is not None and plan is None:
            plan = PlanView(action=str(nxt.action), value=None, plan_s=None, graph=None, chooser=nxt.chooser)
        snap, previous = snapshot_at(self.initial_world, steps, self.position, plan=plan,
                                     steps=int(self.session.meta.get("steps", self.last)),
                                     done=self.position == self.last and bool(steps and steps[-1].done),
                                     initial_frame=self.session.initial_frame_png)
        note = "" if nxt is not None else "end of the recorded session"
        self.show_snapshot(snap, previous, plan_note=note,
                           camera_note="no camera frame recorded for this step")
        if self.position > 0:
            self.log_line(step_line(steps[self.position - 1]))
        self.query_one(ReplayBar).show(self.position, self.last, self.playing, self.rate)

    def _tick(self) -> None:
        if self.position < self.last:
            self.show_position(self.position + 1)
        if self.position >= self.last:
            self._set_playing(False)

    def _set_playing(self, playing: bool) -> None:
        self.playing = playing
        if self._timer is not None:
            self._timer.resume() if playing else self._timer.pause()
        self.query_one(ReplayBar).show(self.position, self.last, self.playing, self.rate)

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

    def action_replay_toggle_play(self) -> None:
        if not self.playing and self.position >= self.last:
            self.show_position(0)
        self._set_playing(not self.playing)

    def action_replay_jump(self) -> None:
        self.push_screen(JumpDialog(self.last, self.position), self._jump_to)

    def _jump_to(self, step: int | None) -> None:
        if step is not None:
            self.show_position(step)


def run_replay(path: str, rate: float = 1.0, start_paused: bool = True) -> int:
    """Open the console on a recorded session (what `dishbot replay FILE` calls)."""
    from sessions.reader import read_session

    if rate <= 0:
        raise UsageError(f"--rate must be positive, got {rate}")
    session = read_session(path)
    app = ReplayApp(session, rate=rate, start_paused=start_paused)
    check_terminal("replay")
    return app.run() or 0
