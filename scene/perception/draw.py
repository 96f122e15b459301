"""The annotated image of what perception saw (the right-hand image of the paper's set-up
figure): each object's edge (its TOT pixels) drawn in blue, and beside it its id, its
occlusion ratio and what was observed (D dirty / C clean)."""

from __future__ import annotations

import cv2
import numpy as np

EDGE = (40, 90, 255)        # RGB
TEXT_BG = (0, 0, 0)
DIRTY = (60, 230, 60)
CLEAN = (255, 255, 255)


def edge_mask(labels: np.ndarray) -> np.ndarray:
    """Pixels of an object with fewer than 8 of their 8 neighbours in the same object."""
    lab = labels.astype(np.int32)
    inside = lab > 0
    if not inside.any():
        return inside
    lo = cv2.erode(lab.astype(np.float32), np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    hi = cv2.dilate(lab.astype(np.float32), np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return inside & ((lo != lab) | (hi != lab))


def draw(frame, perception, ids=None, lifted: str | None = None) -> np.ndarray:
    """The camera frame with perception's objects annotated; `ids` (the tracker's id of each
    perceived object) replaces the plain indices when given. Returns (H, W, 3) uint8 RGB."""
    rgb = np.ascontiguousarray(np.asarray(frame.rgb)[:, :, :3], dtype=np.uint8).copy()
    if perception.labels.shape != rgb.shape[:2]:
        return rgb
    edges = edge_mask(perception.labels)
    rgb[edges] = EDGE
    h, w = rgb.shape[:2]
    scale = max(0.35, min(1.0, h / 960))
    thick = 1
    for o in perception.objects:
        name = ids[o.index] if ids is not None and o.index < len(ids) and ids[o.index] else f"#{o.index}"
        lines = [f"{name}", f"r={o.ratio:.2f} {'D' if o.observed == 'dirty' else 'C'}"]
        x0, y0, x1, y1 = o.bbox
        x = min(max(0, x1 + 3), w - 1)
        y = max(12, y0 + 10)
        for k, text in enumerate(lines):
            (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)
            xx = x if x + tw < w else max(0, x0 - tw - 3)
            yy = min(h - 2, y + k * (th + 4))
            cv2.rectangle(rgb, (xx - 1, yy - th - 2), (xx + tw + 1, yy + base - 1), TEXT_BG, -1)
            colour = DIRTY if (k == 1 and o.observed == "dirty") else CLEAN
            cv2.putText(rgb, text, (xx, yy), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, thick, cv2.LINE_AA)
    if lifted:
        cv2.putText(rgb, f"holding {lifted}", (6, h - 8), cv2.FONT_HERSHEY_SIMPLEX, scale, CLEAN, thick, cv2.LINE_AA)
    for k, warn in enumerate(perception.warnings[:3]):
        cv2.putText(rgb, warn[:80], (6, 16 + k * 16), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 80, 80), 1, cv2.LINE_AA)
    return rgb


def to_png(rgb: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[:, :, ::-1]))
    if not ok:  # pragma: no cover - OpenCV always encodes uint8 images
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()
