"""The experiment harness's own pieces (planning/harness): the run store, progress, the
executors' argument checks; and the layering it relies on."""

from __future__ import annotations

import io
import subprocess
import sys

import pytest

from planning.errors import InputError, UsageError
from planning.harness import ExecutorSpec, Progress, RunStore, execute, run_into
from planning.harness.executors import executor_from_args


def _row(k, v, err=""):
    return {"k": str(k), "v": str(v), "error": err, "t": "0.1"}


def test_store_resume_retry_and_canonical_order(tmp_path):
    s = RunStore(tmp_path, ["k"], ["v", "error"], ["t"], retry=lambda r: bool(r["error"]))
    s.append([_row(10, "a"), _row(2, "b"), _row(3, "", "E: boom")])
    s.close()
    with open(tmp_path / "runs.csv", "a") as f:
        f.write("4,half a ro")  # killed mid-write
    s = RunStore(tmp_path, ["k"], ["v", "error"], ["t"], retry=lambda r: bool(r["error"]))
    assert set(s.rows) == {("10",), ("2",), ("3",)} and s.done_keys() == {("10",), ("2",)}
    s.append([_row(3, "c")])  # the retried task replaces its failed row
    s.finalize()
    assert (tmp_path / "runs.csv").read_text() == "k,v,error\n2,b,\n3,c,\n10,a,\n"
    assert (tmp_path / "timings.csv").read_text().splitlines()[0] == "k,t"
    with pytest.raises(InputError, match="not this program's experiment CSV"):
        RunStore(tmp_path, ["key"], ["v", "error"])


def _square(chunk):
    return [{"k": str(chunk), "v": str(chunk * chunk)}]


@pytest.mark.parametrize("workers", [1, 2])
def test_local_executor_runs_every_chunk(tmp_path, workers):
    store = RunStore(tmp_path, ["k"], ["v"])
    assert run_into(store, _square, range(5), ExecutorSpec("local", workers)) == 5
    store.finalize()
    assert (tmp_path / "runs.csv").read_text() == "k,v\n0,0\n1,1\n2,4\n3,9\n4,16\n"
    assert list(execute(_square, [], ExecutorSpec())) == []


def test_executor_arguments():
    assert executor_from_args("local", None, None, default_workers=3).workers == 3
    for args, msg in ((("local", 0, None), "--workers must be at least 1"),
                      (("dask", None, None), "--executor dask needs --scheduler"),
                      (("local", 1, "tcp://127.0.0.1:1"), "--scheduler is for --executor dask"),
                      (("ray", 1, None), "unknown executor 'ray'")):
        with pytest.raises(UsageError, match=msg):
            executor_from_args(*args)


def test_progress_lines_without_a_terminal():
    out = io.StringIO()
    p = Progress(10, "calibrate", stream=out, every=4, tty=False)
    p.skip(2)
    for _ in range(8):
        p.advance()
    p.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 3 and lines[-1].startswith("calibrate 10/10 (100%)") and "left" in lines[0]
    quiet = io.StringIO()
    Progress(3, "x", stream=quiet, tty=False).advance(3)
    assert quiet.getvalue() == ""
    bar = io.StringIO()
    Progress(2, "x", stream=bar, tty=True).advance()
    assert bar.getvalue().startswith("\r[") and "1/2" in bar.getvalue()


def test_episode_and_setup_do_not_import_each_other():
    code = ("import sys, sessions.episode; assert 'sessions.setup' not in sys.modules, 'episode imports setup'; "
            "import sessions.setup; from planning.seeds import child_seeds; "
            "assert sessions.setup.child_seeds is child_seeds")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_planning_imports_no_drake():
    code = ("import sys, planning.harness, planning.experiments.simulated, planning.experiments.robot, "
            "planning.experiments.calibration, planning.experiments.simulated_report, "
            "planning.experiments.pomcp_budget; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('pydrake', 'open3d', 'cv2', 'textual', 'scene', "
            "'sessions')]; assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_stopping_with_a_task_still_running_says_it_waits(capsys):
    """Ctrl-C (or a caller that stops reading) while a worker is busy: the pool waits for the
    running task, and the user is told so instead of seeing nothing for up to an episode."""
    import time

    results = execute(time.sleep, [0, 2], ExecutorSpec("local", 2))
    assert next(results) is None  # sleep(0) ended; sleep(2) is running in the other worker
    t0 = time.monotonic()
    results.close()
    err = capsys.readouterr().err
    assert "stopping: waiting for 1 running task to end" in err
    assert time.monotonic() - t0 < 10
