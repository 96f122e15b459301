"""The override list: every legal action with the planner's estimate of it and its object's
P(dirty), P(grasp) and occlusion; it opens on the planner's proposal."""

from __future__ import annotations

from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Label, OptionList, Static
from textual.widgets.option_list import Option

from console.widgets.view import ActionChoice


def _num(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def choice_line(c: ActionChoice, width: int) -> Table:
    """One option: action, value, P(dirty), P(grasp), occlusion, proposal mark."""
    row = Table.grid(padding=(0, 1))
    row.add_column(width=max(12, width - 34), no_wrap=True, overflow="ellipsis")
    for _ in range(4):
        row.add_column(width=6, justify="right", no_wrap=True)
    row.add_column(width=3, no_wrap=True)
    style = "bold" if c.proposed else ""
    row.add_row(Text(c.label, style=style), _num(c.value, "+.2f"), _num(c.p_dirty, ".2f"),
                _num(c.p_grasp, ".2f"), _num(c.ratio, ".2f"), Text("<-" if c.proposed else "", style="bold"))
    return row


HEADER = ("action", "value", "dirty", "grasp", "occl", "")


class OverrideDialog(ModalScreen[str | None]):
    """Returns the chosen action's text, or None (escape). The list opens on the planner's
    proposal, so one enter approves it; FINISH is confirmed by the app however it is chosen."""

    BINDINGS = [Binding("escape", "cancel", "cancel")]
    DEFAULT_CSS = """
    OverrideDialog #override-header { padding: 0 0 0 2; }
    """

    def __init__(self, choices: list[ActionChoice], note: str = "") -> None:
        super().__init__()
        self.choices = choices
        self.note = note

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog override"):
            yield Static("Override: enter executes the highlighted action, escape cancels. value: "
                         "the planner's estimate of the reward to come with that action first "
                         "(all on the same particles); dirty, grasp: P(dirty), P(grasp) of its "
                         "object; occl: its occlusion ratio; <-: the proposal."
                         + (f"\n{self.note}" if self.note else ""), classes="question")
            yield Label("", id="override-header")
            yield OptionList(*[Option("", id=c.action) for c in self.choices], id="override-list")

    def on_mount(self) -> None:
        self._draw()
        options = self.query_one(OptionList)
        proposed = [i for i, c in enumerate(self.choices) if c.proposed]
        options.highlighted = proposed[0] if proposed else 0
        options.focus()

    def on_resize(self) -> None:
        self._draw()

    def _draw(self) -> None:
        options = self.query_one(OptionList)
        width = max(40, options.content_region.width or options.size.width or 60) - 2
        head = Table.grid(padding=(0, 1))
        head.add_column(width=max(12, width - 34), no_wrap=True)
        for _ in range(4):
            head.add_column(width=6, justify="right", no_wrap=True)
        head.add_row(*[Text(h, style="bold") for h in HEADER[:5]])
        self.query_one("#override-header", Label).update(head)
        for i, c in enumerate(self.choices):
            options.replace_option_prompt_at_index(i, choice_line(c, width))

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        self.dismiss(event.option.id)

    def action_cancel(self) -> None:
        self.dismiss(None)
