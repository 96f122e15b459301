"""The simulator's truth: what only the simulation knows, for rewards, metrics and tests.

`Truth(station)` reads the objects' poses, locations ('table', 'dishwasher', 'floor', 'hand'),
contacts and speeds, the renderer's label image and, from it, each object's visible points. The
robot never decides from it: scene/motion.py does not import this module
(tests/test_architecture.py), and the environment gives the planner only what perception and the
hand report (sessions/drake_env.py); `DrakeWorld` uses it to judge an action's outcome
(`ActionOutcome`'s truth fields) and for `ground_truth()`.
"""

from __future__ import annotations

import math

import numpy as np

from scene.camera import back_project
from scene.controllers import grasp_point_of
from scene.layout import (DISHWASHER_INNER, DISHWASHER_WALL, DISHWASHER_XY, FINGER_JOINTS, KNOCK_MOVE_M, STILL_V,
                          TABLE_X, TABLE_Y, TIP_DEG)
from scene.scenario import CUP_HEIGHT
from scene.datatypes import ObjectTruth


class Truth:
    def __init__(self, station):
        self._s = station
        plant, arm = station.plant, station.h.arm
        self.label_to_object = station.label_to_object
        self._objects = {o.name: o for o in station.scenario.objects}
        self._fingers = {int(plant.GetBodyByName(f"{f}{s}", arm).index()) for f in FINGER_JOINTS for s in ("", "_tip")}
        self._arm_bodies = {int(b) for b in plant.GetBodyIndices(arm)}

    def _contacts(self):
        s = self._s
        results = s.plant.get_contact_results_output_port().Eval(s.plant_context)
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            yield int(info.bodyA_index()), int(info.bodyB_index())

    # ---- poses and locations -----------------------------------------------------------
    def poses(self) -> dict[str, np.ndarray]:
        s = self._s
        return {n: s.plant.EvalBodyPoseInWorld(s.plant_context, b).GetAsMatrix4() for n, b in s.h.bodies.items()}

    def location(self, name: str, X: np.ndarray) -> str:
        """Where the object `name` at pose X is: dishwasher, floor, hand or table."""
        p = X[:3, 3]
        # Inside the box's footprint and below 2.5 wall heights (objects heap up in it).
        if (abs(p[0] - DISHWASHER_XY[0]) < DISHWASHER_INNER / 2 and abs(p[1] - DISHWASHER_XY[1]) < DISHWASHER_INNER / 2
                and p[2] < 2.5 * DISHWASHER_WALL and not self.touching_fingers(name)):
            return "dishwasher"
        if p[2] < -0.03 or not (TABLE_X[0] < p[0] < TABLE_X[1] and TABLE_Y[0] < p[1] < TABLE_Y[1]):
            return "floor"
        s = self._s
        if (p[2] > 0.03 and np.linalg.norm(p - grasp_point_of(s.plant, s.plant_context, s.h.arm)) < 0.12
                and self.touching_fingers(name)):
            return "hand"
        return "table"

    def touching_fingers(self, name: str) -> bool:
        """Do at least two contacts join the object to the fingers?"""
        body = int(self._s.h.bodies[name].index())
        n = sum(1 for a, b in self._contacts() if (a == body and b in self._fingers) or (b == body and a in self._fingers))
        return n >= 2

    def ground_truth(self) -> list[ObjectTruth]:
        out = []
        for n, X in self.poses().items():
            o = self._objects[n]
            out.append(ObjectTruth(name=n, kind=o.kind if o.kind == "cup" else f"toy:{o.shape}", dirty=o.dirty,
                                   pose=X, location=self.location(n, X), straws=o.straws, lying=o.lying))
        return out

    def nearest_object(self, p) -> str | None:
        """The object whose centre (a cup's: half its height up its axis, however it stands or
        lies now) is nearest the point `p` in the table plane, within 8 cm: what a hand aimed at
        `p` went for. (A cup that fell over has its middle 4.75 cm from its base: gen-5-011's cup,
        dropped in the carry and washed from where it lay, was judged "no object at the target
        point".)"""
        best, bd = None, 0.08
        for n, X in self.poses().items():
            c = X[:3, 3].copy()
            if self._objects[n].kind == "cup":
                c += X[:3, 2] * (CUP_HEIGHT / 2)
            d = np.linalg.norm((c - p)[:2])
            if d < bd:
                best, bd = n, d
        return best

    # ---- what an action did --------------------------------------------------------------
    def disturbed(self, before: dict, exclude: str | None) -> str | None:
        """An object other than `exclude` (not in the dishwasher) tipped or pushed since `before`."""
        now = self.poses()
        for n, X0 in before.items():
            if n == exclude or self.location(n, now[n]) == "dishwasher":
                continue
            X = now[n]
            moved = np.linalg.norm(X[:2, 3] - X0[:2, 3])
            lean = math.degrees(math.acos(np.clip(X[:3, 2] @ X0[:3, 2], -1, 1)))
            if lean > TIP_DEG:
                return f"knocked over {n}"
            if moved > KNOCK_MOVE_M:
                return f"pushed {n} {moved * 100:.0f} cm"
        return None

    def arm_contacts(self, exclude: str | None = None) -> list[str]:
        """The scenario objects other than `exclude` the arm touches now."""
        names = {int(b.index()): n for n, b in self._s.h.bodies.items()}
        out = set()
        for a, b in self._contacts():
            for x, y in ((a, b), (b, a)):
                if x in self._arm_bodies and y in names and names[y] != exclude:
                    out.add(names[y])
        return sorted(out)

    def left_table(self, before: dict) -> dict:
        """Objects on the table before that are now on the floor, with where they are."""
        out = {}
        now = self.poses()
        for n, X0 in before.items():
            if self.location(n, X0) == "table" and self.location(n, now[n]) == "floor":
                out[n] = {"location": "floor", "position": [round(float(v), 3) for v in now[n][:3, 3]]}
        return out

    def snapshot(self) -> tuple[float, dict[str, np.ndarray]]:
        """(simulated time, every object's pose) now: for `still_moving(since=...)`."""
        return self._s.time, self.poses()

    def still_moving(self, since: tuple[float, dict] | None = None) -> dict:
        """Objects on the table still moving faster than STILL_V (m/s). With `since`, a
        `snapshot` taken earlier, only those that also moved, on the mean, at least half that
        fast in the table plane since then: a resting object's contacts can chatter at several
        cm/s while it stays put (gen-1-124: a lying cup put back read 2 cm/s at the end of the
        next action, 12 s after its put-down, while it crept 0.05 cm/s)."""
        s = self._s
        out = {}
        now = self.poses()
        for n, b in s.h.bodies.items():
            v = np.linalg.norm(s.plant.EvalBodySpatialVelocityInWorld(s.plant_context, b).translational())
            if v <= STILL_V or self.location(n, now[n]) != "table":
                continue
            if since is not None and n in since[1]:
                dt = s.time - since[0]
                if dt > 0 and np.linalg.norm(now[n][:2, 3] - since[1][n][:2, 3]) / dt < STILL_V / 2:
                    continue
            out[n] = round(float(v), 3)
        return out

    # ---- what the camera shows of each object ------------------------------------------------
    def label_image(self) -> np.ndarray:
        return self._s.label_image()

    def object_points(self, name: str, frame) -> np.ndarray | None:
        """The object's visible points (world, (N, 3)) in `frame` (which carries the label
        image): the stand-in for perception's segment in tests and benches. None when not seen."""
        label = next(k for k, v in self.label_to_object.items() if v == name)
        vs, us = np.nonzero((frame.label == label) & np.isfinite(frame.depth))
        if len(us) == 0:
            return None
        return back_project(us, vs, frame.depth[vs, us].astype(float), frame.K, frame.X_WC)
