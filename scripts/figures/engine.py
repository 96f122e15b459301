"""The mechanism behind `python -m scripts.figures`: run a figure's command, record its result
with its provenance, write it into README/docs between markers, and check that what the
docs show is what the recorded run gave on the code as it is now.

A figure (`Figure`, registered in scripts/figures/registry.py) is a command that prints one
JSON object, a function reading the figure's values from it, and templates rendering the
values as the docs show them (views). Its result lives in docs/figures.json:

    {"format": "dishbot-figures", "version": 1, "figures": {NAME: {
        "kind": "exact" | "timing" | "archived", "command": [...], "values": {...},
        "code": {"sha": ..., "files": {path: sha256[:16]}},      # what the run depended on
        "measured": {"date", "load_before", "load_after", "cores", "host", "commit", "wall_s"}}}}

The code a figure depends on is found, not declared: the command runs under
`scripts/figures/_run.py`, which records every project module it imported (planning/,
scene/, sessions/, models/, and the command's own console/commands/<name>.py; the CLI's
plumbing - console/cli.py, console/options.py - is left out: it formats, it does not
compute), plus the figure's declared data files (a world model, the scenarios). An
"archived" figure is read from a stored results file instead (an experiment of hours); its
provenance is that file's hash, and the code hash its runs recorded is reported, not
checked.

In the docs a figure is written between markers, `<!-- fig:NAME -->12.30 [10.89, 13.74]<!--
/fig -->` (or `fig:NAME:VIEW` for another template of the same result); Markdown shows only
the text between them.

`check()` (fast, tests/test_figures.py) lists every problem: a figure never measured, its
command changed, a file it depends on changed since it was measured, a marker for an unknown
figure, a marker whose text is not what the recorded result renders, a registered figure
no marker shows. `update(names)` re-runs the figures named (default: the stale ones), one
at a time, saving docs/figures.json after each (so an interrupted update resumes where it
stopped), then rewrites every marker; an exact figure re-run on unchanged code must give
the same values bit for bit (else nothing is recorded and it says so).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[2]
RESULTS = "docs/figures.json"
DOCS = ("README.md", "docs/*.md", "docs/**/*.md")
FORMAT = "dishbot-figures"
MARKER = re.compile(r"<!-- fig:([a-z0-9-]+)(?::([a-z0-9-]+))? -->(.*?)<!-- /fig -->", re.S)
KINDS = ("exact", "timing", "archived")


@dataclass(frozen=True)
class Figure:
    """One figure. `command`: argv; `dishbot ...` runs this checkout's CLI, `measure NAME`
    a measurement of scripts/figures/measure.py. `read(output) -> values` (numbers, text).
    `views`: template per view ("" the default), `str.format` of the values and of `_date`,
    `_load` (1-minute load average at the start), `_cores`. `data`: globs (from the checkout)
    of data files the result depends on besides the code it imports. `kind`: "exact"
    (deterministic: a re-run on the same code gives the same values, but for the `varying`
    ones, timings it also reports), "timing" (carries the
    load and the date), "archived" (`source`: a stored results file, read by `read`;
    `command` is how it was made, not re-run by `update`). `minutes`: the cost, roughly, on
    the idle reference machine."""

    name: str
    command: tuple[str, ...]
    read: Callable[[dict], dict]
    views: dict[str, str]
    kind: str = "exact"
    data: tuple[str, ...] = ()
    source: str | None = None
    minutes: float = 1.0
    note: str = ""
    varying: tuple[str, ...] = ()      # values of an exact figure that are timings: not compared

    def same(self, a: dict, b: dict) -> bool:
        """Bit for bit, but for the values that are timings."""
        keep = lambda v: {k: x for k, x in v.items() if k not in self.varying}  # noqa: E731
        return keep(a) == keep(b)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"figure {self.name}: kind {self.kind!r} is not one of {KINDS}")
        if (self.kind == "archived") != (self.source is not None):
            raise ValueError(f"figure {self.name}: an archived figure (only) has a source file")


@dataclass
class Problem:
    figure: str
    what: str        # "missing" | "command" | "code" | "text" | "marker" | "unused" | "source"
    text: str

    def __str__(self) -> str:
        return f"{self.figure}: {self.text}"


@dataclass
class Book:
    """The figures of one checkout: where it is, its registry and recorded results."""

    root: Path
    figures: dict[str, Figure]
    results_path: Path = field(init=False)

    def __post_init__(self):
        self.results_path = self.root / RESULTS

    # ---- records -------------------------------------------------------------------------
    def load(self) -> dict:
        if not self.results_path.exists():
            return {"format": FORMAT, "version": 1, "figures": {}}
        data = json.loads(self.results_path.read_text(encoding="utf-8"))
        if data.get("format") != FORMAT:
            raise ValueError(f"{self.results_path}: not a {FORMAT} file")
        return data

    def save(self, data: dict) -> None:
        """Atomically (a temporary in the same folder, renamed): an interrupted update keeps
        every figure it finished."""
        text = json.dumps(data, indent=1, sort_keys=True) + "\n"
        fd, tmp = tempfile.mkstemp(dir=self.results_path.parent, prefix=".figures.", suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.results_path)

    # ---- provenance ----------------------------------------------------------------------
    def file_hashes(self, paths) -> dict[str, str]:
        out = {}
        for rel in sorted(set(paths)):
            p = self.root / rel
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()[:16] if p.is_file() else "missing"
        return out

    def data_files(self, fig: Figure) -> list[str]:
        files = {p.relative_to(self.root).as_posix() for g in fig.data for p in self.root.glob(g) if p.is_file()}
        return sorted(f for f in files if "__pycache__" not in f)

    @staticmethod
    def sha(files: dict[str, str]) -> str:
        return hashlib.sha256(json.dumps(files, sort_keys=True).encode()).hexdigest()[:16]

    # ---- the docs ------------------------------------------------------------------------
    def doc_files(self) -> list[Path]:
        found = {p for g in DOCS for p in self.root.glob(g) if p.is_file()}
        return sorted(found)

    def markers(self):
        """(path, line, name, view, text) of every marker in the docs."""
        for path in self.doc_files():
            text = path.read_text(encoding="utf-8")
            for m in MARKER.finditer(text):
                yield path, text.count("\n", 0, m.start()) + 1, m.group(1), m.group(2) or "", m.group(3)

    def render(self, name: str, view: str, record: dict) -> str:
        fig = self.figures[name]
        if view not in fig.views:
            raise KeyError(f"figure {name} has no view {view!r} (views: {', '.join(map(repr, fig.views))})")
        m = record.get("measured", {})
        load = m.get("load_before")
        extra = {"_date": m.get("date", "?"), "_load": f"{load[0]:.1f}" if load else "?",
                 "_cores": m.get("cores", "?")}
        return fig.views[view].format(**record["values"], **extra)

    # ---- check ---------------------------------------------------------------------------
    def check(self) -> list[Problem]:
        data = self.load()["figures"]
        problems: list[Problem] = []
        for name, fig in self.figures.items():
            rec = data.get(name)
            if rec is None:
                problems.append(Problem(name, "missing", "never measured (python -m scripts.figures --update "
                                                         f"{name})"))
                continue
            if rec.get("command") != list(fig.command):
                problems.append(Problem(name, "command", f"its command changed: recorded {rec.get('command')}, "
                                                         f"registered {list(fig.command)}"))
            recorded = rec.get("code", {}).get("files", {})
            wanted = set(recorded) | set(self.data_files(fig))
            if fig.kind == "archived":
                wanted = {fig.source}
            now = self.file_hashes(wanted)
            changed = sorted(f for f in wanted if recorded.get(f) != now.get(f))
            if changed:
                what = "source" if fig.kind == "archived" else "code"
                problems.append(Problem(name, what, f"stale: {len(changed)} file(s) it depends on changed since "
                                                    f"it was measured ({', '.join(changed[:5])}"
                                                    f"{', ...' if len(changed) > 5 else ''})"))
            if fig.kind == "archived":
                try:
                    values = fig.read(json.loads((self.root / fig.source).read_text(encoding="utf-8")))
                except (OSError, ValueError, KeyError, IndexError, StopIteration) as exc:
                    problems.append(Problem(name, "source", f"{fig.source} does not give the values ({exc})"))
                else:
                    if values != rec.get("values"):
                        problems.append(Problem(name, "source", f"{fig.source} gives {values}, recorded "
                                                                f"{rec.get('values')}"))
        shown: set[str] = set()
        for path, line, name, view, text in self.markers():
            where = f"{path.relative_to(self.root)}:{line}"
            if name not in self.figures:
                problems.append(Problem(name, "marker", f"{where}: a marker of a figure the registry does not have"))
                continue
            shown.add(name)
            rec = data.get(name)
            if rec is None:
                continue
            try:
                expected = self.render(name, view, rec)
            except (KeyError, ValueError, IndexError) as exc:
                problems.append(Problem(name, "marker", f"{where}: {exc}"))
                continue
            if text != expected:
                problems.append(Problem(name, "text", f"{where}: shows {text!r}, the recorded result is {expected!r}"))
        for name in self.figures:
            if name not in shown:
                problems.append(Problem(name, "unused", "no marker in README.md or docs/ shows it"))
        return problems

    def stale(self) -> list[str]:
        """Figures whose result must be measured again (never measured, command or code changed)."""
        bad = {p.figure for p in self.check() if p.what in ("missing", "command", "code", "source")}
        return [n for n in self.figures if n in bad]

    # ---- update --------------------------------------------------------------------------
    def measure(self, fig: Figure, *, say=print) -> dict:
        """Run the figure's command; its record (values and provenance)."""
        if fig.kind == "archived":
            values = fig.read(json.loads((self.root / fig.source).read_text(encoding="utf-8")))
            files = self.file_hashes([fig.source])
            return {"kind": fig.kind, "command": list(fig.command), "values": values,
                    "code": {"sha": self.sha(files), "files": files}, "measured": _machine(self.root, 0.0)}
        load_before = _load()
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            deps_file = Path(tmp) / "deps.json"
            argv = [sys.executable, "-m", "scripts.figures._run", str(deps_file), "--", *fig.command]
            say(f"figures: {fig.name}: {' '.join(fig.command)}")
            proc = subprocess.run(argv, cwd=self.root, capture_output=True, text=True,
                                  env={**os.environ, "PYTHONPATH": str(ROOT)})
            if proc.returncode != 0:
                raise RuntimeError(f"figure {fig.name}: the command exited {proc.returncode}: "
                                   f"{proc.stderr.strip()[-2000:]}")
            output = json.loads(proc.stdout)
            imported = json.loads(deps_file.read_text())
        wall = time.perf_counter() - t0
        files = self.file_hashes([*imported, *self.data_files(fig)])
        measured = _machine(self.root, wall)
        measured["load_before"] = load_before
        return {"kind": fig.kind, "command": list(fig.command), "values": fig.read(output),
                "code": {"sha": self.sha(files), "files": files}, "measured": measured}

    def update(self, names: list[str] | None = None, *, force: bool = False, say=print) -> list[str]:
        """Measure `names` (default: every stale figure; `force`: also the current ones among
        `names`), one at a time, saving the results after each; then write the docs. Returns
        the problems met (an exact figure that did not reproduce)."""
        unknown = [n for n in names or [] if n not in self.figures]
        if unknown:
            raise KeyError(f"no figure {', '.join(unknown)} (figures: {', '.join(self.figures)})")
        stale = set(self.stale())
        if names:   # as asked: stale ones, and current ones too with `force` (archived ones are re-read)
            todo = [n for n in names if force or n in stale or self.figures[n].kind == "archived"]
        else:
            todo = [n for n in self.figures if n in stale]
        failures = []
        for name in todo:
            fig = self.figures[name]
            data = self.load()
            old = data["figures"].get(name)
            rec = self.measure(fig, say=say)
            same_code = old is not None and old.get("code", {}).get("sha") == rec["code"]["sha"] \
                and old.get("command") == rec["command"]
            if fig.kind == "exact" and same_code and not fig.same(old.get("values", {}), rec["values"]):
                failures.append(f"{name}: not reproduced on the same code: recorded {old['values']}, "
                                f"now {rec['values']} (nothing recorded)")
                say(f"figures: {failures[-1]}")
                continue
            data["figures"][name] = rec
            self.save(data)
            say(f"figures: {name}: {rec['values']} ({rec['measured']['wall_s']:.0f} s)")
        self.write()
        return failures

    def write(self) -> list[Path]:
        """Rewrite every marker's text from the recorded results; the files changed."""
        data = self.load()["figures"]
        changed = []
        for path in self.doc_files():
            text = path.read_text(encoding="utf-8")

            def sub(m):
                name, view = m.group(1), m.group(2) or ""
                if name not in self.figures or name not in data:
                    return m.group(0)
                head = f"<!-- fig:{name}{':' + view if view else ''} -->"
                return f"{head}{self.render(name, view, data[name])}<!-- /fig -->"

            new = MARKER.sub(sub, text)
            if new != text:
                path.write_text(new, encoding="utf-8")
                changed.append(path)
        return changed

    def verify(self, name: str, *, say=print) -> str | None:
        """Re-run an exact figure and compare bit for bit with its record (nothing written);
        the problem, or None."""
        fig = self.figures[name]
        rec = self.load()["figures"].get(name)
        if fig.kind != "exact":
            return f"{name} is a {fig.kind} figure: only exact figures reproduce bit for bit"
        if rec is None:
            return f"{name} was never measured"
        new = self.measure(fig, say=say)
        if new["code"]["sha"] != rec["code"]["sha"]:
            return f"{name}: the code changed since it was measured: update it instead"
        if not fig.same(new["values"], rec["values"]):
            return f"{name}: recorded {rec['values']}, re-run {new['values']}"
        return None


def _load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _machine(root: Path, wall: float) -> dict:
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                                text=True, timeout=30).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {"date": _dt.date.today().isoformat(), "load_before": _load(), "load_after": _load(),
            "cores": os.cpu_count(), "host": socket.gethostname(), "commit": commit, "wall_s": round(wall, 1)}
