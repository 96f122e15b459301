"""The adversarial suite: every command and every field gets the same treatment.

The rule (docs/architecture.md, "Errors"): bad input is one line naming the file, the
field and the problem, exit status 2; an interrupted run is a clear line with the finished
steps kept and replayable, exit 130 / 143 / 129; never a traceback, never exit 0 on
failure, never a saved file destroyed.

The tables are data, and most of them are generated from the command line itself:

- `BASE`: a minimal valid command line for every command (a new command must add one);
- every numeric option (read from the argparse parser) must have a bounded type
  (`console.options.int_in` / `float_in`) and refuses values just outside its range, NaN,
  infinities, huge numbers and words;
- every file option is classified in `OUTPUTS` or `INPUTS` (a new one must be) and gets
  the output rows (existing file, directory, missing folder, name too long, device, an
  input of the command) or the input rows (missing, directory, /dev/zero, name too long,
  empty, binary, ...);
- per file format, a table of bad fields (`WORLD_FIELDS`, `SCENARIO_TEXTS`) and of damaged
  and cut session files;
- signals (SIGINT, SIGTERM, SIGHUP) mid-episode, a closed stdout, stdout on /dev/full (the
  full-disk recording is in tests/test_sessions_safefile.py).

Everything here runs in seconds: errors must come before any real work (no Drake world is
built for a bad option or output path).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from console.cli import build_parser, main
from console.options import BoundedType
from planning.errors import DishbotError
from planning.world import load_world
from sessions.reader import read_session
from sessions.safefile import partial_path

REAL_WRITE = os.write

ROOT = Path(__file__).resolve().parents[1]
LONG_NAME = "x" * 300 + ".json"   # longer than any Linux filesystem allows (255 bytes)

# A minimal valid command line per command (and subcommand), positionals filled in.
BASE: dict[str, list[str]] = {
    "console": ["console", "--env", "simulated", "--planner", "heuristic"],
    "plan": ["plan", "single-cup"],
    "simulate": ["simulate", "single-cup", "--planner", "heuristic", "--runs", "1"],
    "scenes": ["scenes"],
    "scenes generate": ["scenes", "generate", "--count", "1"],
    "act": ["act", "isolated-cup", "FINISH"],
    "perceive": ["perceive", "isolated-cup"],
    "capture": ["capture", "isolated-cup"],
    "run": ["run", "single-cup", "--auto", "--env", "simulated", "--planner", "heuristic"],
    "replay": ["replay", "FILE", "--headless"],
    "experiment robot": ["experiment", "robot"],
    "experiment simulated": ["experiment", "simulated"],
    "bench": ["bench", "planner"],
    "calibrate": ["calibrate"],
    "doctor": ["doctor"],
}

# Numeric options whose checks are pending elsewhere: (command, option) -> reason.
PENDING: dict = {}  # (command, option) -> why it is not bounded yet

# File options: (command, option) -> what it is. Outputs are checked before any work.
OUTPUTS = {("plan", "--dot"), ("act", "--html"), ("run", "--html"), ("console", "--html"), ("perceive", "--png"), ("capture", "--output"),
           ("run", "--record"), ("console", "--record")}
# Options that name a folder or a list and are validated by their own module (H13's harness).
OTHER_PATHS = {("console", "--frames"),  # a folder, checked before the terminal is taken over
               ("experiment robot", "--out"), ("experiment simulated", "--out"), ("calibrate", "--out"),
               ("experiment simulated", "--configs"), ("experiment simulated", "--scheduler"),
               ("experiment robot", "--scheduler"), ("calibrate", "--scheduler"),
               ("bench", "--out"),
               ("scenes generate", "--out")}  # a folder of scenario files, checked (each file too) before any is written  # bench beliefs --record's run store (the harness's, as --out above)
# Input files given by option (the positional inputs are in INPUT_COMMANDS below).
INPUTS = {("run", "--params"), ("simulate", "--params"), ("console", "--params"),
          ("experiment robot", "--params"), ("experiment simulated", "--params"),
          ("bench", "--scenes"),  # scenario files (or built-in names), read as scenarios are
          ("bench", "--corpus"),  # bench beliefs' belief corpus (INPUT_COMMANDS "belief corpus")
          # perception files (INPUT_COMMANDS "perception"), on every command that perceives Drake frames
          *((c, "--perception") for c in ("run", "console", "act", "perceive", "capture", "bench", "calibrate",
                                          "experiment robot"))}


def commands() -> dict[str, argparse.ArgumentParser]:
    """Every command's parser by name ('experiment robot' for subcommands)."""
    out = {}
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        nested = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if nested:
            for n2, p2 in nested[0].choices.items():
                out[f"{name} {n2}"] = p2
        else:
            out[name] = p
    return out


def options(kinds=(int, float)):
    """(command, option string, action) of every option with a numeric type."""
    for cmd, p in commands().items():
        for a in p._actions:
            if a.option_strings and (isinstance(a.type, BoundedType) or a.type in kinds):
                yield cmd, a.option_strings[-1] if a.option_strings[-1].startswith("--") else a.option_strings[0], a


