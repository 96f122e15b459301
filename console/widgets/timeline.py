"""The replay timeline: one cell per recorded step, the position marked; click a step to go there.

Each step is its action's letter (L LIFT, W WASH, F FINISH), green when it earned a reward,
red when it cost more than a LIFT, yellow underlined when the operator overrode the planner,
`!` for a fault. Position p (the belief after p steps) is drawn reversed; cell 0 is the start.
"""

from __future__ import annotations

from rich.style import Style
from rich.text import Text
from textual import events
from textual.message import Message
from textual.widget import Widget

CELL = 3  # columns per step (wide enough to click)


def step_glyph(record) -> tuple[str, str]:
    kind = str(record.action)[:1]
    style = ""
    if record.reward > 0:
        style = "green"
    elif record.reward < -0.5:
        style = "red"
    if record.chooser == "operator-override":
        style += " yellow underline"
    return ("!" if record.fault else kind), style.strip()


def timeline_text(records: list, position: int) -> Text:
    text = Text()
    cells = [(" 0 ", "")] + [(f" {step_glyph(r)[0]} ", step_glyph(r)[1]) for r in records]
    for i, (glyph, style) in enumerate(cells):
        st = Style.parse(style) if style else Style()
        if i == position:
            st = st + Style(reverse=True, bold=True)
        text.append(glyph, st)
    return text


class Timeline(Widget):
    """`show(records, position)`; posts `Timeline.Jump(step)` when a cell is clicked."""

    DEFAULT_CSS = """
    Timeline { height: 1; width: auto; }
    """

    class Jump(Message):
        def __init__(self, step: int) -> None:
            super().__init__()
            self.step = step

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.records: list = []
        self.position = 0

    def show(self, records: list, position: int) -> None:
        self.records = list(records)
        self.position = position
        self.refresh(layout=True)

    def render(self) -> Text:
        return timeline_text(self.records, self.position)

    def get_content_width(self, container, viewport) -> int:
        return CELL * (len(self.records) + 1)

    def on_click(self, event: events.Click) -> None:
        step = event.x // CELL
        if 0 <= step <= len(self.records):
            self.post_message(self.Jump(step))
