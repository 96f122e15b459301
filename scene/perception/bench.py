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
from dataclasses import dataclass

from scene.perception.params import PerceptionParams


@dataclass
class BenchFrame:
    """One benchmark frame: what perception gets (`frame`, through the scenario's sensor model
    or the `--noise` override) and the exact frame of the same instant (`truth`: the label
    image, the exact depth and colour the ground truth is measured on)."""

    name: str
    seed: int
    frame: object
    truth: object
    label_to_object: dict
    dirty: dict
    off_table: set
    solids: dict | None = None      # name -> the true solid where it rests (scene/shapes.py), scoring only
    X_WC_true: np.ndarray | None = None   # where the camera really is (the render; `frame.X_WC` is the nominal pose)


def true_solids(world, scenario) -> dict:
    """Every object's solid (scene/shapes.py) placed by its true pose in `world` (truth: for
    scoring hulls only)."""
    from scene.perception.hulltruth import true_solid

    poses = world.truth.poses()
    return {o.name: true_solid(o.shape if o.kind == "toy" else "cup", poses[o.name], straws=o.straws, handle=o.handle)
            for o in scenario.objects if o.name in poses}


def scenario_with_noise(scenario, noise: str | None):
    """The scenario with its camera model replaced by `noise` ('kinect' | 'none'), or as it is."""
    from planning.errors import UsageError
    from scene.scenario import NOISE_MODELS

    if noise is None:
        return scenario
    if noise not in NOISE_MODELS:
        raise UsageError(f"--noise must be one of {', '.join(NOISE_MODELS)} (got {noise!r})")
    return scenario.with_noise(noise)


def render_frames(sources=None, seeds=(0,), noise: str | None = None, progress=None,
                  variation=None) -> list[BenchFrame]:
    """The first frame of every scenario (built-in names or YAML files; default: all built-ins)
    in the world of every seed; `noise` and `variation` (a VariationSpec) override the
    scenarios' camera model and variation ranges."""
    from scene.scenario import builtin_names, load_scenario

    sources = list(sources) if sources else builtin_names()
    scenarios = [scenario_with_noise(load_scenario(s), noise) for s in sources]
    if variation is not None:
        scenarios = [sc.with_variation(variation) for sc in scenarios]
    return render_scenarios([(sc, seeds) for sc in scenarios], progress)


def render_generated(count: int, seed: int, progress=None) -> list[BenchFrame]:
    """The first frame of `count` generated scenes (scene/generate.py, generator seed `seed`)
    under the Kinect model, each in the world of its own seed."""
    from scene.generate import generate

    return render_scenarios([(g.scenario.with_noise("kinect"), (g.scenario.seed,)) for g in generate(count, seed)],
                            progress)


def generated_option(args, also_refused=()) -> dict | None:
    """`--generated N` of a `dishbot bench` target: None without it, else {"count", "seed" (the
    generator's: --seed), "command" (the `dishbot scenes generate` that writes those scenes)}.
    It refuses --scenes, --seeds and a --noise but kinect: the scenes are generated, under the
    Kinect model, each in the world of its own seed (`also_refused`: more options of the
    target, as (attribute, option) pairs, refused with it). UsageError otherwise."""
    from planning.errors import UsageError

    count = getattr(args, "generated", None)
    if count is None:
        return None
    refused = (("scenes", "--scenes"), ("seeds", "--seeds"), *also_refused)
    given = [opt for attr, opt in refused if getattr(args, attr, None)]
    if getattr(args, "noise", None) not in (None, "kinect"):
        given.append("--noise")
    if given:
        raise UsageError(f"--generated does not take {given[0]}: its scenes are generated (--seed is the "
                         "generator's), under the Kinect model, each in the world of its own seed")
    seed = int(getattr(args, "seed", 0) or 0)
    return {"count": int(count), "seed": seed, "command": generated_command(int(count), seed)}


GENERATED_DIR = "generated-scenes"   # where `generated_command` writes the scenes


def generated_command(count: int, seed: int) -> str:
    """The command that writes the generated scenes a bench used, as GENERATED_DIR/gen-SEED-K.yaml."""
    return f"dishbot scenes generate --count {count} --seed {seed} --out {GENERATED_DIR}"


