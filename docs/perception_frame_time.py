"""Perception's CPU time per frame on saved frames (docs/perception.md, "Speed").

    python docs/perception_frame_time.py [CACHE_DIR] [REPEATS]

Renders the first frame of every built-in scene (seed 0, the Kinect model) once into
CACHE_DIR (default /tmp/perception-frames, .npz files; reused when present), then times
`Tracker.observe` + `world_model()` on each frame REPEATS times (default 3) and prints the
median over the frames of each frame's minimum CPU time: with the rendering out of the way
and the minimum taken, two versions of the code can be compared on a shared machine; then,
as `dishbot bench perception` reports them, the medians of all runs' CPU and wall times.
The first frame (imports, the dirt colour table, loading or compiling the numba kernels of
scene/perception/kernels.py) is run before the timing.
"""

from __future__ import annotations

import os
import sys
import time
import types
from pathlib import Path

import numpy as np


def frames(cache: Path) -> list:
    if not cache.is_dir() or not any(cache.glob("*.npz")):
        from scene.perception.bench import render_frames

        cache.mkdir(parents=True, exist_ok=True)
        for bf in render_frames(None, (0,), "kinect"):
            f = bf.frame
            np.savez_compressed(cache / f"{bf.name}.npz", rgb=f.rgb, depth=f.depth, K=f.K, X_WC=f.X_WC)
    out = []
    for path in sorted(cache.glob("*.npz")):
        d = np.load(path)
        out.append(types.SimpleNamespace(rgb=d["rgb"], depth=d["depth"], K=d["K"], X_WC=d["X_WC"]))
    return out


def main() -> None:
    from scene.perception.params import PerceptionParams
    from scene.perception.tracker import Tracker

    cache = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("/tmp/perception-frames")
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    fs = frames(cache)
    params = PerceptionParams(seed=0)
    from scene.perception import kernels

    kernels.load()                                      # the numba kernels (compiled or from the cache)
    Tracker(params, name="warm-up").observe(fs[0])      # imports and the colour table
    best, cpu, wall = [], [], []
    for fr in fs:
        b = float("inf")
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            tracker = Tracker(params, name="frame")
            tracker.observe(fr)
            tracker.world_model()
            cpu.append(time.process_time() - c0)
            wall.append(time.perf_counter() - t0)
            b = min(b, cpu[-1])
        best.append(b)
    print(f"{len(fs)} frames, CPU per frame (minimum of {repeats}), median {1000 * np.median(best):.1f} ms, "
          f"max {1000 * max(best):.1f} ms; all runs (as the bench): CPU median {1000 * np.median(cpu):.1f} ms, "
          f"wall median {1000 * np.median(wall):.1f} ms; load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
