"""Replay controls: buttons that call the same `action_replay_*` methods as the keys."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Horizontal
from textual.widgets import Button, Label

# button id -> the app action it runs (the key bindings run the same actions)
BUTTONS: list[tuple[str, str, str]] = [
    ("replay-back", "<< back", "replay_back"),
    ("replay-play", "play", "replay_toggle_play"),
    ("replay-forward", "forward >>", "replay_forward"),
    ("replay-jump", "jump (g)", "replay_jump"),
]


class ReplayBar(Horizontal):
    DEFAULT_CSS = """
    ReplayBar { height: 1; }
    ReplayBar Button { min-width: 8; height: 1; border: none; margin: 0 1 0 0; }
    ReplayBar Label { padding: 0 1; }
    """

    def compose(self) -> ComposeResult:
        for button_id, label, action in BUTTONS:
            yield Button(label, id=button_id, action=f"app.{action}", compact=True)
        yield Label("", id="replay-position")

    def show(self, position: int, last: int, playing: bool, rate: float) -> None:
        self.query_one("#replay-play", Button).label = "pause" if playing else "play"
        state = "playing" if playing else "paused"
        self.query_one("#replay-position", Label).update(
            f"step {position} / {last}   {state}   rate {rate:g} steps/s"
        )
