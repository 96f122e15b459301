"""Make docs/perception-noise.png: one frame of a scene, exact and through the Kinect model,
each annotated by perception, over their depth images.

    .venv/bin/python docs/perception_noise_figure.py [SCENARIO] [SEED]   (default robot-1 0)
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def depth_image(depth: np.ndarray, lo: float = 0.4, hi: float = 1.1) -> np.ndarray:
    """Depth as colour (near red, far blue), no return black; RGB uint8."""
    v = np.clip((np.where(np.isfinite(depth), depth, hi) - lo) / (hi - lo), 0, 1)
    img = cv2.applyColorMap((255 * (1 - v)).astype(np.uint8), cv2.COLORMAP_JET)[:, :, ::-1].copy()
    img[~np.isfinite(depth)] = 0
    return img


def label(img: np.ndarray, text: str) -> np.ndarray:
    out = img.copy()
    cv2.rectangle(out, (0, 0), (out.shape[1], 26), (0, 0, 0), -1)
    cv2.putText(out, text, (8, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def main(scenario: str = "robot-1", seed: int = 0) -> Path:
    from scene.perception import PerceptionParams, Tracker, draw
    from scene.world import DrakeWorld

    world = DrakeWorld(scenario, seed)
    noisy, exact = world.render(), world.render(noise=False)
    panels = []
    for frame, name in ((exact, "exact image (camera.noise: none)"), (noisy, "Kinect v1 model (camera.noise: kinect)")):
        report = Tracker(PerceptionParams(seed=seed), name=scenario).observe(frame)
        top = label(draw(frame, report.perception, report.ids), f"{name}: perceived")
        bottom = label(depth_image(frame.depth), "depth (black: no return)")
        panels.append(np.vstack([top, bottom]))
    fig = np.hstack([panels[0], np.full((panels[0].shape[0], 6, 3), 255, np.uint8), panels[1]])
    out = Path(__file__).resolve().parent / "perception-noise.png"
    cv2.imwrite(str(out), cv2.cvtColor(fig, cv2.COLOR_RGB2BGR))
    return out


if __name__ == "__main__":
    args = sys.argv[1:]
    print(main(args[0] if args else "robot-1", int(args[1]) if len(args) > 1 else 0))
