"""Where the occlusion ratios' error lies (docs/perception.md, "Tenth round"): oracles on the
perceived outlines, and a colour rule tried on them.

    python -m scripts.ratio_oracles [--generated N] [--seed S] [--json]

Renders the first frame of N generated scenes (scene/generate.py, generator seed S, under the
Kinect model, each in the world of its own seed: what `dishbot bench perception --generated N`
renders), perceives each one and scores, as the bench does (`groundtruth.truth` and `match`),
the occlusion ratio's mean absolute error and the occluder relations' precision and recall for:

- `perceived`: the labels perception measures TOT and TOU on (the segments grown across the
  sensor's gaps and smoothed; scene/perception/perceive.py, step 7), as they are;
- `truth within D px` (D = 1, 2, 3): those labels with every pixel within D px of their
  outlines replaced by the truth's (a true object by the perceived object matched to it; a
  pixel of an unmatched true object keeps its perceived label): what a perfect local
  refinement of the outlines could reach;
- `truth adds` / `truth takes from nearer`: only the truth's pixels within 1 px that perception
  left in no segment / gave to a nearer segment;
- `colour adds` (a rule, not the truth): a pixel within 1 px of an outline that is in no
  segment joins the segment next to it whose local colour (CIE Lab, lightness weighted as for
  dirt, the mean over the segment's pixels in a 15 x 15 window off the outlines) it matches
  best, by 3 units more than the background's; `colour relabels`: the same between any two
  labels.

The truth is for scoring only (the oracles use it as their one input besides perception's).
"""

from __future__ import annotations

import argparse
import importlib
import json
import statistics
import sys

import numpy as np


def _capture():
    """perceive(frame, params) -> (Perception, the labels, their depth and the measurement's
    arguments TOT and TOU were taken on, the crop's origin, the colour contact step's inputs)."""
    P = importlib.import_module("scene.perception.perceive")
    cap: dict = {}
    smooth, stats, contacts, objects = P.smooth_outlines, P.occlusion_stats, P.contacts_seen_in_colour, P._objects

    def _smooth(labels, rounds):
        cap["smoothed"] = out = smooth(labels, rounds)
        return out

    def _stats(labels, n, depth, *a, **k):
        if labels is cap.get("smoothed"):
            cap["final"] = (labels, n, depth, a, k)
        return stats(labels, n, depth, *a, **k)

    def _contacts(st, labels, n, rgb, chroma, params):
        cap["colour"] = (rgb, chroma)
        return contacts(st, labels, n, rgb, chroma, params)

    def _objects(full, origin, *a, **k):
        cap["origin"] = origin
        return objects(full, origin, *a, **k)

    def run(frame, params):
        """One frame perceived with the four steps wrapped (put back afterwards)."""
        cap.clear()
        P.smooth_outlines, P.occlusion_stats, P.contacts_seen_in_colour, P._objects = \
            _smooth, _stats, _contacts, _objects
        try:
            return P.perceive(frame, params), dict(cap)
        finally:
            P.smooth_outlines, P.occlusion_stats, P.contacts_seen_in_colour, P._objects = \
                smooth, stats, contacts, objects

    return run, stats, contacts


def _edge_band(labels: np.ndarray, d: int) -> np.ndarray:
    import cv2

    lab16 = labels.astype(np.uint16)
    k3 = np.ones((3, 3), np.uint8)
    edge = ((cv2.erode(lab16, k3) != lab16) | (cv2.dilate(lab16, k3) != lab16)).astype(np.uint8)
    return cv2.dilate(edge, np.ones((2 * d + 1, 2 * d + 1), np.uint8)) > 0


def colour_rule(labels, depth, rgb, objects, params, only_add: bool, margin: float = 3.0, win: int = 15):
    """The colour rule of the module docstring (NumPy and OpenCV; a trial, not perception's)."""
    import cv2

    from scene.perception.dirt import lab

    h, w = labels.shape
    n = int(labels.max())
    wgt = np.array([params.dirt_lightness_weight, 1.0, 1.0], np.float32)
    L = (lab(np.ascontiguousarray(rgb).reshape(-1, 3)).reshape(h, w, 3) * wgt).astype(np.float32)
    band = _edge_band(labels, 1)
    ys, xs = np.nonzero(band)
    px = L[ys, xs]
    best = np.full(len(ys), np.inf, np.float32)
    arg = labels[ys, xs].copy()
    cur = np.full(len(ys), np.inf, np.float32)
    for c in range(n + 1):
        mc = labels == c
        near = cv2.dilate(mc.astype(np.uint8), np.ones((3, 3), np.uint8))[ys, xs] > 0
        if not near.any():
            continue
        inner = (mc & ~band).astype(np.float32)
        cnt = cv2.boxFilter(inner, -1, (win, win), normalize=False, borderType=cv2.BORDER_CONSTANT)[ys, xs]
        sums = np.stack([cv2.boxFilter(L[:, :, k] * inner, -1, (win, win), normalize=False,
                                       borderType=cv2.BORDER_CONSTANT)[ys, xs] for k in range(3)], 1)
        whole = L[mc & ~band].mean(axis=0) if (mc & ~band).any() else L[mc].mean(axis=0)
        model = np.where((cnt >= 8)[:, None], sums / np.maximum(cnt, 1)[:, None], whole[None, :])
        dist = np.where(near, np.linalg.norm(px - model, axis=1), np.inf)
        own = labels[ys, xs] == c
        cur[own] = dist[own]
        better = dist < best
        best[better], arg[better] = dist[better], c
    change = (arg != labels[ys, xs]) & (cur - best > margin)
    if only_add:
        change &= (labels[ys, xs] == 0) & (arg > 0)
    out, z = labels.copy(), depth.copy()
    med = np.array([0.0] + [o.depth for o in objects], np.float32)
    cy, cx, cl = ys[change], xs[change], arg[change]
    out[cy, cx] = cl
    z[cy[cl > 0], cx[cl > 0]] = med[cl[cl > 0]]
    return out, z


