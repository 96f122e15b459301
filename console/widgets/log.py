"""The event log: what happened each step, plus the operator's refused or queued keys."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import RichLog


class EventLog(RichLog):
    def __init__(self, **kw) -> None:
        super().__init__(wrap=True, markup=False, highlight=False, max_lines=2000, min_width=20, **kw)
        self.lines_text: list[str] = []

    def add(self, message: str, style: str = "") -> None:
        self.lines_text.append(message)
        self.write(Text(message, style=style))

    def show_lines(self, lines: list[tuple[str, str]]) -> None:
        """Replace the log with `lines` ((text, style) each)."""
        self.clear()
        self.lines_text = []
        for text, style in lines:
            self.add(text, style)
