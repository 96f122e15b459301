"""`dishbot bench inheritance`: the predicted occlusion inheritance against what the camera sees
after the removal, in Drake.

For every scene and seed: perceive the first frame and predict the inheritance
(scene.perception.inheritance); then, for every perceived object A that occludes another, take
A off the table (the simulator moves it far away without stepping the physics, so nothing else
moves: what a WASH leaves in view), render, perceive again, and put it back. Scored against
the label image of the frame after the removal (exact depth, scene.perception.groundtruth):

- relations: a triple (A, C, B) is truly inherited when C's TOU on B after A's removal exceeds
  C's TOU on B before it by at least `min_pixels`; precision and recall of the predicted
  triples (predicted TOU >= `min_pixels`) against them;
- ratios: for every B that A occluded, the occlusion ratio after the removal predicted from the
  frame before (planning.model's formula with B's occluders but A, plus the inherited TOU)
  against the ratio perception measures on the frame after and against the label image's
  ratio after (the MAEs, and the same for the paper's prediction without inheritance: A's
  share taken away). The prediction keeps B's TOT of the frame before (the world model has
  one TOT per object), while B's edge grows once A is gone: part of the ratio error.

A true triple whose C was not seen at all in the frame before (wholly hidden, e.g. behind A)
cannot be predicted from that frame: a physical limit, counted apart (`missed_unseen`,
`recall_seen`). Objects are named through the label image (the ground truth's matching); objects perception
does not match to a true one are left out of the scores. This is a measurement (the simulator
moves A): never a path the robot's decisions take.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from scene.perception.inheritance import predict
from scene.perception.params import PerceptionParams

FAR = (0.0, 6.0, -3.0)   # where a removed object goes: out of every camera's view
WRONG_LISTED = 20        # a generated bench's text lists this many removals with a wrong prediction


def _truth_with_tou(frame, world, params):
    """The ground truth of a frame with its TOU matrix (occlusion_stats on the label masks)."""
    from scene.perception.groundtruth import truth
    from scene.perception.occlusion import occlusion_stats

    t = truth(frame, world.label_to_object, params)
    n = len(t.names)
    depth = np.where(np.isfinite(frame.depth), frame.depth, np.inf)
    stats = occlusion_stats(t.labels, n, depth, params.occlusion_margin)
    tou = {(t.names[a], t.names[i]): int(stats.tou[i, a]) for i in range(n) for a in range(n) if stats.tou[i, a] > 0}
    return t, tou


def _remove(world, name):
    """Move object `name` far away (no physics step); returns its pose to put it back."""
    from pydrake.math import RigidTransform

    st = world.station
    body = st.h.bodies[name]
    X = st.plant.GetFreeBodyPose(st.plant_context, body)
    st.plant.SetFreeBodyPose(st.plant_context, body, RigidTransform(np.array(FAR)))
    return X


def _restore(world, name, X) -> None:
    st = world.station
    st.plant.SetFreeBodyPose(st.plant_context, st.h.bodies[name], X)


def measure_scene(world, params: PerceptionParams, min_pixels: int = 3) -> dict:
    """One world (its current state): every removal's predicted and seen inheritance."""
    from planning.model import occlusion_ratio
    from scene.perception.groundtruth import match
    from scene.perception.perceive import perceive

    frame = world.render()
    exact = world.render(noise=False)
    p0 = perceive(frame, params)
    t0, tou0 = _truth_with_tou(exact, world, params)
    name0 = match(p0, t0)
    cpu = time.process_time()
    pred = predict(p0, frame)
    predict_s = time.process_time() - cpu
    removals = []
    for a_idx, a_name in sorted(name0.items()):
        hidden = [b for b, o in enumerate(p0.objects) if a_idx in o.occluders and b in name0]
        if not hidden:
            continue
        X = _remove(world, a_name)
        try:
            f1, e1 = world.render(), world.render(noise=False)
        finally:
            _restore(world, a_name, X)
        p1 = perceive(f1, params)
        t1, tou1 = _truth_with_tou(e1, world, params)
        name1 = match(p1, t1)
        index1 = {n: i for i, n in name1.items()}
        predicted = {}
        for b in hidden:
            for c, n in pred.get(b, {}).get(a_idx, {}).items():
                if c in name0 and n >= min_pixels:
                    predicted[(name0[c], name0[b])] = n
        true = {}
        for (c, b), n in tou1.items():
            if c != a_name and n - tou0.get((c, b), 0) >= min_pixels and (a_name, b) in tou0:
                true[(c, b)] = n - tou0.get((c, b), 0)
        ratios = []
        for b in hidden:
            bn = name0[b]
            o = p0.objects[b]
            rest = sum(v for c, v in o.occluders.items() if c != a_idx)
            inh = sum(pred.get(b, {}).get(a_idx, {}).values())
            if bn not in index1:
                continue
            seen = float(p1.objects[index1[bn]].ratio)
            truth_after = float(t1.ratio[t1.names.index(bn)]) if bn in t1.names else None
            ratios.append({"object": bn, "seen": seen, "truth": truth_after,
                           "predicted": float(occlusion_ratio(o.perimeter, rest + inh)),
                           "paper": float(occlusion_ratio(o.perimeter, rest))})
        seen_before = set(name0.values())
        removals.append({"removed": a_name, "predicted": {f"{c}>{b}": n for (c, b), n in sorted(predicted.items())},
                         "true": {f"{c}>{b}": n for (c, b), n in sorted(true.items())},
                         "unseen": sorted(f"{c}>{b}" for (c, b) in true if c not in seen_before),
                         "ratios": ratios})
    return {"removals": removals, "predict_cpu_s": predict_s}