VARIANTS = ("perceived", "truth within 1 px", "truth within 2 px", "truth within 3 px", "truth adds",
            "truth takes from nearer", "colour adds", "colour relabels")


def measure(frames) -> dict:
    from scene.perception.groundtruth import match, truth
    from scene.perception.params import PerceptionParams

    run, stats_of, contacts = _capture()
    acc = {v: {"errors": [], "tp": 0, "fp": 0, "fn": 0} for v in VARIANTS}
    for bf in frames:
        pp = PerceptionParams(seed=bf.seed)
        p, cap = run(bf.frame, pp)
        if "final" not in cap:          # an exact frame, or no objects: nothing to refine
            continue
        t = truth(bf.truth, bf.label_to_object, pp, exclude=bf.off_table)
        m = match(p, t)
        labels, n, depth, a, k = cap["final"]
        ya, xa = cap["origin"]
        h, w = labels.shape
        tl = t.labels[ya:ya + h, xa:xa + w]
        index = {name: i for i, name in m.items()}
        to_perceived = np.array([0] + [index[nm] + 1 if nm in index else -1 for nm in t.names], np.int32)
        want = to_perceived[tl]                       # -1: an unmatched true object (kept as perceived)
        med = np.array([0.0] + [o.depth for o in p.objects], np.float32)
        for v in VARIANTS:
            lb, z = labels, depth
            if v.startswith("truth"):
                d = int(v.split()[2]) if "within" in v else 1
                sel = _edge_band(labels, d) & (want >= 0) & (want != labels)
                if v == "truth adds":
                    sel &= (labels == 0) & (want > 0)
                elif v == "truth takes from nearer":
                    sel &= (labels > 0) & (want > 0) & (med[np.maximum(want, 0)] > med[labels])
                lb, z = labels.copy(), depth.copy()
                lb[sel] = want[sel]
                grown = sel & (lb > 0)
                z[grown] = med[lb[grown]]
            elif v.startswith("colour"):
                if "colour" not in cap:
                    continue
                lb, z = colour_rule(labels, depth, cap["colour"][0], p.objects, pp, only_add=v == "colour adds")
            st = stats_of(lb, n, z, *a, **k)
            if "colour" in cap:
                st = contacts(st, lb, n, cap["colour"][0], cap["colour"][1], pp)
            ratios = st.ratios()
            pred = {(m.get(int(o), f"?{o}"), m.get(i, f"?{i}")) for i in range(n) for o in np.flatnonzero(st.tou[i] > 0)}
            tp = len(pred & t.relations)
            r = acc[v]
            r["tp"] += tp
            r["fp"] += len(pred) - tp
            r["fn"] += len(t.relations) - tp
            r["errors"] += [abs(float(ratios[i]) - float(t.ratio[t.names.index(nm)])) for i, nm in m.items()]
    out = {}
    for v, r in acc.items():
        tp = r["tp"]
        out[v] = {"ratio_mae": round(statistics.fmean(r["errors"]), 4) if r["errors"] else None,
                  "relation_precision": round(tp / max(tp + r["fp"], 1), 4),
                  "relation_recall": round(tp / max(tp + r["fn"], 1), 4), "objects": len(r["errors"])}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scripts.ratio_oracles", description=__doc__.split("\n\n")[0])
    ap.add_argument("--generated", type=int, default=200, help="generated scenes (default 200)")
    ap.add_argument("--seed", type=int, default=0, help="the generator's seed (default 0)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.generated < 1:
        ap.error(f"--generated must be at least 1 (got {args.generated})")
    from scene.perception.bench import render_generated

    frames = render_generated(args.generated, args.seed,
                              progress=lambda i, n, what: print(f"rendering {i + 1}/{n}: {what}", file=sys.stderr))
    res = measure(frames)
    if args.json:
        print(json.dumps({"generated": args.generated, "seed": args.seed, "variants": res}, indent=1))
    else:
        print(f"{'labels measured':26s} {'ratio MAE':>9s} {'P':>7s} {'R':>7s}")
        for v, r in res.items():
            print(f"{v:26s} {r['ratio_mae']:9.4f} {r['relation_precision']:7.4f} {r['relation_recall']:7.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
