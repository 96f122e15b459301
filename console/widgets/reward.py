"""Reward over steps: the cumulative reward after each step as bars from a zero line (gains
rise above it in green, losses hang below it in red, so a negative total never looks like a
positive one), with the total and the last step's reward."""

from __future__ import annotations

import itertools

from rich.segment import Segment
from rich.text import Text
from rich.style import Style
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.strip import Strip
from textual.widget import Widget
from textual.widgets import Label

RISING = " ▁▂▃▄▅▆▇█"  # eighths of a cell, filled from the bottom (bars above zero)
HANGING = " ▀█"  # halves of a cell, filled from the top (bars below zero)
GAIN, LOSS = "green", "red"
MAX_COLUMNS = 3  # columns per step at most (a few steps do not fill the panel with one block)


def bar_cells(values: list[float], width: int, height: int) -> list[list[tuple[str, str | None]]]:
    """`height` rows of `width` cells (char, colour) drawing `values` as bars from zero: the
    rows above the zero line in proportion to the largest gain, those below to the largest
    loss; one column (or more, when there is room) per value, the latest at the right."""
    blank = [[(" ", None)] * width for _ in range(height)]
    if width <= 0 or height <= 0 or not values:
        return blank
    per = max(1, min(MAX_COLUMNS, width // len(values)))
    values = values[-(width // per):]
    top, bottom = max(0.0, max(values)), min(0.0, min(values))
    span = top - bottom
    if span <= 0:
        return blank
    above = int(round(height * top / span))
    below = height - above
    if top > 0 and above == 0:
        above, below = 1, height - 1
    if bottom < 0 and below == 0:
        above, below = height - 1, 1
    rows = blank
    for i, v in enumerate(values):
        cols = range(i * per, (i + 1) * per)
        if v > 0:
            eighths = int(round(v / top * above * 8))
            for r in range(above):  # r = 0 is the row just above the zero line
                fill = min(8, max(0, eighths - 8 * r))
                for c in cols:
                    rows[above - 1 - r][c] = (RISING[fill], GAIN if fill else None)
        elif v < 0:
            halves = max(1, int(round(-v / -bottom * below * 2)))
            for r in range(below):  # r = 0 is the row just below the zero line
                fill = min(2, max(0, halves - 2 * r))
                for c in cols:
                    rows[above + r][c] = (HANGING[fill], LOSS if fill else None)
    return rows


class RewardBars(Widget):
    """The cumulative reward after each step as bars from zero (`values`, from 0 before step 1)."""

    DEFAULT_CSS = """
    RewardBars { height: 1fr; }
    """

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.values: list[float] = []

    def show(self, values: list[float]) -> None:
        self.values = list(values)
        self.refresh()

    def render_line(self, y: int) -> Strip:
        width, height = self.size.width, self.size.height
        rows = bar_cells(self.values, width, height)
        if y >= len(rows):
            return Strip.blank(width, self.rich_style)
        base = self.rich_style
        segments = [Segment(ch, base + Style(color=colour) if colour else base) for ch, colour in rows[y]]
        return Strip(list(Segment.simplify(segments)), width)


class RewardPlot(Vertical):
    DEFAULT_CSS = """
    RewardPlot { height: 4; }
    """

    def compose(self) -> ComposeResult:
        yield Label("reward: -", id="reward-label")
        yield RewardBars(id="reward-bars")

    def show(self, rewards: list[float]) -> None:
        cumulative = list(itertools.accumulate(rewards))  # after each step
        self.query_one(RewardBars).show(cumulative)
        last = f"  last {rewards[-1]:+.2f}" if rewards else ""
        total = cumulative[-1] if cumulative else 0.0
        colour = GAIN if total > 0 else LOSS if total < 0 else ""
        label = Text("total ")
        label.append(f"{total:+.2f}", style=f"bold {colour}".strip())
        label.append(last)
        self.query_one("#reward-label", Label).update(label)
