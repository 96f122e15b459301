"""The camera image drawn with half-block characters (the fallback of `console/pixels.py`).

Each terminal cell shows two image pixels: the upper half block `▀` takes the top pixel as
its foreground colour and the bottom pixel as its background. This works in every terminal
that has true colour (and degrades to the nearest palette colour elsewhere); where the
terminal speaks Sixel or the Kitty graphics protocol the console can draw real pixels
instead. The image is scaled to the widget keeping its aspect ratio (a cell is about twice
as tall as wide, so two pixels per cell give square pixels) and centred.
"""

from __future__ import annotations

import numpy as np
from rich.segment import Segment
from rich.style import Style
from textual.geometry import Size
from textual.strip import Strip
from textual.widget import Widget

HALF_BLOCK = "\u2580"


def fit_size(image_hw: tuple[int, int], cells_wh: tuple[int, int]) -> tuple[int, int]:
    """Pixel size (width, height) that fits `cells_wh` cells (2 pixels a cell vertically)."""
    h, w = image_hw
    cw, ch = cells_wh
    if h <= 0 or w <= 0 or cw <= 0 or ch <= 0:
        return 0, 0
    scale = min(cw / w, 2 * ch / h)
    out_w = max(1, min(cw, int(round(w * scale))))
    out_h = max(2, min(2 * ch, int(round(h * scale))))
    out_h += out_h % 2
    return out_w, min(out_h, 2 * ch)


def resample(rgb: np.ndarray, out_w: int, out_h: int) -> np.ndarray:
    """Area-average down-sampling (nearest when up-sampling), pure NumPy."""
    h, w = rgb.shape[:2]
    ys = np.linspace(0, h, out_h + 1)
    xs = np.linspace(0, w, out_w + 1)
    if out_h <= h and out_w <= w:
        # Integral image: the mean over each output cell's source rectangle.
        integral = np.zeros((h + 1, w + 1, 3), dtype=np.float64)
        integral[1:, 1:] = rgb.astype(np.float64).cumsum(0).cumsum(1)
        y0 = ys[:-1].astype(int)
        y1 = np.maximum(ys[1:].astype(int), y0 + 1)
        x0 = xs[:-1].astype(int)
        x1 = np.maximum(xs[1:].astype(int), x0 + 1)
        total = (
            integral[y1][:, x1] - integral[y0][:, x1] - integral[y1][:, x0] + integral[y0][:, x0]
        )
        area = ((y1 - y0)[:, None] * (x1 - x0)[None, :])[..., None]
        return np.clip(total / area + 0.5, 0, 255).astype(np.uint8)
    yi = np.minimum(((ys[:-1] + ys[1:]) / 2).astype(int), h - 1)
    xi = np.minimum(((xs[:-1] + xs[1:]) / 2).astype(int), w - 1)
    return rgb[yi][:, xi]


def half_block_lines(rgb: np.ndarray, width: int, height: int) -> list[list[Segment]]:
    """The image as `height` lines of at most `width` half-block segments, centred."""
    out_w, out_h = fit_size(rgb.shape[:2], (width, height))
    if out_w == 0:
        return []
    small = resample(rgb, out_w, out_h)
    pad_left = (width - out_w) // 2
    pad_top = (height - out_h // 2) // 2
    cache: dict[tuple, Style] = {}
    lines: list[list[Segment]] = [[] for _ in range(pad_top)]
    for row in range(out_h // 2):
        top = small[2 * row]
        bottom = small[2 * row + 1]
        segments = [Segment(" " * pad_left)] if pad_left else []
        for (r1, g1, b1), (r2, g2, b2) in zip(top.tolist(), bottom.tolist()):
            key = (r1, g1, b1, r2, g2, b2)
            style = cache.get(key)
            if style is None:
                style = Style(color=f"rgb({r1},{g1},{b1})", bgcolor=f"rgb({r2},{g2},{b2})")
                cache[key] = style
            segments.append(Segment(HALF_BLOCK, style))
        lines.append(list(Segment.simplify(segments)))
    return lines


class CameraView(Widget):
    """Shows an RGB image (H, W, 3 uint8) scaled to the widget, or a one-line message."""

    DEFAULT_CSS = """
    CameraView { height: 1fr; }
    """
    ALLOW_MAXIMIZE = True  # the console's `z` key shows it on the whole screen

    def __init__(self, *, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes)
        self._rgb: np.ndarray | None = None
        self._message = "no image yet"
        self._lines: list[list[Segment]] | None = None
        self._lines_size: Size | None = None

    def show_image(self, rgb: np.ndarray | None, message: str = "") -> None:
        """Show `rgb`, or `message` when there is no image."""
        if rgb is not None:
            rgb = np.asarray(rgb)
            if rgb.ndim != 3 or rgb.shape[2] < 3:
                raise ValueError(f"camera image must be (H, W, 3), got {rgb.shape}")
            rgb = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8)
        self._rgb = rgb
        self._message = message
        self._lines = None
        self.refresh()

    @property
    def has_image(self) -> bool:
        return self._rgb is not None

    def _ensure_lines(self) -> list[list[Segment]]:
        size = self.size
        if self._lines is None or self._lines_size != size:
            if self._rgb is None:
                self._lines = []
            else:
                self._lines = half_block_lines(self._rgb, size.width, size.height)
            self._lines_size = size
        return self._lines

    def render_line(self, y: int) -> Strip:
        width = self.size.width
        if self._rgb is None:
            if y == self.size.height // 2:
                text = self._message[:width]
                pad = (width - len(text)) // 2
                style = self.rich_style + Style(dim=True, italic=True)
                return Strip([Segment(" " * pad + text, style)]).extend_cell_length(width)
            return Strip.blank(width, self.rich_style)
        lines = self._ensure_lines()
        if y < len(lines):
            return Strip(lines[y]).extend_cell_length(width, self.rich_style)
        return Strip.blank(width, self.rich_style)
