"""The status panel: step, reward so far, planner and parameters, timings, Meshcat address,
and what the worker is doing right now (with its elapsed time, so long work shows progress);
while the arm moves: the motion phase, the simulated time and the real-time factor."""

from __future__ import annotations

import time

from rich.table import Table
from rich.text import Text
from textual.reactive import reactive
from textual.widgets import Static

from console.widgets.view import Snapshot


# The paper's symbols for the planner's settings (the status line is short).
SHORT = {"horizon": "T", "width": "W", "particles": "N"}


def _seconds(value: float | None) -> str:
    if value is None:
        return "-"
    return f"{value * 1000:.0f} ms" if value < 1 else f"{value:.2f} s"


class StatusPanel(Static):
    """`show(snapshot)` for the episode, `busy(label)` / `idle()` for the worker."""

    auto: reactive[bool] = reactive(False)

    def __init__(self, *, planner: str, params: dict, meshcat_url: str | None, mode: str, **kw) -> None:
        super().__init__(**kw)
        self.planner = planner
        self.params = params
        self.meshcat_url = meshcat_url
        self.mode = mode
        self._snapshot: Snapshot | None = None
        self._busy: str | None = None
        self._busy_since = 0.0
        self._motion: tuple[str, float, float | None] | None = None  # phase, sim s, real-time factor
        self.plain = ""  # the panel as plain text (for tests and logs)

    def on_mount(self) -> None:
        self.set_interval(0.25, self._tick)

    def _tick(self) -> None:
        if self._busy:
            self._redraw()

    def show(self, snapshot: Snapshot) -> None:
        self._snapshot = snapshot
        self._redraw()

    def busy(self, label: str) -> None:
        self._busy = label
        self._busy_since = time.monotonic()
        self._redraw()

    def idle(self) -> None:
        self._busy = None
        self._motion = None
        self._redraw()

    def moving(self, phase: str, sim_s: float, rtf: float | None) -> None:
        """The arm's progress (`scene.datatypes.MotionProgress`): phase, simulated seconds since the
        action started, simulated / wall time."""
        self._motion = (phase, sim_s, rtf)
        self._redraw()

    def watch_auto(self) -> None:
        self._redraw()

    def _rows(self) -> list[tuple[str, str | Text]]:
        s = self._snapshot
        rows: list[tuple[str, str | Text]] = []
        if s is not None:
            state = "finished" if s.done else ("AUTO" if self.auto else self.mode)
            rows.append(("step", f"{s.step}/{s.steps} {state}  reward {s.total_reward:+.2f}"))
        params = " ".join(f"{SHORT.get(k, k)}={v}" for k, v in self.params.items())
        rows.append(("planner", f"{self.planner} {params}".strip()))
        if s is not None:
            plan_s = s.plan.plan_s if s.plan and s.plan.plan_s is not None else s.timing.get("plan_s")
            rows.append(("timing", f"plan {_seconds(plan_s)}  act {_seconds(s.timing.get('act_s'))}"))
        if self.meshcat_url:
            rows.append(("meshcat", self.meshcat_url))
        if self._busy:
            elapsed = time.monotonic() - self._busy_since
            spinner = "|/-\\"[int(elapsed * 4) % 4]
            rows.append(("working", Text(f"{spinner} {self._busy} {elapsed:4.1f} s", style="bold yellow")))
            if self._motion is not None:
                phase, sim_s, rtf = self._motion
                speed = "" if rtf is None else f"  x{rtf:.1f} real time" if rtf >= 1 else f"  {rtf:.2f} real time"
                rows.append(("arm", Text(f"{phase}  sim {sim_s:4.1f} s{speed}", style="bold cyan")))
        elif self.mode == "operator":
            waiting = "episode over: q quits" if s is not None and s.done else (
                "auto: space pauses" if self.auto else "waiting for the operator")
            rows.append(("", Text(waiting, style="italic")))
        return rows

    def _redraw(self) -> None:
        grid = Table.grid(padding=(0, 1))
        grid.add_column(style="bold", no_wrap=True)
        grid.add_column()
        rows = self._rows()
        for label, value in rows:
            grid.add_row(label, value)
        self.plain = "\n".join(f"{label} {value}" for label, value in rows)
        self.update(grid)