def generated_file(name: str) -> str:
    """The file `generated_command` writes generated scene `name` to (what `dishbot run` takes)."""
    return f"{GENERATED_DIR}/{name}.yaml"


def render_scenarios(jobs, progress=None) -> list[BenchFrame]:
    """The first frame of each (scenario, seeds) job in the world of each seed."""
    from scene.world import DrakeWorld

    out = []
    total = sum(len(seeds) for _, seeds in jobs)
    for sc, seeds in jobs:
        world = None                       # one world per scenario, reset to each seed
        for seed in seeds:
            if progress:
                progress(len(out), total, f"{sc.name} seed {seed}")
            if world is None:
                world = DrakeWorld(sc, seed)
            else:
                world.reset(seed)
            out.append(bench_frame(world, sc))
    return out


def bench_frame(world, scenario) -> BenchFrame:
    """The benchmark frame of `world` (the DrakeWorld of `scenario`) as it is now."""
    import numpy as np

    frame = world.render()
    truth = world.render(noise=False)
    truths = {t.name: t for t in world.ground_truth()}
    return BenchFrame(scenario.name, int(world.seed), frame, truth, dict(world.label_to_object),
                      {n: t.dirty for n, t in truths.items()},
                      {n for n, t in truths.items() if t.location != "table"},
                      true_solids(world, scenario), np.asarray(world.sample.X_WC_true, float))


def render_first_frames(names=None, seed: int = 0, progress=None, noise: str | None = None,
                        variation=None) -> list[BenchFrame]:
    """Every built-in scenario (or `names`) in the world of one seed."""
    return render_frames(names, (seed,), noise, progress, variation)