def measure(sources=None, seeds=(0,), noise: str | None = None, min_pixels: int = 3, progress=None,
            jobs=None) -> dict:
    """Every removal of every scene and seed, pooled. `sources`: built-in names or YAML files
    (default every built-in), each in the worlds of `seeds` under `noise`; or `jobs`: a list of
    (Scenario, seeds) instead (the generated scenes, each in the world of its own seed)."""
    from scene.perception.bench import scenario_with_noise
    from scene.scenario import builtin_names, load_scenario
    from scene.world import DrakeWorld

    t_start = time.process_time()
    if jobs is None:
        sources = list(sources) if sources else builtin_names()
        jobs = [(scenario_with_noise(load_scenario(s), noise), seeds) for s in sources]
    per = []
    tp = fp = fn = unseen = 0
    err_inh, err_paper, cpu = [], [], []
    terr_inh, terr_paper = [], []
    for sc, sc_seeds in jobs:
        world = None
        for seed in sc_seeds:
            if progress:
                progress(f"{sc.name} seed {seed}")
            world = DrakeWorld(sc, seed) if world is None else (world.reset(seed) or world)
            r = measure_scene(world, PerceptionParams(seed=seed), min_pixels)
            cpu.append(r["predict_cpu_s"])
            for rem in r["removals"]:
                pk, tk = set(rem["predicted"]), set(rem["true"])
                tp += len(pk & tk)
                fp += len(pk - tk)
                fn += len(tk - pk)
                unseen += len(set(rem["unseen"]) - pk)
                for x in rem["ratios"]:
                    err_inh.append(abs(x["predicted"] - x["seen"]))
                    err_paper.append(abs(x["paper"] - x["seen"]))
                    if x["truth"] is not None:
                        terr_inh.append(abs(x["predicted"] - x["truth"]))
                        terr_paper.append(abs(x["paper"] - x["truth"]))
            per.append({"scenario": sc.name, "seed": int(seed), **r})
    return {
        "scenarios": len(jobs), "seeds": sorted({int(x) for _, sd in jobs for x in sd}), "noise": noise,
        "min_pixels": min_pixels,
        "removals": sum(len(p["removals"]) for p in per),
        "true_inherited": tp + fn, "predicted_inherited": tp + fp,
        "precision": tp / (tp + fp) if tp + fp else None, "recall": tp / (tp + fn) if tp + fn else None,
        "missed_unseen": unseen,
        "recall_seen": tp / (tp + fn - unseen) if tp + fn - unseen else None,
        "ratio_mae_inheritance": float(np.mean(err_inh)) if err_inh else None,
        "ratio_mae_paper": float(np.mean(err_paper)) if err_paper else None,
        "ratios": len(err_inh),
        "ratio_mae_truth_inheritance": float(np.mean(terr_inh)) if terr_inh else None,
        "ratio_mae_truth_paper": float(np.mean(terr_paper)) if terr_paper else None,
        "predict_cpu_ms_median": 1e3 * float(np.median(cpu)) if cpu else None,
        "bench_cpu_s": time.process_time() - t_start,
        "load_average": list(os.getloadavg()),
        "per_scene": per,
    }


