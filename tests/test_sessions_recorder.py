"""Session files: MCAP round trip, Foxglove image schema, killed runs, damaged and foreign files."""

from __future__ import annotations

import base64
import json
import signal
import struct
import subprocess
import sys
import threading
import zlib
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from planning.actions import Action, Observation
from planning.world import load_world
from planning.errors import DishbotError
from sessions.errors import SessionError
from sessions.reader import read_session
from sessions.recorder import Recorder, _sigint_deferred
from sessions.safefile import partial_path
from sessions.records import StepRecord
from sessions.setup import open_episode

ROOT = Path(__file__).resolve().parents[1]
META = {"env": "simulated", "world": "worked-example", "seed": 0, "steps": 10,
        "planner": {"name": "heuristic", "params": {}}}


def tiny_png(width: int = 3, height: int = 2, rgb=(255, 0, 0)) -> bytes:
    """A valid RGB PNG built by hand (so the test needs no image library)."""
    raw = b"".join(b"\x00" + bytes(rgb) * width for _ in range(height))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw))
            + chunk(b"IEND", b""))


def make_record(i: int, world: dict, png: bytes | None = None) -> StepRecord:
    return StepRecord(
        index=i, action=Action("LIFT", "front"), chooser="planner",
        decision={"action": "LIFT:front", "value": 1.25, "plan_s": 0.01, "info": {}, "graph": None},
        observation=Observation(True, ("D", "-")), grasp=True, reward=-0.5, fault=None,
        world_before=world, world_after=world, timing={"plan_s": 0.01, "act_s": 0.02},
        frame_png=png, info={"note": f"step {i}"}, total_reward=-0.5 * (i + 1), done=False)


def write_session(path: Path, n_steps: int, *, close: bool = True) -> list[int]:
    """Write n_steps synthetic steps; return the file size after each step. Unclosed, the
    recording stays in `partial_path(path)` (as a killed run leaves it)."""
    world = load_world("worked-example").to_json()
    rec = Recorder(str(path), META)
    rec.write_initial_frame(tiny_png(rgb=(9, 9, 9)))
    sizes = []
    for i in range(n_steps):
        record = make_record(i, world, tiny_png(rgb=(i, 100, 200)))
        if i == 1:
            record.lifted_png = tiny_png(rgb=(1, 2, 3))
        rec.write_step(record)
        sizes.append(partial_path(path).stat().st_size)
    if close:
        rec.close({"steps": n_steps, "total_reward": -0.5 * n_steps, "done": False,
                   "ended": "closed", "final": None})
    return sizes


def test_round_trip_of_an_episode(tmp_path):
    path = tmp_path / "run.mcap"
    episode = open_episode(env="simulated", source="eight-cups", planner="heuristic-history",
                           params={}, seed=4, steps=10, record=str(path))
    with episode:
        episode.run_auto()
    session = read_session(str(path))
    assert session.warnings == []
    assert session.complete
    assert session.meta["planner"] == {"name": "heuristic-history", "params": {}}
    assert session.meta["versions"]["mcap"]
    assert [r.to_json() for r in session.steps] == [r.to_json() for r in episode.records]
    assert session.summary["total_reward"] == pytest.approx(episode.total_reward)
    assert session.summary["ended"] == "done"
    assert session.summary["final"] == episode.final_summary()


def test_camera_frames_follow_foxglove_schema(tmp_path):
    path = tmp_path / "frames.mcap"
    write_session(path, 3)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        assert {"foxglove.CompressedImage", "dishbot.Step", "dishbot.SessionMeta"} <= set(schemas)
        for s in schemas.values():
            assert s.encoding == "jsonschema"
            json.loads(s.data)  # the schema is JSON
        images = []
        for schema, channel, message in reader.iter_messages(topics=["/camera"]):
            assert channel.message_encoding == "json"
            assert schema.name == "foxglove.CompressedImage"
            images.append(json.loads(message.data))
    assert len(images) == 4  # the initial frame and one after each step
    for i, img in enumerate(images):
        assert set(img) == {"timestamp", "frame_id", "data", "format"}
        assert img["format"] == "png"
        expected = tiny_png(rgb=(9, 9, 9)) if i == 0 else tiny_png(rgb=(i - 1, 100, 200))
        assert base64.b64decode(img["data"]) == expected
    session = read_session(str(path))
    assert session.initial_frame_png == tiny_png(rgb=(9, 9, 9))
    assert [r.frame_png for r in session.steps] == [tiny_png(rgb=(i, 100, 200)) for i in range(3)]
    assert [r.lifted_png for r in session.steps] == [None, tiny_png(rgb=(1, 2, 3)), None]


