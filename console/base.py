"""`ConsoleApp`: the screen both modes share (camera, status, plan, belief, log, reward) and
the actions they share (zoom, frame view, save the frame, help, the command palette).

Each panel is a widget in `console/widgets/`; what they show is computed in
`console/widgets/view.py`. The operator mode is `console/operator.py`, the replay mode
`console/replay.py`.
"""

from __future__ import annotations

import os
from functools import partial
from pathlib import Path
from typing import Iterable

from textual.app import App, ComposeResult, SystemCommand
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen, Screen
from textual.widgets import Footer, Static

from console.widgets.belief import BeliefTable
from console.widgets.camera_panel import CameraPanel
from console.widgets.dialogs import Confirm, HelpScreen
from console.widgets.log import EventLog
from console.widgets.plan import PlanPanel
from console.widgets.reward import RewardPlot
from console.widgets.status import StatusPanel
from console.widgets.view import BeliefRow, Snapshot
from console.terminal import MIN_HEIGHT, MIN_WIDTH

COMPACT_HEIGHT = 34  # below this many lines the log and belief rows shrink
NARROW_WIDTH = 100  # below this many columns the plan panel takes more of the width

PANEL_TITLES = {"status": "status", "plan": "plan", "belief": "belief", "log": "log",
                "reward": "reward"}


def unique_path(folder: Path, stem: str, suffix: str = ".png") -> Path:
    """folder/stem.png, or stem-2.png, stem-3.png, ... - never an existing file."""
    path = folder / f"{stem}{suffix}"
    n = 2
    while path.exists():
        path = folder / f"{stem}-{n}{suffix}"
        n += 1
    return path


