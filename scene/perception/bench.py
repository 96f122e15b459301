"""`dishbot bench perception`: time from RGB-D frame to world model, and accuracy against the
label image's ground truth over every built-in scenario (the first frame of each).

Speed: the median over all scenarios and repetitions of perceive + tracking + building the
`WorldModel` for one frame (the frame already rendered). Accuracy (scene.perception.groundtruth):
object count exact, precision and recall of occluder relations (pooled over scenarios),
mean absolute error of the occlusion ratio against the ratio of the ground-truth masks, and
dirt observations against visible green (plus: no truly clean object seen dirty, every dirty
object whose green is hidden seen clean).
"""

from __future__ import annotations

import os
import statistics
import sys
import time

from scene.perception.params import PerceptionParams


def render_first_frames(names=None, seed: int = 0, progress=None):
    """(name, frame, label_to_object, dirty truth) for every built-in scenario (or `names`)."""
    from scene.scenario import builtin_names
    from scene.world import DrakeWorld

    out = []
    names = list(names) if names else builtin_names()
    for k, name in enumerate(names):
        if progress:
            progress(k, len(names), name)
        world = DrakeWorld(name, seed)
        frame = world.render()
        truths = {t.name: t for t in world.ground_truth()}
        out.append((name, frame, dict(world.label_to_object), {n: t.dirty for n, t in truths.items()},
                    {n for n, t in truths.items() if t.location != "table"}))
    return out


def measure(frames, params: PerceptionParams = PerceptionParams(), repeats: int = 5) -> dict:
    from scene.perception.groundtruth import compare
    from scene.perception.perceive import perceive
    from scene.perception.tracker import Tracker

    times = []
    cpu = []
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    per = []
    tp = fp = fn = 0
    errors = []
    dirt_agree = dirt_total = 0
    clean_seen_dirty = hidden_dirt = hidden_dirt_seen_clean = 0
    warnings = []
    first = None
    if frames:  # the first call pays for imports and the dirt colour table: timed apart
        t0 = time.perf_counter()
        Tracker(params, name="warm-up").observe(frames[0][1])
        first = time.perf_counter() - t0
    for name, frame, l2o, dirty, off_table in frames:
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            tracker = Tracker(params, name=name)
            tracker.observe(frame)
            tracker.world_model()
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        p = perceive(frame, params)
        s = compare(frame, l2o, p, params, exclude=off_table)
        tp += s.true_positive
        fp += s.false_positive
        fn += s.false_negative
        errors += s.ratio_errors
        dirt_agree += s.dirt_agree
        dirt_total += s.dirt_total
        for d in s.details:
            if d.get("truth") is None:
                continue
            if not dirty.get(d["truth"], False) and d["observed"] == "dirty":
                clean_seen_dirty += 1
            if dirty.get(d["truth"], False) and d["observed_truth"] == "clean":
                hidden_dirt += 1
                hidden_dirt_seen_clean += d["observed"] == "clean"
        warnings += [f"{name}: {w}" for w in p.warnings]
        per.append({"scenario": name, "objects_truth": s.truth_count, "objects_perceived": s.perceived_count,
                    "count_exact": s.count_exact, "relations_tp": s.true_positive,
                    "relations_fp": s.false_positive, "relations_fn": s.false_negative,
                    "ratio_mae": round(statistics.fmean(s.ratio_errors), 4) if s.ratio_errors else 0.0,
                    "ratio_max_error": round(max(s.ratio_errors), 4) if s.ratio_errors else 0.0,
                    "dirt_agree": s.dirt_agree, "dirt_total": s.dirt_total,
                    "frame_s_median": round(statistics.median(times[-repeats:]), 5),
                    "objects": s.details})
    n = len(frames)
    return {
        "frame_s_median": round(statistics.median(times), 5) if times else None,
        "frame_s_max": round(max(times), 5) if times else None,
        "frame_cpu_s_median": round(statistics.median(cpu), 5) if cpu else None,
        "load_average": round(load, 2) if load is not None else None,
        "first_frame_s": round(first, 5) if first is not None else None,
        "resolution": list(frames[0][1].depth.shape[::-1]) if frames else None,
        "scenarios": n,
        "count_exact_fraction": round(sum(p["count_exact"] for p in per) / n, 4) if n else None,
        "relation_precision": round(tp / (tp + fp), 4) if tp + fp else 1.0,
        "relation_recall": round(tp / (tp + fn), 4) if tp + fn else 1.0,
        "relations_truth": tp + fn,
        "ratio_mae": round(statistics.fmean(errors), 4) if errors else 0.0,
        "ratio_max_error": round(max(errors), 4) if errors else 0.0,
        "dirt_agreement": round(dirt_agree / dirt_total, 4) if dirt_total else 1.0,
        "clean_seen_dirty": clean_seen_dirty,
        "hidden_dirt": hidden_dirt,
        "hidden_dirt_seen_clean": hidden_dirt_seen_clean,
        "repeats": repeats,
        "warnings": warnings,
        "per_scenario": per,
    }


