"""Tracking objects across steps and building the planning world model from what was seen.

`Tracker.observe(frame)` perceives a frame and associates its objects with the tracked ones;
`Tracker.after_action(action, frame, lifted_frame)` does the bookkeeping of one executed
LIFT/WASH/FINISH (grasp success or failure, the dishwasher, the observation of the objects
the target hid) and returns a `StepReport` with the planning `Observation`.
`Tracker.world_model()` is the planning core's `WorldModel`.

Choices the paper and the spec leave open (the paper: "objects are matched between steps when
less than 4 cm from their last position; an object still at its place after WASH or LIFT means
the grasp failed"):
- Distances for matching are measured in the table plane (x, y): the 3-D centroid of the
  visible points moves up and down by several centimetres as an object's occlusion changes.
- Association is greedy by distance (deterministic): first pairs closer than `match_distance`
  (same object), then leftover pairs closer than `moved_distance` (the object moved: knocked,
  dropped, put back elsewhere; reported as "moved"; never a segment that rests on nothing,
  `_could_rest`: a cup's straws seen above its rim). Farther, up to `KNOCKED_M`: when exactly
  one track of a known colour kind is not found and the camera sees past its place, and
  exactly one new segment of that kind appears, with a perimeter within a factor 3 of the
  track's (`KNOCKED_SIZE`), it is that object knocked far (a toy that rolled 33 cm in gen-1-000), "moved" too.
  The action's target is never matched so: not found at its place it is held, washed or lost -
  except a WASH's target that the hand held through the lift and had lost before the release
  (`after_action`'s `hand`): it fell somewhere along the carry, which spans the table to the
  dishwasher, so the one new segment of its kind is it at any distance (gen-5-011: dropped
  48 cm from its place; under a new id its "dirty" was forgotten and the robot finished with it
  on the table).
- A tracked object that is not detected is *hidden* unless the camera sees past where it was:
  when the depth at the pixel of its last centroid is nearer than that centroid (plus
  `GONE_BEYOND_M`) something covers it or it is still there but not segmented apart (beside
  the held object in a lifted frame, merged with a neighbour), and with no depth there (a
  Kinect shadow) the camera cannot tell; it stays, fully occluded by the object covering that
  pixel, if any (TOU = TOT). Only when the camera sees past it (the table behind) has it
  *vanished* (off the table, e.g. on the floor) and it leaves the world model. (Before issue
  24 any undetected object the pixel did not show covered vanished: in `clutter-10` a back-row
  cup beside the held one in a LIFT's frame vanished and came back under a new id.)
- Grasp success, when the hand's reading is given (`after_action(..., hand=...)`, what the
  Jaco's fingers sensed: scene/motion.py): the hand held the object through the lift (and a
  WASH's carry) AND vision no longer finds the target at its place (LIFT: in the frame taken
  while it is held up; WASH: after the action, when it is then in the dishwasher). The hand
  holding but the target still at its place is a failure and a "hand-vision-mismatch" event;
  an empty hand with the target gone from its place is a failure and a "lost" event (knocked
  over, off the table or out of view), with where vision last saw it. A hand holding with a
  frame perception cannot use trusts the hand. Without a hand reading (vision only): success
  when the target is no longer at its place; no lifted frame, or a frame perception cannot
  use, counts as a failure: success is never assumed without seeing it. A failure whose cause
  the robot sensed (`after_action(..., sensed=...)`: the descent stopped short on something) is
  not counted in the object's grasp counts: it is not the chance the counts estimate, and the
  next grasp of it keeps clear of what was felt (sessions/drake_env.py).
- A frame perception cannot use at all (no depth, no table, malformed) changes nothing: the
  tracks stay as they were and a "frame-unusable" event is reported.
- A vanished object is removed from the other objects' occluders together with the
  remembered settings that contain it (the world model names only the objects it holds).
- Occluders are re-measured on every frame taken with nothing held (not on lifted frames,
  where the held object is missing). An occluder that left the table keeps its last TOU (so
  the remembered settings that contain it stay readable); one on the table that no longer
  touches the object keeps TOU 0 while remembered settings mention it, otherwise it is dropped.
- The observation memory: each time an object is seen, its occlusion setting (its occluders
  present: on the table and not held) and what was seen of it (dirty when at least the
  threshold of green pixels) are stored, unless that setting is already remembered (the model
  says observing again in a remembered setting gives no new information). When an object
  moves (between two frames taken with nothing held up), every setting with it in it no
  longer is what it was when seen: it becomes evidence (the symbol at the ratio it was seen at, still counted in
  P(dirty): `planning.world.Evidence`), and the setting may be observed anew.
- Ids are `obj1`, `obj2`, ... in order of first sighting, objects of one frame sorted by x then y.
  A new detection within `match_distance` of where a vanished object was last seen, with a
  perimeter within a factor 2 of its, is that object seen again ("reappeared"): it gets its id
  back with its observation memory and grasp counts (the settings of other objects that named
  it were forgotten when it vanished).
- A piece is never of another colour kind than the object it is a piece of (gen-1-001: a
  tower mostly hidden behind a cup with straws was taken for a piece of the cup and had no id).
- A new segment that touches a tracked object's segment in the image and has under
  `FRAGMENT_FRACTION` of its pixels is a piece of it (a toy's foot perception cut off: 126
  pixels beside a 4500-pixel block in `robot-4`), not a new object: its id is None and a
  "fragment" event names the object (before issue 24 it became a phantom second object).
  So is a new segment whose centroid lies within `match_distance` of where an object matched
  in the same frame was last seen: one object cut in two by something in front of it (in
  `clutter-10`, seed 0, the held tower and the arm split back_right into 467 and 307 pixels in
  the LIFT's frame; the farther piece became a phantom `obj11`, hidden behind back_right for
  the rest of the episode). Two objects' centroids are never that close.
- A new segment of an object's kind that a nearer object touching both cuts off from it (or
  that touches it, behind or beside it), whose centroid is within `PIECE_M` of where the object
  was last seen and which, joined to the object's segment (their points' mean), lies within
  `PIECE_JOINED_M` of that place, is a piece of it too (issue 24: in gen-0-006, 12 objects, a
  cup cut in two by a nearer one left its farther piece 5.1 cm off, a phantom; a lying cup cut
  in the middle leaves its pieces 4-6 cm from its middle). Then the object is where both
  pieces' points are. These pieces are judged before the "moved" rule: in gen-0-013 (16
  objects) an unmoved cup not segmented at its place took, as "moved", a piece of a lying cup
  10 cm off (a phantom and a loss); it stays unmatched instead (hidden, with its memory). In a
  frame taken while an object is held up the arm, which is no segment, cuts objects too: there
  a new segment farther than `moved_distance` from the held object's place (which it cannot
  have revealed) needs only the kind and `PIECE_M`.
- In a frame taken while an object is held up, an object not found at its place whose place
  something nearer covers (`_covered`: the arm, the held object) is hidden there, not moved: a
  segment beyond `match_distance` of it, of its kind, at least `moved_distance` from where the
  held object was (which it cannot have revealed) is a part of it seen past them, a "fragment"
  with no id (`_seen_past`; gen-1-124 step 5: cup10 held up hid cup3 but for its straws' tops,
  12 cm from the cup's place; they were taken for the cup moved there, and back after the
  put-back: two "moved" faults, and the cup marked loose, its straws free to lie apart,
  though nothing had moved). Seen past (the table behind its place) it has moved, as before;
  and a move during the lift shows in the frame after the put-back, taken with nothing held.
- In a frame taken while an object is held up, a new segment that arrived nearer the camera
  than what it saw there in the last frame with nothing held up (`_arrived`: by
  `ARRIVED_NEARER_M` over half of its pixels) is the arm, the hand or the held object reaching
  into the height band, not an object: an "arm" event, no id (gen-1-124 step 5: the arm's elbow,
  low beside the cup it held up, "appeared" and "vanished" in one step). An object the lift
  reveals lies farther than what hid it, and appears as before.
- A knocked-over cup's straws are its own, not a new object. A cup holds straws
  (`Track.straws`) once its segment showed `STRAWS_SEEN_VOTES` votes of a straw's red (the
  block's hue: a red straw stays its cup's segment) while standing `STRAWS_TALLER_M` taller
  than a cup; it is `loose` once it has moved since (its straws may lie apart from it now).
  A new segment lower than that, holding `STRAW_MIN_PX` pixels of a straw's colour all in
  parts no thicker than `STRAW_WIDE_M` (a straw is 7 mm thick, a block 6 cm), within
  `STRAW_FALLEN_M` of a loose cup matched in the frame, is a piece of that cup, with or
  without a part of its body (issue 24: in gen-1-001 a descent into cup12's straws knocked it
  over and its red straw, 338 pixels 9 mm wide 7 cm from the cup's middle, became a phantom
  "block"; in gen-0-013 a fallen cup's two crossed straws, 1946 pixels, became one, and later
  the straws with a part of the cup's body another). The rule is the one exception to the
  colour kinds below: a straw votes block (red) or cup (blue).
- Kinds: each segment's kind by colour (`shape.kind_codes` / `kind_of`: cup, block, duck,
  tower or unknown); a track keeps the first known kind it was seen as and is matched only
  to segments not of another kind (and a vanished one is seen again only so): in gen-0-006 a
  lying cup fell against a toy and, matched by position alone, took the toy's id and the toy
  its. The world model reports a track seen as a block, duck or tower as a "toy" (which the
  planners know cannot be dirty, `ObjectModel.can_be_dirty`), any other as a "cup" (a
  segment of no known colour may still be a dirty cup).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scene.perception.inheritance import predict as predict_inheritance
from scene.perception.params import PerceptionParams
from scene.perception.perceive import Perception, perceive
from scene.shapes import CUP_HEIGHT, HEIGHT

MAX_OCCLUDERS = 8
# An undetected object has gone only when the camera sees this far past its last centroid
# (the table behind it): a cup's centroid lies 1-3 cm behind its front surface, so its own
# unsegmented surface reads nearer than the centroid.
GONE_BEYOND_M = 0.02
# held up, a new segment this much nearer than the camera saw there before the lift, over at
# least half of its pixels, is the arm, the hand or the held object: no object (`_arrived`)
ARRIVED_NEARER_M = 0.03
# A new segment under this fraction of the pixels of a tracked object's segment it touches in
# the image is a piece of that object (a foot or edge perception cut off), not a new object.
FRAGMENT_FRACTION = 0.1
# A new segment of a matched object's kind, touching its segment in the image or a nearer object
# that touches both (one object cut in two by something in front of it), its centroid within
# PIECE_M of where that object was last seen (x, y), is a piece of it when the two joined (the
# mean of their points) lie within PIECE_JOINED_M of that place: a lying cup cut in the middle
# leaves pieces at its ends, 4-6 cm from its middle; a whole neighbour of its kind (8 cm off for
# cups) would move the joined centroid by more unless it were a third of the object's size.
PIECE_M = 0.075
PIECE_JOINED_M = 0.02
# The farthest an object may be knocked and keep its id when it is the one of its kind not found
# and the one new segment of its kind (module docstring): the table's reach in front of the arm.
KNOCKED_M = 0.45
# ... with a perimeter within this factor of the track's: a knocked object lands fallen over and
# often partly hidden (gen-1-000: a duck seen with 158 of its 348 edge pixels); the one of its
# kind is what decides.
KNOCKED_SIZE = 3.0
# Every KIND_STRIDE-th pixel of every KIND_STRIDE-th row votes for its segment's kind (colour).
KIND_STRIDE = 2
TOY_KINDS = ("block", "duck", "tower")     # the colour kinds that are toys in the world model
# The highest a segment's points' mean can lie when it is an object resting on the table, seen in
# any part: the tallest object's top (scene/shapes.py HEIGHT) and a centimetre for the sensor.
RESTING_TOP_M = max(HEIGHT.values()) + 0.01
# A cup holds straws (`Track.straws`) once its segment showed at least STRAWS_SEEN_VOTES votes
# of a straw's red (the block's hue: a red straw stays its cup's segment, perceive.py step 6c)
# and stood at least STRAWS_TALLER_M taller than a cup (the straws rise 11 cm above the rim).
STRAWS_SEEN_VOTES = 25
STRAWS_TALLER_M = 0.02
# A new segment lower than a cup with straws that holds STRAW_MIN_PX pixels of a straw's colour,
# in parts no thicker than STRAW_WIDE_M (a straw is 7 mm thick), within STRAW_FALLEN_M of a cup
# that holds straws and has moved since (the straws are 20 cm long), holds that cup's straws: a
# knocked-over cup's straws lie apart from its body, with or without a part of the body.
STRAW_WIDE_M = 0.015
STRAW_FALLEN_M = 0.2
STRAW_MIN_PX = 50


@dataclass
class Track:
    id: str
    position: np.ndarray            # last 3-D centroid (world)
    depth: float                    # last median camera depth of its pixels
    perimeter: int
    location: str = "table"         # 'table' | 'dishwasher'
    occluders: dict[str, int] = field(default_factory=dict)
    memory: dict[frozenset, str] = field(default_factory=dict)   # setting -> 'dirty'|'clean'
    seen_at: dict[frozenset, float] = field(default_factory=dict)  # setting -> the ratio it was seen at
    # observations of settings that moved away (the object or one of the setting's occluders
    # moved since): (ratio then, 'dirty'|'clean'), planning.world.Evidence
    evidence: list[tuple[float, str]] = field(default_factory=list)
    # occlusion inheritance (only with model_params.occlusion_inheritance): occluder -> {the
    # object that would touch this one once that occluder is gone: TOU}, predicted on the
    # last frame taken with nothing held (scene.perception.inheritance)
    inherited: dict[str, dict[str, int]] = field(default_factory=dict)
    success: int = 0
    failure: int = 0
    seen: int = 0                   # frames in which it was detected
    last_index: int | None = None   # index in the last perception it was detected in
    ratio: float = 0.0
    green_pixels: int = 0
    kind: str = "unknown"           # by colour (shape.kind_of): the first known kind it was seen as
    pixels: int = 0                 # its segment's pixels when last detected
    straws: bool = False            # a cup seen holding straws (STRAWS_SEEN_VOTES)
    loose: bool = False             # ... that has moved since: its straws may lie apart from it
    rest: np.ndarray | None = None  # its position in the last frame taken with nothing held up


@dataclass
class TrackReport:
    """What one frame told the tracker."""

    perception: Perception
    ids: list[str | None]           # id of each perceived object (None: not a table object)
    events: list[dict]              # {"event": appeared|vanished|moved|hidden|washed|..., "id": ..., "step": n}
    lifted: str | None = None       # the object held up in this frame (not found at its place)
    target_found: bool | None = None  # the held/washed object was found at its place
    pieces: dict[int, str] = field(default_factory=dict)  # segment index -> the id of the object it is a piece of

    @property
    def warnings(self) -> list[str]:
        return self.perception.warnings


@dataclass
class StepReport:
    action: str
    grasp: bool | None
    observation: object | None      # planning.actions.Observation (None for FINISH)
    observed: list[str]             # ids of the objects whose symbols the observation carries
    events: list[dict]
    reports: list[TrackReport]      # the lifted frame's (if any) and the after frame's


def _xy(p) -> np.ndarray:
    return np.asarray(p, float)[:2]


def _could_rest(o) -> bool:
    """Could the segment be a whole object resting on the table, seen in part? Its points' mean
    is no higher than the tallest object's top (`RESTING_TOP_M`): a segment whose mean lies
    higher is a part held above the table (a cup's straws above its rim), which an object that
    moved cannot be (gen-0-013: a lying cup put back rolled 13 cm; its id went to its
    neighbour's straws, 147 pixels 14.5 cm up, 9 cm from where it lay)."""
    return float(o.centroid[2]) <= RESTING_TOP_M


def _same_kind(a: str, b: str) -> bool:
    """May an object seen as kind `a` be a segment of kind `b`? Unless both are known and differ."""
    return a == "unknown" or b == "unknown" or a == b


def _touch(o, other, margin: int = 2) -> bool:
    """Do two segments touch in the image (within `margin` pixels)?"""
    x0, y0, x1, y1 = o.bbox
    a0, b0, a1, b1 = other.bbox
    if a0 > x1 + margin or x0 > a1 + margin or b0 > y1 + margin or y0 > b1 + margin:
        return False
    ys, xs = np.nonzero(o.mask[y0:y1 + 1, x0:x1 + 1])
    ys, xs = ys + y0, xs + x0
    h, w = other.mask.shape
    return any(other.mask[np.clip(ys + dy, 0, h - 1), np.clip(xs + dx, 0, w - 1)].any()
               for dy in (-margin, 0, margin) for dx in (-margin, 0, margin))


class Tracker:
    def __init__(self, params: PerceptionParams = PerceptionParams(), *, name: str = "perceived",
                 match_distance: float = 0.04, moved_distance: float = 0.15,
                 model_params=None, rewards=None, episode_steps: int = 10):
        from planning.world import ModelParams, Rewards

        self.params = params
        self.name = name
        self.match_distance = match_distance
        self.moved_distance = moved_distance
        self.model_params = model_params if model_params is not None else ModelParams()
        self.rewards = rewards if rewards is not None else Rewards()
        self.episode_steps = episode_steps
        self.step = 0
        self.tracks: dict[str, Track] = {}
        self.gone: dict[str, Track] = {}     # vanished tracks (kept for the record)
        self._next = 1
        self.frames = 0                      # frames processed
        self._rest_depth = None              # the (cleaned) depth of the last frame taken with nothing held up
        self.events: list[dict] = []         # every event so far
        # within one action (after_action): what each track was seen as in each setting, and
        # the tracks whose settings moved away (`_moved_away`, `_symbol`)
        self._seen_this_step: dict[tuple[str, frozenset], str] = {}
        self._moved_this_step: set[str] = set()

    # ------------------------------------------------------------------ frames

    def observe(self, frame, *, held: str | None = None, washed: str | None = None,
                dropped: str | None = None) -> TrackReport:
        """Perceive `frame` and update the tracks.

        `held`: the id of the object a LIFT is holding up in this frame (if it is not found at
        its place it is in the hand: not on the table, hiding nothing). `washed`: the id of the
        object a WASH just carried away (if it is not found at its place it is in the dishwasher).
        `dropped`: the id of the object a WASH's hand lost after the lift, before the release (it
        lies anywhere along the carry: found as one knocked, at any distance).
        """
        perception = perceive(frame, self.params)
        return self.update(perception, frame, held=held, washed=washed, dropped=dropped)

    def update(self, perception: Perception, frame=None, *, held: str | None = None,
               washed: str | None = None, dropped: str | None = None) -> TrackReport:
        if not perception.usable:
            # a frame that could not be analysed tells nothing: the tracks stay as they are
            event = {"event": "frame-unusable", "warnings": list(perception.warnings), "step": self.step}
            self.events.append(event)
            self.frames += 1
            return TrackReport(perception, [], [event], None, None)
        events: list[dict] = []
        objs = perception.objects
        ids: list[str | None] = [None] * len(objs)
        target = held or washed
        active = [t for t in self.tracks.values() if t.location == "table"]
        kinds, red = self._kinds(perception, frame)
        pairs = []
        # held up (a LIFT's frame), segments an object not found at its place may be seen past
        # the arm and the held object, `_seen_past`: segment -> [(distance, track id)]
        past: dict[int, list[tuple[float, str]]] = {}
        if active and objs:
            # (tracks x segments) distances in the table plane, vectorised
            tp = np.array([_xy(t.position) for t in active])
            op = np.array([_xy(o.centroid) for o in objs])
            dist = np.linalg.norm(tp[:, None, :] - op[None, :, :], axis=2)
            for ti, t in enumerate(active):
                # the action's target only counts as found at its own place (the paper's rule); a
                # farther detection is more likely an object it used to hide
                limit = self.match_distance if t.id == target else self.moved_distance
                for oi in np.flatnonzero(dist[ti] < limit):
                    # never a segment of another kind than the object was seen as (a fallen cup
                    # beside a toy does not take the toy's id), nor, moved, one that rests on
                    # nothing (`RESTING_TOP_M`)
                    if _same_kind(t.kind, kinds[oi]) and (dist[ti, oi] < self.match_distance
                                                          or _could_rest(objs[oi])):
                        if dist[ti, oi] >= self.match_distance and self._seen_past(t, objs[oi], held, frame):
                            past.setdefault(int(oi), []).append((float(dist[ti, oi]), t.id))
                        else:
                            pairs.append((float(dist[ti, oi]), t.id, int(oi)))
        pairs.sort()
        used_t: set[str] = set()
        used_o: set[int] = set()
        pieces: dict[int, int] = {}
        cut: dict[int, int] = {}        # pieces of objects cut in two (`_cut_piece_of`)
        for limit, kind in ((self.match_distance, None), (self.moved_distance, "moved")):
            if kind:
                # before an object is judged moved: the pieces of the objects found at their
                # place (a piece of one is not another object that moved there)
                for oi in range(len(objs)):
                    if oi not in used_o and (whole := self._cut_piece_of(oi, objs, ids, kinds, held)) is not None:
                        pieces[oi] = cut[oi] = whole
                        used_o.add(oi)
            for d, tid, oi in pairs:
                if d >= limit or tid in used_t or oi in used_o:
                    continue
                used_t.add(tid)
                used_o.add(oi)
                ids[oi] = tid
                if kind:
                    events.append({"event": "moved", "id": tid, "distance_m": round(d, 3)})
                    self.tracks[tid].loose |= self.tracks[tid].straws
        target_found = None if target is None else target in used_t
        lifted = held if (held is not None and not target_found) else None
        if washed is not None and not target_found:
            t = self.tracks[washed]
            t.location = "dishwasher"
            t.last_index = None
            events.append({"event": "washed", "id": washed})
        # new objects: ids in x-then-y order of their centroids; a piece of a tracked one is none
        new = sorted((oi for oi in range(len(objs)) if oi not in used_o),
                     key=lambda oi: (round(float(objs[oi].centroid[0]), 3), round(float(objs[oi].centroid[1]), 3)))
        pieces.update({oi: whole for oi in new
                       if (whole := self._split_piece_of(oi, objs, ids, used_t, kinds)) is not None
                       or (whole := self._fragment_of(oi, objs, kinds)) is not None
                       or (whole := self._straws_of(oi, objs, ids, frame)) is not None})
        new = [oi for oi in new if oi not in pieces]
        # held up: a segment beside an object hidden at its place by the arm or the held object
        # is a part of it seen past them, not that object moved (`_seen_past`)
        behind = {oi: min(c for c in past[oi] if c[1] not in used_t)[1] for oi in new
                  if any(tid not in used_t for _, tid in past.get(oi, ()))}
        new = [oi for oi in new if oi not in behind]
        for oi in list(new):
            back = self._returned(objs[oi], kinds[oi])
            if back is not None:
                new.remove(oi)
                self.tracks[back] = self.gone.pop(back)
                ids[oi] = back
                events.append({"event": "reappeared", "id": back,
                               "centroid": [round(float(c), 3) for c in objs[oi].centroid]})
        for oi, tid, d in self._knocked(new, objs, kinds, active, used_t, target, frame, dropped):
            new.remove(oi)
            used_t.add(tid)
            ids[oi] = tid
            self.tracks[tid].loose |= self.tracks[tid].straws
            events.append({"event": "moved", "id": tid, "distance_m": round(d, 3)})
        if held is not None:
            # held up: what arrived nearer than the camera saw before the lift is the robot's
            # (the arm, the hand) or what it holds; an object the lift reveals lies behind
            for oi in [oi for oi in new if self._arrived(objs[oi], frame, perception.depth)]:
                new.remove(oi)
                events.append({"event": "arm", "pixels": int(objs[oi].pixels),
                               "centroid": [round(float(c), 3) for c in objs[oi].centroid]})
        for oi in new:
            tid = f"obj{self._next}"
            self._next += 1
            self.tracks[tid] = Track(tid, objs[oi].centroid.copy(), objs[oi].depth, objs[oi].perimeter)
            ids[oi] = tid
            if self.frames > 0:
                events.append({"event": "appeared", "id": tid,
                               "centroid": [round(float(c), 3) for c in objs[oi].centroid]})
        piece_of = {oi: ids[whole] for oi, whole in pieces.items()} | behind
        for oi, tid in sorted(piece_of.items()):
            events.append({"event": "fragment", "id": tid, "pixels": int(objs[oi].pixels),
                           "centroid": [round(float(c), 3) for c in objs[oi].centroid]})
        for oi, tid in enumerate(ids):
            if tid is None:
                continue
            t = self.tracks[tid]
            o = objs[oi]
            t.position = o.centroid.copy()
            parts = [oj for oj, whole in cut.items() if whole == oi]
            if parts:
                # an object cut in two is where its pieces' points are (their mean)
                w = np.array([o.pixels] + [objs[oj].pixels for oj in parts], float)
                c = np.array([o.centroid] + [objs[oj].centroid for oj in parts], float)
                t.position = (w[:, None] * c).sum(axis=0) / max(w.sum(), 1.0)
            t.depth = o.depth
            t.seen += 1
            t.last_index = oi
            t.green_pixels = o.green_pixels
            t.pixels = o.pixels
            if t.kind == "unknown":
                t.kind = kinds[oi]
            if t.kind == "cup" and kinds[oi] == "cup" and red[oi] >= STRAWS_SEEN_VOTES \
                    and o.height >= CUP_HEIGHT + STRAWS_TALLER_M:
                t.straws = True
        # undetected tracks: held, hidden or vanished
        for t in active:
            if t.id in used_t or t.id == lifted or t.location != "table":
                continue
            t.last_index = None
            if frame is not None and self._covered(t, frame):
                events.append({"event": "hidden", "id": t.id})
            else:
                self.gone[t.id] = self.tracks.pop(t.id)
                events.append({"event": "vanished", "id": t.id, "forgotten_settings": self._forget(t.id),
                               "last_position": [round(float(c), 3) for c in t.position]})
        if lifted is None and held is None:
            # (in a frame with nothing held up: a partly hidden object's centroid swings by
            # centimetres while its occluder is held up, and back, without anything moving)
            moved = set()
            for oi, tid in enumerate(ids):
                t = self.tracks.get(tid) if tid is not None else None
                if t is not None:
                    if t.rest is not None and np.linalg.norm(_xy(t.position) - _xy(t.rest)) >= self.match_distance:
                        moved.add(tid)
                    t.rest = t.position.copy()
            self._moved_away(moved)
        if lifted is None:
            self._measure_occlusion(perception, ids, frame)
        if held is None:
            rest = perception.depth if perception.depth is not None else getattr(frame, "depth", None)
            self._rest_depth = None if rest is None else np.asarray(rest, np.float32)
        self._remember(perception, ids, lifted)
        for e in events:
            e.setdefault("step", self.step)
        self.events.extend(events)
        self.frames += 1
        return TrackReport(perception, ids, events, lifted, target_found,
                           {oi: tid for oi, tid in piece_of.items() if tid is not None})

    def _seen_past(self, t: Track, o, held: str | None, frame) -> bool:
        """In a frame taken while `held` is held up, may the segment `o` (beyond match_distance
        of `t`'s place) be a part of `t` seen past the arm and the held object rather than `t`
        moved? Yes when the camera cannot see `t`'s place (`_covered`: something nearer covers
        it) and `o` lies at least moved_distance from where the held object was (so the lift
        cannot have revealed it). gen-1-124 step 5: cup10 held up hid cup3 from the camera but
        for its straws' tops; they, 12 cm from the cup's place, were taken for the cup moved
        there, and again for it moved back after the put-back (two "moved" faults, and the cup
        marked `loose`, though nothing had moved)."""
        if held is None or t.id == held or held not in self.tracks or frame is None:
            return False
        if float(np.linalg.norm(_xy(self.tracks[held].position) - _xy(o.centroid))) < self.moved_distance:
            return False
        return self._covered(t, frame)

    def _knocked(self, new, objs, kinds, active, used_t, target, frame,
                 dropped: str | None = None) -> list[tuple[int, str, float]]:
        """(segment, track id, distance) of each object knocked far (module docstring): per
        known kind, the one track not found whose place the camera sees past, and the one new
        segment of that kind, within `KNOCKED_M` (any distance for the `dropped` one) and a
        factor `KNOCKED_SIZE` in perimeter."""
        missing = [t for t in active if t.id not in used_t and t.id != target and t.kind != "unknown"]
        out = []
        for kind in sorted({t.kind for t in missing}):
            ts = [t for t in missing if t.kind == kind]
            segs = [oi for oi in new if kinds[oi] == kind]
            if len(ts) != 1 or len(segs) != 1:
                continue
            t, oi = ts[0], segs[0]
            d = float(np.linalg.norm(_xy(t.position) - _xy(objs[oi].centroid)))
            if (d < KNOCKED_M or t.id == dropped) and _could_rest(objs[oi]) \
                    and 1 / KNOCKED_SIZE <= objs[oi].perimeter / max(t.perimeter, 1) <= KNOCKED_SIZE \
                    and not (frame is not None and self._covered(t, frame)):
                out.append((oi, t.id, d))
        return out

    def _returned(self, o, kind: str = "unknown") -> str | None:
        """The vanished object a new detection `o` is, seen again at its place: within
        match_distance (x, y) of where it was last seen, with a perimeter within a factor 2 of
        its last, not of another kind (the nearest such), or None."""
        best, bd = None, self.match_distance
        for t in self.gone.values():
            d = float(np.linalg.norm(_xy(t.position) - _xy(o.centroid)))
            if d < bd and t.location == "table" and 0.5 <= o.perimeter / max(t.perimeter, 1) <= 2.0 \
                    and _same_kind(t.kind, kind):
                best, bd = t.id, d
        return best

    def _kinds(self, perception: Perception, frame) -> tuple[list[str], list[int]]:
        """Each segment's kind by colour (`shape.kind_codes` / `kind_of`, the votes of every
        KIND_STRIDE-th pixel of every KIND_STRIDE-th row), "unknown" without a colour image;
        and each segment's votes for the block's red (a straw's red, in a cup's segment)."""
        from scene.perception.shape import KINDS, kind_codes, kind_of

        objs = perception.objects
        rgb = getattr(frame, "rgb", None) if frame is not None else None
        labels = perception.labels
        none = (["unknown"] * len(objs), [0] * len(objs))
        if rgb is None or not objs:
            return none
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[:2] != labels.shape:
            return none
        ys = [o.bbox[1] for o in objs]
        xs = [o.bbox[0] for o in objs]
        y0, x0 = min(ys), min(xs)
        y1 = max(o.bbox[3] for o in objs) + 1
        x1 = max(o.bbox[2] for o in objs) + 1
        lab = labels[y0:y1:KIND_STRIDE, x0:x1:KIND_STRIDE]
        on = lab > 0
        col = rgb[y0:y1:KIND_STRIDE, x0:x1:KIND_STRIDE, :3][on]
        if col.dtype != np.uint8:
            col = np.clip(col, 0, 255).astype(np.uint8)
        codes = kind_codes(col).astype(np.int64)
        seg = lab[on].astype(np.int64)
        k = len(KINDS) + 1
        counts = np.bincount(seg * k + codes, minlength=(len(objs) + 1) * k).reshape(-1, k)
        sizes = counts.sum(axis=1)
        kinds = [kind_of({kd: int(counts[i + 1, j + 1]) for j, kd in enumerate(KINDS)}, int(sizes[i + 1]))
                 for i in range(len(objs))]
        return kinds, [int(v) for v in counts[1:len(objs) + 1, 1 + KINDS.index("block")]]

    def _cut_piece_of(self, oi: int, objs, ids, kinds, held: str | None = None) -> int | None:
        """The index of the matched segment the unmatched segment `oi` is another piece of, or
        None: one object cut in two by something in front of it (module docstring). The
        segment is not of another kind, nor in front of that object's segment (what cuts it),
        its centroid lies within PIECE_M (x, y) of where that object was last seen, it touches
        that object's segment in the image or a nearer object touches both, and the two joined (their points' mean) lie within PIECE_JOINED_M of where
        the object was last seen (the nearest such). In a frame taken while `held` is held up
        the arm, which is no segment, cuts objects too: there a segment farther than
        moved_distance from where the held object was (it can have revealed no object there) needs
        only its kind and PIECE_M."""
        o = objs[oi]
        best, bd = None, PIECE_M
        arm = held is not None and held in self.tracks and \
            float(np.linalg.norm(_xy(self.tracks[held].position) - _xy(o.centroid))) >= self.moved_distance
        for oj, tid in enumerate(ids):
            if tid is None or oj == oi or not _same_kind(kinds[oj], kinds[oi]) \
                    or not _same_kind(self.tracks[tid].kind, kinds[oi]):
                continue
            last = _xy(self.tracks[tid].position)
            d = float(np.linalg.norm(last - _xy(o.centroid)))
            if d >= bd:
                continue
            other = objs[oj]
            if oi in other.occluders:
                continue                # in front of it: what cuts it, not a piece of it
            if arm:
                best, bd = oj, d
                continue
            joined = (other.pixels * _xy(other.centroid) + o.pixels * _xy(o.centroid)) / max(other.pixels + o.pixels, 1)
            if np.linalg.norm(joined - last) >= PIECE_JOINED_M:
                continue
            if set(o.occluders) & set(other.occluders) or oj in o.occluders or _touch(o, other):
                best, bd = oj, d
        return best

    def _split_piece_of(self, oi: int, objs, ids, used_t, kinds) -> int | None:
        """The index of the segment the new segment `oi` is another piece of (module docstring),
        or None: not of another colour kind, its centroid is within match_distance (x, y) of
        where a track matched in this frame was last seen (the nearest such). Two objects'
        centroids are never that close (a cup is 8 cm across); one object cut in two by
        something in front of it is."""
        o = objs[oi]
        best, bd = None, self.match_distance
        for oj, tid in enumerate(ids):
            if tid is None or tid not in used_t or not _same_kind(kinds[oj], kinds[oi]):
                continue
            d = float(np.linalg.norm(_xy(self.tracks[tid].position) - _xy(o.centroid)))
            if d < bd:
                best, bd = oj, d
        return best

    @staticmethod
    def _fragment_of(oi: int, objs, kinds) -> int | None:
        """The index of the segment the segment `oi` is a piece of (module docstring), or None:
        not of another colour kind, it touches that segment in the image (within 2 pixels) and
        has under FRAGMENT_FRACTION of its pixels (the largest such segment). A toy mostly
        hidden behind a cup is no piece of it (gen-1-001: a tower's 1064 pixels behind a
        13740-pixel cup with straws had no id)."""
        o = objs[oi]
        best = None
        for oj, other in enumerate(objs):
            if oj == oi or o.pixels >= FRAGMENT_FRACTION * other.pixels or not _same_kind(kinds[oj], kinds[oi]):
                continue
            if (best is None or other.pixels > objs[best].pixels) and _touch(o, other):
                best = oj
        return best

    def _straws_of(self, oi: int, objs, ids, frame) -> int | None:
        """The index of the cup segment whose straws the new segment `oi` holds (module
        docstring), or None: it holds at least STRAW_MIN_PX pixels of a straw's colour
        (`shape.straw_mask`), all in parts no thicker than STRAW_WIDE_M at its depth (twice the
        largest distance of such a pixel to the nearest other pixel: a straw is 7 mm thick, a
        block 6 cm), it stands lower than a cup with straws, and it lies within STRAW_FALLEN_M
        (x, y) of a cup matched in this frame that holds straws and has moved since it was seen
        with them (`Track.loose`; the nearest such cup)."""
        o = objs[oi]
        if frame is None or not hasattr(frame, "K") or getattr(frame, "rgb", None) is None \
                or o.height >= CUP_HEIGHT + STRAWS_TALLER_M:
            return None
        cups = [(float(np.linalg.norm(_xy(objs[oj].centroid) - _xy(o.centroid))), oj) for oj, tid in enumerate(ids)
                if tid is not None and self.tracks[tid].loose]
        cups = [c for c in cups if c[0] < STRAW_FALLEN_M]
        if not cups:
            return None
        import cv2

        from scene.perception.shape import straw_mask

        x0, y0, x1, y1 = o.bbox
        mask = o.mask[y0:y1 + 1, x0:x1 + 1]
        rgb = np.asarray(frame.rgb)[y0:y1 + 1, x0:x1 + 1, :3]
        straw = np.zeros(mask.shape, np.uint8)
        straw[mask] = straw_mask(np.clip(rgb[mask], 0, 255).astype(np.uint8))
        if int(straw.sum()) < STRAW_MIN_PX:
            return None
        inner = cv2.distanceTransform(np.pad(straw, 1), cv2.DIST_L2, 3)
        thick = 2.0 * float(inner.max()) * o.depth / float(np.asarray(frame.K)[0, 0])
        return min(cups)[1] if thick <= STRAW_WIDE_M else None

    def _forget(self, gone: str) -> int:
        """Remove a vanished object from the other objects' occluders, with the remembered
        settings that contain it (their occlusion ratio needs its TOU; the world model only
        names objects it holds). Returns how many settings were forgotten."""
        n = 0
        for t in self.tracks.values():
            if gone in t.occluders:
                del t.occluders[gone]
                keep = {s: v for s, v in t.memory.items() if gone not in s}
                n += len(t.memory) - len(keep)
                t.memory = keep
        return n

    def _arrived(self, o, frame, depth=None) -> bool:
        """In a frame taken while something is held up: is the new segment `o` something that
        arrived nearer the camera than what it saw there in the last frame with nothing held up
        (by `ARRIVED_NEARER_M`, over at least half of the pixels where both frames have depth,
        and those at least a third of the segment)? That is the arm, the hand or the held
        object reaching into the height band (gen-1-124 step 5: the arm's elbow, low beside the
        cup it held up, became an object that "appeared" and "vanished" in one step). An object
        the lift reveals was hidden behind the held one: it lies farther than what was there.
        `depth`: the frame's cleaned depth the segments were cut from (perception's: the
        sensor leaves a dark arm without depth, and the hole filling gives it its neighbours'),
        else the frame's own."""
        before = self._rest_depth
        now = depth if depth is not None else getattr(frame, "depth", None)
        if before is None or now is None or np.shape(now) != before.shape:
            return False
        m = np.asarray(o.mask, bool)
        a = before[m]
        b = np.asarray(now, np.float32)[m]
        both = np.isfinite(a) & np.isfinite(b) & (a > 0) & (b > 0)
        n = int(np.count_nonzero(both))
        if n == 0 or 3 * n < int(np.count_nonzero(m)):
            return False
        return 2 * int(np.count_nonzero(b[both] < a[both] - ARRIVED_NEARER_M)) >= n

    def _covered(self, t: Track, frame) -> bool:
        """May the undetected track still be at its place? Yes unless the camera sees past it:
        the median depth around the pixel of its last centroid is nearer than the centroid plus
        `GONE_BEYOND_M` (something covers it, or it is still there but not segmented apart -
        beside the held object in a lifted frame, or merged with a neighbour), or there is no
        depth there (a shadow of the Kinect: the camera cannot tell). Out of the image: gone."""
        try:
            K = np.asarray(frame.K, float)
            X = np.asarray(frame.X_WC, float)
            depth = np.asarray(frame.depth, float)
        except AttributeError:
            return False
        p_C = X[:3, :3].T @ (t.position - X[:3, 3])
        if not np.isfinite(p_C).all() or p_C[2] <= 0:
            return False
        u = int(round(K[0, 0] * p_C[0] / p_C[2] + K[0, 2]))
        v = int(round(K[1, 1] * p_C[1] / p_C[2] + K[1, 2]))
        h, w = depth.shape
        if not (0 <= u < w and 0 <= v < h):
            return False
        win = depth[max(0, v - 2):v + 3, max(0, u - 2):u + 3]
        win = win[np.isfinite(win)]
        return not len(win) or float(np.median(win)) < p_C[2] + GONE_BEYOND_M

    def _measure_occlusion(self, perception: Perception, ids, frame) -> None:
        objs = perception.objects
        labels = perception.labels
        for oi, tid in enumerate(ids):
            if tid is None:
                continue
            t = self.tracks[tid]
            o = objs[oi]
            t.perimeter = o.perimeter
            t.ratio = o.ratio
            measured = {ids[a]: tou for a, tou in o.occluders.items() if ids[a] is not None and ids[a] != tid}
            remembered = set().union(*t.memory) if t.memory else set()
            new = {}
            for a, tou in t.occluders.items():
                if a in measured:
                    continue
                other = self.tracks.get(a)
                if other is None or other.location != "table":
                    if a in remembered:
                        new[a] = tou          # left the table: keep its last TOU
                elif a in remembered:
                    new[a] = 0               # on the table, not touching now
            new.update(measured)
            t.occluders = new
        if self.model_params.occlusion_inheritance:
            self._predict_inheritance(perception, ids, frame)
        # hidden tracks: fully occluded by the object now covering their last centroid
        if frame is not None and hasattr(frame, "X_WC") and hasattr(frame, "K"):
            X = np.asarray(frame.X_WC, float)
            K = np.asarray(frame.K, float)
            h, w = labels.shape
            for t in self.tracks.values():
                if t.location != "table" or t.last_index is not None or t.seen == 0:
                    continue
                p_C = X[:3, :3].T @ (t.position - X[:3, 3])
                if p_C[2] <= 0:
                    continue
                u = int(round(K[0, 0] * p_C[0] / p_C[2] + K[0, 2]))
                v = int(round(K[1, 1] * p_C[1] / p_C[2] + K[1, 2]))
                if 0 <= u < w and 0 <= v < h and labels[v, u] > 0:
                    front = ids[labels[v, u] - 1]
                    if front and front != t.id:
                        t.occluders[front] = max(t.perimeter, 1)
                        t.ratio = 1.0
                        other = self.tracks[front]       # it is in front now: never mutual
                        if t.id in other.occluders:
                            del other.occluders[t.id]
                            other.memory = {s: v for s, v in other.memory.items() if t.id not in s}
        # never mutual: when both directions are recorded, the one measured now wins
        for t in self.tracks.values():
            for a in list(t.occluders):
                other = self.tracks.get(a)
                if other is not None and t.id in other.occluders and t.occluders[a] > 0:
                    measured_here = t.last_index is not None and other.last_index is not None and \
                        perception.objects[t.last_index].occluders.get(other.last_index)
                    if measured_here:
                        other.occluders.pop(t.id, None)
                        other.memory = {s: v for s, v in other.memory.items() if t.id not in s}
        for t in self.tracks.values():
            if len(t.occluders) > MAX_OCCLUDERS:
                keep = sorted(t.occluders.items(), key=lambda kv: (-kv[1], kv[0]))[:MAX_OCCLUDERS]
                t.occluders = dict(keep)
                t.memory = {s: v for s, v in t.memory.items() if s <= set(t.occluders)}

    def _predict_inheritance(self, perception: Perception, ids, frame) -> None:
        """Every track's inherited occluders, predicted on this frame (only for occluders seen
        in it: once an occluder is gone, the frame measures the inheriting object directly)."""
        pred = predict_inheritance(perception, frame) if frame is not None and hasattr(frame, "K") else {}
        for t in self.tracks.values():
            t.inherited = {}
        for b, by in pred.items():
            t = self.tracks[ids[b]]
            for a, cs in by.items():
                t.inherited[ids[a]] = {ids[c]: n for c, n in cs.items() if ids[c] != t.id}

    def _members(self, t: Track) -> list[str]:
        """The objects whose presence decides a track's occlusion setting (ObjectModel.setting_members)."""
        members = list(t.occluders)
        if self.model_params.occlusion_inheritance:
            for by in t.inherited.values():
                members += [c for c in by if c not in members]
        return members

    def setting(self, tid: str, lifted: str | None = None) -> frozenset:
        """The occlusion setting of a tracked object now: its occluders (with inheritance: and
        its inherited occluders) on the table, not held, as the camera sees it
        (`planning.world.ObjectModel.canonical`)."""
        t = self.tracks[tid]
        present = [a for a in self._members(t) if a != lifted and a in self.tracks and self.tracks[a].location == "table"]
        if not (self.model_params.occlusion_inheritance and t.inherited):
            return frozenset(present)
        from planning.world import ObjectModel

        return ObjectModel(id=t.id, occluders=t.occluders, inherited=t.inherited).canonical(present, True)

    def _remember(self, perception: Perception, ids, lifted) -> None:
        for oi, tid in enumerate(ids):
            if tid is None:
                continue
            t = self.tracks[tid]
            s = self.setting(tid, lifted)
            seen = perception.objects[oi].observed
            self._seen_this_step[(tid, s)] = seen
            if s not in t.memory:
                t.memory[s] = seen
                t.seen_at[s] = float(perception.objects[oi].ratio)

    def _moved_away(self, moved: set[str]) -> None:
        """What was remembered before an occluder moved no longer tells what a look in its
        setting shows: every setting that has an object in it that moved (at least
        `match_distance` between two frames taken with nothing held up) becomes evidence
        (`Track.evidence`: the symbol at the ratio it was seen at, still counted in P(dirty)),
        and the setting may be observed anew. (Not the moved object's own settings: its
        centroid also moves when what hides it does, and a setting seen again would invite a
        second look: gen-1-000 LIFTed cup2 twice so, cup1 behind it "moving" 4 cm each time.)
        gen-1-000: cup1 seen clean 79 % hidden behind cup2; cup2, knocked 7 cm aside, then
        touched it with 19 pixels, and the old "clean" read as seen almost in plain view held
        cup1's P(dirty) at 0.34 though it had since been seen dirty: the robot FINISHed with it
        on the table."""
        if not moved:
            return
        from planning.world import MAX_EVIDENCE

        for t in self.tracks.values():
            stale = [s for s in t.memory if s & moved]
            for s in stale:
                t.evidence.append((round(t.seen_at.pop(s, t.ratio), 4), t.memory.pop(s)))
                self._moved_this_step.add(t.id)
            if len(t.evidence) > MAX_EVIDENCE:
                del t.evidence[:len(t.evidence) - MAX_EVIDENCE]

    # ------------------------------------------------------------------ actions

    def after_action(self, action, frame=None, lifted_frame=None, hand: dict | None = None,
                     sensed: str | None = None) -> StepReport:
        """Book-keep one executed action and return what the robot observed.

        `action` is a planning Action (or text like 'LIFT:obj1'); `lifted_frame` the frame taken
        while a LIFT held the object up (None if it never was); `frame` the frame after the
        action (None: none taken); `hand` what the hand sensed (`ActionOutcome.hand`: its
        "holding" verdict) or None. The grasp succeeded when the hand held it (if known) and
        the target is not found at its place (LIFT: in the lifted frame; WASH: after the
        action); see the module docstring. The observation's symbols are those of
        `planning.model.observed_objects` (the k nearest objects the target occludes), read
        from the memory of the setting they were seen in.
        """
        from planning.actions import Action, Observation
        from planning.model import observed_objects

        if isinstance(action, str):
            action = Action.parse(action)
        self._seen_this_step, self._moved_this_step = {}, set()
        reports: list[TrackReport] = []
        if action.kind == "FINISH":
            if frame is not None:
                reports.append(self.observe(frame))
            self.step += 1
            return StepReport(str(action), None, None, [], [e for r in reports for e in r.events], reports)
        tid = action.target
        if tid not in self.tracks or self.tracks[tid].location != "table":
            event = {"event": "unknown-target", "id": tid, "step": self.step}
            self.events.append(event)
            if frame is not None:
                reports.append(self.observe(frame))
            self.step += 1
            return StepReport(str(action), False, Observation(False, ()), [],
                              [event] + [e for r in reports for e in r.events], reports)
        observed = observed_objects(self.world_model(), tid)
        extra: list[dict] = []
        grasp = False
        lifted = None
        holding = None if hand is None else bool(hand.get("holding"))
        last = [round(float(c), 3) for c in self.tracks[tid].position]
        found = None                                   # vision: the target still at its place
        if action.kind == "LIFT":
            if lifted_frame is not None:
                rep = self.observe(lifted_frame, held=tid)
                reports.append(rep)
                found = rep.target_found
                lifted = rep.lifted
            if frame is not None:
                rep = self.observe(frame)
                reports.append(rep)
                if lifted_frame is None:
                    found = self._at_place(tid, last)
        else:
            if frame is not None:
                # an empty hand cannot have put it in the dishwasher: then vision alone says
                # whether it is still at its place (hidden, vanished or found); held through the
                # lift and lost before the release, it fell somewhere along the carry
                dropped = tid if (action.kind == "WASH" and holding is False
                                  and bool((hand.get("after_lift") or {}).get("holding"))) else None
                rep = self.observe(frame, washed=None if holding is False else tid, dropped=dropped)
                reports.append(rep)
                found = rep.target_found if holding is not False else self._at_place(tid, last)
        if holding is None:
            grasp = found is False                 # vision only; an unusable frame is no success
        elif holding:
            grasp = found is not True              # the hand holds it and vision does not see it there
            if found:
                extra.append({"event": "hand-vision-mismatch", "id": tid, "step": self.step,
                              "detail": "the hand held something but the target is still at its place"})
        else:
            grasp = False
            if found is False:
                t = self.tracks.get(tid)
                where = "not seen" if t is None or t.last_index is None else "seen elsewhere"
                extra.append({"event": "lost", "id": tid, "step": self.step, "last_position": last,
                              "detail": f"neither in the hand nor at its place ({where})"})
        explained = None if grasp else sensed
        if not grasp:
            failed = {"event": "grasp-failed", "id": tid, "step": self.step}
            if explained:
                failed["sensed"] = explained
            extra.append(failed)
        self.events.extend(extra)
        t = self.tracks.get(tid) or self.gone.get(tid)
        if t is not None:
            if grasp:
                t.success += 1
            elif not explained:
                t.failure += 1
        symbols = tuple(self._symbol(oid, lifted) for oid in observed)
        self.step += 1
        evs = [e for r in reports for e in r.events] + extra
        return StepReport(str(action), grasp, Observation(grasp, symbols), observed, evs, reports)

    def _at_place(self, tid: str, last) -> bool:
        """Was the track detected in the last frame within match_distance of `last`?"""
        t = self.tracks.get(tid)
        return bool(t is not None and t.location == "table" and t.last_index is not None
                    and np.linalg.norm(_xy(t.position) - _xy(last)) < self.match_distance)

    def _symbol(self, oid: str, lifted: str | None) -> str:
        """The observed symbol of an object: what is remembered for its setting during the
        observation (perception stored what it saw there). An object not seen in that setting
        (fully hidden) showed no green: it is remembered clean."""
        t = self.tracks.get(oid)
        if t is None or t.location != "table":
            return "-"
        s = self.setting(oid, lifted)
        seen = t.memory.get(s)
        if seen is None:
            # seen in that setting in this step, which then moved away (`_moved_away`)
            seen = self._seen_this_step.get((oid, s))
        if seen is None:
            seen = "clean"  # not visible in that frame: no green seen
            if oid in self._moved_this_step:
                t.evidence.append((1.0, seen))
            else:
                t.memory[s] = seen
                t.seen_at[s] = 1.0
        return "D" if seen == "dirty" else "C"

    # ------------------------------------------------------------------ the world model

    def _sanitise(self) -> None:
        """Last guard before the world model: occluders name tracked objects only, and a pair
        never occludes both ways (after objects moved, an old relation can meet a new one in
        the other direction; the larger TOU wins, then the smaller id), nor does a longer cycle
        (`_acyclic_occluders`)."""
        for t in self.tracks.values():
            for a in [a for a in t.occluders if a not in self.tracks]:
                del t.occluders[a]
                t.memory = {s: v for s, v in t.memory.items() if a not in s}
            # inherited occluders: of occluders it has, by tracked objects it does not hide,
            # at most MAX_OCCLUDERS setting members in all (the largest TOU first)
            inh = {a: {c: n for c, n in by.items() if c in self.tracks and t.id not in self.tracks[c].occluders}
                   for a, by in t.inherited.items() if a in t.occluders}
            extra = sorted({(n, c) for by in inh.values() for c, n in by.items() if c not in t.occluders},
                           key=lambda nc: (-nc[0], nc[1]))
            room, keep = MAX_OCCLUDERS - len(t.occluders), []
            for _, c in extra:
                if c not in keep and len(keep) < room:
                    keep.append(c)
            t.inherited = {a: d for a, d in ((a, {c: n for c, n in by.items() if c in t.occluders or c in keep})
                                            for a, by in inh.items()) if d}
        for t in sorted(self.tracks.values(), key=lambda t: (len(t.id), t.id)):
            for a in sorted(t.occluders):
                other = self.tracks[a]
                if t.id in other.occluders and a in t.occluders:
                    mine, theirs = t.occluders[a], other.occluders[t.id]
                    loser, drop = (other, t.id) if (mine, -len(a)) >= (theirs, -len(t.id)) else (t, a)
                    self._drop_occluder(loser, drop)
        self._acyclic_occluders()

    def _drop_occluder(self, t: Track, a: str) -> None:
        """`a` no longer occludes `t`: with the remembered settings naming it."""
        del t.occluders[a]
        t.inherited.pop(a, None)
        t.memory = {s: v for s, v in t.memory.items() if a not in s}

    def _acyclic_occluders(self) -> None:
        """No longer cycle of occluders either (a -> b -> c -> a): a relation kept from an older
        frame (TOU 0: its occluder no longer touches, kept while a setting names it) meets
        newer ones after an object moved. The weakest relation of the cycle goes (the smallest
        TOU, then the first on the cycle), as the larger TOU wins between two."""
        from planning.world import ObjectModel, occlusion_cycle

        while True:
            cycle = occlusion_cycle([ObjectModel(id=t.id, occluders=t.occluders) for t in self.tracks.values()])
            if not cycle:
                return
            edges = list(zip(cycle, cycle[1:]))          # (x, y): y occludes x
            x, y = min(edges, key=lambda e: (self.tracks[e[0]].occluders[e[1]], edges.index(e)))
            self._drop_occluder(self.tracks[x], y)

    def _acyclic_inheritance(self) -> None:
        """Inherited occluders never close an occlusion cycle (each occluder is nearer the
        camera): an inherited relation on a cycle is dropped, the cycle's first one first."""
        from planning.world import ObjectModel, occlusion_cycle

        while True:
            objs = [ObjectModel(id=t.id, occluders=t.occluders, inherited=t.inherited) for t in self.tracks.values()]
            cycle = occlusion_cycle(objs, True)
            if not cycle:
                return
            for x, y in zip(cycle, cycle[1:]):
                t = self.tracks[x]
                if y not in t.occluders:
                    t.inherited = {a: d for a, d in ((a, {c: n for c, n in by.items() if c != y})
                                                    for a, by in t.inherited.items()) if d}
                    break
            else:
                return                          # a cycle of measured occluders: not ours to break

    def _memory_json(self, t: Track) -> list[dict]:
        """The remembered settings the world model can name; with inheritance each as the
        camera sees it (`ObjectModel.canonical`), a setting that became another remembered one
        dropped (the smaller one kept)."""
        members = set(self._members(t))
        entries = [(s, v) for s, v in sorted(t.memory.items(), key=lambda kv: (len(kv[0]), sorted(kv[0])))
                   if s <= members]
        if self.model_params.occlusion_inheritance and t.inherited:
            from planning.world import ObjectModel

            canon = ObjectModel(id=t.id, occluders=t.occluders, inherited=t.inherited).canonical
            kept: dict = {}
            for s, v in entries:
                kept.setdefault(canon(s, True), v)   # the smaller setting first
            entries = list(kept.items())
        return [{"occluders": sorted(s), "observed": v} for s, v in entries]

    def world_json(self) -> dict:
        from planning.world import FORMAT, VERSION

        self._sanitise()
        if self.model_params.occlusion_inheritance:
            self._acyclic_inheritance()
        objects = []
        for tid in sorted(self.tracks, key=lambda s: (len(s), s)):
            t = self.tracks[tid]
            objects.append({
                "id": t.id, "kind": "toy" if t.kind in TOY_KINDS else "cup", "location": t.location,
                "centroid": [round(float(c), 4) for c in t.position],
                "perimeter": int(t.perimeter),
                "occluders": {a: int(min(n, t.perimeter)) for a, n in sorted(t.occluders.items())},
                "memory": self._memory_json(t),
                **({"evidence": [{"ratio": r, "observed": v} for r, v in t.evidence]} if t.evidence else {}),
                "grasps": {"success": t.success, "failure": t.failure},
                **({"inherited": {a: {c: int(min(n, t.perimeter)) for c, n in sorted(by.items())}
                                  for a, by in sorted(t.inherited.items())}}
                   if t.inherited and self.model_params.occlusion_inheritance else {}),
            })
        wm = {"format": FORMAT, "version": VERSION, "name": self.name, "objects": objects,
              **({"params": {"occlusion_inheritance": True}} if self.model_params.occlusion_inheritance else {}),
              "episode_steps": self.episode_steps, "step": min(self.step, self.episode_steps)}
        return wm

    def world_model(self):
        from dataclasses import replace as dc_replace

        from planning.world import WorldModel

        world = WorldModel.from_json(self.world_json(), source=f"perception of {self.name}")
        return dc_replace(world, params=self.model_params, rewards=self.rewards)
