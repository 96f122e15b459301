"""The operator console (Textual): watch, approve and override the planner; replay sessions.

The app is thin and in parts:

- `console/base.py`: `ConsoleApp`, the layout both modes share and their shared actions
  (zoom, the LIFT frame, save the frame, help, the command palette);
- `console/operator.py`: `OperatorApp`, which drives a `sessions.episode.Episode` through the
  `EpisodeThread` (`console/episode_thread.py`, which also turns the arm's motion progress
  into messages);
- `console/replay.py`: `ReplayApp` and `run_replay`, a recorded `sessions.reader.Session`;
- `console/terminal.py`: the terminal checks and which stream the screen is drawn on;
- `console/pixels.py`: how the camera image is drawn (half blocks, Sixel, Kitty);
- the panels in `console/widgets/` (one module each), what they show computed in
  `console/widgets/view.py`; worker messages in `console/messages.py`; styles in
  `console/console.tcss`.

This module keeps the names other code imports.
"""

from __future__ import annotations

from console.base import ConsoleApp
from console.episode_thread import EpisodeThread, MotionReporter
from console.operator import OperatorApp
from console.replay import ReplayApp, run_replay
from console.terminal import MIN_HEIGHT, MIN_WIDTH, check_terminal, drawing_on_a_terminal
from console.widgets.camera_panel import decode_png

__all__ = ["ConsoleApp", "EpisodeThread", "MotionReporter", "OperatorApp", "ReplayApp", "run_replay",
           "MIN_HEIGHT", "MIN_WIDTH", "check_terminal", "drawing_on_a_terminal", "decode_png"]
