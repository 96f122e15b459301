"""Reward over steps: a Sparkline of the cumulative reward (from 0 before the first step),
with the total and the last step's reward."""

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
        spark = self.query_one(Sparkline)
        spark.data = cumulative
        spark.display = len(cumulative) > 1
        last = f"  last {rewards[-1]:+.2f}" if rewards else "  (no steps yet)"
        self.query_one("#reward-label", Label).update(f"total {cumulative[-1]:+.2f}{last}")