def test_cut_file_replays_its_complete_prefix(tmp_path):
    path = tmp_path / "full.mcap"
    sizes = write_session(path, 4)
    data = path.read_bytes()
    # cut exactly after step 2, in the middle of step 3's records, and one byte short of the end
    # (one byte short of step 3's end cuts only its message index: its chunk is whole)
    for cut, expected in [(sizes[1], 2), ((sizes[1] + sizes[2]) // 2, 2), (sizes[2] - 1, 3),
                          (sizes[3], 4), (len(data) - 1, 4)]:
        cut_path = tmp_path / f"cut{cut}.mcap"
        cut_path.write_bytes(data[:cut])
        session = read_session(str(cut_path))
        assert len(session.steps) == expected, cut
        assert not session.complete
        assert session.summary is None or cut == len(data) - 1
        assert any("did not end cleanly" in w or "interrupted" in w for w in session.warnings), session.warnings
        assert [r.index for r in session.steps] == list(range(expected))


def test_killed_writer_leaves_a_replayable_file(tmp_path):
    """A process that dies without closing (os._exit) leaves every finished step readable."""
    path = tmp_path / "killed.mcap"
    code = (
        "import os, sys\n"
        "sys.path.insert(0, %r)\n"
        "from tests.test_sessions_recorder import write_session\n"
        "from pathlib import Path\n"
        "write_session(Path(%r), 3, close=False)\n"
        "os._exit(9)\n" % (str(ROOT), str(path))
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True)
    assert proc.returncode == 9, proc.stderr.decode()
    assert not path.exists()  # the final name appears only at a clean close
    session = read_session(str(partial_path(path)))
    assert len(session.steps) == 3
    assert session.summary is None
    assert session.warnings


@pytest.fixture
def sigint_raises():
    """SIGINT as in a terminal (KeyboardInterrupt), whatever the test run inherited: a
    pytest started in the background by a shell without job control (`./test.sh &`,
    nohup) inherits SIGINT ignored, and Python then keeps it ignored."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)


def _sigint_now() -> None:
    """Send SIGINT to the main thread itself (not the process: with other threads alive the
    kernel may hand a process-wide signal to one of them, and the main thread would see it
    late). Python runs the handler before `pthread_kill` returns."""
    signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)


def test_sigint_during_a_write_is_held_back(tmp_path, sigint_raises):
    path = tmp_path / "sigint.mcap"
    world = load_world("worked-example").to_json()
    rec = Recorder(str(path), META)
    written = []
    with pytest.raises(KeyboardInterrupt):
        with _sigint_deferred():
            _sigint_now()
            rec.write_step(make_record(0, world))  # still written in full
            written.append(True)
    assert written == [True]  # the interrupt came after the block, not at the signal
    rec.close()
    assert len(read_session(str(path)).steps) == 1


def test_sigint_outside_the_held_block_interrupts_at_once(sigint_raises):
    """The counter-check: without the deferral the same signal stops the code at once."""
    reached = []
    with pytest.raises(KeyboardInterrupt):
        _sigint_now()
        reached.append(True)
    assert reached == []


def test_an_ignored_sigint_stays_ignored_after_the_held_block():
    """nohup / a background job: SIGINT ignored before the block is not raised after it."""
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with _sigint_deferred():
            _sigint_now()
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)


def test_a_damaged_byte_loses_only_the_step_it_is_in(tmp_path):
    """A flipped byte in a step's chunk costs that step, not the steps and the summary after
    it; a flipped byte in MCAP's indexes loses nothing."""
    path = tmp_path / "good.mcap"
    sizes = write_session(path, 3)
    data = path.read_bytes()
    png_text = base64.b64encode(tiny_png(rgb=(2, 100, 200))).decode()
    other = base64.b64encode(tiny_png(rgb=(1, 100, 200))).decode()
    unique = next(i for i, (a, b) in enumerate(zip(png_text, other)) if a != b)  # step 3's image
    targets = [(data.index(b'"note":"step 1"') + 9, [0, 2], [1], "step 2", True),
               (data.index(png_text[unique - 8: unique + 8].encode()), [0, 1], [2], "step 3", True),
               (data.index(b'"ended":"closed"') + 10, [0, 1, 2], [], "the summary", False)]
    for offset, kept, lost_steps, lost, has_summary in targets:
        bad = bytearray(data)
        bad[offset] ^= 0x01
        bad_path = tmp_path / f"bad{offset}.mcap"
        bad_path.write_bytes(bytes(bad))
        session = read_session(str(bad_path))
        assert session.damage and not session.complete, offset
        assert session.warnings[0] == session.damage
        assert "CRC does not match" in session.damage
        assert [r.index for r in session.steps] == kept, session.damage
        assert session.lost_steps == lost_steps
        assert session.damage.endswith(f"lost {lost}; replaying the {len(kept)} intact steps"), session.damage
        assert (session.summary is not None) == has_summary
        # what survives is what was written
        assert [r.info for r in session.steps] == [{"note": f"step {i}"} for i in kept]
    for offset, where in ((sizes[-1] - 5, "message indexes"), (len(data) - 40, "summary section")):
        bad = bytearray(data)
        bad[offset] ^= 0x5A
        (tmp_path / "index.mcap").write_bytes(bytes(bad))
        session = read_session(str(tmp_path / "index.mcap"))
        assert len(session.steps) == 3 and session.damage is None, session.damage
        assert any(where in w for w in session.warnings), session.warnings


@pytest.mark.parametrize("close", [True, False], ids=["finished", "cut"])
def test_a_broken_record_header_is_skipped_to_the_next_intact_chunk(tmp_path, close):
    """A damaged chunk length (the framing itself) loses that chunk only: the walk finds the
    next chunk whose CRC matches and reads on, in a finished file and in a killed run's."""
    from sessions.mcap_walk import walk

    path = tmp_path / "s.mcap"
    write_session(path, 3, close=close)
    source = path if close else partial_path(path)
    data = bytearray(source.read_bytes())
    step2 = next(it.offset for it in walk(bytes(data)).items
                 if getattr(it.record, "data", b"").find(b'"note":"step 1"') >= 0)
    for byte, value in ((8, 0x7F), (0, 0x80)):     # the length's top byte; the opcode
        bad = bytearray(data)
        bad[step2 + byte] ^= value
        (tmp_path / "bad.mcap").write_bytes(bytes(bad))
        session = read_session(str(tmp_path / "bad.mcap"))
        assert [r.index for r in session.steps] == [0, 2], session.damage
        assert session.lost_steps == [1] and "lost step 2" in session.damage, session.damage
        assert (session.summary is not None) == close
    # a length that is wrong but leads nowhere, while the chunk's own fields (CRC-checked)
    # lead to the next record: read by the fields, nothing lost
    bad = bytearray(data)
    bad[step2 + 1] ^= 0xEE
    (tmp_path / "bad.mcap").write_bytes(bytes(bad))
    session = read_session(str(tmp_path / "bad.mcap"))
    assert [r.index for r in session.steps] == [0, 1, 2] and session.damage is None
    assert any(w.startswith(f"a damaged record length (") and f"at byte {step2}" in w
               for w in session.warnings), session.warnings


def test_damaged_message_in_a_cut_file_loses_only_its_step(tmp_path):
    """No data CRC in a cut file: the step's own chunk CRC finds the broken byte; the steps
    before and after it survive."""
    path = tmp_path / "cut.mcap"
    sizes = write_session(path, 3, close=False)
    data = bytearray(partial_path(path).read_bytes())
    at = data.find(b'"chooser":"planner"', sizes[0])
    data[at + len(b'"chooser"')] = ord(";")  # the colon after the key
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    session = read_session(str(damaged))
    assert [r.index for r in session.steps] == [0, 2]
    assert "CRC does not match" in session.damage
    assert "lost step 2;" in session.damage, session.damage
    assert "ends without MCAP's footer" in session.warnings[1]


def test_foreign_files_are_refused(tmp_path):
    text = tmp_path / "notes.mcap"
    text.write_text("this is not a session\n")
    with pytest.raises(SessionError, match="not an MCAP file"):
        read_session(str(text))
    with pytest.raises(SessionError, match="no such file"):
        read_session(str(tmp_path / "missing.mcap"))

    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("x.Pose", "jsonschema", b"{}")
        ch = w.register_channel("/pose", "json", sid)
        w.add_message(ch, 1, b'{"x": 1}', 1)
        w.finish()
    with pytest.raises(SessionError, match="not a dishbot session"):
        read_session(str(other))

    wrong = tmp_path / "wrong.mcap"
    with open(wrong, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("dishbot.SessionMeta", "jsonschema", b"{}")
        ch = w.register_channel("/meta", "json", sid)
        w.add_message(ch, 1, json.dumps({"format": "something-else"}).encode(), 1)
        w.finish()
    with pytest.raises(SessionError, match="format"):
        read_session(str(wrong))


def test_schema_violations_name_the_field(tmp_path):
    path = tmp_path / "schema.mcap"
    world = load_world("worked-example").to_json()
    rec = Recorder(str(path), META)
    rec.write_step(make_record(0, world))
    record = make_record(1, world)
    record.chooser = "somebody"  # not a chooser the schema allows
    rec.write_step(record)
    rec.close()
    session = read_session(str(path))
    assert len(session.steps) == 1
    assert "/step (sequence 1)" in session.damage and "chooser" in session.damage


def test_unwritable_path_is_a_clear_error(tmp_path):
    with pytest.raises(DishbotError, match="no-such-dir does not exist"):
        Recorder(str(tmp_path / "no-such-dir" / "s.mcap"), META)


def test_the_step_line_says_where_a_lift_put_its_object_down_when_not_where_it_was_picked():
    """A LIFT whose put-down met a neighbour above the table and came down beside it is no
    fault, but the operator's one-line step log says so (the hand's own record of its tries)."""
    world = load_world("worked-example").to_json()
    note = "put down 3 cm beside where it was picked: it met something 7 cm above the table there"
    r = StepRecord(index=0, action=Action("LIFT", "front"), chooser="planner", decision={}, grasp=True,
                   observation=Observation(True, ("D", "-")), reward=-0.5, fault=None, world_before=world,
                   world_after=world, timing={}, frame_png=None, total_reward=-0.5, done=False,
                   info={"hand": {"put_down": {"tries": [{}, {}], "note": note}}})
    assert r.summary_line().endswith(f"  note: {note}")
    r.info["hand"]["put_down"].pop("note")
    assert "note:" not in r.summary_line()