def run_bench(args) -> dict:
    seed = int(getattr(args, "seed", 0) or 0)
    quick = bool(getattr(args, "quick", False))
    progress = None
    if sys.stderr.isatty():
        def progress(k, n, name):
            print(f"\rrendering {k + 1}/{n}: {name:<24}", end="" if k + 1 < n else "\n", file=sys.stderr)
    frames = render_first_frames(seed=seed, progress=progress)
    result = measure(frames, PerceptionParams(seed=seed), repeats=2 if quick else 7)
    result["seed"] = seed
    return result


def format_bench(r: dict) -> str:
    lines = [
        f"perception over {r['scenarios']} built-in scenarios at {r['resolution'][0]}x{r['resolution'][1]}"
        if r.get("resolution") else f"perception over {r['scenarios']} scenarios",
        f"  frame -> world model  median {r['frame_s_median'] * 1000:.1f} ms   max {r['frame_s_max'] * 1000:.1f} ms"
        if r.get("frame_s_median") is not None else "  no frames",
        f"  CPU time per frame    median {r['frame_cpu_s_median'] * 1000:.1f} ms   (load average {r['load_average']} at start)"
        if r.get("frame_cpu_s_median") is not None else None,
        f"  object count exact    {r['count_exact_fraction']:.2%} of scenarios" if r.get("count_exact_fraction") is not None else "",
        f"  occluder relations    precision {r['relation_precision']:.3f}  recall {r['relation_recall']:.3f}"
        f"  ({r['relations_truth']} true)",
        f"  occlusion ratio       mean abs error {r['ratio_mae']:.4f}  max {r['ratio_max_error']:.4f}",
        f"  dirt vs visible green {r['dirt_agreement']:.2%} agree; clean seen dirty {r['clean_seen_dirty']}; "
        f"hidden dirt seen clean {r['hidden_dirt_seen_clean']}/{r['hidden_dirt']}",
        "",
        f"  {'scenario':<24} {'objects':>9} {'rel tp/fp/fn':>13} {'ratio mae':>10} {'dirt':>7} {'ms':>7}",
    ]
    if r.get("first_frame_s") is not None:
        lines.insert(2, f"  first frame of a process {r['first_frame_s'] * 1000:.0f} ms (imports, colour table)")
    for p in r["per_scenario"]:
        lines.append(f"  {p['scenario']:<24} {p['objects_perceived']:>4}/{p['objects_truth']:<4} "
                     f"{p['relations_tp']:>5}/{p['relations_fp']}/{p['relations_fn']:<5} {p['ratio_mae']:>10.4f} "
                     f"{p['dirt_agree']:>3}/{p['dirt_total']:<3} {p['frame_s_median'] * 1000:>7.1f}")
    for w in r.get("warnings", []):
        lines.append(f"  warning: {w}")
    return "\n".join(x for x in lines if x is not None)
