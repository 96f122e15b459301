"""Make the README's Meshcat screenshot, docs/meshcat-live.png, in the test browser.

    .venv/bin/python docs/meshcat_screenshot.py [--scene dirty-behind-clean] [--seed 0]

Serves the Drake world of the scene in Meshcat (localhost, any free port), opens the live
page in headless chromium (tests/browser.py), and takes two screenshots of the live page
while the arm acts: while a LIFT holds the front cup up (the camera then sees the cup
behind it), and after a WASH put the back cup in the dishwasher. The two are cropped and
placed side by side.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

CROP = (slice(40, 560), slice(300, 1020))   # rows, columns of the 1280x800 page


def main() -> int:
    import cv2
    import numpy as np

    from scene.meshcat_server import start_meshcat
    from scene.world import DrakeWorld
    from tests.browser import Browser, find_chromium
    from tests.meshcat_page import MeshcatPage, expected

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="dirty-behind-clean")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(HERE / "meshcat-live.png"))
    args = ap.parse_args()

    meshcat = start_meshcat("localhost", 0)
    world = DrakeWorld(args.scene, seed=args.seed, meshcat=meshcat)
    shots = []
    with Browser(find_chromium()) as b:
        b.open(meshcat.web_url())
        page = MeshcatPage(b)
        camera = page.camera()

        def shoot(_frame=None):
            page.wait_until_at(expected(world, camera)["positions"])
            page.ensure_loaded()
            shots.append(b.screenshot()[CROP])

        names = list(world.h.bodies)
        world.execute("LIFT", world.object_centroid(names[0]), observe=shoot)
        world.execute("WASH", world.object_centroid(names[1]))
        shoot()
    img = np.hstack([shots[0], np.full((shots[0].shape[0], 8, 3), 255, np.uint8), shots[1]])
    cv2.imwrite(args.out, img[:, :, ::-1])
    print(f"wrote {args.out} ({img.shape[1]}x{img.shape[0]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
