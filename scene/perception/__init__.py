"""Perception: from the RGB-D frame to objects, occlusion ratios and dirt observations
(`perceive`), tracked across steps into the planning world model (`Tracker`), and the
annotated image (`draw`). See docs/perception.md."""

from scene.perception.draw import draw, to_png
from scene.perception.params import PerceptionParams
from scene.perception.perceive import PerceivedObject, Perception, perceive
from scene.perception.tracker import StepReport, Tracker, TrackReport

__all__ = ["PerceivedObject", "Perception", "PerceptionParams", "StepReport", "Tracker", "TrackReport",
           "draw", "perceive", "to_png"]
