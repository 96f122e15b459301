"""The Foxglove layout in the repository (docs/foxglove/dishbot-layout.json): current with its
generator (foxglove-sdk's layout types), and showing topics and fields the session files
really have (sessions/schemas.py)."""

from __future__ import annotations

import json
import re
from pathlib import Path

from scripts import foxglove_layout
from sessions.schemas import BELIEF_SCHEMA, FOXGLOVE_TOPICS, TOPICS

ROOT = Path(__file__).resolve().parents[1]


def _panels(node):
    if node.get("type") == "panel":
        yield node
    for item in node.get("items", []):
        yield from _panels(item["content"])


def test_the_layout_file_is_what_its_generator_writes():
    assert foxglove_layout.LAYOUT.read_text() == foxglove_layout.layout_text(), \
        "run .venv/bin/python -m scripts.foxglove_layout"


def test_the_layout_shows_the_scene_the_camera_and_the_belief_of_a_session_file():
    layout = json.loads(foxglove_layout.LAYOUT.read_text())
    assert layout["version"] == 1 and layout["content"]["type"] == "split"
    panels = {p["panelType"]: p["config"] for p in _panels(layout["content"])}
    assert set(panels) == {"ThreeDee", "Image", "Plot"}
    assert set(panels["ThreeDee"]["topics"]) == {"/scene"} and "/scene" in FOXGLOVE_TOPICS and "/tf" in FOXGLOVE_TOPICS
    assert panels["ThreeDee"]["followTf"] == "world"
    assert panels["Image"]["imageMode"]["imageTopic"] == "/camera" and \
        TOPICS["/camera"]["title"] == "foxglove.CompressedImage"
    fields = BELIEF_SCHEMA["properties"]["objects"]["items"]["properties"]
    for series in panels["Plot"]["paths"]:
        topic, field = re.fullmatch(r'(/\w+)\.objects\[:\]\{id=="obj\d"\}\.(\w+)', series["value"]).groups()
        assert topic == "/belief" and field in fields and "id" in fields
    assert len(panels["Plot"]["paths"]) == 4
