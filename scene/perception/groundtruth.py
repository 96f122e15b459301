"""Ground truth for tests and benchmarks, from the label image (never an input to perception).

`compare(frame, label_to_object, perception, params)` matches perceived objects to the
label image's objects and measures the issue's accuracy figures on one frame:
- ground-truth objects: the label values that `label_to_object` names, with at least the
  minimum cluster size of visible pixels;
- a perceived object is matched to the ground-truth object holding most of its pixels when
  that object also has most of its visible pixels inside the perceived mask (one-to-one);
- ground-truth TOT/TOU/ratios are measured with the same code (scene.perception.occlusion)
  on the label image's masks and the rendered depth;
- segments per object: split (one object, two or more segments) and merged (one segment
  holding much of two or more objects), `segments`;
- dirt: the ground-truth observation is "dirty" when the object's visible pixels in the
  label image hold at least the threshold of green pixels (visible green).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scene.perception.dirt import green_pixels
from scene.perception.occlusion import occlusion_stats
from scene.perception.params import PerceptionParams

MERGED_SHARE = 0.25     # a segment holding this share of each of two objects' visible pixels merges them


@dataclass
class FrameTruth:
    names: list[str]
    labels: np.ndarray                  # (H, W) 0 = none, j + 1 = names[j]
    ratio: np.ndarray
    relations: set[tuple[str, str]]     # (occluder, occluded)
    green: np.ndarray                   # visible green pixels per object
    observed: list[str]


@dataclass
class FrameScore:
    truth_count: int
    perceived_count: int
    matched: int
    count_exact: bool
    true_positive: int                  # occluder relations found
    false_positive: int
    false_negative: int
    ratio_errors: list[float] = field(default_factory=list)
    dirt_agree: int = 0
    dirt_total: int = 0
    details: list[dict] = field(default_factory=list)
    split: list[str] = field(default_factory=list)       # true objects seen as two or more segments
    merged: list[list[str]] = field(default_factory=list)  # segments holding much of two or more objects


def _overlaps(perception, t: FrameTruth):
    """(perceived object, its pixel count, counts (n + 1,) of the true labels under its mask,
    the background's count set to 0, the label holding most of them) for every perceived
    object with pixels, and the true objects' visible sizes (n + 1,)."""
    n = len(t.names)
    sizes = np.bincount(t.labels.reshape(-1), minlength=n + 1)
    rows = []
    for o in perception.objects:
        vals = t.labels[o.mask]
        if len(vals) == 0:
            continue
        counts = np.bincount(vals, minlength=n + 1)
        counts[0] = 0
        rows.append((o, len(vals), counts, int(np.argmax(counts))))
    return rows, sizes


def segments(perception, t: FrameTruth) -> tuple[list[str], list[list[str]]]:
    """Split and merged objects: a true object is split when two or more perceived segments
    each hold most of their pixels in it; a segment is merged when it holds at least
    `MERGED_SHARE` of the visible pixels of two or more true objects."""
    n = len(t.names)
    rows, sizes = _overlaps(perception, t)
    owners: dict[int, int] = {}
    merged = []
    for _, npix, counts, j in rows:
        if j and counts[j] * 2 > npix:
            owners[j] = owners.get(j, 0) + 1
        held = [t.names[k - 1] for k in range(1, n + 1) if sizes[k] and counts[k] >= MERGED_SHARE * sizes[k]]
        if len(held) >= 2:
            merged.append(held)
    return sorted(t.names[j - 1] for j, c in owners.items() if c >= 2), merged


def truth(frame, label_to_object: dict[int, str], params: PerceptionParams,
          exclude: set[str] | frozenset = frozenset()) -> FrameTruth:
    h, w = frame.label.shape
    min_px = params.scaled_pixels(params.min_cluster_pixels, h, w)
    labels = np.zeros((h, w), np.int32)
    names = []
    for value, name in sorted(label_to_object.items(), key=lambda kv: kv[1]):
        if name in exclude:
            continue
        m = (frame.label == value) & np.isfinite(frame.depth)
        if m.sum() >= min_px:
            names.append(name)
            labels[m] = len(names)
    n = len(names)
    stats = occlusion_stats(labels, n, np.where(np.isfinite(frame.depth), frame.depth, np.inf),
                            params.occlusion_margin)
    ratio = np.array([stats.ratio(i) for i in range(n)])
    rel = {(names[a], names[i]) for i, a in zip(*np.nonzero(stats.tou > 0))}
    inside = labels > 0
    g = np.zeros((h, w), bool)
    g[inside] = green_pixels(np.asarray(frame.rgb)[:, :, :3][inside], params)
    green = np.bincount(labels[g], minlength=n + 1)[1:]
    thr = params.scaled_pixels(params.dirty_pixels, h, w)
    return FrameTruth(names, labels, ratio, rel, green, ["dirty" if c >= thr else "clean" for c in green])


def match(perception, t: FrameTruth) -> dict[int, str]:
    """Perceived index -> ground-truth name (one-to-one majority overlap)."""
    rows, sizes = _overlaps(perception, t)
    return {o.index: t.names[j - 1] for o, npix, counts, j in rows
            if j and counts[j] * 2 > npix and counts[j] * 2 > sizes[j]}


def compare(frame, label_to_object, perception, params: PerceptionParams = PerceptionParams(),
            exclude=frozenset()) -> FrameScore:
    t = truth(frame, label_to_object, params, exclude)
    m = match(perception, t)
    pred_rel = set()
    for o in perception.objects:
        for a in o.occluders:
            if o.index in m and a in m:
                pred_rel.add((m[a], m[o.index]))
            else:
                pred_rel.add((f"?{a}", f"?{o.index}"))   # a relation on an unmatched segment
    tp = len(pred_rel & t.relations)
    score = FrameScore(
        truth_count=len(t.names), perceived_count=len(perception.objects), matched=len(m),
        count_exact=len(perception.objects) == len(t.names) == len(m),
        true_positive=tp, false_positive=len(pred_rel) - tp, false_negative=len(t.relations) - tp)
    score.split, score.merged = segments(perception, t)
    for o in perception.objects:
        if o.index not in m:
            score.details.append({"perceived": o.index, "truth": None})
            continue
        j = t.names.index(m[o.index])
        err = abs(o.ratio - float(t.ratio[j]))
        score.ratio_errors.append(err)
        score.dirt_total += 1
        score.dirt_agree += int(o.observed == t.observed[j])
        score.details.append({"perceived": o.index, "truth": m[o.index], "ratio": round(o.ratio, 4),
                              "ratio_truth": round(float(t.ratio[j]), 4), "observed": o.observed,
                              "observed_truth": t.observed[j], "green": o.green_pixels,
                              "green_truth": int(t.green[j])})
    return score
