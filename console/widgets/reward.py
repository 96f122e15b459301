"""Reward over steps: a Sparkline of the cumulative reward with its last value."""

from __future__ import annotations

import itertools

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Label, Sparkline


class RewardPlot(Vertical):
    DEFAULT_CSS = """
    RewardPlot { height: 4; }
    RewardPlot Sparkline { height: 1fr; }
    """

    def compose(self) -> ComposeResult:
        yield Label("reward: -", id="reward-label")
        yield Sparkline([0.0], summary_function=max)

    def show(self, rewards: list[float]) -> None:
        cumulative = [0.0, *itertools.accumulate(rewards)]
        self.query_one(Sparkline).data = cumulative
        steps = " ".join(f"{r:+.1f}" for r in rewards[-8:])
        self.query_one("#reward-label", Label).update(
            f"cumulative reward {cumulative[-1]:+.2f}" + (f"   steps: {steps}" if steps else "")
        )
