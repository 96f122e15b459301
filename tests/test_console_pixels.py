"""Real pixels in the camera panel: the Sixel data the console emits decodes back to the
camera image, and the Kitty mode transmits the image and lays out its placeholder cells.
(No Sixel or Kitty terminal exists on the test machine: these check the bytes sent.)"""

from __future__ import annotations

import base64
import dataclasses
import io
import re
import sys

import cv2
import numpy as np
import pytest

from console.app import ReplayApp
from console.pixels import choose_mode, fit_cells
from sessions.reader import read_session
from sessions.setup import open_episode

from tests.helpers import run_async

pytest.importorskip("textual_image")


def two_colour_png() -> bytes:
    image = np.zeros((60, 80, 3), dtype=np.uint8)
    image[:, :40] = (230, 20, 20)  # left half red
    image[:, 40:] = (20, 20, 230)  # right half blue
    ok, data = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    assert ok
    return data.tobytes()


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("pixels") / "s.mcap")
    episode = open_episode(env="simulated", source="worked-example", planner="heuristic", params={},
                           seed=0, steps=2, record=path)
    with episode:
        episode.run_auto()
    s = read_session(path)
    return dataclasses.replace(s, meta={**s.meta, "env": "drake"}, initial_frame_png=two_colour_png())


def decode_sixel(data: str) -> np.ndarray:
    """A Sixel image (DCS ... q ... ST) as RGB pixels (unpainted pixels black)."""
    start = data.index("q", data.index("\x1bP")) + 1
    body = data[start:data.index("\x1b\\", start)]
    colours: dict[int, tuple[int, int, int]] = {}
    painted: dict[tuple[int, int], tuple[int, int, int]] = {}
    x = y = current = 0
    i = 0

    def number(j: int) -> tuple[list[int], int]:
        m = re.match(r"[0-9;]*", body[j:])
        return [int(v) for v in m.group(0).split(";") if v], j + len(m.group(0))

    while i < len(body):
        c = body[i]
        if c == '"':
            _, i = number(i + 1)
            continue
        if c == "#":
            parts, i = number(i + 1)
            current = parts[0]
            if len(parts) == 5 and parts[1] == 2:
                colours[current] = tuple(round(v * 255 / 100) for v in parts[2:])
            continue
        repeat = 1
        if c == "!":
            (repeat,), i = number(i + 1)
            c = body[i]
        if c == "$":
            x = 0
        elif c == "-":
            x, y = 0, y + 6
        elif 63 <= ord(c) <= 126:
            bits = ord(c) - 63
            for dx in range(repeat):
                for b in range(6):
                    if bits >> b & 1:
                        painted[(x + dx, y + b)] = colours[current]
            x += repeat
        i += 1
    w = max(p[0] for p in painted) + 1
    h = max(p[1] for p in painted) + 1
    out = np.zeros((h, w, 3), dtype=np.uint8)
    for (px, py), rgb in painted.items():
        out[py, px] = rgb
    return out


def test_fitting_keeps_the_aspect_ratio():
    assert fit_cells((640, 480), (40, 40), (10, 20)) == (40, 15)  # width-limited
    assert fit_cells((640, 480), (100, 10), (10, 20)) == (26, 10)  # height-limited
    assert fit_cells((0, 480), (10, 10), (10, 20)) == (0, 0)


def test_auto_without_a_terminal_is_half_blocks():
    assert choose_mode("auto") == "halfblock"  # pytest's stdout is not a terminal
    assert choose_mode("sixel") == "sixel"


@run_async
async def test_the_sixel_data_decodes_to_the_camera_image(session):
    app = ReplayApp(session, pixels="sixel")
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        await pilot.pause()
        widget = app.query_one("#pixel-image")
        assert widget.display and widget.region.width > 10
        impl = widget.children[0]
        lines = impl.render_lines(impl.region.reset_offset)
        data = "".join(seg.text for line in lines for seg in line)
        assert data.startswith("\x1bP") or "\x1bP" in data
        pixels = decode_sixel(data)
        h, w = pixels.shape[:2]
        assert w > 100 and abs(w / h - 80 / 60) < 0.15  # scaled to the panel, aspect kept
        left, right = pixels[h // 2, w // 4].astype(int), pixels[h // 2, 3 * w // 4].astype(int)
        assert np.abs(left - (230, 20, 20)).max() <= 16 and np.abs(right - (20, 20, 230)).max() <= 16


@run_async
async def test_the_kitty_mode_transmits_the_image_and_its_placeholders(session, monkeypatch):
    sent = io.StringIO()
    monkeypatch.setattr(sys, "__stdout__", sent)  # textual-image writes its messages there
    app = ReplayApp(session, pixels="kitty")
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        await pilot.pause()
        widget = app.query_one("#pixel-image")
        from docs.console_screenshot import screen_lines

        screen = "".join(seg.text for line in screen_lines(app) for seg in line)
        cells = screen.count(chr(0x10EEEE))
        assert cells == widget.region.width * widget.region.height > 100
    messages = re.findall(r"\x1b_G([^;\x1b]*)(?:;([^\x1b]*))?\x1b\\", sent.getvalue())
    chunks = [payload for keys, payload in messages if "f=100" in keys]
    assert chunks and any("U=1" in keys and "a=p" in keys for keys, _ in messages)
    image = cv2.cvtColor(cv2.imdecode(np.frombuffer(base64.b64decode("".join(chunks)), np.uint8),
                                      cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    h, w = image.shape[:2]
    assert np.abs(image[h // 2, w // 4].astype(int) - (230, 20, 20)).max() <= 8
    assert np.abs(image[h // 2, 3 * w // 4].astype(int) - (20, 20, 230)).max() <= 8