def cli(capsys, argv: list[str]) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, *words: str, status: int = 2) -> None:
    lines = err.strip().splitlines()
    assert code == status, (code, err)
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("dishbot") and "error" in lines[0], lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])


# ---- the command line ----------------------------------------------------------------------

def test_every_command_has_a_base_command_line():
    missing = sorted(set(commands()) - set(BASE))
    assert not missing, f"add a minimal valid command line for {missing} to BASE"


def test_every_numeric_option_is_bounded():
    loose = [(c, o) for c, o, a in options() if not isinstance(a.type, BoundedType) and (c, o) not in PENDING]
    assert not loose, (f"numeric options without a range: {loose}; use console.options.int_in / "
                       "float_in so that bad values are refused before any work")


def _bad_values(t: BoundedType) -> list[str]:
    values = ["nan", "inf", "-inf", "1e999", "x", "", "9" * 40, "0x10" if "whole" in t.kind else "1,5"]
    below = t.lo - 1 if "whole" in t.kind else t.lo - 1e-3 * max(1.0, abs(t.lo))
    above = t.hi + 1 if "whole" in t.kind else t.hi * 1.001 + 1e-3
    values += [str(below), str(above)]
    if getattr(t, "open_lo", False):
        values.append(str(t.lo))
    return values


NUMERIC_ROWS = [(c, o, v) for c, o, a in options() if isinstance(a.type, BoundedType)
                for v in _bad_values(a.type)]


@pytest.mark.parametrize("command, option, value", NUMERIC_ROWS,
                         ids=[f"{c}-{o}={v[:12]}" for c, o, v in NUMERIC_ROWS])
def test_bad_numeric_option_values_are_refused_before_any_work(command, option, value, capsys):
    code, out, err = cli(capsys, BASE[command] + [option, value])
    assert_one_line_error(code, err, option)
    assert out == ""


def test_unknown_options_and_choices_are_one_line(capsys):
    for argv in (["plan", "single-cup", "--bogus"], ["run", "x", "--env", "mars"], ["nope"],
                 ["simulate", "single-cup", "--planner", "oracle"]):
        code, out, err = cli(capsys, argv)
        assert_one_line_error(code, err)


# ---- output files --------------------------------------------------------------------------

def test_every_file_option_is_classified():
    unclassified = []
    for cmd, p in commands().items():
        for a in p._actions:
            if not a.option_strings or a.type is not None or a.nargs == 0:
                continue
            if a.choices is not None:
                continue
            name = a.option_strings[-1]
            if (cmd, name) in OUTPUTS or (cmd, name) in OTHER_PATHS or (cmd, name) in INPUTS:
                continue
            if a.metavar in ("FILE", "PATH", "DIR") or any(w in (a.help or "").lower()
                                                           for w in ("file", "folder", "path")):
                unclassified.append((cmd, name))
    assert not unclassified, (f"file options not in OUTPUTS/OTHER_PATHS: {unclassified} - add them "
                              "(and check the path before the work, planning.safeio.check_output)")


def _output_rows(tmp: Path):
    existing = tmp / "existing.out"
    return [
        ("existing", str(existing), "exists; pass --force"),
        ("directory", str(tmp), "is a directory"),
        ("missing folder", str(tmp / "no" / "such" / "x.out"), "does not exist"),
        ("name too long", str(tmp / LONG_NAME), "file name too long"),
        ("device", "/dev/full", "not a regular file"),
        ("empty name", "", "empty file name"),
        # a folder that takes no files (os.access says yes to root): exit 2, not the full disk's 1
        ("folder without files", "/proc/x.out", "cannot create a file in the folder /proc"),
    ]


OUTPUT_ROWS = sorted(OUTPUTS - {("console", "--record")})  # the console checks it too, then needs a terminal


@pytest.mark.parametrize("command, option", OUTPUT_ROWS, ids=[f"{c}{o}" for c, o in OUTPUT_ROWS])
def test_output_paths_are_checked_before_the_work_and_nothing_is_overwritten(command, option, tmp_path, capsys):
    existing = tmp_path / "existing.out"
    existing.write_bytes(b"saved work")
    for label, path, words in _output_rows(tmp_path):
        code, out, err = cli(capsys, BASE[command] + [option, path])
        assert_one_line_error(code, err, words)
        assert existing.read_bytes() == b"saved work", label
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing.out"]  # no temporaries left


def test_an_input_is_never_an_output(tmp_path, capsys):
    world = tmp_path / "w.json"
    world.write_text(json.dumps(load_world("single-cup").to_json()))
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: s\nobjects:\n  - {name: c, x: 0.5}\n")
    before = world.read_bytes(), scenario.read_bytes()
    for argv in (["plan", str(world), "--dot", str(world), "--force"],
                 ["run", str(world), "--auto", "--env", "simulated", "--record", str(world), "--force"],
                 ["run", str(scenario), "--auto", "--record", str(scenario), "--force"],
                 ["perceive", str(scenario), "--png", str(scenario), "--force"],
                 ["capture", str(scenario), "-o", str(scenario), "--force"],
                 ["act", str(scenario), "FINISH", "--html", str(scenario), "--force"]):
        code, out, err = cli(capsys, argv)
        assert_one_line_error(code, err, "input of this command")
    assert (world.read_bytes(), scenario.read_bytes()) == before


