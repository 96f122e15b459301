"""The scene map: a top view of the world model, shown in the camera's place when there is
no camera (the simulated environment).

Objects on the table are placed by their centroids (x away from the robot upwards, y to the
robot's left leftwards, the camera's point of view), each drawn as its id with its P(dirty)
as the colour: the more likely dirty, the greener (the paper's dirt is green). Objects in
the dishwasher are listed below the table. This is the world model, not a picture: it says
so in its caption.
"""

from __future__ import annotations

from rich.style import Style
from rich.text import Text
from textual.widgets import Static

from console.widgets.view import BeliefRow


def _style(p_dirty: float, occluded: bool) -> Style:
    r = b = int(200 - 170 * p_dirty)  # light grey (clean) to green (dirty)
    g = int(200 + 20 * p_dirty)
    return Style(color="black", bgcolor=f"rgb({r},{g},{b})", bold=p_dirty >= 0.5, dim=occluded)


def scene_map(rows: list[BeliefRow], centroids: dict[str, tuple[float, float, float]],
              width: int, height: int) -> Text:
    """The map as `height` lines of `width` cells (the caption and dishwasher line included)."""
    table = [r for r in rows if r.location == "table"]
    washed = [r.id for r in rows if r.location != "table"]
    grid_h = max(1, height - 2)
    cells: list[list[tuple[str, Style | None]]] = [[(" ", None)] * width for _ in range(grid_h)]
    if table:
        xs = [centroids[r.id][0] for r in table]
        ys = [centroids[r.id][1] for r in table]
        x0, x1 = min(xs) - 0.05, max(xs) + 0.05
        y0, y1 = min(ys) - 0.05, max(ys) + 0.05
        # With P(dirty) in the labels when they do not overlap, else the ids alone.
        for fmt in (lambda r: f" {r.id} {r.p_dirty:.2f} ", lambda r: f" {r.id} ", lambda r: r.id):
            placed = _place(table, centroids, fmt, (x0, x1, y0, y1), width, grid_h)
            if placed is not None:
                break
        for row, col, label, r in placed:
            style = _style(r.p_dirty, bool(r.occluded_by))
            for i, ch in enumerate(label):
                cells[row][col + i] = (ch, style)
    text = Text()
    for line in cells:
        for ch, style in line:
            text.append(ch, style)
        text.append("\n")
    text.append("dishwasher: " + (", ".join(washed) if washed else "empty") + "\n", style="bold")
    text.append("top view, no camera; green = P(dirty)"[:width], style="dim italic")
    return text


def _place(table, centroids, fmt, bounds, width, grid_h):
    """(row, col, label, row data) for every object, or None if two labels would overlap
    (the last format always succeeds: overlapping ids are then drawn over each other)."""
    x0, x1, y0, y1 = bounds
    taken: dict[int, list[tuple[int, int]]] = {}
    placed = []
    overlap = False
    for r in sorted(table, key=lambda r: centroids[r.id][0]):  # far objects drawn last
        x, y = centroids[r.id][:2]
        label = fmt(r)[:width]
        row = int(round((x1 - x) / (x1 - x0) * (grid_h - 1)))
        col = int(round((y1 - y) / (y1 - y0) * (width - 1))) - len(label) // 2
        col = max(0, min(width - len(label), col))
        span = (col, col + len(label))
        if any(a < span[1] and span[0] < b for a, b in taken.get(row, [])):
            overlap = True
        taken.setdefault(row, []).append(span)
        placed.append((row, col, label, r))
    if overlap and fmt(table[0]) != table[0].id:
        return None
    return placed


class SceneMap(Static):
    DEFAULT_CSS = """
    SceneMap { height: 1fr; }
    """
    ALLOW_MAXIMIZE = True  # the console's `z` key shows it on the whole screen

    def __init__(self, **kw) -> None:
        super().__init__("", **kw)
        self._rows: list[BeliefRow] = []
        self._centroids: dict[str, tuple[float, float, float]] = {}

    def show_map(self, rows: list[BeliefRow], centroids: dict[str, tuple[float, float, float]]) -> None:
        self._rows = rows
        self._centroids = centroids
        self._draw()

    def on_resize(self) -> None:
        self._draw()

    def _draw(self) -> None:
        if self.size.width and self.size.height and self._rows:
            self.update(scene_map(self._rows, self._centroids, self.size.width, self.size.height))