def measure(frames: list[BenchFrame], params: PerceptionParams | None = None, repeats: int = 5,
            perception_file: dict | None = None) -> dict:
    """Speed and accuracy over `frames`; `params` None = the defaults (with `perception_file`, a
    --perception record: its parameters) seeded with each frame's seed. Accuracy is pooled over all frames; `per_scenario` sums each scenario's seeds and
    `per_frame` lists every frame's objects."""
    from scene.perception.groundtruth import compare
    from scene.perception.params_file import perception_params
    from scene.perception.perceive import perceive
    from scene.perception.tracker import Tracker

    times = []
    cpu = []
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    per_frame = []
    tp = fp = fn = 0
    errors = []
    dirt_agree = dirt_total = 0
    acc_agree = acc_total = 0
    clean_seen_dirty = hidden_dirt = hidden_dirt_seen_clean = hidden_dirt_partly = 0
    warnings = []
    split = merged = seg_exact = 0
    geometry = []
    first = None
    if frames:  # the first call pays for imports, the dirt colour table and the numba kernels
        from scene.perception import kernels     # (compiled, or loaded from their cache): timed apart

        t0 = time.perf_counter()
        kernels.load()                           # (also when the first frame shows no table)
        Tracker(params or perception_params(perception_file, seed=frames[0].seed),
                name="warm-up").observe(frames[0].frame)
        first = time.perf_counter() - t0
    for bf in frames:
        pp = params or perception_params(perception_file, seed=bf.seed)
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            tracker = Tracker(pp, name=bf.name)
            tracker.observe(bf.frame)
            tracker.world_model()
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        p = perceive(bf.frame, pp)
        sc = compare(bf.truth, bf.label_to_object, p, pp, exclude=bf.off_table)
        tp += sc.true_positive
        fp += sc.false_positive
        fn += sc.false_negative
        errors += sc.ratio_errors
        dirt_agree += sc.dirt_agree
        dirt_total += sc.dirt_total
        f_acc = f_tot = 0
        for d in sc.details:
            if d.get("truth") is None:
                continue
            dirty = bf.dirty.get(d["truth"], False)
            if not dirty and d["observed"] == "dirty":
                clean_seen_dirty += 1
            if dirty and d["observed_truth"] == "clean":
                hidden_dirt += 1
                hidden_dirt_seen_clean += d["observed"] == "clean"
                hidden_dirt_partly += d["green_truth"] > 0      # some of it in view, under the threshold
                continue            # its patch is hidden: not counted in dirt_accuracy
            f_tot += 1
            f_acc += d["observed"] == ("dirty" if dirty else "clean")
        acc_agree += f_acc
        acc_total += f_tot
        split += len(sc.split)
        merged += len(sc.merged)
        seg_exact += not sc.split and not sc.merged
        geo = hull_scores(bf, p, sc) if bf.solids else []
        geometry += geo
        warnings += [f"{bf.name} seed {bf.seed}: {w}" for w in p.warnings]
        per_frame.append({"scenario": bf.name, "seed": bf.seed, "objects_truth": sc.truth_count,
                          "objects_perceived": sc.perceived_count, "count_exact": sc.count_exact,
                          "relations_tp": sc.true_positive, "relations_fp": sc.false_positive,
                          "relations_fn": sc.false_negative,
                          "ratio_mae": round(statistics.fmean(sc.ratio_errors), 4) if sc.ratio_errors else 0.0,
                          "ratio_max_error": round(max(sc.ratio_errors), 4) if sc.ratio_errors else 0.0,
                          "dirt_agree": sc.dirt_agree, "dirt_total": sc.dirt_total,
                          "dirt_accurate": f_acc, "dirt_in_view": f_tot,
                          "split": sc.split, "merged": sc.merged, "geometry": geo,
                          "frame_s_median": round(statistics.median(times[-repeats:]), 5) if repeats else None,
                          "objects": sc.details})
    n = len(frames)
    return {
        "frame_s_median": round(statistics.median(times), 5) if times else None,
        "frame_s_max": round(max(times), 5) if times else None,
        "frame_cpu_s_median": round(statistics.median(cpu), 5) if cpu else None,
        "load_average": round(load, 2) if load is not None else None,
        "first_frame_s": round(first, 5) if first is not None else None,
        "resolution": list(frames[0].frame.depth.shape[::-1]) if frames else None,
        "scenarios": len({bf.name for bf in frames}),
        "frames": n,
        "seeds": sorted({bf.seed for bf in frames}),
        "count_exact_fraction": round(sum(p["count_exact"] for p in per_frame) / n, 4) if n else None,
        "relation_precision": round(tp / (tp + fp), 4) if tp + fp else 1.0,
        "relation_recall": round(tp / (tp + fn), 4) if tp + fn else 1.0,
        "relations_truth": tp + fn,
        "ratio_mae": round(statistics.fmean(errors), 4) if errors else 0.0,
        "ratio_max_error": round(max(errors), 4) if errors else 0.0,
        "dirt_agreement": round(dirt_agree / dirt_total, 4) if dirt_total else 1.0,
        "dirt_accuracy": round(acc_agree / acc_total, 4) if acc_total else 1.0,
        "dirt_in_view": acc_total,
        "clean_seen_dirty": clean_seen_dirty,
        "hidden_dirt": hidden_dirt,
        "hidden_dirt_seen_clean": hidden_dirt_seen_clean,
        "hidden_dirt_partly_in_view": hidden_dirt_partly,
        "segments_exact_fraction": round(seg_exact / n, 4) if n else None,
        "split_objects": split,
        "merged_segments": merged,
        "geometry": geometry_summary(geometry),
        "repeats": repeats,
        "warnings": warnings,
        "per_scenario": _per_scenario(per_frame),
        "per_frame": per_frame,
    }


