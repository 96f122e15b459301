"""What a `pomdp` planner setting costs, estimated before it starts.

The policy-graph planner's work per decision grows with particles x width x horizon (each
round improves every node of every layer for the particles that reach it) and its memory
with particles x actions x width (the candidate rows of a layer). Measured on the
reference machine (2 cores shared by several jobs; `python -m planning.budget` repeats the
measurement):

    first    ~ BASE_SECONDS + SECONDS_PER_UNIT x particles x horizon^2 x width x rounds / 10
    online   ~ ONLINE_SHARE x first            (each later decision: 4 rounds on a shifted graph)
    an episode of n steps ~ first + (n - 1) x online
    bytes    ~ BASE_BYTES + BYTES_PER_ROW x particles x (2 objects + 1) x width

`check(...)` refuses (UsageError, exit 2) a setting whose memory estimate exceeds what the
machine has available, and returns a warning line when the time estimate is long, so the
commands say so before they start instead of running out of memory or time.
"""

from __future__ import annotations

import os

from planning.errors import UsageError

# CPU seconds (time.process_time) of reset + the first decision (10 offline rounds) on rows
# worlds of 8 and 16 cups, T 3..10, W 3..64, 200..4000 particles, and of the online decisions
# after it (`python -m planning.budget`; 2026-12-23, load 8-10, numba kernels loaded): the
# first decision is mostly fixed cost at the default settings (1.8 s at 200 particles, 1.9 s at
# 800) and grows with the work only for long settings (T 10, W 64: 42 s); an online decision is
# a tenth of it. Checked against `dishbot simulate eight-cups --planner pomdp --runs 10`: 15.5 s
# of CPU (31.7 s wall at load 10) where this estimates 17 s; the 2.3 s per run of the model
# before (2 s fixed, online 0.4 x first) said 23 min for the 100 runs that take about 3.
SECONDS_PER_UNIT = 2.5e-5
BASE_SECONDS = 0.8
ONLINE_SHARE = 0.1
BYTES_PER_ROW = 280
BASE_BYTES = 60e6
LONG_S = 60.0              # warn above this


def estimate(n_objects: int, horizon: int, width: int, particles: int, rounds: int = 10) -> tuple[float, float]:
    """(seconds, bytes) for the first decision (offline rounds) at these settings."""
    seconds = BASE_SECONDS + SECONDS_PER_UNIT * particles * horizon ** 2 * width * max(rounds, 1) / 10
    memory = BASE_BYTES + BYTES_PER_ROW * particles * (2 * max(n_objects, 1) + 1) * width
    return seconds, memory


def available_bytes() -> float:
    """Memory available to a new process (Linux: MemAvailable), or the physical total."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return float("inf")


def _human_s(s: float) -> str:
    return f"{s:.0f} s" if s < 120 else (f"{s / 60:.0f} min" if s < 7200 else f"{s / 3600:.1f} h")


def check(n_objects: int, horizon: int, width: int, particles: int, *, what: str = "the planner",
          runs: int = 1, steps: int = 1) -> str | None:
    """Refuse settings that cannot fit in memory; a warning line if `runs` episodes of
    `steps` decisions (the first offline, 10 rounds; the others online, 4) will take long
    (the estimate is CPU seconds: on a loaded machine the wall clock may be twice that)."""
    seconds, memory = estimate(n_objects, horizon, width, particles)
    avail = available_bytes()
    if memory > 0.8 * avail:
        raise UsageError(
            f"--particles {particles} --width {width} with {n_objects} objects would need about "
            f"{memory / 1e9:.1f} GB for {what}; this machine has {avail / 1e9:.1f} GB available "
            "(use fewer particles or a smaller width)")
    total = max(runs, 1) * seconds * (1 + ONLINE_SHARE * (max(steps, 1) - 1))
    if total > LONG_S:
        return (f"--horizon {horizon} --width {width} --particles {particles} with {n_objects} "
                f"objects: {what} will take roughly {_human_s(total)} on this machine "
                f"(memory about {memory / 1e9:.1f} GB)")
    return None


if __name__ == "__main__":  # pragma: no cover - the measurement behind the constants
    import statistics

    from planning import pomdp_planner
    from planning.bench import rows_world
    from planning.particle_planner import ParticlePolicyGraphPlanner as PolicyGraphPlanner
    from planning.loop import play
    from planning.simulation import SimulatedEnvironment

    pomdp_planner.warm()
    for n, T, W, P in [(8, 3, 3, 200), (8, 3, 3, 800), (8, 5, 3, 200), (8, 3, 9, 200), (16, 3, 3, 200),
                       (8, 6, 12, 200), (8, 3, 3, 4000), (8, 8, 24, 400), (8, 10, 64, 200)]:
        planner = PolicyGraphPlanner(horizon=T, width=W, particles=P)
        world = rows_world(n)
        cpu, online = 0.0, []
        for turn in play(SimulatedEnvironment(world, 0), planner, world, 0):
            if turn.now is None:
                cpu = turn.plan_cpu_s  # reset + the first choose
            else:
                online.append(turn.plan_cpu_s)  # update + choose
            if len(online) >= (3 if T * W <= 100 else 0):
                break
        est, mem = estimate(n, T, W, P)
        print(f"{n} objects T {T} W {W} {P} particles: first {cpu:.2f} s CPU (estimate {est:.2f} s), online "
              f"{statistics.median(online) if online else float('nan'):.2f} s (estimate {ONLINE_SHARE * est:.2f} s), "
              f"{mem / 1e6:.0f} MB", flush=True)