def capture(source, seed: int = 0, noise: str | None = None):
    """The world model the tracker builds from a scene's first frame with occlusion inheritance
    on (its `inherited` predicted from that frame): the truth of the reward measurement."""
    from planning.world import ModelParams
    from scene.perception.bench import scenario_with_noise
    from scene.perception.tracker import Tracker
    from scene.scenario import load_scenario
    from scene.world import DrakeWorld

    sc = scenario_with_noise(load_scenario(source), noise)
    world = DrakeWorld(sc, seed)
    tr = Tracker(PerceptionParams(seed=seed), name=sc.name, model_params=ModelParams(occlusion_inheritance=True))
    tr.observe(world.render())
    return tr.world_model()


def reward_effect(sources, runs: int, seed: int = 0, noise: str | None = None, planner: str = "pomdp") -> dict:
    """`planning.inheritance_effect.measure` on the captures of the scenes whose world model
    has inherited occluders (the others would give the same episodes with and without)."""
    from planning.inheritance_effect import measure as effect

    worlds = {}
    for s in sources:
        w = capture(s, seed, noise)
        if any(o.inherited for o in w.objects):
            worlds[w.name] = w
    return effect(worlds, runs, seed, planner)


def run_bench(args) -> dict:
    """`dishbot bench inheritance [--noise kinect|none] [--seeds N] [--scenes NAME|FILE ...]`, or
    `--generated N [--seed S]`: the first N generated scenes of generator seed S (scene/generate.py),
    under the Kinect model, each in the world of its own seed."""
    from scene.perception.bench import generated_option

    seed = int(getattr(args, "seed", 0) or 0)
    n_seeds = int(getattr(args, "seeds", None) or 1)
    generated = generated_option(args, also_refused=(("runs", "--runs"),))
    progress = None
    if sys.stderr.isatty():
        def progress(text):
            print(f"\rmeasuring {text:<40}", end="", file=sys.stderr)
    if generated is not None:
        from scene.generate import generate_one

        scenes = [generate_one(seed, k) for k in range(generated["count"])]
        r = measure(jobs=[(g.scenario.with_noise("kinect"), (g.scenario.seed,)) for g in scenes], progress=progress)
        r.update(noise="kinect", generated=generated)
        for p, g in zip(r["per_scene"], scenes):
            p.update(objects=len(g.scenario.objects), layout=g.layout, low_camera=g.low_camera)
        r["by_size"] = by_size(r["per_scene"])
    else:
        r = measure(getattr(args, "scenes", None) or None, tuple(range(seed, seed + n_seeds)),
                    getattr(args, "noise", None), progress=progress)
    if progress:
        print(file=sys.stderr)
    r["seed"] = seed
    runs = int(getattr(args, "runs", None) or 0)
    if runs:
        r["reward"] = reward_effect(getattr(args, "scenes", None) or builtin_scenes(), runs, seed,
                                    getattr(args, "noise", None))
    return r


def builtin_scenes() -> list[str]:
    from scene.scenario import builtin_names

    return builtin_names()


def format_bench(r: dict) -> str:
    f = lambda x, spec: "-" if x is None else format(x, spec)  # noqa: E731
    g = r.get("generated")
    what = (f"{r['scenarios']} generated scenes (`{g['command']}`, each in the world of its own seed)" if g else
            f"{r['scenarios']} scene(s) x {len(r['seeds'])} seed(s)")
    return "\n".join([
        f"occlusion inheritance over {what}, "
        f"{r['removals']} removals (noise: {r['noise'] or 'the scenes own camera model'})",
        f"inherited relations: {r['true_inherited']} seen after the removals, {r['predicted_inherited']} predicted; "
        f"precision {f(r['precision'], '.3f')}, recall {f(r['recall'], '.3f')} (at least {r['min_pixels']} px); "
        f"{r['missed_unseen']} missed with an occluder not seen before the removal (a physical limit: "
        f"recall without them {f(r['recall_seen'], '.3f')})",
        f"ratio after the removal, MAE over {r['ratios']} objects: with inheritance "
        f"{f(r['ratio_mae_inheritance'], '.4f')}, without (the paper) {f(r['ratio_mae_paper'], '.4f')} against "
        f"perception after; {f(r['ratio_mae_truth_inheritance'], '.4f')} and {f(r['ratio_mae_truth_paper'], '.4f')} "
        "against the label image after",
        f"prediction: median {f(r['predict_cpu_ms_median'], '.2f')} ms CPU per frame; bench {r['bench_cpu_s']:.0f} s CPU, "
        f"load {r['load_average'][0]:.1f}",
    ] + (_format_sizes(r) + _format_wrong(r) if g else []) + _format_reward(r.get("reward")))


