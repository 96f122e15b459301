"""The Dask executor beyond one process: a real `dask scheduler` and two `dask worker`
processes, started here on 127.0.0.1 only (bounded lifetimes, torn down at the end), run the
simulated experiment and calibration; the results must be those of a local run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from console.cli import main

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).with_name("dask")
START_TIMEOUT_S = 90


def _start(argv, log: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    return subprocess.Popen([str(DASK), *argv], cwd=ROOT, env=env, stdout=log.open("w"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + 20
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=10)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """(scheduler address, client) of a scheduler and two single-threaded worker processes."""
    # skipped here rather than at import: importing distributed costs every worker that
    # collects this file ~0.5 s of CPU, and only the one that runs it needs it
    distributed = pytest.importorskip("distributed")
    if not DASK.exists():
        pytest.skip("the dask command line is not installed")
    d = tmp_path_factory.mktemp("dask")
    sched_file = d / "scheduler.json"
    procs = [_start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                     "--scheduler-file", str(sched_file), "--idle-timeout", "900s"], d / "scheduler.log")]
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not sched_file.exists() and time.monotonic() < deadline:
            assert procs[0].poll() is None, (d / "scheduler.log").read_text()
            time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for i in range(2):
            procs.append(_start(["worker", "--scheduler-file", str(sched_file), "--host", "127.0.0.1",
                                 "--nworkers", "1", "--nthreads", "1", "--no-dashboard", "--name", f"w{i}",
                                 "--death-timeout", "60s", "--lifetime", "1800s", "--local-directory",
                                 str(d / f"w{i}")], d / f"worker{i}.log"))
        client = distributed.Client(address, timeout="30s")
        client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        assert len({w["host"] for w in client.scheduler_info()["workers"].values()}) == 1
        yield address, client
        client.close()
    finally:
        _stop(procs)


def _executed(client) -> list[int]:
    return sorted(client.run(lambda dask_worker: dask_worker.state.executed_count).values())


SIM = ["--configs", "eight-cups,worked-example", "--runs", "4", "--methods", "heuristic,heuristic-history,pomdp",
       "--horizons", "1", "--particles", "50", "--seed", "3"]


def test_simulated_experiment_on_two_worker_processes(cluster, tmp_path, capsys):
    address, client = cluster
    assert main(["experiment", "simulated", *SIM, "--workers", "1", "--out", str(tmp_path / "local"), "--json"]) == 0
    before = _executed(client)
    assert main(["experiment", "simulated", *SIM, "--executor", "dask", "--scheduler", address,
                 "--out", str(tmp_path / "dask"), "--json"]) == 0
    after = _executed(client)
    assert all(a > b for a, b in zip(after, before)), (before, after)  # both worker processes ran tasks
    assert (tmp_path / "dask" / "runs.csv").read_bytes() == (tmp_path / "local" / "runs.csv").read_bytes()
    capsys.readouterr()


@pytest.mark.slow
def test_calibration_on_two_worker_processes(cluster, tmp_path, capsys):
    address, client = cluster
    argv = ["calibrate", "--families", "dirty,clean", "--trials", "2", "--bootstrap", "20", "--noise", "none",
            "--json"]
    assert main([*argv, "--workers", "1", "--out", str(tmp_path / "local")]) == 0
    before = _executed(client)
    assert main([*argv, "--executor", "dask", "--scheduler", address, "--out", str(tmp_path / "dask")]) == 0
    after = _executed(client)
    assert all(a > b for a, b in zip(after, before)), (before, after)
    assert (tmp_path / "dask" / "runs.csv").read_bytes() == (tmp_path / "local" / "runs.csv").read_bytes()
    assert (json.loads((tmp_path / "dask" / "params.json").read_text())["theta_dirty"]
            == json.loads((tmp_path / "local" / "params.json").read_text())["theta_dirty"])
    capsys.readouterr()
