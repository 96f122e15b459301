"""The recorder's file safety: nothing saved is destroyed, one writer per file, a temporary
name renamed at the end, a killed run leaves a replayable partial file, a full disk keeps
the finished steps (sessions/safefile.py)."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from planning.errors import DishbotError
from planning.world import load_world
from sessions.reader import read_session
from sessions.recorder import Recorder
from sessions.safefile import SessionWriteError, partial_path
from sessions.setup import open_episode
from tests.test_sessions_recorder import META, make_record, tiny_png

ROOT = Path(__file__).resolve().parents[1]
WORLD = load_world("worked-example").to_json()


def _steps(rec: Recorder, n: int) -> None:
    for i in range(n):
        rec.write_step(make_record(i, WORLD, tiny_png(rgb=(i, 1, 2))))


def test_the_final_name_appears_only_at_a_clean_close(tmp_path):
    path = tmp_path / "s.mcap"
    rec = Recorder(str(path), META)
    _steps(rec, 2)
    assert not path.exists() and partial_path(path).exists()
    rec.close({"steps": 2, "total_reward": -1.0, "done": False, "ended": "closed", "final": None})
    assert path.exists() and not partial_path(path).exists()
    assert len(read_session(str(path)).steps) == 2


def test_an_existing_file_is_refused_unless_force(tmp_path):
    path = tmp_path / "s.mcap"
    path.write_bytes(b"precious")
    with pytest.raises(DishbotError, match="exists; pass --force"):
        Recorder(str(path), META)
    assert path.read_bytes() == b"precious" and not partial_path(path).exists()
    rec = Recorder(str(path), META, force=True)
    assert path.read_bytes() == b"precious"  # still there while the new run records
    _steps(rec, 1)
    rec.close()
    assert len(read_session(str(path)).steps) == 1


@pytest.mark.parametrize("device", ["/dev/null", "/dev/full"])
def test_a_device_is_never_recorded_onto(device):
    with pytest.raises(DishbotError, match="not a regular file"):
        Recorder(device, META, force=True)
    assert not Path(device + ".partial").exists()


def test_an_input_is_never_written_onto_even_with_force(tmp_path):
    world = tmp_path / "w.json"
    world.write_text(json.dumps(WORLD))
    before = world.read_bytes()
    for force in (False, True):
        with pytest.raises(DishbotError, match="input of this command"):
            open_episode(env="simulated", source=str(world), planner="heuristic", params={},
                         seed=0, steps=3, record=str(world), force=force)
    assert world.read_bytes() == before


def test_two_runs_recording_to_one_path(tmp_path):
    path = tmp_path / "s.mcap"
    first = Recorder(str(path), META)
    with pytest.raises(DishbotError, match="another dishbot run is recording"):
        Recorder(str(path), META, force=True)
    _steps(first, 1)
    first.close()
    with pytest.raises(DishbotError, match="exists"):
        Recorder(str(path), META)
    assert len(read_session(str(path)).steps) == 1


def test_a_killed_runs_partial_file_is_kept_until_force(tmp_path):
    path = tmp_path / "s.mcap"
    rec = Recorder(str(path), META)
    _steps(rec, 2)
    rec.abandon()  # as a killed run leaves it (unlocked, not renamed)
    with pytest.raises(DishbotError, match=r"s\.mcap\.partial exists.*replay it"):
        Recorder(str(path), META)
    assert len(read_session(str(partial_path(path))).steps) == 2
    with pytest.raises(DishbotError, match=r"no such file; .*s\.mcap\.partial is the unfinished"):
        read_session(str(path))
    rec = Recorder(str(path), META, force=True)
    rec.close()
    assert read_session(str(path)).steps == []


def test_a_run_that_fails_before_its_first_step_leaves_nothing(tmp_path, monkeypatch):
    from planning import heuristics

    path = tmp_path / "s.mcap"

    def broken(self, world, seed=None):
        raise RuntimeError("planner broke")
    monkeypatch.setattr(heuristics.HeuristicPlanner, "reset", broken)
    with pytest.raises(RuntimeError):
        open_episode(env="simulated", source="eight-cups", planner="heuristic", params={},
                     seed=0, steps=3, record=str(path))
    assert not path.exists() and not partial_path(path).exists()


# ---- a full disk -------------------------------------------------------------------------

def _small_disk(tmp_path: Path, size_kb: int):
    """A folder on a tmpfs of `size_kb` KiB (we are root in CI), or None if mounting fails."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(mnt)],
                          capture_output=True)
    return mnt if proc.returncode == 0 else None


def _limit_file_size(limit: int):
    """For a subprocess: files may not grow past `limit` bytes (writes fail with EFBIG, as
    on a full disk) - the fallback when no tmpfs can be mounted."""
    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def run_until_the_disk_is_full(tmp_path: Path) -> tuple[subprocess.CompletedProcess, Path]:
    """`dishbot run --env simulated` recording onto a disk that fills after a few steps."""
    size_kb = 24
    disk = _small_disk(tmp_path, size_kb)
    folder = disk or tmp_path
    path = folder / "full.mcap"
    cmd = [sys.executable, "-m", "console.cli", "run", "eight-cups", "--env", "simulated",
           "--auto", "--planner", "heuristic", "--steps", "10", "--record", str(path)]
    try:
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120,
                              preexec_fn=None if disk else _limit_file_size(size_kb * 1024))
        data = partial_path(path).read_bytes() if partial_path(path).exists() else None
    finally:
        if disk:
            subprocess.run(["umount", str(disk)], capture_output=True)
    copy = tmp_path / "full.mcap.partial"
    if data is not None:
        copy.write_bytes(data)
    return proc, copy


def test_a_full_disk_stops_the_run_with_one_line_and_keeps_the_steps(tmp_path):
    proc, partial = run_until_the_disk_is_full(tmp_path)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1, proc.stderr
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "cannot write the session file" in lines[0] and "finished step" in lines[0]
    assert "full.mcap.partial" in lines[0]
    kept = int(lines[0].split("; the ")[1].split(" finished")[0])
    assert kept >= 1
    session = read_session(str(partial))
    assert len(session.steps) == kept
    assert not any("dropped" in w and "bytes" not in w for w in session.warnings)


def test_write_errors_become_session_write_errors(tmp_path, monkeypatch):
    """Any OSError while a step is written (here EIO): the error names the kept steps and
    the partial file ends after the last whole step."""
    import errno

    path = tmp_path / "s.mcap"
    rec = Recorder(str(path), META)
    _steps(rec, 2)
    real_write = os.write

    def failing(fd, data):
        real_write(fd, bytes(data)[: len(data) // 2])  # half a step reaches the disk
        raise OSError(errno.EIO, "Input/output error")
    monkeypatch.setattr(os, "write", failing)
    with pytest.raises(SessionWriteError, match=r"Input/output error.*the 2 finished steps are in"):
        _steps_from(rec, 2)
    monkeypatch.setattr(os, "write", real_write)
    rec.close()  # nothing more is written
    session = read_session(str(partial_path(path)))
    assert len(session.steps) == 2
    assert session.damage is None


def _steps_from(rec: Recorder, start: int) -> None:
    rec.write_step(make_record(start, WORLD, tiny_png(rgb=(start, 1, 2))))
