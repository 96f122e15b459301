"""How the camera image is drawn in the terminal: half-block characters everywhere, real
pixels where the terminal speaks an image protocol.

- `halfblock`: `console.widgets.camera.CameraView`, two pixels a cell, in every true-colour
  terminal; the fallback.
- `sixel`: Sixel graphics (xterm -ti vt340, foot, WezTerm, mlterm, Windows Terminal, ...).
- `kitty`: the Kitty terminal graphics protocol with Unicode placeholders (Kitty).
- `auto` (the default): asks the terminal before the console starts (textual-image's
  queries: a Sixel-capable device-attributes answer, then a Kitty graphics query, 0.1 s each)
  and takes the first it supports, else `halfblock`. Inside tmux or screen the answer is the
  multiplexer's, so `auto` gives half blocks there.

The real-pixel modes use textual-image (https://github.com/lnqs/textual-image) for the
encoding; it imports and runs on Python 3.11 although its classifiers list 3.12+. What is
tested here (tests/test_console_pixels.py): the Sixel data the widget emits decodes back to
the camera image, and the Kitty mode transmits the image and lays out its placeholder cells.
No Sixel or Kitty terminal is installed on the test machine, so what such a terminal shows
has not been seen. (This module imports nothing heavy: the CLI reads MODES when it builds
its parser; the widget is `console/widgets/pixel_image.py`, and the camera panel,
`console/widgets/camera_panel.py`, picks the widget for a mode.)
"""

from __future__ import annotations

import os

MODES = ("auto", "halfblock", "sixel", "kitty")


def choose_mode(mode: str) -> str:
    """The drawing mode for `--image MODE`. `auto` asks the terminal, so call this before the
    app starts (once Textual reads stdin the answers go to it)."""
    if mode != "auto":
        return mode
    if not (os.isatty(0) and os.isatty(1)) or os.environ.get("TERM", "").startswith(("screen", "tmux")):
        return "halfblock"
    try:
        from textual_image import renderable
    except ImportError:  # pragma: no cover - a dependency; without it the fallback is honest
        return "halfblock"
    return {renderable.SixelImage: "sixel", renderable.TGPImage: "kitty"}.get(renderable.Image, "halfblock")


def fit_cells(image_wh: tuple[int, int], box_wh: tuple[int, int], cell_px: tuple[int, int]) -> tuple[int, int]:
    """The largest (columns, rows) inside `box_wh` cells that shows an image of `image_wh`
    pixels with its aspect ratio, for terminal cells of `cell_px` pixels."""
    (iw, ih), (bw, bh), (cw, ch) = image_wh, box_wh, cell_px
    if min(iw, ih, bw, bh, cw, ch) <= 0:
        return 0, 0
    scale = min(bw * cw / iw, bh * ch / ih)
    return max(1, min(bw, int(iw * scale / cw))), max(1, min(bh, int(ih * scale / ch)))