def hull_scores(bf: BenchFrame, p, sc) -> list[dict]:
    """Every perceived object matched to a true one: its obstacle hull and its centroid as the
    grasp checks get them (the completed extent of scene/perception/shape.py, as
    sessions/drake_env.py hands it over through `completed_clouds`, and scene/grasping.py's
    `obstacle_hulls` of the frame's extents) against the true solids (scene/perception/hulltruth.py). A segment whose
    object another segment carries (`same_as`: a split object) is no obstacle of its own and is
    counted by the split figures, not here."""
    from scene.grasping import obstacle_parts
    from scene.perception.hulltruth import hull_overlaps, score_hull
    from scene.perception.shape import complete

    solids = {n: s for n, s in bf.solids.items() if n not in bf.off_table}
    seen = seen_solids(solids, bf.frame.X_WC, getattr(bf, "X_WC_true", None))
    comps = complete(bf.frame, p)
    parts = obstacle_parts({i: c.hull for i, c in enumerate(comps) if len(c.hull) and c.same_as is None})
    hulls = {i: q[0] for i, q in parts.items()}
    out = []
    for d in sc.details:
        name = d.get("truth")
        if name is None or name not in solids:
            continue
        c = comps[d["perceived"]]
        if c.same_as is not None:
            continue
        hv = hulls.get(d["perceived"])
        r = score_hull(hv, c.centroid, solids[name], {n: s for n, s in solids.items() if n != name},
                       parts=parts.get(d["perceived"], [])[1:])      # (a cup's straws: parts of their own)
        row = {"truth": name, "ratio_truth": d["ratio_truth"], "hull": r["hull"], "iou": round(r["iou"], 4),
               "centroid_m": round(r["centroid_m"], 4), "centroid_xy_m": round(r["centroid_xy_m"], 4),
               "miss_m": round(r["miss_m"], 4), "excess_m": round(r["excess_m"], 4),
               "overlaps": {k: round(v, 4) for k, v in sorted(r["overlaps"].items())}}
        row.update(_aim_errors(bf, p.objects[d["perceived"]], c, (seen or solids)[name], name))
        if seen is not None:           # the same hull against the truth as the robot's camera model places it
            over = {}
            for q in ([hv] + list(parts.get(d["perceived"], [])[1:]) if hv is not None and len(hv) >= 4 else []):
                for n, v in hull_overlaps(q, {k: s for k, s in seen.items() if k != name}).items():
                    over[n] = max(v, over.get(n, 0.0))
            row["overlaps_seen"] = {k: round(v, 4) for k, v in sorted(over.items())}
        out.append(row)
    return out


def _aim_errors(bf: BenchFrame, obj, comp, solid, name: str) -> dict:
    """An upright cup's grasp aim against its true axis (in the robot's frame): where the closed
    fingers press in the table plane (`scene.grasping.grasp_point` of `aim`, as
    sessions/drake_env.py aims: the completion's centre once the cup is partly hidden) and,
    for comparison, where the visible points' mean moved the fixed bias back puts them
    (`aim_visible_xy_m`). {} for anything else."""
    import numpy as np

    from scene.grasping import aim, grasp_point
    from scene.layout import CENTROID_BIAS

    X = np.asarray(solid.X, float)
    if not name.startswith("cup") or X[2, 2] < 0.9:
        return {}
    cam = np.asarray(bf.frame.X_WC, float)[:2, 3]
    target = np.asarray(obj.centroid, float)
    centre = comp.centroid if comp.fitted and comp.kind == "cup" and not comp.lying else None
    used = grasp_point(aim(target, centre, obj.ratio, cam, CENTROID_BIAS, lying=False), cam, CENTROID_BIAS, 0.0)
    visible = grasp_point(target, cam, CENTROID_BIAS, 0.0)
    return {"aim_xy_m": round(float(np.linalg.norm(used[:2] - X[:2, 3])), 4),
            "aim_visible_xy_m": round(float(np.linalg.norm(visible[:2] - X[:2, 3])), 4)}


def seen_solids(solids: dict, X_WC, X_WC_true) -> dict | None:
    """The true solids where the robot's camera model places them (scoring only): a randomised
    world renders from the camera's true pose `X_WC_true` while perception computes with the
    nominal, calibrated `X_WC` (scene/variation.py), so everything the robot sees is moved by
    X_WC X_WC_true^-1 (up to about 7 mm at the objects: 3 mm and 0.3 degrees). A perceived hull
    exact in the robot's frame reaches that far into a true neighbour on the side it moves to
    (and a grasp checked against it is that far off); no rule of perception can see it. None
    without the true pose (frames recorded before it was kept)."""
    if X_WC_true is None:
        return None
    import numpy as np

    from scene import shapes

    T = np.asarray(X_WC, float) @ np.linalg.inv(np.asarray(X_WC_true, float))
    return {n: shapes.Solid(s.prims, T @ np.asarray(s.X, float)) for n, s in solids.items()}