def _format_sizes(r: dict) -> list[str]:
    from scene.generate import SIZES

    f = lambda x: "-" if x is None else f"{x:.3f}"  # noqa: E731
    rows = [(name, r["by_size"][name]) for name, _, _ in SIZES if name in r.get("by_size", {})]   # in SIZES order
    return ["by object count: " + "; ".join(
        f"{name}{' (clutter)' if name == SIZES[-1][0] else ''}: {s['removals']} removals, {s['true_inherited']} seen, "
        f"{s['predicted_inherited']} predicted, P {f(s['precision'])} R {f(s['recall'])}" for name, s in rows)]


def by_size(per_scene: list[dict]) -> dict:
    """Precision and recall of the inherited relations by the scenes' object count (the
    tracking bench's SIZES rows)."""
    from scene.generate import SIZES, size_class

    out = {}
    for name, _, _ in SIZES:
        tp = fp = fn = removals = 0
        for p in per_scene:
            if size_class(p["objects"]) != name:
                continue
            for rem in p["removals"]:
                pk, tk = set(rem["predicted"]), set(rem["true"])
                tp, fp, fn, removals = tp + len(pk & tk), fp + len(pk - tk), fn + len(tk - pk), removals + 1
        out[name] = {"removals": removals, "true_inherited": tp + fn, "predicted_inherited": tp + fp,
                     "precision": tp / (tp + fp) if tp + fp else None, "recall": tp / (tp + fn) if tp + fn else None}
    return out


def _format_wrong(r: dict) -> list[str]:
    """Every removal of a generated bench with a relation predicted and not seen, or seen and not
    predicted (C>B: C's TOU on B, in px), with the scene's file to look at it."""
    from scene.perception.bench import generated_file

    out = []
    for p in r["per_scene"]:
        for rem in p["removals"]:
            wrong = [f"{k} predicted {n} px, not seen" for k, n in rem["predicted"].items() if k not in rem["true"]]
            wrong += [f"{k} seen {n} px, not predicted" + (" (C unseen before the removal)" if k in rem["unseen"] else "")
                      for k, n in rem["true"].items() if k not in rem["predicted"]]
            if wrong:
                out.append(f"  {generated_file(p['scenario'])} seed {p['seed']} ({p.get('objects', '?')} objects, "
                           f"{p.get('layout', '?')}{', low camera' if p.get('low_camera') else ''}), removing "
                           f"{rem['removed']}: " + "; ".join(wrong))
    if not out:
        return []
    more = [f"  ... and {len(out) - WRONG_LISTED} more (--json has every removal)"] if len(out) > WRONG_LISTED else []
    return [f"removals with a wrong prediction: {len(out)}"] + out[:WRONG_LISTED] + more


def _format_reward(e: dict | None) -> list[str]:
    if not e:
        return []
    out = [f"reward in the simulated dynamics with inheritance ({e['planner']}, {e['runs']} paired runs per world; "
           "mean [95% CI]: inheritance model, the paper's model, difference):"]
    rows = list(e["worlds"].items()) + [("pooled", e["pooled"])]
    for name, c in rows:
        a, b, d = c["a"], c["b"], c["diff"]
        out.append(f"  {name:<22} {a[0]:7.2f} [{a[1]:.2f}, {a[2]:.2f}]  {b[0]:7.2f} [{b[1]:.2f}, {b[2]:.2f}]  "
                   f"{d[0]:+.2f} [{d[1]:+.2f}, {d[2]:+.2f}]")
    return out
