"""The measured reach map: where the arm can grasp, shipped as data (`scene/reach_map.json`).

For every node of a grid of target points over the table (x, y every 2 cm, three heights) the
map holds which tilts of the grasp family (scene/grasping.py: 0, 15 or 30 degrees from
vertical) have a whole IK chain - pre-grasp, half-way, grasp, lifted and put-back poses -
with solutions, with the same IK, seeds and order as the robot uses before it moves. A turn of
the hand about its axis is joint j6 alone, so reach does not depend on the turn. The grasp
planner skips a tilt's IK where the map says it fails at every node around the target; the
scenario loader uses `ReachMap.reachable(x, y, z)` to refuse objects no candidate can grasp
(unless `reachable: false`). Lookups are conservative: a point counts as reachable only when
every grid node around it (the four corners of its cell, at the two bracketing heights) is.

This module is the map and its lookup only (JSON and NumPy: the scenario loader imports it);
the builder that measures it is scene/reach.py (`python -m scene.reach build`).
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

import numpy as np

MAP_PATH = Path(__file__).resolve().parent / "reach_map.json"
FORMAT = "dishbot-reach-map"
GRID_X = (0.10, 0.86, 0.02)        # start, stop (inclusive), step (m)
GRID_Y = (-0.36, 0.36, 0.02)
HEIGHTS = (0.03, 0.075, 0.12)      # target heights (m): a lying cup's or toy's centroid ... a tall object's


def _axis(spec) -> np.ndarray:
    a, b, s = spec
    return np.round(np.arange(a, b + s / 2, s), 4)


class ReachMap:
    """The reach map: `bits[iz, iy, ix]` has bit k set when tilt `tilts_deg[k]`'s IK chain
    solves at that node; `min_tilt` is the index of the least such tilt, or -1 (unreachable)."""

    def __init__(self, xs, ys, zs, tilts_deg, bits, meta=None):
        self.xs, self.ys, self.zs = (np.asarray(v, float) for v in (xs, ys, zs))
        self.tilts_deg = tuple(float(t) for t in tilts_deg)
        self.bits = np.asarray(bits, dtype=np.int16)
        low = np.full(self.bits.shape, -1, dtype=np.int8)
        for k in reversed(range(len(self.tilts_deg))):
            low[(self.bits >> k) & 1 == 1] = k
        self.min_tilt = low
        self.meta = dict(meta or {})

    # ---- data ---------------------------------------------------------------------------
    def to_json(self) -> dict:
        return {"format": FORMAT, "version": 2, **self.meta,
                "x": self.xs.tolist(), "y": self.ys.tolist(), "z": self.zs.tolist(),
                "tilts_deg": list(self.tilts_deg), "bits": self.bits.tolist()}

    @classmethod
    def from_json(cls, d: dict) -> "ReachMap":
        if d.get("format") != FORMAT:
            raise ValueError(f"not a reach map (format {d.get('format')!r})")
        meta = {k: v for k, v in d.items() if k not in ("format", "version", "x", "y", "z", "tilts_deg", "bits")}
        return cls(d["x"], d["y"], d["z"], d["tilts_deg"], d["bits"], meta)

    # ---- lookups ------------------------------------------------------------------------
    def _bracket(self, axis: np.ndarray, v: float):
        if v < axis[0] - 1e-9 or v > axis[-1] + 1e-9:
            return None
        i = int(np.clip(np.searchsorted(axis, v, side="right") - 1, 0, len(axis) - 1))
        j = min(i + 1, len(axis) - 1)
        if abs(axis[i] - v) < 1e-9:
            j = i
        return (i, j)

    def _cell(self, arr, x, y, z):
        z = float(np.clip(z, self.zs[0], self.zs[-1]))
        bx, by, bz = self._bracket(self.xs, x), self._bracket(self.ys, y), self._bracket(self.zs, z)
        if bx is None or by is None or bz is None:
            return None
        return arr[np.ix_(sorted(set(bz)), sorted(set(by)), sorted(set(bx)))]

    def min_tilt_at(self, x: float, y: float, z: float) -> float | None:
        """The least tilt (degrees) reaching every grid node around (x, y, z) (else the
        largest of the nodes' least tilts); None when some node is unreachable or the point
        is off the grid."""
        cell = self._cell(self.bits, x, y, z)
        if cell is None or (cell == 0).any():
            return None
        for k, tilt in enumerate(self.tilts_deg):
            if ((cell >> k) & 1 == 1).all():
                return tilt
        return self.tilts_deg[int(self._cell(self.min_tilt, x, y, z).max())]

    def measured_for(self, camera_xy) -> bool:
        """Was the map measured with the camera at `camera_xy`? (The camera sets the direction of
        the centroid bias, so a map holds for the camera it was measured with only.)"""
        return bool(np.allclose(np.asarray(camera_xy, float)[:2], self.meta.get("camera_xy", (np.nan, np.nan))))

    def reachable(self, x: float, y: float, z: float) -> bool:
        return self.min_tilt_at(x, y, z) is not None

    def tilt_fails_around(self, x: float, y: float, z: float, tilt_deg: float) -> bool:
        """Does `tilt_deg`'s chain fail at every grid node around (x, y, z) (both bracketing
        heights)? Then the planner need not try it there (off the grid: False, try it)."""
        if tilt_deg not in self.tilts_deg:
            return False
        cell = self._cell(self.bits, x, y, z)
        return cell is not None and bool(((cell >> self.tilts_deg.index(tilt_deg)) & 1 == 0).all())

    def radial_bounds(self, x: float, y: float, z: float) -> tuple[float, float] | None:
        """The reachable interval [r_min, r_max] (m from the arm's base) along the azimuth of
        (x, y) at height z, from the map (None: nothing reachable on that ray)."""
        psi = math.atan2(y, x)
        rs = np.arange(0.05, 1.0, 0.005)
        ok = [r for r in rs if self.reachable(r * math.cos(psi), r * math.sin(psi), z)]
        if not ok:
            return None
        return float(min(ok)), float(max(ok))

    def describe(self, x: float, y: float, z: float) -> str:
        """The reachable bound at (x, y, z) in words, for error messages."""
        psi = math.degrees(math.atan2(y, x))
        b = self.radial_bounds(x, y, z)
        r = math.hypot(x, y)
        if b is None:
            return f"nothing is reachable at azimuth {psi:.0f} deg"
        return (f"at azimuth {psi:.0f} deg the arm grasps from r = {b[0]:.2f} to {b[1]:.2f} m from its base "
                f"(this object's grasp target: r = {r:.2f} m)")


@functools.lru_cache(maxsize=1)
def shipped_map() -> ReachMap:
    """The reach map shipped with dishbot (`scene/reach_map.json`)."""
    return ReachMap.from_json(json.loads(MAP_PATH.read_text(encoding="utf-8")))
