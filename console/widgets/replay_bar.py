"""Replay controls: buttons that call the same `action_replay_*` methods as the keys, the
timeline, and one line saying where the replay is (step p / steps recorded, play state,
rate, loop)."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Button, Label

from console.widgets.timeline import Timeline

# button id -> the app action it runs (the key bindings run the same actions)
BUTTONS: list[tuple[str, str, str]] = [
    ("replay-back", "<< back", "replay_back"),
    ("replay-play", "play", "replay_toggle_play"),
    ("replay-forward", "forward >>", "replay_forward"),
    ("replay-jump", "jump (g)", "replay_jump"),
    ("replay-slower", "- slower", "replay_slower"),
    ("replay-faster", "+ faster", "replay_faster"),
    ("replay-loop", "loop (l)", "replay_toggle_loop"),
]


def position_text(position: int, last: int, playing: bool, rate: float, loop: bool) -> str:
    state = "playing" if playing else "paused"
    return f"step {position} / {last}   {state}   {rate:g} steps/s   loop {'on' if loop else 'off'}"


class ReplayBar(Vertical):
    DEFAULT_CSS = """
    ReplayBar { height: 2; }
    ReplayBar Horizontal { height: 1; }
    ReplayBar Button { min-width: 6; height: 1; border: none; margin: 0 1 0 0; }
    ReplayBar Label { padding: 0 1; }
    """

    def compose(self) -> ComposeResult:
        with Horizontal(id="replay-buttons"):
            for button_id, label, action in BUTTONS:
                yield Button(label, id=button_id, action=f"app.{action}", compact=True)
        with Horizontal(id="replay-line"):
            yield Timeline(id="replay-timeline")
            yield Label("", id="replay-position")

    def show(self, records: list, position: int, playing: bool, rate: float, loop: bool) -> None:
        self.query_one("#replay-play", Button).label = "pause" if playing else "play"
        self.query_one(Timeline).show(records, position)
        self.query_one("#replay-position", Label).update(
            position_text(position, len(records), playing, rate, loop))
