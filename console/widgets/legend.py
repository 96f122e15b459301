"""The camera legend: beside the image, what perception found in it, one line per object.

The annotated image carries each object's id and `r=ratio D/C` label, but scaled into a
terminal panel the labels are unreadable; the legend gives them as text: the robot's id (the
simulator's name beside it), the occlusion ratio in this frame (`occl`, the belief table's word), the objects occluding it, and
what was observed (D dirt seen, C clean). In a LIFT's observation frame the object held up is
listed last as "held up".
"""

from __future__ import annotations

from rich.table import Table
from rich.text import Text
from textual.containers import VerticalScroll
from textual.widgets import Static

from console.widgets.view import LegendRow


def legend_table(rows: list[LegendRow]) -> Table | Text:
    if not rows:
        return Text("no objects perceived", style="dim italic")
    table = Table.grid(padding=(0, 1))
    table.add_column(no_wrap=True)  # id (name)
    table.add_column(justify="right", no_wrap=True)  # ratio
    table.add_column(no_wrap=True)  # occluders
    table.add_column(no_wrap=True)  # D/C
    table.add_row(Text("id", style="bold"), Text("occl", style="bold"), Text("by", style="bold"),
                  Text("obs", style="bold"))
    for row in rows:
        if row.held:
            table.add_row(Text(row.label, style="bold cyan"), "", Text("held up", style="cyan"), "")
            continue
        observed = Text(row.observed, style="bold green" if row.observed == "D" else "")
        table.add_row(row.label, f"{row.ratio:.2f}", ",".join(row.occluders) or "-", observed)
    return table


def legend_text(rows: list[LegendRow]) -> str:
    """The legend as plain lines (tests, logs)."""
    return "\n".join(
        f"{r.label} held up" if r.held else
        f"{r.label} occl={r.ratio:.2f} by {','.join(r.occluders) or '-'} {r.observed}" for r in rows)


class Legend(VerticalScroll):
    """`show(rows)`; scrolls when there are more objects than lines."""

    DEFAULT_CSS = """
    Legend { width: 30; height: 1fr; padding: 0 0 0 1; }
    Legend > Static { width: 100%; }
    """

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.rows: list[LegendRow] = []
        self.plain = ""

    def compose(self):
        yield Static("", id="legend-text")

    def show(self, rows: list[LegendRow]) -> None:
        self.rows = list(rows)
        self.plain = legend_text(self.rows)
        self.query_one("#legend-text", Static).update(legend_table(self.rows))