OVERLAP_TOL_M = 0.002   # a hull reaching deeper into another true object blocks that object's grasps
EXCESS_TOL_M = 0.015    # a hull reaching further beyond its own object into free space (a cup's rim dropped
#                         onto the table alone reaches 7 mm past its foot, the camera pose's error a few mm)


def geometry_summary(rows: list[dict]) -> dict:
    """The hulls' and centroids' scores over all matched objects and over the partly hidden
    ones (true occlusion ratio above 0), and the failure counts: hulls reaching more than
    `OVERLAP_TOL_M` into another true object (its grasps refused as blocked), more than
    `EXCESS_TOL_M` beyond their own into free space, and hulls the true object reaches more than
    the grasp checks' clearance (`CLEARANCE_MIN`) outside of (a grasp checked against them could
    touch it)."""
    from scene.grasping import CLEARANCE_MIN

    def stats(rs):
        if not rs:
            return {"objects": 0}
        aimed = [r for r in rs if "aim_xy_m" in r]
        aims = ({"upright_cups": len(aimed),
                 "aim_xy_median_m": round(statistics.median(r["aim_xy_m"] for r in aimed), 4),
                 "aim_xy_p90_m": round(sorted(r["aim_xy_m"] for r in aimed)[int(0.9 * (len(aimed) - 1))], 4),
                 "aim_visible_xy_median_m": round(statistics.median(r["aim_visible_xy_m"] for r in aimed), 4),
                 "aim_visible_xy_p90_m": round(sorted(r["aim_visible_xy_m"] for r in aimed)[int(0.9 * (len(aimed) - 1))],
                                               4)} if aimed else {})
        return {"objects": len(rs), **aims,
                "iou_median": round(statistics.median(r["iou"] for r in rs), 4),
                "iou_mean": round(statistics.fmean(r["iou"] for r in rs), 4),
                "centroid_median_m": round(statistics.median(r["centroid_m"] for r in rs), 4),
                "centroid_xy_median_m": round(statistics.median(r["centroid_xy_m"] for r in rs), 4),
                "centroid_p90_m": round(sorted(r["centroid_m"] for r in rs)[int(0.9 * (len(rs) - 1))], 4),
                "overlapping_hulls": sum(any(v > OVERLAP_TOL_M for v in r["overlaps"].values()) for r in rs),
                "overlap_max_m": round(max((v for r in rs for v in r["overlaps"].values()), default=0.0), 4),
                "excess_hulls": sum(r["excess_m"] > EXCESS_TOL_M for r in rs),
                "missing_hulls": sum(r["miss_m"] > CLEARANCE_MIN for r in rs),
                "no_hull": sum(not r["hull"] for r in rs),
                **({"overlapping_hulls_seen": sum(any(v > OVERLAP_TOL_M for v in r.get("overlaps_seen", {}).values()) for r in rs),
                    "overlap_seen_max_m": round(max((v for r in rs for v in r.get("overlaps_seen", {}).values()), default=0.0), 4)}
                   if any("overlaps_seen" in r for r in rs) else {})}

    return {"all": stats(rows), "hidden": stats([r for r in rows if r["ratio_truth"] > 0.0]),
            "overlap_tol_m": OVERLAP_TOL_M, "excess_tol_m": EXCESS_TOL_M, "miss_tol_m": CLEARANCE_MIN}


