"""The belief table: one row per object, values that changed this step highlighted."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import DataTable

from console.widgets.view import BeliefRow

COLUMNS: list[tuple[str, str]] = [
    ("id", "id"),
    ("location", "loc"),
    ("p_dirty", "P(dirty)"),
    ("p_grasp", "P(grasp)"),
    ("grasps", "S/F"),
    ("ratio", "occl"),
    ("occluded_by", "occluded by"),
    ("last_observation", "last obs"),
]

CHANGED_STYLE = "bold black on yellow"


def _cells(row: BeliefRow, names: dict[str, str] | None = None) -> dict[str, str]:
    from sessions.naming import label

    return {
        "id": label(row.id, names),
        "location": row.location,
        "p_dirty": f"{row.p_dirty:.2f}",
        "p_grasp": "-" if row.p_grasp is None else f"{row.p_grasp:.2f}",
        "grasps": f"{row.successes}/{row.failures}",
        "ratio": f"{row.ratio:.2f}",
        "occluded_by": ",".join(row.occluded_by) or "-",
        "last_observation": row.last_observation,
    }


class BeliefTable(DataTable):
    """Rows keyed by object id; `show(rows, previous)` marks cells that differ from `previous`
    (every cell of an object that was not in `previous`, e.g. one perception found this step).
    It scrolls (arrow keys when focused, the mouse wheel) when there are more objects than
    lines."""

    DEFAULT_CSS = """
    BeliefTable { height: auto; max-height: 100%; overflow-y: auto; }
    """

    def __init__(self, **kwargs) -> None:
        super().__init__(cursor_type="none", zebra_stripes=True, **kwargs)
        self.changed: set[tuple[str, str]] = set()

    def on_mount(self) -> None:
        for key, label in COLUMNS:
            self.add_column(label, key=key)

    def show(self, rows: list[BeliefRow], previous: list[BeliefRow] | None = None,
             names: dict[str, str] | None = None) -> None:
        """`names`: the simulator's name of each robot id, shown beside it (`obj2 (back)`)."""
        before = {r.id: _cells(r, names) for r in previous or []}
        self.changed = set()
        self.clear()
        for row in rows:
            cells = _cells(row, names)
            old = before.get(row.id)
            is_new = previous is not None and old is None  # appeared this step (perception)
            rendered = []
            for key, _ in COLUMNS:
                value = cells[key]
                if is_new or (old is not None and old[key] != value):
                    self.changed.add((row.id, key))
                    rendered.append(Text(value, style=CHANGED_STYLE))
                elif key == "p_dirty" and row.p_dirty >= 0.5:
                    rendered.append(Text(value, style="bold red"))
                else:
                    rendered.append(Text(value))
            self.add_row(*rendered, key=row.id)
