"""CPU time of the session recorder during one recorded Drake episode, and the file it writes
(docs/sessions.md, "Writing": the cost of the small chunks).

    .venv/bin/python scripts/recorder_cost.py OUT.mcap robot-3
    PYTHONPATH=/path/to/another/checkout .venv/bin/python scripts/recorder_cost.py OUT.mcap robot-3

Runs the heuristic planner (seed 0, 10 steps at most) with `Recorder`'s calls timed by
time.process_time; prints one JSON line: bytes, chunks, steps, the recorder's CPU seconds.
"""
import json, sys, time
from sessions import recorder as R
from sessions.setup import open_episode
spent = {"s": 0.0, "calls": 0}
def timed(fn):
    def wrap(*a, **k):
        c0 = time.process_time()
        try:
            return fn(*a, **k)
        finally:
            spent["s"] += time.process_time() - c0; spent["calls"] += 1
    return wrap
for name in ("_start", "write_initial_frame", "write_step", "close"):
    setattr(R.Recorder, name, timed(getattr(R.Recorder, name)))
out = sys.argv[1]
ep = open_episode(env="drake", source=sys.argv[2], planner="heuristic", params={}, seed=0, steps=10, record=out, force=True)
with ep:
    ep.run_auto()
from mcap.stream_reader import StreamReader
from mcap.records import Chunk
chunks = sum(isinstance(r, Chunk) for r in StreamReader(open(out, "rb"), emit_chunks=True).records)
import os
print(json.dumps({"file": out, "bytes": os.path.getsize(out), "chunks": chunks, "steps": len(ep.records),
                  "recorder_cpu_s": round(spent["s"], 3), "calls": spent["calls"]}))