def test_force_replaces_an_output_atomically(tmp_path, capsys):
    dot = tmp_path / "g.dot"
    dot.write_text("old")
    code, out, err = cli(capsys, ["plan", "single-cup", "--dot", str(dot), "--force"])
    assert code == 0 and dot.read_text().startswith("digraph")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.dot"]


# ---- input files, per format -----------------------------------------------------------------

def _input_rows(tmp: Path, suffix: str):
    rows = []

    def add(label, content, words):
        path = tmp / f"{label.replace(' ', '-')}{suffix}"
        if content is not None:
            path.write_bytes(content)
        rows.append((label, str(path), words))
    add("missing", None, "no such file")
    rows.append(("directory", str(tmp), "directory"))
    rows.append(("dev zero", "/dev/zero", "not a regular file"))
    rows.append(("name too long", str(tmp / ("y" * 300 + suffix)), "too long"))
    add("empty", b"", "")
    add("binary", bytes(range(256)) * 4, "")
    add("not utf8", b"\xff\xfe name: x\n", "")
    if suffix != ".mcap":  # session files may be large (4 GB)
        add("too large", b" " * (17 * 1024 * 1024), "too large")
    return rows


INPUT_COMMANDS = {  # file format -> a command reading it (file last), and what a field error names
    "world": (lambda f: ["plan", f], ".json"),
    "world (simulated run)": (lambda f: ["run", f, "--auto", "--env", "simulated"], ".json"),
    "scenario": (lambda f: ["perceive", f], ".yaml"),
    "session": (lambda f: ["replay", f, "--headless"], ".mcap"),
    "params (run --params)": (lambda f: ["run", "single-cup", "--auto", "--env", "simulated",
                                         "--planner", "heuristic", "--params", f], ".json"),
    "params (simulate --params)": (lambda f: ["simulate", "single-cup", "--runs", "1", "--params", f], ".json"),
    "belief corpus": (lambda f: ["bench", "beliefs", "--limit", "1", "--corpus", f], ".json"),
    "perception (run --perception)": (lambda f: ["run", "isolated-cup", "--auto", "--perception", f], ".json"),
    "perception (perceive --perception)": (lambda f: ["perceive", "isolated-cup", "--perception", f], ".json"),
}


@pytest.mark.parametrize("fmt", sorted(INPUT_COMMANDS))
def test_bad_input_files_are_one_line_errors(fmt, tmp_path, capsys):
    make, suffix = INPUT_COMMANDS[fmt]
    for label, path, words in _input_rows(tmp_path, suffix):
        code, out, err = cli(capsys, make(path))
        assert_one_line_error(code, err, "no such" if words == "no such file" else words)
        assert Path(path).name[:40] in err or path == str(tmp_path), (label, err)


def test_a_world_model_and_a_scenario_are_not_taken_for_each_other(tmp_path, capsys):
    """The two input formats given to the wrong command: one line saying which is which."""
    scenario = ROOT / "scene" / "scenarios" / "isolated-cup.yaml"
    code, out, err = cli(capsys, ["plan", str(scenario)])
    assert_one_line_error(code, err, str(scenario), "not a world model")
    world = tmp_path / "w.json"
    world.write_text((ROOT / "planning" / "worlds" / "single-cup.json").read_text())
    for argv in (["perceive", str(world)], ["run", str(world), "--auto"]):
        code, out, err = cli(capsys, argv)
        assert_one_line_error(code, err, str(world), "is a world model, not a Drake scenario", "--env simulated")


def cup(id, **kw):
    return {"id": id, "kind": "cup", "location": "table", "centroid": [0.5, 0.0, 0.05],
            "perimeter": 190, "occluders": {}, "memory": [], "grasps": {"success": 0, "failure": 0}, **kw}


