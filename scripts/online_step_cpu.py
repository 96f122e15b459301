"""CPU time (process_time) per online step of the pomdp planner on eight-cups, T = 3, W = 3, 200 particles.

    .venv/bin/python scripts/online_step_cpu.py [workers] [episodes] [planner kwargs as JSON]

Steps with a full look-ahead of episodes run_seeds(0, 0..episodes-1); prints the median and p90 CPU
time, the median wall time, the offline plan CPU median and a hash of every decision (action, value),
equal for runs that made the same decisions.
"""
import sys, time, json, numpy as np
from planning.world import load_world
from planning.particle_planner import ParticlePolicyGraphPlanner as PolicyGraphPlanner
from planning.seeds import run_seeds
from planning.loop import play
from planning.simulation import SimulatedEnvironment
world = load_world('eight-cups')
workers = int(sys.argv[1]) if len(sys.argv) > 1 else 1
episodes = int(sys.argv[2]) if len(sys.argv) > 2 else 6
params = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
on_cpu, on_wall, off_cpu, trace = [], [], [], []
for ep in range(episodes):
    es, ps = run_seeds(0, ep)
    env = SimulatedEnvironment(world, es)
    pl = PolicyGraphPlanner(horizon=3, width=3, particles=200, workers=workers, **params)
    for turn in play(env, pl, world, ps):
        trace.append((str(turn.decision.action), turn.decision.value))
        if turn.now is None:
            off_cpu.append(turn.plan_cpu_s)
        elif turn.now.steps_left >= 3:
            on_cpu.append(turn.plan_cpu_s); on_wall.append(turn.plan_s)
import hashlib
print(f"workers={workers} online steps {len(on_cpu)}: CPU median {1e3*np.median(on_cpu):.1f} ms p90 {1e3*np.percentile(on_cpu,90):.1f} ms; wall median {1e3*np.median(on_wall):.1f} ms; offline CPU median {1e3*np.median(off_cpu):.0f} ms; trace {hashlib.sha256(repr(trace).encode()).hexdigest()[:12]}")