def _per_scenario(per_frame: list[dict]) -> list[dict]:
    rows: dict[str, dict] = {}
    for f in per_frame:
        r = rows.setdefault(f["scenario"], {"scenario": f["scenario"], "frames": 0, "count_exact": 0,
                                           "objects_truth": 0, "objects_perceived": 0, "relations_tp": 0,
                                           "relations_fp": 0, "relations_fn": 0, "_errors": [],
                                           "dirt_agree": 0, "dirt_total": 0, "dirt_accurate": 0,
                                           "dirt_in_view": 0, "split": 0, "merged": 0, "_times": []})
        r["frames"] += 1
        r["count_exact"] += bool(f["count_exact"])
        for k in ("objects_truth", "objects_perceived", "relations_tp", "relations_fp", "relations_fn",
                  "dirt_agree", "dirt_total", "dirt_accurate", "dirt_in_view"):
            r[k] += f[k]
        r["split"] += len(f.get("split", ()))
        r["merged"] += len(f.get("merged", ()))
        r["_errors"] += [abs(o["ratio"] - o["ratio_truth"]) for o in f["objects"] if o.get("truth")]
        if f["frame_s_median"] is not None:
            r["_times"].append(f["frame_s_median"])
    out = []
    for r in rows.values():
        e, t = r.pop("_errors"), r.pop("_times")
        r["count_exact_fraction"] = round(r["count_exact"] / r["frames"], 4)
        r["ratio_mae"] = round(statistics.fmean(e), 4) if e else 0.0
        r["ratio_max_error"] = round(max(e), 4) if e else 0.0
        r["frame_s_median"] = round(statistics.median(t), 5) if t else None
        out.append(r)
    return out


def run_bench(args) -> dict:
    """`dishbot bench perception [--noise kinect|none] [--seeds N] [--scenes NAME|FILE ...]`:
    seeds --seed .. --seed + N - 1 of every scenario (default: the 19 built-ins)."""
    from planning.errors import UsageError

    seed = int(getattr(args, "seed", 0) or 0)
    quick = bool(getattr(args, "quick", False))
    n_seeds = int(getattr(args, "seeds", None) or 1)
    if n_seeds < 1:
        raise UsageError(f"--seeds must be 1 or more (got {n_seeds})")
    if seed < 0:
        raise UsageError(f"--seed must be 0 or more (got {seed})")
    noise = getattr(args, "noise", None)
    progress = None
    if sys.stderr.isatty():
        def progress(k, n, name):
            print(f"\rrendering {k + 1}/{n}: {name:<32}", end="" if k + 1 < n else "\n", file=sys.stderr)
    perception_file = getattr(args, "perception_file", None)   # --perception (console/commands/bench.py)
    generated = generated_option(args)
    if generated is not None:
        frames = render_generated(generated["count"], seed, progress)
        result = measure(frames, None, repeats=1 if quick else 2, perception_file=perception_file)
        result.update(seed=seed, noise="kinect", generated=generated)
        if perception_file:
            result["perception_file"] = perception_file
        return result
    seeds = tuple(range(seed, seed + n_seeds))
    frames = render_frames(getattr(args, "scenes", None) or None, seeds, noise, progress)
    result = measure(frames, None, repeats=2 if quick else (7 if n_seeds == 1 else 3),
                     perception_file=perception_file)
    result["seed"] = seed
    result["noise"] = noise or "as each scenario says"
    if perception_file:
        result["perception_file"] = perception_file
    return result


def _wrong(p: dict) -> bool:
    """A scenario row with any error (the rows a generated bench lists)."""
    return (p["count_exact"] < p["frames"] or p["relations_fp"] or p["relations_fn"] or p["ratio_max_error"] > 0.05
            or p.get("split") or p.get("merged") or p["dirt_accurate"] < p["dirt_in_view"])


