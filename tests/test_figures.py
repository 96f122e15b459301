"""Every figure in README.md and docs/ is current: what the docs show is what its recorded run
gave, on the code as it is now (scripts/figures; docs/figures.md). And the mechanism itself:
staleness, markers, resumable updates, bit-for-bit reproduction."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from scripts.figures.engine import Book, Figure
from scripts.figures.registry import FIGURES

ROOT = Path(__file__).resolve().parents[1]


def test_every_figure_in_readme_and_docs_is_current():
    """Fails when a figure's code or command changed since it was measured, or when README/docs
    show a number that is not the recorded result: `python -m scripts.figures --update` (all
    stale ones, resumable) or `--update NAME` regenerates them."""
    problems = Book(ROOT, {f.name: f for f in FIGURES}).check()
    assert not problems, "\n".join(map(str, problems))


def test_the_registry_is_well_formed():
    names = [f.name for f in FIGURES]
    assert len(names) == len(set(names))
    for f in FIGURES:
        assert f.command[0] in ("dishbot", "measure") and "" in f.views and f.note, f.name
        if f.kind == "archived":
            assert (ROOT / f.source).is_file(), f.name


# ---- the mechanism, on a checkout of its own -----------------------------------------------

def _fig(name="demo", kind="exact", **kw) -> Figure:
    return Figure(name=name, command=("dishbot", "demo"), read=lambda out: out, kind=kind,
                  views={"": "{x:.2f} [{lo:.1f}]", "x": "{x:.3f} ({_date}, load {_load})"}, data=("data/*.txt",),
                  note="a demo", **kw)


def _checkout(tmp_path: Path) -> Path:
    (tmp_path / "docs").mkdir()
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "a.txt").write_text("one")
    (tmp_path / "code.py").write_text("x = 1\n")
    (tmp_path / "README.md").write_text("The demo: <!-- fig:demo -->?<!-- /fig --> and "
                                        "<!-- fig:demo:x -->?<!-- /fig -->.\n")
    return tmp_path


def _record(book: Book, values: dict, files=("code.py",)) -> dict:
    hashes = book.file_hashes([*files, *book.data_files(book.figures["demo"])])
    return {"kind": "exact", "command": ["dishbot", "demo"], "values": values,
            "code": {"sha": book.sha(hashes), "files": hashes},
            "measured": {"date": "2026-12-23", "load_before": [0.5, 0.4, 0.3], "wall_s": 1.0}}


def test_check_finds_stale_code_changed_data_edited_numbers_and_strays(tmp_path):
    root = _checkout(tmp_path)
    book = Book(root, {"demo": _fig()})
    assert [p.what for p in book.check()] == ["missing"]
    book.save({"format": "dishbot-figures", "version": 1,
               "figures": {"demo": _record(book, {"x": 12.3049, "lo": 10.94})}})
    assert [p.what for p in book.check()] == ["text", "text"]          # the markers still say ?
    assert book.write() == [root / "README.md"]
    assert (root / "README.md").read_text() == ("The demo: <!-- fig:demo -->12.30 [10.9]<!-- /fig --> and "
                                                "<!-- fig:demo:x -->12.305 (2026-12-23, load 0.5)<!-- /fig -->.\n")
    assert book.check() == [] and book.stale() == []

    (root / "code.py").write_text("x = 2\n")                            # the code it imported
    assert [(p.what, "code.py" in p.text) for p in book.check()] == [("code", True)]
    assert book.stale() == ["demo"]
    (root / "code.py").write_text("x = 1\n")
    (root / "data" / "b.txt").write_text("new")                         # a new data file
    assert [p.what for p in book.check()] == ["code"]
    (root / "data" / "b.txt").unlink()

    text = (root / "README.md").read_text()
    (root / "README.md").write_text(text.replace("12.30 [10.9]", "12.51 [11.0]"))   # a hand-edited number
    (problem,) = book.check()
    assert problem.what == "text" and "README.md:1: shows '12.51 [11.0]'" in problem.text
    (root / "README.md").write_text(text + "<!-- fig:nobody -->1<!-- /fig --> <!-- fig:demo:nope -->1<!-- /fig -->\n")
    assert sorted(p.what for p in book.check()) == ["marker", "marker"]

    other = Book(root, {"demo": _fig(), "unused": _fig("unused")})
    (root / "README.md").write_text(text)
    other.save({"format": "dishbot-figures", "version": 1, "figures": {
        "demo": _record(book, {"x": 12.3049, "lo": 10.94}),
        "unused": {**_record(book, {"x": 1, "lo": 1}), "command": ["dishbot", "demo"]}}})
    assert [(p.figure, p.what) for p in other.check()] == [("unused", "unused")]


def test_a_changed_command_is_stale(tmp_path):
    root = _checkout(tmp_path)
    book = Book(root, {"demo": _fig()})
    book.save({"format": "dishbot-figures", "version": 1,
               "figures": {"demo": {**_record(book, {"x": 1.0, "lo": 1.0}), "command": ["dishbot", "demo", "--old"]}}})
    book.write()
    assert [p.what for p in book.check()] == ["command"]


def test_update_is_resumable_one_figure_at_a_time_and_exact_figures_must_reproduce(tmp_path, monkeypatch):
    root = _checkout(tmp_path)
    (root / "README.md").write_text("<!-- fig:demo -->?<!-- /fig --> <!-- fig:two -->?<!-- /fig -->\n")
    book = Book(root, {"demo": _fig(), "two": _fig("two")})
    runs = []

    def measure(fig, say=print):
        runs.append(fig.name)
        if fig.name == "two" and len(runs) == 2:
            raise KeyboardInterrupt       # stopped while measuring the second figure
        return {**_record(book, {"x": 2.0, "lo": 1.0}), "command": list(fig.command)}

    monkeypatch.setattr(book, "measure", measure)
    with pytest.raises(KeyboardInterrupt):
        book.update(say=lambda *a: None)
    assert set(book.load()["figures"]) == {"demo"}                   # the first one is kept
    assert book.stale() == ["two"]
    assert book.update(say=lambda *a: None) == []                    # resumes: only "two" is run
    assert runs == ["demo", "two", "two"]
    assert (root / "README.md").read_text() == "<!-- fig:demo -->2.00 [1.0]<!-- /fig --> <!-- fig:two -->2.00 [1.0]<!-- /fig -->\n"
    assert book.update(["demo"], say=lambda *a: None) == [] and runs[-1] == "two"   # current: not re-run
    # forced again on the same code: an exact figure must give the same values bit for bit
    monkeypatch.setattr(book, "measure", lambda fig, say=print: {**_record(book, {"x": 2.0000001, "lo": 1.0}),
                                                                  "command": list(fig.command)})
    (failure,) = book.update(["demo"], force=True, say=lambda *a: None)
    assert "not reproduced on the same code" in failure
    assert book.load()["figures"]["demo"]["values"]["x"] == 2.0       # nothing recorded


def test_a_seeded_figure_reproduces_bit_for_bit():
    """The real runner, end to end, on the cheapest exact figure: its recorded values again."""
    proc = subprocess.run([sys.executable, "-m", "scripts.figures", "--verify", "simulate-eight-cups-heuristic"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "reproduced bit for bit" in proc.stdout
