"""The override list: every legal action with the planner's estimate of it (and its standard
error) and its object's P(dirty), P(grasp) and occlusion; it opens on the planner's proposal.
The values are the ones the plan panel shows (the decision's root action values); an action
the planner cannot tell from the proposal (within the estimates' noise) is marked `=`."""

from __future__ import annotations

from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Label, OptionList, Static
from textual.widgets.option_list import Option

from console.widgets.plan import value_text
from console.widgets.view import ActionChoice


def _num(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


VALUE_WIDTH = 12  # "+4.52 ± 0.03"
NUMBER_WIDTH = 5
MARK_WIDTH = 2


def _columns(width: int) -> Table:
    row = Table.grid(padding=(0, 1))
    fixed = VALUE_WIDTH + 3 * NUMBER_WIDTH + MARK_WIDTH + 5  # + the five gaps
    row.add_column(width=max(12, width - fixed), no_wrap=True, overflow="ellipsis")
    row.add_column(width=VALUE_WIDTH, justify="right", no_wrap=True)
    for _ in range(3):
        row.add_column(width=NUMBER_WIDTH, justify="right", no_wrap=True)
    row.add_column(width=MARK_WIDTH, no_wrap=True)
    return row


def choice_line(c: ActionChoice, width: int) -> Table:
    """One option: action, value ± standard error, P(dirty), P(grasp), occlusion, and a mark:
    `<-` the proposal, `=` as good as the proposal within the noise."""
    row = _columns(width)
    style = "bold" if c.proposed else ""
    mark = Text("<-", style="bold") if c.proposed else Text("=", style="cyan") if c.as_good else Text("")
    row.add_row(Text(c.label, style=style), value_text(c.value, c.value_se), _num(c.p_dirty, ".2f"),
                _num(c.p_grasp, ".2f"), _num(c.ratio, ".2f"), mark)
    return row


HEADER = ("action", "value", "dirty", "grasp", "occl", "")


class OverrideDialog(ModalScreen[str | None]):
    """Returns the chosen action's text, or None (escape). The list opens on the planner's
    proposal, so one enter approves it; FINISH is confirmed by the app however it is chosen."""

    BINDINGS = [Binding("escape", "cancel", "cancel")]
    DEFAULT_CSS = """
    OverrideDialog #override-header { padding: 0 0 0 2; }
    """

    def __init__(self, choices: list[ActionChoice], note: str = "", dirty_left: float | None = None) -> None:
        super().__init__()
        self.choices = choices
        self.note = note
        # the world's reward for each dirty object left on the table (rewards.dirty_left)
        self._penalty = ("counting the penalty for each dirty object left at its end" if dirty_left is None
                         else f"{dirty_left:+g} for each dirty object left at its end")

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog override"):
            yield Static("Override: enter executes the highlighted action, escape cancels.\n"
                         "value: the planner's estimate (± its standard error) of the reward of "
                         "the look-ahead with that action first, " + self._penalty +
                         " (all on the same particles; the plan panel shows the "
                         "proposal's). dirty, grasp: P(dirty), P(grasp) of its object; occl: its "
                         "occlusion ratio; <-: the proposal; =: as good within the noise."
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
        head = _columns(width)
        head.add_row(*[Text(h, style="bold") for h in HEADER])
        self.query_one("#override-header", Label).update(head)
        for i, c in enumerate(self.choices):
            options.replace_option_prompt_at_index(i, choice_line(c, width))

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        self.dismiss(event.option.id)

    def action_cancel(self) -> None:
        self.dismiss(None)
