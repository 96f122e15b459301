"""Modal screens: yes/no questions (quit, FINISH), jump to a step, help. (The override list is
in `override.py`.) Their text wraps to the dialog's width: nothing is cut, at 80x24 or larger."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Static


class Confirm(ModalScreen[bool]):
    """A yes/no question (y / n or escape): before quitting, before finishing the episode."""

    BINDINGS = [
        Binding("y", "answer(True)", "yes"),
        Binding("n,escape", "answer(False)", "no"),
    ]

    def __init__(self, question: str, yes: str = "Quit", no: str = "Stay", role: str = "quit") -> None:
        super().__init__()
        self.role = role  # "quit" or "finish": Ctrl-C answers yes to the quit question only
        self.question = question
        self.yes = yes
        self.no = no

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Static(self.question, classes="question")
            with Horizontal(classes="buttons"):
                yield Button(f"{self.yes} (y)", id="yes", variant="error")
                yield Button(f"{self.no} (n)", id="no", variant="primary")

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id == "yes")

    def action_answer(self, value: bool) -> None:
        self.dismiss(value)


class JumpDialog(ModalScreen[int | None]):
    """Ask for a step number in [0, last]."""

    BINDINGS = [Binding("escape", "cancel", "cancel")]

    def __init__(self, last: int, current: int) -> None:
        super().__init__()
        self.last = last
        self.current = current

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Static(f"Jump to step (0 - {self.last}), enter to go, escape to cancel", classes="question")
            yield Input(placeholder=f"now at {self.current}", id="jump-input", type="integer")
            yield Label("", id="jump-error")

    def on_mount(self) -> None:
        self.query_one(Input).focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        try:
            value = int(event.value)
        except ValueError:
            value = -1
        if not 0 <= value <= self.last:
            self.query_one("#jump-error", Label).update(
                f"not a step: {event.value!r} (expected 0 - {self.last})"
            )
            return
        self.dismiss(value)

    def action_cancel(self) -> None:
        self.dismiss(None)


class HelpScreen(ModalScreen[None]):
    BINDINGS = [Binding("escape,question_mark,q", "close", "close")]

    def __init__(self, text: str) -> None:
        super().__init__()
        self.text = text

    def compose(self) -> ComposeResult:
        with VerticalScroll(classes="dialog help"):
            yield Static(self.text, classes="question")
            yield Label("escape or ? to close (arrows scroll)", classes="hint")

    def action_close(self) -> None:
        self.dismiss(None)


class SummaryScreen(ModalScreen[None]):
    """The episode's summary when it ends (`console.summary.summary_lines`: each step, the total
    reward, where the objects are) - on screen in the terminal and in the browser of `--web`,
    where what is printed after quitting never reaches the page. Escape or enter closes it;
    q closes it and asks to quit."""

    BINDINGS = [Binding("escape,enter", "close", "close"), Binding("q", "quit", "quit")]

    def __init__(self, text: str) -> None:
        super().__init__()
        self.text = text

    def compose(self) -> ComposeResult:
        with VerticalScroll(classes="dialog summary"):
            yield Static("The episode is over.", classes="title")
            yield Static(self.text, classes="question", id="summary-text")
            yield Label("escape closes (the screen stays as it ended); q quits", classes="hint")

    def on_resize(self) -> None:
        self.query_one("#summary-text", Static).update(self.fitted(self.query_one("#summary-text").size.width))

    def fitted(self, width: int) -> str:
        """The text for `width` columns: a line too long keeps its indent and loses the spaces
        that align its columns, so that it still fits on one line where it can."""
        out = []
        for line in self.text.splitlines():
            if width and len(line) > width:
                indent = line[: len(line) - len(line.lstrip())]
                line = indent + " ".join(line.split())
            out.append(line)
        return "\n".join(out)

    def action_close(self) -> None:
        self.dismiss(None)

    async def action_quit(self) -> None:
        self.dismiss(None)
        await self.app.run_action("quit")
