"""`dishbot doctor`: versions, machine, EGL, the kernel caches and chromium - fast and safe
(nothing compiled, no Drake world built, nothing imported that would)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from console.cli import main
from console.commands import doctor

ROOT = Path(__file__).resolve().parents[1]


def test_doctor_json_reports_the_installation_and_the_machine(capsys):
    assert main(["doctor", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert set(r["versions"]) >= {"python", "dishbot", "numpy", "numba", "drake", "textual", "open3d"}
    assert r["versions"]["dishbot"] != "not installed"
    m = r["machine"]
    assert m["cores"] == os.cpu_count() and 1 <= m["cores_usable"] <= m["cores"]
    assert len(m["load_average"]) == 3 and m["memory_total_gb"] >= m["memory_available_gb"] > 0
    assert isinstance(r["egl"]["available"], bool)
    assert set(r["kernel_caches"]) == {"planner", "planner-exact", "perception"}
    for c in r["kernel_caches"].values():
        assert c["state"] in ("compiled", "partly compiled", "not compiled") and c["kernels"] >= 5
    assert "render" not in r


def test_doctor_text_names_load_and_caches(capsys):
    assert main(["doctor"]) == 0
    out = capsys.readouterr().out
    for words in ("versions:", "load average", "memory", "EGL", "planner", "perception", "chromium"):
        assert words in out, words


def test_doctor_builds_nothing_heavy():
    """No Drake, no numba, no Textual imported: `doctor` is safe on a broken installation."""
    code = ("import sys; from console.commands import doctor; doctor.report(); "
            "print(sorted(m for m in ('pydrake', 'numba', 'textual', 'open3d') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_the_kernel_cache_state_is_read_from_numbas_index_files(tmp_path, monkeypatch):
    """A copy of the planner's kernels without a cache is "not compiled"; index files newer
    than the source make it "compiled"; a source edited after them is stale again."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    source, declares = doctor.KERNELS["planner"]
    copy = tmp_path / "kernel.py"
    copy.write_text(source.read_text())
    state = doctor.kernel_cache(copy, declares)
    assert state["state"] == "not compiled" and state["cached"] == 0 and state["kernels"] >= 10
    lines = copy.read_text().splitlines()
    names = [f"kernel.{lines[i + 1].split('def ')[1].split('(')[0]}-{i + 1}.py{sys.version_info[0]}{sys.version_info[1]}.nbi"
             for i, line in enumerate(lines) if declares.search(line)]
    (tmp_path / "__pycache__").mkdir()
    for name in names[:-1]:
        (tmp_path / "__pycache__" / name).write_bytes(b"")
    assert doctor.kernel_cache(copy, declares)["state"] == "partly compiled"
    (tmp_path / "__pycache__" / names[-1]).write_bytes(b"")
    assert doctor.kernel_cache(copy, declares) == {"state": "compiled", "kernels": len(names), "cached": len(names),
                                                   "folder": str(tmp_path / "__pycache__")}
    later = time.time() + 10
    os.utime(copy, (later, later))
    assert doctor.kernel_cache(copy, declares)["state"] == "not compiled"



@pytest.mark.slow
def test_doctor_render_proves_a_frame_renders(capsys):
    assert main(["doctor", "--render", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["render"]["ok"] and r["render"]["image"][2] == 3
