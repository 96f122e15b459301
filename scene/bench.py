"""`dishbot bench sim`: speed of the Drake world; `python -m scene.bench rates`: grasp rates.

Speed (run_bench): on `isolated-cup`, the wall time and simulated time of one WASH and one
LIFT (the WASH in a freshly built world, the LIFT in the same world reset to the seed -
bit for bit a fresh one, scene/station.py; the realtime factor is simulated / wall time of
the WASH, IK included; also the process's CPU time, which other load on the machine does not
inflate), the time to build a world and to reset one, and the time of one RGB-D frame
(colour + depth + label, after the first frame, which also builds the renderer's pipeline;
reported separately). Repetitions: 3 (1 with --quick), the median is reported.

Grasp rates (grasp_rates): WASH success over seeded trials with 5 mm centroid noise, for a
plain cup, a cup with straws, a cup lying on its side, a low-friction cup and a heavy cup,
each alone on the table.
"""

from __future__ import annotations

import os
import re
import statistics
import time

import numpy as np

from scene.scenario import parse_scenario
from scene.world import DrakeWorld


def _noisy(world, name, rng, mm):
    c = world.object_centroid(name)
    if c is None or mm <= 0:
        return c
    d = rng.normal(size=3)
    return c + d / np.linalg.norm(d) * mm / 1000


def run_bench(args) -> dict:
    seed = int(getattr(args, "seed", 0))
    reps = 1 if getattr(args, "quick", False) else 3
    build, reset, first, render, wash_wall, wash_sim, lift_wall, lift_sim = [], [], [], [], [], [], [], []
    wash_cpu, lift_cpu = [], []
    ok = {"WASH": 0, "LIFT": 0}
    load0 = os.getloadavg()[0]
    for r in range(reps):
        t = time.perf_counter()
        w = DrakeWorld("isolated-cup", seed=seed + r)
        build.append(time.perf_counter() - t)
        t = time.perf_counter()
        w.render()
        first.append(time.perf_counter() - t)
        for _ in range(5):
            # Advance one step first: the sensor's outputs are cached until the state changes.
            w.simulator.AdvanceTo(w.time + w.scenario.time_step)
            t = time.perf_counter()
            w.render()
            render.append(time.perf_counter() - t)
        c0 = time.process_time()
        out = w.execute("WASH", w.object_centroid("cup1"))
        wash_cpu.append(time.process_time() - c0)
        wash_wall.append(out.wall_s)
        wash_sim.append(out.sim_s)
        ok["WASH"] += out.ok
        t = time.perf_counter()
        w.reset(seed + r)
        reset.append(time.perf_counter() - t)
        c0 = time.process_time()
        out = w.execute("LIFT", w.object_centroid("cup1"), observe=lambda f: None)
        lift_cpu.append(time.process_time() - c0)
        lift_wall.append(out.wall_s)
        lift_sim.append(out.sim_s)
        ok["LIFT"] += out.ok
    med = statistics.median
    return {
        "scenario": "isolated-cup",
        "repetitions": reps,
        "realtime_factor": round(med(s / w for s, w in zip(wash_sim, wash_wall)), 2),
        "wash_wall_s": round(med(wash_wall), 3),
        "wash_sim_s": round(med(wash_sim), 3),
        "lift_wall_s": round(med(lift_wall), 3),
        "lift_sim_s": round(med(lift_sim), 3),
        "render_s": round(med(render), 4),
        "first_render_s": round(med(first), 3),
        "world_build_s": round(med(build), 3),
        "world_reset_s": round(med(reset), 3),
        "wash_cpu_s": round(med(wash_cpu), 3),
        "lift_cpu_s": round(med(lift_cpu), 3),
        "load_average": round(max(load0, os.getloadavg()[0]), 2),
        "wash_ok": ok["WASH"],
        "lift_ok": ok["LIFT"],
    }


def format_bench(result: dict) -> str:
    r = result
    return "\n".join([
        f"Drake world speed ({r['scenario']}, median of {r['repetitions']}):",
        f"  WASH   {r['wash_wall_s']:.2f} s wall for {r['wash_sim_s']:.1f} s simulated "
        f"(realtime factor {r['realtime_factor']:.1f}); succeeded {r['wash_ok']}/{r['repetitions']}",
        f"  LIFT   {r['lift_wall_s']:.2f} s wall for {r['lift_sim_s']:.1f} s simulated; "
        f"succeeded {r['lift_ok']}/{r['repetitions']}",
        f"  frame  {r['render_s'] * 1000:.0f} ms (RGB + depth + label, 640x480); first frame "
        f"{r['first_render_s'] * 1000:.0f} ms",
        f"  world  {r['world_build_s']:.2f} s to build and settle, {r['world_reset_s']:.2f} s to reset to a seed",
        f"  (CPU time of this process: WASH {r['wash_cpu_s']:.2f} s, LIFT {r['lift_cpu_s']:.2f} s; "
        f"machine load average {r['load_average']:.1f} on {os.cpu_count()} cores)",
    ])


RATE_CASES = {
    "plain cup": "{name: cup1, kind: cup, x: 0.52, y: 0.0, dirty: true}",
    "cup with straws": "{name: cup1, kind: cup, x: 0.52, y: 0.0, dirty: true, straws: true}",
    "cup lying on its side": "{name: cup1, kind: cup, x: 0.48, y: -0.05, dirty: true, lying: true, yaw_deg: 90}",
    "lying cup, axis to camera": "{name: cup1, kind: cup, x: 0.45, y: 0.0, dirty: true, lying: true, yaw_deg: 0}",
    "low friction (0.15)": "{name: cup1, kind: cup, x: 0.52, y: 0.0, dirty: true, friction: 0.15}",
    "heavy cup (1.2 kg)": "{name: cup1, kind: cup, x: 0.52, y: 0.0, dirty: true, mass: 1.2}",
}


def grasp_rates(trials: int = 10, noise_mm: float = 5.0, seed: int = 0, cases=None) -> dict:
    """WASH success rate per case over `trials` seeded worlds (5 mm centroid noise)."""
    out = {}
    for label in cases or RATE_CASES:
        sc = parse_scenario(f"name: rate\nobjects:\n  - {RATE_CASES[label]}\n", f"rate case {label}")
        rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
        reasons: dict[str, int] = {}
        ok = 0
        w = None                           # one world per case, reset to each trial's seed
        for s in range(trials):
            if w is None:
                w = DrakeWorld(sc, seed=seed + s)
            else:
                w.reset(seed + s)
            r = w.execute("WASH", _noisy(w, "cup1", rng, noise_mm))
            ok += r.ok
            if not r.ok:
                kind = re.sub(r"(?<![A-Za-z_])\d+(\.\d+)?", "N", r.reason)   # group "stopped 6 cm short" etc.
                reasons[kind] = reasons.get(kind, 0) + 1
        out[label] = {"success": ok, "trials": trials, "rate": ok / trials, "failures": reasons}
    return out


if __name__ == "__main__":  # python -m scene.bench rates [TRIALS]
    import json
    import sys

    if len(sys.argv) >= 2 and sys.argv[1] == "rates":
        n = int(sys.argv[2]) if len(sys.argv) > 2 else 10
        print(json.dumps(grasp_rates(n), indent=2))
    else:
        print("usage: python -m scene.bench rates [TRIALS]", file=sys.stderr)
        sys.exit(2)