class ConsoleApp(App[int]):
    """The layout and the shared actions. Subclasses set BINDINGS, HELP_TEXT and PALETTE
    (action, title, help) - the commands offered in the command palette (ctrl+p)."""

    CSS_PATH = "console.tcss"
    AUTO_FOCUS = None  # nothing focused at first: the footer lists the app's keys in their order
    TITLE = "dishbot console"
    HELP_TEXT = ""
    PALETTE: list[tuple[str, str, str]] = []
    # The keys both modes share. Quit and help come first (the footer shows the keys in this
    # order, so a narrow terminal never hides them), then the mode's keys (BINDINGS =
    # QUIT_AND_HELP + the mode's + CAMERA_BINDINGS). Ctrl-C is the same as q: Textual's own
    # Ctrl-C only says "press ctrl+q".
    QUIT_AND_HELP = [
        Binding("q", "quit", "quit"),
        Binding("question_mark", "help", "help", key_display="?"),
        Binding("ctrl+c", "interrupt", "quit", show=False, priority=True),  # in dialogs too
    ]
    CAMERA_BINDINGS = [
        Binding("z", "zoom_camera", "zoom"),
        Binding("v", "toggle_frame", "frame", show=False),
        Binding("s", "save_frame", "save frame", show=False),
    ]
    SHARED_PALETTE = [
        ("zoom_camera", "Zoom the camera", "the camera panel on the whole screen, or back (z)"),
        ("toggle_frame", "LIFT frame / after frame", "after a LIFT: the frame taken while held up, or after (v)"),
        ("save_frame", "Save the camera frame", "write the frame on screen as a PNG file (s)"),
        ("help", "Keys", "what each key does (?)"),
    ]

    def __init__(self, *, planner: str, params: dict, meshcat_url: str | None, mode: str,
                 simulated: bool, pixels: str = "halfblock", frame_stem: str = "dishbot-frame",
                 frame_dir: str | os.PathLike | None = None) -> None:
        super().__init__()
        self.simulated = simulated  # no camera: the camera panel shows the scene map
        self.pixels = pixels
        self.frame_stem = frame_stem
        self.frame_dir = Path(frame_dir) if frame_dir is not None else Path.cwd()
        self._status_args = dict(planner=planner, params=params, meshcat_url=meshcat_url, mode=mode)
        self.names: dict[str, str] = {}  # robot id -> the simulator's name (sessions/naming.py)

    # ---- layout ---------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        with Horizontal(id="top"):
            yield CameraPanel(id="camera", simulated=self.simulated, pixels=self.pixels)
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
        for wid, title in PANEL_TITLES.items():
            self.query_one(f"#{wid}").border_title = title
        self._fit(self.size.width, self.size.height)

    def on_resize(self, event) -> None:
        self._fit(event.size.width, event.size.height)

    def _fit(self, width: int, height: int) -> None:
        small = width < MIN_WIDTH or height < MIN_HEIGHT
        self.screen.set_class(small, "-too-small")
        self.screen.set_class(height < COMPACT_HEIGHT, "-compact")
        self.screen.set_class(width < NARROW_WIDTH, "-narrow")
        footer = self.query_one(Footer)
        footer.compact = width < NARROW_WIDTH  # every key that matters fits in 80 columns;
        footer.show_command_palette = width >= NARROW_WIDTH  # ctrl+p still works (the help says so)
        if small:
            self.query_one("#too-small", Static).update(
                f"terminal too small: {width}x{height}\n"
                f"the console needs at least {MIN_WIDTH}x{MIN_HEIGHT}; enlarge the window (q quits)"
            )

    # ---- showing a moment of the episode ----------------------------------------------------
    def show_snapshot(self, snap: Snapshot, previous: list[BeliefRow] | None, *,
                      plan_note: str = "", camera_note: str = "") -> None:
        self.names = dict(snap.names)
        self.query_one(BeliefTable).show(snap.rows, previous, snap.names)
        self.query_one(PlanPanel).show(snap.plan, note=plan_note)
        self.query_one(StatusPanel).show(snap)
        self.query_one(RewardPlot).show(snap.rewards)
        self.query_one(CameraPanel).show(snap, note=camera_note or "no camera image")

    def log_line(self, text: str, style: str = "") -> None:
        self.query_one(EventLog).add(text, style)

    def say(self, text: str, severity: str = "information") -> None:
        """A message the operator must see: in the log and as a notification."""
        self.log_line(text, "bold yellow" if severity != "information" else "")
        self.notify(text, severity=severity, timeout=3)

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        # While a dialog is open only the dialog's own keys work (and Ctrl-C).
        return action == "interrupt" or not isinstance(self.screen, ModalScreen)

    # ---- the command palette ----------------------------------------------------------------
    def get_system_commands(self, screen: Screen) -> Iterable[SystemCommand]:
        """The console's own commands first (the same actions as the keys), then Textual's."""
        for action, title, help_text in self.PALETTE:
            yield SystemCommand(title, help_text, partial(self.run_action, action))
        yield from super().get_system_commands(screen)

    # ---- shared actions ---------------------------------------------------------------------
    async def action_interrupt(self) -> None:
        """Ctrl-C, in the terminal and in the browser: the same as q. Pressed while the quit
        question is open it answers yes (Ctrl-C twice quits); any other dialog is closed as
        escape would close it, then the quit question is asked."""
        screen = self.screen
        if isinstance(screen, Confirm) and screen.role == "quit":
            screen.dismiss(True)
            return
        if isinstance(screen, ModalScreen):
            screen.dismiss(None)
        await self.run_action("quit")

    def help_text(self) -> str:
        """The help screen's text (a mode may fill in numbers of its episode)."""
        return self.HELP_TEXT

    def action_help(self) -> None:
        self.push_screen(HelpScreen(self.help_text()))

    def action_zoom_camera(self) -> None:
        """Show the camera panel (or the scene map) on the whole screen, or back in its place."""
        if self.screen.maximized is not None:
            self.screen.minimize()
            return
        self.screen.maximize(self.query_one(CameraPanel), container=False)

    def action_toggle_frame(self) -> None:
        """After a LIFT: the frame taken while the object was held up, or the one after."""
        self.log_line(self.query_one(CameraPanel).toggle_view(), "dim")

    def action_save_frame(self) -> None:
        """Save the camera frame on screen as a PNG (full resolution, with the annotations)."""
        camera = self.query_one(CameraPanel)
        frame = camera.frame
        if frame is None:
            what = "the scene map is not a camera frame" if self.simulated else "no camera frame on screen"
            self.say(f"save frame: {what}", "warning")
            return
        stem = f"{self.frame_stem}-step{frame.step}" + ("-lifted" if frame.lifted else "")
        path = unique_path(self.frame_dir, stem)
        try:
            out = open(path, "xb")  # a new file only: never one made since unique_path looked
        except OSError as exc:
            self.say(f"save frame: cannot write {path}: {exc.strerror or exc}", "error")
            return
        try:
            with out:
                out.write(frame.png)
        except OSError as exc:
            try:
                path.unlink()  # our own new file: no half-written PNG left (a full disk)
            except OSError:
                pass
            self.say(f"save frame: cannot write {path}: {exc.strerror or exc}", "error")
            return
        self.say(f"frame saved: {path}")