BIG = 10 ** 400
# (label, a world-model JSON object or raw text, words the error must contain)
WORLD_FIELDS = [
    ("bool as string", {"objects": [cup("a")], "params": {"sample_beta": "false"}}, "params.sample_beta"),
    ("bool as number", {"objects": [cup("a")], "params": {"occlusion_inheritance": 0}}, "true or false"),
    ("no centroid", {"objects": [{k: v for k, v in cup("a").items() if k != "centroid"}]}, "objects[a].centroid: missing"),
    ("no location", {"objects": [{k: v for k, v in cup("a").items() if k != "location"}]}, "objects[a].location: missing"),
    ("no perimeter", {"objects": [{k: v for k, v in cup("a").items() if k != "perimeter"}]}, "objects[a].perimeter: missing"),
    ("cycle of three", {"objects": [cup("a", occluders={"b": 5}), cup("b", occluders={"c": 5}),
                                    cup("c", occluders={"a": 5})]}, "occlusion cycle"),
    ("cycle of four", {"objects": [cup("a", occluders={"b": 5}), cup("b", occluders={"c": 5}),
                                   cup("c", occluders={"d": 5}), cup("d", occluders={"a": 5})]}, "occlusion cycle"),
    ("id with newline", {"objects": [cup("a\nb")]}, "objects[0].id"),
    ("id with tab", {"objects": [cup("a\tb")]}, "objects[0].id"),
    ("id too long", {"objects": [cup("a" * 500)]}, "at most 200 characters"),
    ("name with newline", {"name": "x\ny", "objects": [cup("a")]}, "name"),
    ("reward near float max", {"objects": [cup("a")], "rewards": {"lift": -1.7e308}}, "rewards.lift"),
    ("reward huge int", {"objects": [cup("a")], "rewards": {"lift": BIG}}, "integer of"),
    ("perimeter huge", {"objects": [cup("a", perimeter=10 ** 20)]}, "objects[a].perimeter"),
    ("centroid far", {"objects": [cup("a", centroid=[1e9, 0, 0])]}, "objects[a].centroid[0]"),
    ("theta huge", {"objects": [cup("a")], "params": {"theta_grasp": [1e300, 0]}}, "params.theta_grasp[0]"),
    ("episode steps huge", {"objects": [cup("a")], "episode_steps": 10 ** 9}, "episode_steps"),
    ("grasps huge", {"objects": [cup("a", grasps={"success": 10 ** 12, "failure": 0})]}, "grasps.success"),
    ("too many objects", {"objects": [cup(f"c{i}") for i in range(501)]}, "at most 500 objects"),
    ("NaN", '{"objects": [{"id": "a", "location": "table", "centroid": [NaN, 0, 0], "perimeter": 1}]}', "finite"),
    ("Infinity", '{"objects": [], "rewards": {"lift": -Infinity}}', "rewards.lift"),
    ("duplicate key", '{"objects": [], "objects": []}', "appears twice"),
    ("integer of 1000 digits", '{"objects": [], "step": ' + "1" * 1000 + "}", "digits"),
    ("nested deeply", '{"objects": ' + "[" * 100000 + "]" * 100000 + "}", "nested too deeply"),
    ("not an object", "[1, 2]", "top level"),
    ("broken", '{"objects": [', "line 1 column"),
]


@pytest.mark.parametrize("label, content, words", WORLD_FIELDS, ids=[r[0] for r in WORLD_FIELDS])
def test_bad_world_model_fields(label, content, words, tmp_path, capsys):
    path = tmp_path / "w.json"
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    code, out, err = cli(capsys, ["plan", str(path)])
    assert_one_line_error(code, err, str(path), words)


SCENARIO_TEXTS = [
    ("duplicate key", "name: t\nname: u\nobjects:\n  - {name: c}\n", "duplicate key 'name'"),
    ("duplicate nested key", "name: t\nobjects:\n  - {name: c, x: 0.5, x: 0.6}\n", "duplicate key 'x'"),
    ("yes is not a boolean", "name: t\nobjects:\n  - {name: c, dirty: yes}\n", "objects[0].dirty"),
    ("alias", "name: &a t\ndescription: *a\nobjects:\n  - {name: c}\n", "aliases"),
    ("deep nesting", "name: t\nobjects:\n  - " + "[" * 2000 + "]" * 2000 + "\n", "nested"),
    ("huge integer", "name: t\nseed: " + "9" * 500 + "\nobjects:\n  - {name: c}\n", "seed"),
    ("negative seed", "name: t\nseed: -1\nobjects:\n  - {name: c}\n", "seed"),
    ("name with newline", 'name: "a\\nb"\nobjects:\n  - {name: c}\n', "name"),
    ("inf", "name: t\nobjects:\n  - {name: c, x: .inf}\n", "objects[0].x"),
    ("nan", "name: t\nobjects:\n  - {name: c, friction: .nan}\n", "objects[0].friction"),
    ("float for int", "name: t\ncamera: {width: 1e3}\nobjects:\n  - {name: c}\n", "camera.width"),
]


