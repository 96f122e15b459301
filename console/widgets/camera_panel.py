"""The camera panel: what the robot saw, with a legend beside it.

It shows one `view.Frame` at a time: the annotated image after the last step, or - after a
LIFT - the frame taken while the object was held up (the one the observation was made in:
where dirt hidden behind it is actually seen); `v` switches between the two. While the arm
moves it shows the live camera at a low rate (a plain render, not perceived). In the
simulated environment there is no camera: a top view of the world model (`SceneMap`) takes
its place.

The image is drawn by `CameraView` (half-block characters, every terminal) or, where the
terminal speaks an image protocol, with real pixels (`pixels="sixel"` or `"kitty"`, through
textual-image; see `console/pixels.py`).
"""

from __future__ import annotations

import numpy as np
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical

from console.widgets.camera import CameraView
from console.widgets.legend import Legend
from console.widgets.pixel_image import PixelImage
from console.widgets.scene_map import SceneMap
from console.widgets.view import Frame, Snapshot


def decode_png(data: bytes) -> np.ndarray:
    """PNG bytes -> RGB (H, W, 3) uint8."""
    import cv2

    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError("the camera frame is not a readable PNG")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def image_widget(mode: str, **kw):
    """The widget that draws the camera image in `mode` (console/pixels.py: MODES; it has
    `show_image(rgb, message)`): real pixels for `sixel` and `kitty`, half blocks else."""
    if mode in ("sixel", "kitty"):
        return PixelImage(mode, **kw)
    return CameraView(**kw)


