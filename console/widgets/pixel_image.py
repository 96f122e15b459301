"""The camera image with real pixels (Sixel or the Kitty graphics protocol, through
textual-image); see `console/pixels.py` for when it is used and what is tested."""

from __future__ import annotations

import numpy as np
from textual.containers import Container
from textual.widgets import Static

from console.pixels import fit_cells


class PixelImage(Container):
    """The camera image with real pixels (textual-image's Sixel or Kitty widget), fitted to the
    panel with its aspect ratio, or a one-line message when there is no image."""

    DEFAULT_CSS = """
    PixelImage { align: center middle; }
    PixelImage > #pixel-message { width: auto; height: 1; color: $text-muted; text-style: italic; }
    """

    def __init__(self, mode: str, **kw) -> None:
        super().__init__(**kw)
        self.mode = mode
        self._rgb: np.ndarray | None = None
        self.image_widget = None

    def compose(self):
        from textual_image.widget import SixelImage, TGPImage

        cls = SixelImage if self.mode == "sixel" else TGPImage
        self.image_widget = cls(None, id="pixel-image")
        yield Static("no image yet", id="pixel-message")
        yield self.image_widget

    @property
    def has_image(self) -> bool:
        return self._rgb is not None

    def show_image(self, rgb: np.ndarray | None, message: str = "") -> None:
        from PIL import Image

        message_widget = self.query_one("#pixel-message", Static)
        if rgb is None:
            self._rgb = None
            self.image_widget.image = None
            self.image_widget.display = False
            message_widget.update(message or "no image")
            message_widget.display = True
            return
        self._rgb = np.ascontiguousarray(np.asarray(rgb)[..., :3], dtype=np.uint8)
        message_widget.display = False
        self.image_widget.display = True
        self.image_widget.image = Image.fromarray(self._rgb)
        self._fit()

    def on_resize(self) -> None:
        self._fit()

    def _fit(self) -> None:
        if self._rgb is None:
            return
        from textual_image._terminal import get_cell_size

        cell = get_cell_size()
        h, w = self._rgb.shape[:2]
        cols, rows = fit_cells((w, h), (self.size.width, self.size.height), (cell.width, cell.height))
        self.image_widget.styles.width = cols
        self.image_widget.styles.height = rows