@pytest.mark.parametrize("label, text, words", SCENARIO_TEXTS, ids=[r[0] for r in SCENARIO_TEXTS])
def test_bad_scenario_fields(label, text, words, tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    code, out, err = cli(capsys, ["perceive", str(path)])
    assert_one_line_error(code, err, str(path), words)


@pytest.mark.parametrize("text, x", [("5e-1", 0.5), ("3.5e-1", 0.35), ("4.5E-1", 0.45), ("+6e-1", 0.6)])
def test_yaml_12_floats_are_numbers(text, x):
    from scene.scenario import parse_scenario

    sc = parse_scenario(f"name: t\ntime_step: 1e-3\nobjects:\n  - {{name: c, x: {text}}}\n", "t.yaml")
    assert sc.objects[0].x == pytest.approx(x) and sc.time_step == pytest.approx(1e-3)


# ---- an empty table ----------------------------------------------------------------------------

@pytest.mark.parametrize("argv", [["plan"], ["plan", "--json"], ["simulate", "--runs", "2"],
                                  ["simulate", "--runs", "2", "--planner", "pomcp"],
                                  ["run", "--auto", "--env", "simulated"],
                                  ["run", "--auto", "--env", "simulated", "--planner", "pomcp", "--json"]])
def test_an_empty_world_is_finish(argv, tmp_path, capsys):
    path = tmp_path / "empty.json"
    path.write_text('{"objects": []}')
    code, out, err = cli(capsys, [argv[0], str(path), *argv[1:]])
    assert code == 0 and "Traceback" not in err, err
    if argv[0] == "plan":
        assert "FINISH" in out
    if "--json" in argv:
        data = json.loads(out)
        assert data.get("action", "FINISH") == "FINISH"
        assert all(s["action"] == "FINISH" for s in data.get("steps", []))


# ---- session files: damaged, cut, hand-edited ------------------------------------------------------

@pytest.fixture(scope="module")
def session_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("session") / "s.mcap"
    assert main(["run", "eight-cups", "--auto", "--env", "simulated", "--planner", "heuristic",
                 "--record", str(path)]) == 0
    return path


def _prefix_of(steps, reference) -> bool:
    return [s.to_json() for s in steps] == [s.to_json() for s in reference[: len(steps)]]


def test_every_cut_of_a_session_replays_a_prefix(session_file, tmp_path):
    from sessions.mcap_walk import walk

    data = session_file.read_bytes()
    reference = read_session(str(session_file)).steps
    meta_end = walk(data).messages()[0].end  # the first chunk: the schemas, channels and /meta
    path = tmp_path / "cut.mcap"
    for cut in sorted({*range(0, len(data), max(1, len(data) // 60)), len(data) - 1, len(data) - 8}):
        path.write_bytes(data[:cut])
        try:
            session = read_session(str(path))
        except Exception as exc:  # noqa: BLE001 - only a SessionError is allowed
            assert type(exc).__name__ == "SessionError", (cut, exc)
            assert cut < meta_end, (cut, exc)  # only a file cut before its /meta is refused
            continue
        assert _prefix_of(session.steps, reference), cut
        assert session.warnings, cut


def test_a_flipped_byte_loses_at_most_the_step_it_is_in(session_file, tmp_path):
    """Wherever one byte is flipped, what is read back is what was written, and at most the
    one step whose chunk the byte is in is lost (said in `damage`); the steps after it stay."""
    data = session_file.read_bytes()
    reference = read_session(str(session_file)).steps
    path = tmp_path / "flip.mcap"
    for offset in range(8, len(data), max(1, len(data) // 80)):
        bad = bytearray(data)
        bad[offset] ^= 0x20
        path.write_bytes(bytes(bad))
        try:
            session = read_session(str(path))
        except Exception as exc:  # noqa: BLE001
            assert type(exc).__name__ == "SessionError", (offset, exc)
            continue
        assert [s.to_json() for s in session.steps] == [reference[s.index].to_json() for s in session.steps], offset
        assert len(session.steps) >= len(reference) - 1, (offset, session.damage)
        assert session.lost_steps == sorted(set(range(len(reference))) - {s.index for s in session.steps}), offset
        assert session.damage or session.warnings or len(session.steps) == len(reference), offset
        assert bool(session.lost_steps) <= bool(session.damage), offset


def test_a_flipped_sequence_number_costs_its_step_and_invents_no_lost_steps(session_file, tmp_path):
    """A byte flipped in the header of a /step message, its sequence number (2 -> 34): the
    chunk's CRC fails, so that step is lost, and only that one - not steps 8 to 35 "lost"
    because the damaged chunk's own bytes said so. (Found by flipping every byte of a
    session: the sampled test above hits it only when the file's length puts a sample there.)"""
    import re
    import struct

    from sessions.mcap_walk import walk

    data = session_file.read_bytes()
    reference = read_session(str(session_file)).steps
    step_channel = next(c.id for c in walk(data).channels.values() if c.topic == "/step")
    # a Message record: opcode 0x05, u64 length, u16 channel id, u32 sequence, u64 log and publish times
    found = re.search(rb"\x05.{8}" + re.escape(struct.pack("<HI", step_channel, 2)), data, re.DOTALL)
    assert found, "no /step message of sequence 2"
    bad = bytearray(data)
    bad[found.start() + 1 + 8 + 2] ^= 0x20
    path = tmp_path / "sequence.mcap"
    path.write_bytes(bytes(bad))
    session = read_session(str(path))
    assert [s.to_json() for s in session.steps] == [s.to_json() for s in reference if s.index != 2]
    assert session.lost_steps == [2]
    assert "lost step 3;" in session.damage, session.damage


def test_a_footer_pointing_past_the_file_is_read_with_a_warning(session_file, tmp_path):
    """A byte flipped in the footer's summary offset (0x20 in its second byte: 8 KiB on) made
    it point past the file's end, and reading the file raised IndexError. Every step is there;
    the summary it names cannot be checked, which is said."""
    import struct

    data = bytearray(session_file.read_bytes())
    footer = len(data) - 8 - (1 + 8 + 20)            # the footer record before the closing magic
    assert data[footer] == 0x02
    start = struct.unpack_from("<Q", data, footer + 9)[0]
    data[footer + 9 + 1] ^= 0x20
    assert struct.unpack_from("<Q", data, footer + 9)[0] > len(data) > start
    path = tmp_path / "footer.mcap"
    path.write_bytes(bytes(data))
    session = read_session(str(path))
    assert [s.to_json() for s in session.steps] == [s.to_json() for s in read_session(str(session_file)).steps]
    assert any("summary section" in w for w in session.warnings), session.warnings


def test_replay_of_a_damaged_file_shows_what_was_recovered_and_exits_1(session_file, tmp_path, capsys):
    data = bytearray(session_file.read_bytes())
    at = data.index(b'"index":3')
    data[at + 2] ^= 0x01
    path = tmp_path / "damaged.mcap"
    path.write_bytes(bytes(data))
    code, out, err = cli(capsys, ["replay", str(path), "--headless"])
    assert code == 1 and "Traceback" not in err
    assert "step  3: WASH" in out and "step  4: (lost: the file is damaged here)" in out and "step  5:" in out
    assert "damaged at byte" in err and "lost step 4;" in err


def _edited(session_file: Path, tmp_path: Path, edit) -> Path:
    """A copy of the session with its /meta hand-edited."""
    from sessions.recorder import Recorder

    s = read_session(str(session_file))
    meta = copy.deepcopy(s.meta)
    edit(meta)
    out = tmp_path / "edited.mcap"
    rec = Recorder(str(out), meta, force=True)
    for step in s.steps:
        rec.write_step(step)
    rec.close(s.summary)
    return out


META_EDITS = [
    ("seed negative", lambda m: m.update(seed=-1), "/meta.seed"),
    ("seed huge", lambda m: m.update(seed=10 ** 30), "/meta.seed"),
    ("steps zero", lambda m: m.update(steps=0), "/meta.steps"),
    ("env unknown", lambda m: m.update(env="mars"), "/meta.env"),
    ("planner unknown", lambda m: m["planner"].update(name="oracle"), "/meta.planner.name"),
    ("param foreign", lambda m: m["planner"]["params"].update(horizon=3), "/meta.planner.params.horizon"),
    ("param huge", lambda m: m["planner"].update(name="pomdp", params={"width": 10 ** 9}), "/meta.planner.params.width"),
    ("world broken", lambda m: m.update(initial_world={"objects": "x"}), "cannot be re-run"),
    ("world not an object", lambda m: m.update(initial_world=[1]), "/meta.initial_world"),
    ("env params here", lambda m: m.update(env_params={"rewards": 5}), "/meta.env_params"),
    ("params file broken", lambda m: m.update(params_file=5), "/meta.params_file"),
    ("perception file broken", lambda m: m.update(perception_file=5), "/meta.perception_file"),
    ("perception file in a simulated session", lambda m: m.update(
        perception_file={"path": "p.json", "sha256": "0" * 64, "params": {"dirty_pixels": 100}}),
     "/meta.perception_file: only a Drake session"),
    ("param not recorded", lambda m: m["planner"].update(name="pomdp", params={"particles": 5, "seed": 3}),
     "/meta.planner.params.seed"),
]


@pytest.mark.parametrize("label, edit, words", META_EDITS, ids=[r[0] for r in META_EDITS])
def test_verify_of_a_hand_edited_meta_names_the_field(label, edit, words, session_file, tmp_path, capsys):
    path = _edited(session_file, tmp_path, edit)
    code, out, err = cli(capsys, ["replay", str(path), "--verify"])
    assert_one_line_error(code, err, str(path), words)
    assert "--seed" not in err


@pytest.fixture(scope="module")
def drake_session(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("drake-session") / "s.mcap"
    assert main(["run", "isolated-cup", "--planner", "heuristic", "--steps", "1", "--record", str(path)]) == 0
    return path


def _scenario_yaml(meta: dict, **change) -> str:
    import yaml

    data = yaml.safe_load(meta["scenario_data"]["yaml"])
    data.update(change)
    return yaml.safe_dump(data)


DRAKE_META_EDITS = [
    ("rewards a number", lambda m: m.update(env_params={"rewards": 5}), "/meta.env_params.rewards"),
    ("aim noise out of range", lambda m: m.update(env_params={"aim_noise_mm": 1e9}), "/meta.env_params.aim_noise_mm"),
    ("no objects", lambda m: m["scenario_data"].update(yaml=_scenario_yaml(m, objects=[])),
     "/meta.scenario_data.yaml: objects: empty"),
    ("a python tag", lambda m: m["scenario_data"].update(
        yaml='name: !!python/object/apply:os.system ["touch /tmp/dishbot-pwned"]\n'),
     "/meta.scenario_data.yaml: line 1: not valid YAML (could not determine a constructor"),
    ("resolved not text", lambda m: m["scenario_data"].update(resolved_yaml=3), "/meta.scenario_data.resolved_yaml"),
    ("data not an object", lambda m: m.update(scenario_data=[]), "/meta.scenario_data"),
    ("perception value out of range", lambda m: m.update(
        perception_file={"path": "p.json", "sha256": "0" * 64, "params": {"dirty_pixels": 0}}),
     "/meta.perception_file.params.dirty_pixels: invalid value 0 (must be >= 1)"),
    ("perception seed", lambda m: m.update(
        perception_file={"path": "p.json", "sha256": "0" * 64, "params": {"seed": 4}}),
     "/meta.perception_file.params.seed: not set by a perception file"),
]


@pytest.mark.slow
@pytest.mark.parametrize("label, edit, words", DRAKE_META_EDITS, ids=[r[0] for r in DRAKE_META_EDITS])
def test_verify_of_a_hand_edited_drake_meta_names_the_field(label, edit, words, drake_session, tmp_path, capsys):
    path = _edited(drake_session, tmp_path, edit)
    code, out, err = cli(capsys, ["replay", str(path), "--verify"])
    assert_one_line_error(code, err, str(path), words)
    assert not Path("/tmp/dishbot-pwned").exists()


@pytest.mark.slow
def test_verify_says_when_the_recorded_scenario_text_differs_from_the_one_re_run(drake_session, tmp_path, capsys):
    """The re-run is of `resolved_yaml` (the world recorded with its defaults); a `yaml` text
    that describes another scenario is said, though the re-run matches."""
    def move(m):
        objects = [{**o, "x": 0.5} for o in __import__("yaml").safe_load(m["scenario_data"]["yaml"])["objects"]]
        m["scenario_data"]["yaml"] = _scenario_yaml(m, objects=objects)

    path = _edited(drake_session, tmp_path, move)
    code, out, err = cli(capsys, ["replay", str(path), "--verify"])
    assert code == 0 and "verify: OK, 1 steps" in out, out + err
    (line,) = [l for l in err.splitlines() if "differ" in l]
    assert ("the recorded scenario text (/meta.scenario_data.yaml) and the scenario the re-run uses "
            "(/meta.scenario_data.resolved_yaml) differ first in objects[0].x (0.5 against 0.52)") in line, line


# ---- Meshcat ports (H15b) -------------------------------------------------------------------------

@pytest.mark.parametrize("port", ["-1", "70000", "in-use"])
def test_meshcat_port_problems_are_one_line(port, tmp_path):
    import socket

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        value = str(busy.getsockname()[1]) if port == "in-use" else port
        proc = subprocess.run([sys.executable, "-m", "console.cli", "act", "isolated-cup", "FINISH",
                               "--meshcat", "--port", value], cwd=ROOT, capture_output=True,
                              text=True, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "--port" in lines[0], proc.stderr


# ---- signals, a closed stdout, a full stdout ----------------------------------------------------------

def _run_cmd(record: Path) -> list[str]:
    return [sys.executable, "-m", "console.cli", "run", "eight-cups", "--auto", "--env", "simulated",
            "--record", str(record)]


def _signals_as_in_a_terminal() -> None:
    """In the child: SIGINT/SIGTERM/SIGHUP at their defaults, as in a user's terminal (a test
    run started in the background inherits SIGINT ignored, and so would the run)."""
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        signal.signal(getattr(signal, name), signal.SIG_DFL)


@pytest.mark.parametrize("signame, status", [("SIGINT", 130), ("SIGTERM", 143), ("SIGHUP", 129)])
def test_a_signal_mid_episode_keeps_the_finished_steps(signame, status, tmp_path):
    record = tmp_path / "s.mcap"
    proc = subprocess.Popen(_run_cmd(record), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_signals_as_in_a_terminal)
    first = proc.stdout.readline()
    assert first.startswith("step  1"), first + proc.stderr.read()
    proc.send_signal(getattr(signal, signame))
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    assert "Traceback" not in err
    words = {"SIGINT": "interrupted (Ctrl-C)", "SIGTERM": "terminated (SIGTERM)", "SIGHUP": "hung up (SIGHUP)"}
    assert words[signame] in err and "the session file" in err, err
    assert "(interrupted)" in out  # the summary is printed
    session = read_session(str(record))
    assert session.complete and session.summary["ended"] == "interrupted"
    assert len(session.steps) >= 1 and not partial_path(record).exists()


def _as_under_nohup() -> None:
    _signals_as_in_a_terminal()
    signal.signal(signal.SIGHUP, signal.SIG_IGN)


def test_a_run_under_nohup_ignores_sighup(tmp_path):
    """A signal the user's shell chose to ignore (nohup: SIGHUP) stays ignored: the run goes
    on to its end, even when the signal arrives while a step is being recorded."""
    record = tmp_path / "s.mcap"
    proc = subprocess.Popen(_run_cmd(record), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_as_under_nohup)
    first = proc.stdout.readline()
    assert first.startswith("step  1"), first + proc.stderr.read()
    for _ in range(3):
        proc.send_signal(signal.SIGHUP)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    session = read_session(str(record))
    assert session.complete and session.summary["ended"] == "done"


def test_a_closed_stdout_is_a_failure_and_the_session_is_kept(tmp_path):
    """`dishbot run ... | head -1`: the run stops, says so on stderr, exits 1, closes the file."""
    record = tmp_path / "s.mcap"
    proc = subprocess.Popen(_run_cmd(record), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.readline()
    proc.stdout.close()  # what `head -1` does after its line
    err = proc.stderr.read()
    proc.wait(timeout=120)
    assert proc.returncode == 1, err
    assert err.strip().splitlines() == [l for l in err.strip().splitlines() if "stdout" in l] and err.strip()
    assert "Broken pipe" in err and "Traceback" not in err
    session = read_session(str(record))
    assert session.complete and session.summary["ended"] == "interrupted"


def test_stdout_on_a_full_disk_is_a_failure():
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "console.cli", "plan", "single-cup", "--json"],
                              cwd=ROOT, stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [
        "dishbot plan: error: stdout: cannot write (No space left on device); the output is cut short"]


def test_handlers_are_restored_after_main(capsys):
    before = signal.getsignal(signal.SIGTERM)
    cli(capsys, ["plan", "single-cup"])
    assert signal.getsignal(signal.SIGTERM) is before
    assert os.environ.get("PYTEST_CURRENT_TEST")


@pytest.mark.slow
def test_a_camera_that_sees_nothing_finishes_in_the_drake_world(tmp_path, capsys):
    """The tracker's world model is empty: the planner's answer is FINISH, not a crash."""
    scenario = tmp_path / "blind.yaml"
    scenario.write_text("name: blind\nobjects:\n  - {name: cup1, x: 0.5, y: 0.0}\n"
                        "camera:\n  position: [0.95, 0.0, 0.5]\n  target: [0.95, 0.0, 1.5]\n")
    record = tmp_path / "blind.mcap"
    code, out, err = cli(capsys, ["run", str(scenario), "--auto", "--steps", "3", "--json",
                                  "--record", str(record)])
    assert code == 0, err
    data = json.loads(out)
    assert [s["action"] for s in data["steps"]] == ["FINISH"]
    assert len(read_session(str(record)).steps) == 1


def test_the_console_exits_1_when_it_stopped_on_an_error(monkeypatch, tmp_path, capsys):
    """A crash inside the console app (Textual shows its traceback) is not exit 0."""
    import console.app as app_module

    def crashed_run(self, *args, **kwargs):
        self._return_code = 1  # what Textual sets when an exception ends the app
    monkeypatch.setattr(app_module, "check_terminal", lambda *a, **k: None)
    monkeypatch.setattr(app_module.OperatorApp, "run", crashed_run)
    record = tmp_path / "s.mcap"
    code, out, err = cli(capsys, ["console", "eight-cups", "--env", "simulated", "--planner",
                                  "heuristic", "--record", str(record)])
    assert code == 1 and "internal error" in err and "keeps the finished steps" in err
    assert read_session(str(record)).summary is not None  # the session file was closed


def test_the_console_exits_1_when_recording_failed_mid_episode(monkeypatch, tmp_path, capsys):
    """A full disk while the console ran: it said so in its log; at exit one line on stderr
    says where the finished steps are, exit 1, and no 'session recorded' claim."""
    import console.app as app_module
    from tests.test_sessions_safefile import _fail_writes_after

    def run_two_steps(self, *args, **kwargs):
        self.episode.step()
        _fail_writes_after(monkeypatch, 0)
        try:
            self.episode.step()
        except DishbotError:
            pass
        monkeypatch.setattr(os, "write", REAL_WRITE)  # the disk has room again for the close
    monkeypatch.setattr(app_module, "check_terminal", lambda *a, **k: None)
    monkeypatch.setattr(app_module.OperatorApp, "run", run_two_steps)
    record = tmp_path / "s.mcap"
    code, out, err = cli(capsys, ["console", "eight-cups", "--env", "simulated", "--planner",
                                  "heuristic", "--record", str(record)])
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1, err
    assert "No space left on device" in lines[0] and "the 1 finished step is in" in lines[0]
    assert "session recorded" not in out
    assert len(read_session(str(partial_path(record))).steps) == 1



def test_an_output_that_cannot_be_created_is_the_users_input_but_a_full_disk_is_not(tmp_path, monkeypatch):
    """write_atomic: a path that cannot take a file at all (no permission, read-only, a folder
    such as /proc) is exit 2; a write that began and could not finish (a full disk, an I/O
    error) is exit 1, and neither leaves a file behind."""
    import errno
    import os as _os

    from planning.errors import UsageError
    from planning.safeio import OutputError, write_atomic

    with pytest.raises(UsageError) as refused:
        write_atomic("/proc/x.json", b"{}", what="the world model")
    assert refused.value.exit_code == 2 and str(refused.value).startswith("cannot write the world model /proc/x.json")
    real_write = _os.write

    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(_os, "write", full)
    with pytest.raises(OutputError) as failed:
        write_atomic(tmp_path / "x.json", b"{}", what="the world model")
    monkeypatch.setattr(_os, "write", real_write)
    assert failed.value.exit_code == 1 and "No space left on device" in str(failed.value)
    assert list(tmp_path.iterdir()) == []


def test_the_time_estimate_is_the_order_of_what_simulate_takes():
    """planning/budget.py's estimate for `dishbot simulate eight-cups --planner pomdp` (100
    runs of 10 steps) is minutes, not the 23 min it said for a run that took 3; long settings
    are still warned about."""
    from planning import budget

    assert "roughly 3 min" in budget.check(8, 3, 3, 200, what="100 runs", runs=100, steps=10)
    assert budget.check(8, 3, 3, 200, what="10 runs", runs=10, steps=10) is None   # about 17 s
    assert "roughly 30 min" in budget.check(8, 3, 3, 200, what="1000 runs", runs=1000, steps=10)