def format_bench(r: dict) -> str:
    res = r.get("resolution")
    what = (f"{r['frames']} generated scenes (seed {r['generated']['seed']}, one frame each)" if r.get("generated") else
            f"{r['scenarios']} scenarios x {len(r.get('seeds', [0]))} seeds ({r.get('frames', r['scenarios'])} frames)")
    lines = [
        f"perception over {what}"
        + (f" at {res[0]}x{res[1]}" if res else "") + f", camera noise: {r.get('noise', '?')}",
        f"  frame -> world model  median {r['frame_s_median'] * 1000:.1f} ms   max {r['frame_s_max'] * 1000:.1f} ms"
        if r.get("frame_s_median") is not None else "  no frames",
        f"  CPU time per frame    median {r['frame_cpu_s_median'] * 1000:.1f} ms   (load average {r['load_average']} at start)"
        if r.get("frame_cpu_s_median") is not None else None,
        f"  object count exact    {r['count_exact_fraction']:.2%} of frames" if r.get("count_exact_fraction") is not None else "",
        f"  occluder relations    precision {r['relation_precision']:.3f}  recall {r['relation_recall']:.3f}"
        f"  ({r['relations_truth']} true)",
        f"  occlusion ratio       mean abs error {r['ratio_mae']:.4f}  max {r['ratio_max_error']:.4f}",
        f"  dirt accuracy         {r['dirt_accuracy']:.2%} of {r['dirt_in_view']} objects (clean ones, and dirty ones "
        f"with the patch in view)",
        f"  dirt vs visible green {r['dirt_agreement']:.2%} agree; clean seen dirty {r['clean_seen_dirty']}; "
        f"hidden dirt seen clean {r['hidden_dirt_seen_clean']}/{r['hidden_dirt']}"
        + (f" ({r['hidden_dirt_partly_in_view']} of them partly in view: fewer visible green pixels than the "
           f"paper's threshold, not facing away)" if r.get("hidden_dirt_partly_in_view") else ""),
        f"  segments              {r['segments_exact_fraction']:.2%} of frames with no split or merged object "
        f"({r['split_objects']} split, {r['merged_segments']} merged)" if r.get("segments_exact_fraction") is not None
        else None,
    ]
    geo = r.get("geometry") or {}
    for key, what in (("all", "every matched object"), ("hidden", "partly hidden ones")):
        g = geo.get(key) or {}
        if g.get("objects"):
            seen = f"; {g['overlapping_hulls_seen']} in the robot's camera frame" if "overlapping_hulls_seen" in g else ""
            lines.append(
                f"  hulls, {what + ':':<22} {g['objects']} objects, IoU median {g['iou_median']:.3f}, centroid error median "
                f"{g['centroid_median_m'] * 1000:.1f} mm (on the table {g['centroid_xy_median_m'] * 1000:.1f} mm, 90 % "
                f"{g['centroid_p90_m'] * 1000:.1f} mm); into another object {g['overlapping_hulls']} (deepest "
                f"{g['overlap_max_m'] * 1000:.0f} mm{seen}), into free space {g['excess_hulls']}, missing part "
                f"{g['missing_hulls']} (no hull {g['no_hull']})")
            if g.get("upright_cups"):
                lines.append(
                    f"  grasp aim, {key} upright cups: {g['upright_cups']}, off the axis median "
                    f"{g['aim_xy_median_m'] * 1000:.1f} mm (90 % {g['aim_xy_p90_m'] * 1000:.1f} mm); aimed at the "
                    f"visible points {g['aim_visible_xy_median_m'] * 1000:.1f} mm (90 % "
                    f"{g['aim_visible_xy_p90_m'] * 1000:.1f} mm)")
    rows = r["per_scenario"]
    if r.get("generated"):
        rows = [p for p in rows if _wrong(p)]
        lines.append(f"  generated: `{r['generated']['command']}`; the {len(rows)} scenes with an error:")
    lines += [
        "",
        f"  {'scenario':<24} {'exact':>6} {'objects':>9} {'rel tp/fp/fn':>13} {'ratio mae':>10} {'dirt':>8} {'ms':>7}",
    ]
    if r.get("first_frame_s") is not None:
        lines.insert(2, f"  first frame of a process {r['first_frame_s'] * 1000:.0f} ms (imports, colour table)")
    pf = r.get("perception_file")
    if pf:
        from scene.perception.params_file import describe_perception

        lines.insert(1, f"  {describe_perception(pf)}")
    for p in rows:
        ms = f"{p['frame_s_median'] * 1000:>7.1f}" if p.get("frame_s_median") is not None else "      -"
        lines.append(f"  {p['scenario']:<24} {p['count_exact']:>3}/{p['frames']:<2} {p['objects_perceived']:>4}/{p['objects_truth']:<4} "
                     f"{p['relations_tp']:>5}/{p['relations_fp']}/{p['relations_fn']:<5} {p['ratio_mae']:>10.4f} "
                     f"{p['dirt_accurate']:>4}/{p['dirt_in_view']:<3} {ms}")
    for w in r.get("warnings", []):
        lines.append(f"  warning: {w}")
    return "\n".join(x for x in lines if x is not None)
