"""Measurements that are not one `dishbot` command, for the figures registry
(`measure NAME` in a figure's command; each prints one JSON object through
scripts/figures/_run.py).

- `suite-time`: a fresh clone of the checkout's HEAD (committed files only) and its
  `./test.sh` from nothing - the virtual environment created, the packages installed, the
  numba kernels compiled, the whole suite run (but the one test that every figure is current,
  which cannot pass while this figure is being measured) - timed on the wall clock.
- `session-size`: `dishbot run robot-3 --auto --record FILE` (the POMDP, seed 0) and what its
  session file holds: bytes, chunks, and the bytes of the camera images and the robot log.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CURRENCY_TEST = "tests/test_figures.py::test_every_figure_in_readme_and_docs_is_current"


def suite_time() -> dict:
    with tempfile.TemporaryDirectory(prefix="dishbot-fresh-") as tmp:
        clone = Path(tmp) / "dishbot"
        subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True, timeout=600)
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
        t0 = time.perf_counter()
        # All of it but the check that every figure is current: this one is not, while it is measured.
        proc = subprocess.run(["./test.sh", "--deselect", CURRENCY_TEST], cwd=clone, capture_output=True,
                              text=True, env=env)
        wall = time.perf_counter() - t0
        lines = proc.stdout.strip().splitlines()
        tail = [lines[-1]] if lines else [""]        # pytest's summary: "1200 passed, 1 deselected in 300.1s"
        counts = {k: int(v) for v, k in re.findall(r"(\d+) (passed|failed|skipped|errors?|xfailed|deselected)", tail[0])}
        pytest_s = re.search(r" in ([\d.]+)s", tail[0])
        if proc.returncode != 0 or counts.get("failed") or counts.get("error") or counts.get("errors"):
            failed = [line for line in lines if line.startswith(("FAILED", "ERROR"))]
            raise RuntimeError(f"the fresh clone's ./test.sh failed (exit {proc.returncode}): {tail[0]}\n"
                               + "\n".join(failed[:40]) + f"\n{proc.stderr.strip()[-1500:]}")
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=clone, capture_output=True,
                                text=True).stdout.strip()
    return {"wall_s": round(wall, 1), "minutes": round(wall / 60, 1), "tests": counts.get("passed", 0),
            "skipped": counts.get("skipped", 0), "pytest_s": float(pytest_s.group(1)) if pytest_s else None,
            "commit": commit}


def session_size() -> dict:
    from console.cli import main
    from sessions.mcap_walk import walk

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "r3.mcap"
        with contextlib.redirect_stdout(io.StringIO()):
            code = main(["run", "robot-3", "--auto", "--record", str(path), "--json"])
        if code != 0:
            raise RuntimeError(f"dishbot run robot-3 exited {code}")
        data = path.read_bytes()
    w = walk(data)
    topics = {cid: c.topic for cid, c in w.channels.items()}
    by_topic: dict[str, int] = {}
    count: dict[str, int] = {}
    end = 0
    for it in w.messages():
        if it.summary:
            continue
        t = topics[it.record.channel_id]
        by_topic[t] = by_topic.get(t, 0) + len(it.record.data)
        count[t] = count.get(t, 0) + 1
        end = max(end, it.record.log_time)
    robot = by_topic.get("/tf", 0) + by_topic.get("/joint_states", 0)
    samples = count.get("/tf", 0)
    return {"bytes": len(data), "mib": round(len(data) / 2 ** 20, 1), "chunks": w.chunks,
            "steps": count.get("/step", 0), "simulated_s": round(end / 1e9, 1),
            "camera_mb": round((by_topic.get("/camera", 0) + by_topic.get("/camera/lifted", 0)) / 1e6, 2),
            "frames": count.get("/camera", 0) + count.get("/camera/lifted", 0),
            "robot_log_mb": round(robot / 1e6, 2), "samples": samples,
            "kb_per_sample": round(robot / samples / 1e3, 2) if samples else None}


MEASUREMENTS = {"suite-time": suite_time, "session-size": session_size}