class CameraPanel(Vertical):
    """`show(snapshot)` after every step; `show_live(rgb, caption)` while the arm moves;
    `toggle_view()` between a LIFT's observation frame and the frame after the step."""

    ALLOW_MAXIMIZE = True  # `z` shows the panel (image and legend) on the whole screen
    DEFAULT_CSS = """
    CameraPanel #camera-body { height: 1fr; }
    CameraPanel #camera-image { width: 1fr; height: 1fr; }
    CameraPanel.-legend-below #camera-body { layout: vertical; }
    CameraPanel.-legend-below #camera-legend { width: 100%; height: auto; max-height: 50%; padding: 0; }
    CameraPanel.-legend-hidden #camera-legend { display: none; }
    """
    LEGEND_WIDTH = 30  # columns the legend takes beside the image
    # In a small panel the legend is left to the zoom (`z`) when beside or below the image it
    # would leave the image less than this share of the area it has alone (the belief table
    # holds the same observations, and the title says where the legend is).
    LEGEND_MIN_SHARE = 0.6

    def __init__(self, *, simulated: bool, pixels: str = "halfblock", **kw) -> None:
        super().__init__(**kw)
        self.simulated = simulated
        self.pixels = pixels
        self.view = "auto"  # "auto": a LIFT's observation frame when there is one; "after"
        self.frame: Frame | None = None  # the frame on screen (None: live, a map or nothing)
        self.caption = ""  # what the title says the image is
        self._titles: tuple[str, ...] = ("camera",)  # the title, longest first (`_set_title`)
        self._snapshot: Snapshot | None = None
        self._shown_png: bytes | None = None
        self.live = False

    def compose(self) -> ComposeResult:
        with Horizontal(id="camera-body"):
            yield image_widget(self.pixels, id="camera-image")
            yield Legend(id="camera-legend")
        yield SceneMap(id="scene-map")

    def on_mount(self) -> None:
        self.border_title = "camera"
        self._aspect = 4 / 3  # of the image (width / height), until one is shown

    def on_resize(self) -> None:
        self._place_legend()

    def _place_legend(self) -> None:
        """Beside the image, or below it, whichever leaves the image more room (the image keeps
        its aspect ratio; a cell is two pixels high) - or, in a panel too small for both, not
        at all (zoom shows it)."""
        width, height = self.content_region.width, self.content_region.height
        rows = len(self.query_one(Legend).rows) + 1
        if width <= 0 or height <= 0:
            return

        def image_area(w: int, h: int) -> float:
            if w <= 0 or h <= 0:
                return 0.0
            px_w = min(w, 2 * h * self._aspect)
            return px_w * px_w / self._aspect

        beside = image_area(width - self.LEGEND_WIDTH, height)
        below = image_area(width, height - min(rows, height // 2))
        alone = image_area(width, height)
        hidden = (rows > 1 and not self.is_maximized
                  and max(beside, below) < self.LEGEND_MIN_SHARE * alone)
        self.set_class(below > beside, "-legend-below")
        if hidden != self.has_class("-legend-hidden"):
            self.set_class(hidden, "-legend-hidden")
        self._fit_title()

    @property
    def is_maximized(self) -> bool:
        return self.has_class("-maximized")

    @property
    def legend_shown(self) -> bool:
        return not self.has_class("-legend-hidden")

    # ---- what is shown ----------------------------------------------------------------
    def show(self, snap: Snapshot, note: str = "no camera image") -> None:
        if self._snapshot is not None and snap.step != self._snapshot.step:
            self.view = "auto"  # a new step: its LIFT observation frame first, if any
        self._snapshot = snap
        self.live = False
        use_map = self.simulated and snap.frame is None and snap.world is not None
        self.query_one("#camera-body").display = not use_map
        self.query_one(SceneMap).display = use_map
        if use_map:
            self.frame = None
            self._set_title("scene (world model)", "scene")
            self.query_one(SceneMap).show_map(snap.rows, {o.id: o.centroid for o in snap.world.objects})
            return
        frame = snap.lifted if (snap.lifted is not None and self.view == "auto") else snap.frame
        self.frame = frame
        legend = self.query_one(Legend)
        if frame is None:
            self._set_title("camera")
            self._image(None, note)
            legend.show([])
            return
        if frame.lifted:
            self._set_title(f"camera: held up in {frame.lifted} (step {frame.step}; v: after)",
                            f"held up in {frame.lifted} (v: after)", f"held up: {frame.lifted}", "held up")
        elif frame.step:
            other = snap.lifted is not None
            self._set_title(f"camera after step {frame.step}" + ("; v: held up" if other else ""),
                            f"after step {frame.step}" + (" (v: held up)" if other else ""),
                            f"step {frame.step}" + (" (v)" if other else ""))
        else:
            self._set_title("camera: first frame", "first frame")
        legend.show(frame.legend)
        self._place_legend()
        if frame.png is not self._shown_png:
            try:
                rgb = decode_png(frame.png)
                self._aspect = rgb.shape[1] / max(1, rgb.shape[0])
                self._image(rgb)
            except ValueError as exc:
                self._image(None, str(exc))
            self._shown_png = frame.png

    def show_live(self, rgb: np.ndarray, caption: str) -> None:
        """A camera render while the arm moves (not perceived: no legend)."""
        self.live = True
        self.frame = None
        self.query_one("#camera-body").display = True
        self.query_one(SceneMap).display = False
        self._set_title(f"camera: live, {caption}", f"live: {caption}", "live")
        self.query_one(Legend).show([])
        self._image(rgb)
        self._shown_png = None

    def toggle_view(self) -> str:
        """Switch between a LIFT's observation frame and the frame after the step; returns a
        line saying what is shown."""
        snap = self._snapshot
        if snap is None or snap.lifted is None:
            return "only one frame for this step (a LIFT also has the frame taken while held up)"
        self.view = "after" if self.view == "auto" else "auto"
        self.show(snap)
        return f"showing {self.caption}"

    def _set_title(self, *variants: str) -> None:
        """The title, longest first: the panel shows the longest that fits its border (with
        "z: legend" when the legend is left to the zoom)."""
        self.caption = variants[0]
        self._titles = variants
        self._fit_title()

    def _fit_title(self) -> None:
        titles = self._titles
        room = self.size.width - 6  # the corners, the border's dashes and the title's spaces
        hint = "" if self.legend_shown or not self.query_one(Legend).rows else " · z: legend"
        candidates = [t + hint for t in titles] + list(titles)
        self.border_title = next((t for t in candidates if len(t) <= room), titles[-1])

    def _image(self, rgb: np.ndarray | None, message: str = "") -> None:
        widget = self.query_one("#camera-image")
        widget.show_image(rgb, message)
