"""The session file as a robot log (sessions/robot_log.py): Foxglove's schemas read back with
the `mcap` reader and an independent protobuf decoder, the /belief channel, simulated log
times, the crash-safe prefix, and `replay --info`."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

from console.cli import main
from planning import model
from planning.world import WorldModel, load_world
from scene.pose_log import BodyGeometry, MotionSample, Part
from sessions.reader import read_session
from sessions.recorder import Recorder
from sessions.safefile import partial_path
from tests.test_sessions_recorder import META, make_record, tiny_png

ROOT = Path(__file__).resolve().parents[1]
RATE = 20.0


class FakeLog:
    """A PoseLog (scene/pose_log.py) without Drake: a cup sliding along x while time runs."""

    frames = ["table/table", "front/cup", "arm/link_1"]
    joint_names = ["j1", "finger_1"]
    camera_pose = np.eye(4)

    def __init__(self) -> None:
        self.time = 0.25
        self._pending = [self._sample(t) for t in np.arange(6) / RATE]

    @staticmethod
    def _sample(t: float) -> MotionSample:
        poses = np.array([[0.45, 0, 0, 1, 0, 0, 0],
                          [0.5 + 0.1 * t, 0, 0, math.cos(t / 2), 0, 0, math.sin(t / 2)],
                          [0, 0, 0.15, 1, 0, 0, 0]], float)
        return MotionSample(float(t), poses, np.array([t, 0.3]), np.array([1.0, 0.0]))

    def move(self, seconds: float) -> None:
        """Simulate `seconds` more, sampled at RATE."""
        n = int(round(seconds * RATE))
        start = self.time
        self._pending += [self._sample(start + (k + 1) / RATE) for k in range(n)]
        self.time = start + n / RATE

    def take(self):
        out, self._pending = self._pending, []
        return out

    def geometry(self):
        tri = np.array([[[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]], float)
        return [BodyGeometry("table/table", "table", "table", True,
                             [Part("box", (1.4, 1.6, 0.02), np.eye(4), (0.8, 0.7, 0.6, 1))]),
                BodyGeometry("front/cup", "front", "cup", False,
                             [Part("mesh", (1, 1, 1), np.eye(4), (1, 1, 1, 1), triangles=tri),
                              Part("cylinder", (0.07, 0.07, 0.001), np.eye(4), (0.7, 0.7, 0.7, 1))]),
                BodyGeometry("arm/link_1", "arm", "link_1", False,
                             [Part("sphere", (0.1, 0.1, 0.1), np.eye(4), (0.2, 0.2, 0.2, 1))])]


def record(path: Path, n_steps: int, *, close: bool = True) -> tuple[FakeLog, list[int], list[float]]:
    """A session with the fake robot log: each step moves 1.5 s. Returns the log, the
    partial file's size and the simulated time after each step."""
    log = FakeLog()
    world = load_world("worked-example").to_json()
    rec = Recorder(str(path), META, robot_log=log)
    rec.write_initial_frame(tiny_png())
    sizes, times = [], []
    for i in range(n_steps):
        log.move(1.5)
        rec.write_step(make_record(i, world, tiny_png(rgb=(i, 1, 2))))
        sizes.append(partial_path(path).stat().st_size)
        times.append(log.time)
    if close:
        rec.close({"steps": n_steps, "total_reward": 0.0, "done": True, "ended": "done", "final": None})
    return log, sizes, times


def decoded(path: Path):
    """The robot-log messages, decoded by mcap-protobuf-support from the schemas in the file
    (as Foxglove would); read as a stream, so a cut file gives what comes before the cut."""
    out = []
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        try:
            for s, c, m, d in reader.iter_decoded_messages(topics=["/tf", "/joint_states", "/scene"],
                                                            log_time_order=False):
                out.append((s, c, m, d))
        except (EndOfFile, McapError, struct.error):
            pass
    return out


def stream_messages(path: Path):
    """(channel, message) of every message an MCAP stream reader gets before the file ends."""
    channels, out = {}, []
    try:
        for r in StreamReader(open(path, "rb")).records:
            if isinstance(r, Channel):
                channels[r.id] = r
            elif isinstance(r, Message):
                out.append((channels[r.channel_id], r))
    except (EndOfFile, McapError, struct.error):
        pass
    return out


def test_robot_log_channels_are_foxglove_protobuf_on_simulated_time(tmp_path):
    path = tmp_path / "run.mcap"
    log, _, times = record(path, 3)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    by_topic = {c.topic: (c, summary.schemas[c.schema_id]) for c in summary.channels.values()}
    for topic, name in (("/tf", "foxglove.FrameTransforms"), ("/joint_states", "foxglove.JointStates"),
                        ("/scene", "foxglove.SceneUpdate")):
        channel, schema = by_topic[topic]
        assert (schema.name, schema.encoding, channel.message_encoding) == (name, "protobuf", "protobuf")
    assert by_topic["/belief"][1].name == "dishbot.Belief" and by_topic["/belief"][0].message_encoding == "json"

    msgs = decoded(path)
    tf = [(m.log_time, d) for s, c, m, d in msgs if c.topic == "/tf"]
    n = 6 + 3 * 30                               # the settle samples, then 30 per step
    assert len(tf) == n
    # Log time = the sample's simulated time = the header stamps; every body in every message.
    for log_time, d in tf:
        assert {t.child_frame_id for t in d.transforms} == set(FakeLog.frames) | {"camera"}
        assert all(t.timestamp.seconds * 10**9 + t.timestamp.nanos == log_time for t in d.transforms)
    sim = np.array([lt for lt, _ in tf]) / 1e9
    assert np.all(np.diff(sim) > 0) and np.max(np.diff(sim)) <= 0.1 + 1e-9 and sim[-1] == pytest.approx(times[-1])
    t_last, d_last = tf[-1]
    cup = next(t for t in d_last.transforms if t.child_frame_id == "front/cup")
    t = t_last / 1e9
    assert cup.translation.x == pytest.approx(0.5 + 0.1 * t, abs=1e-5)
    assert (cup.rotation.w, cup.rotation.z) == pytest.approx((math.cos(t / 2), math.sin(t / 2)), abs=1e-6)
    joints = [d for s, c, m, d in msgs if c.topic == "/joint_states"]
    assert len(joints) == n and [j.name for j in joints[-1].joints] == FakeLog.joint_names
    assert joints[-1].joints[0].position == pytest.approx(t, abs=1e-6)
    (scene,) = [d for s, c, m, d in msgs if c.topic == "/scene"]
    entities = {e.id: e for e in scene.entities}
    assert set(entities) == set(FakeLog.frames)
    assert all(e.frame_locked and e.frame_id == e.id for e in entities.values())
    assert len(entities["table/table"].cubes) == 1 and len(entities["arm/link_1"].spheres) == 1
    cyl = entities["front/cup"].cylinders[0]
    assert (cyl.bottom_scale, cyl.top_scale) == (1.0, 1.0)          # a cylinder, not a cone
    assert len(entities["front/cup"].triangles[0].points) == 3

    # Camera images and steps on the same clock.
    with open(path, "rb") as f:
        other = {c.topic: [] for c in summary.channels.values()}
        for s, c, m in make_reader(f).iter_messages(log_time_order=False):
            other[c.topic].append(m.log_time / 1e9)
    assert other["/camera"] == pytest.approx([0.25] + times)
    assert other["/step"] == pytest.approx(times)
    assert read_session(str(path)).warnings == []


def test_belief_channel_holds_the_console_numbers_per_step(tmp_path):
    path = tmp_path / "run.mcap"
    _, _, times = record(path, 2)
    world_json = load_world("worked-example").to_json()
    world = WorldModel.from_json(world_json, source="test")
    with open(path, "rb") as f:
        beliefs = [(m.sequence, m.log_time, json.loads(m.data))
                   for s, c, m in make_reader(f).iter_messages(topics=["/belief"], log_time_order=False)]
    assert [b[0] for b in beliefs] == [0, 1, 2] and [b[2]["step"] for b in beliefs] == [0, 1, 2]
    assert [b[1] / 1e9 for b in beliefs] == pytest.approx([0.25] + times)
    p_dirty = model.dirty_probability(world)
    for _, _, msg in beliefs:
        assert [o["id"] for o in msg["objects"]] == [o.id for o in world.objects]
        for i, o in enumerate(msg["objects"]):
            assert o["p_dirty"] == pytest.approx(p_dirty[i], abs=1e-6)
            assert o["p_grasp"] == pytest.approx(model.grasp_probability(world, o["id"]), abs=1e-6)
            assert o["occlusion"] == pytest.approx(model.ratio_of(world, o["id"]), abs=1e-6)
            assert o["location"] == "table" and set(o["occluded_by"]) == set(world.present_occluders(o["id"]))
    back = next(o for o in beliefs[0][2]["objects"] if o["id"] == "back")
    assert back["occluded_by"] == ["front"] and back["occlusion"] > 0.3


def test_a_cut_robot_log_keeps_every_finished_step(tmp_path):
    """Killed mid-step: the partial file replays the finished steps, and an MCAP stream reader
    gets their poses, up to the cut (the crash-safe prefix holds for the robot log too)."""
    path = tmp_path / "run.mcap"
    _, sizes, times = record(path, 3, close=False)
    data = partial_path(path).read_bytes()
    for steps, cut in ((1, sizes[0]), (1, (sizes[0] + sizes[1]) // 2), (2, sizes[1] + 7), (3, sizes[2])):
        cut_path = tmp_path / f"cut{cut}.mcap"
        cut_path.write_bytes(data[:cut])
        session = read_session(str(cut_path))
        assert len(session.steps) == steps and not session.complete
        tf_times = [m.log_time for c, m in stream_messages(cut_path) if c.topic == "/tf"]
        assert max(tf_times) / 1e9 >= times[steps - 1] - 1e-9


def test_a_damaged_robot_log_chunk_costs_its_samples_not_the_steps(tmp_path, monkeypatch):
    """The robot log goes in small chunks of its own (sessions.recorder.ROBOT_CHUNK_BYTES), the
    step's records in one after them: a damaged byte in the robot log loses a stretch of
    samples, every step replays, and `damage` says which samples and when."""
    from mcap.records import Chunk

    from sessions import recorder
    from sessions.mcap_walk import walk

    monkeypatch.setattr(recorder, "ROBOT_CHUNK_BYTES", 4000)
    path = tmp_path / "run.mcap"
    record(path, 3)
    data = path.read_bytes()
    w = walk(data)
    topics = {cid: c.topic for cid, c in w.channels.items()}
    chunks: dict[int, set] = {}
    for it in w.messages():
        chunks.setdefault(it.offset, set()).add(topics[it.record.channel_id])
    kinds = list(chunks.values())
    assert kinds[0] == {"/meta"} and kinds[1] == {"/scene"}
    assert sum(k == {"/belief", "/camera", "/step"} for k in kinds) == 3            # a chunk per step
    robot = [o for o, k in chunks.items() if k == {"/tf", "/joint_states"}]
    assert len(robot) >= 6                                                     # several per step
    for o in robot:
        end = next(it.end for it in w.items if it.offset == o)
        assert end - o < 4000 + 3000                                         # at most a sample over
    target = robot[len(robot) // 2]
    bad = bytearray(data)
    bad[target + 200] ^= 0x10
    (tmp_path / "bad.mcap").write_bytes(bytes(bad))
    session = read_session(str(tmp_path / "bad.mcap"))
    assert [r.index for r in session.steps] == [0, 1, 2] and session.summary is not None
    lost = [it.record.sequence for it in w.messages() if it.offset == target and topics[it.record.channel_id] == "/tf"]
    times = [it.record.log_time / 1e9 for it in w.messages() if topics[it.record.channel_id] == "/tf"]
    before, after = times[lost[0] - 1], times[lost[-1] + 1]
    assert session.damage == (f"damaged at byte {target} (a chunk whose CRC does not match its bytes): lost "
                              f"{len(lost)} robot-log samples between {before:.2f} and {after:.2f} s; "
                              "replaying the 3 intact steps"), session.damage
    assert not session.complete


@pytest.fixture(scope="module")
def drake_run(tmp_path_factory):
    """A real two-step episode in the Drake world, recorded (both cups washed)."""
    path = tmp_path_factory.mktemp("robotlog") / "run.mcap"
    assert main(["run", "two-dirty-unoccluded", "--auto", "--planner", "heuristic", "--steps", "2",
                 "--record", str(path), "--json"]) == 0
    return path


@pytest.mark.slow
def test_drake_session_is_a_scrubbable_robot_log(drake_run, capsys):
    capsys.readouterr()
    msgs = decoded(drake_run)
    tf = [(m.log_time / 1e9, d) for s, c, m, d in msgs if c.topic == "/tf"]
    frames = {t.child_frame_id for t in tf[-1][1].transforms}
    for body in ("table/table", "dishwasher/dishwasher", "cup1/cup", "cup2/cup", "j2n6s300/link_6",
                 "j2n6s300/finger_1_tip", "camera"):
        assert body in frames
    times = np.array([t for t, _ in tf])
    assert times[0] == 0.0 and np.max(np.diff(times)) <= 0.1 + 1e-6      # >= 10 Hz throughout
    session = read_session(str(drake_run))
    assert times[-1] == pytest.approx(session.steps[-1].info["outcome"]["sim_s"] + session.steps[0].info["outcome"]["sim_s"] + 0.25, abs=1e-6)
    # The washed cup's transform ends in the dishwasher (about (-0.04, -0.62)).
    cup = next(t for t in tf[-1][1].transforms if t.child_frame_id == "cup1/cup")
    assert abs(cup.translation.x + 0.04) < 0.12 and abs(cup.translation.y + 0.62) < 0.12
    (scene,) = [d for s, c, m, d in msgs if c.topic == "/scene"]
    ids = {e.id for e in scene.entities}
    assert {"table/table", "dishwasher/dishwasher", "cup1/cup", "j2n6s300/link_3"} <= ids
    assert frames - {"camera"} == ids                                   # an entity per logged body
    assert session.warnings == [] and session.meta["clock"] == "simulated"

    assert main(["replay", str(drake_run), "--info"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"Duration: +\d+\.\d+ s \(simulated time\)", out)
    assert re.search(r"Topic: /tf +\| Type: foxglove.FrameTransforms +\| Count: +\d+ \| "
                     r"Serialization Format: protobuf \| Rate: 20.0 Hz", out)
    assert main(["replay", str(drake_run), "--info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    counts = {t["topic"]: t["count"] for t in info["topics"]}
    assert counts["/step"] == 2 and counts["/belief"] == 3 and counts["/tf"] == len(tf)
    assert info["steps"] == 2 and info["complete"] and info["clock"] == "simulated"


@pytest.mark.slow
def test_drake_session_still_verifies(drake_run, capsys):
    assert main(["replay", str(drake_run), "--verify"]) == 0
    assert "verify: OK" in capsys.readouterr().out


@pytest.mark.slow
def test_a_killed_drake_run_leaves_its_robot_log_up_to_the_last_step(tmp_path):
    path = tmp_path / "killed.mcap"
    cmd = [sys.executable, "-m", "console", "run", "two-dirty-unoccluded", "--auto", "--planner", "heuristic",
           "--steps", "3", "--record", str(path)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        for line in proc.stdout:
            if line.startswith("step  1:"):
                proc.send_signal(signal.SIGKILL)   # in the middle of step 2 (the second WASH)
                break
        proc.wait(60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    partial = partial_path(path)
    assert not path.exists() and partial.exists()
    session = read_session(str(partial))
    assert len(session.steps) == 1 and not session.complete
    msgs = decoded(partial)
    tf = [m.log_time / 1e9 for s, c, m, d in msgs if c.topic == "/tf"]
    assert tf and max(tf) == pytest.approx(0.25 + session.steps[0].info["outcome"]["sim_s"], abs=1e-6)


def test_replay_info_describes_a_simulated_session_and_refuses_a_foreign_file(tmp_path, capsys):
    path = tmp_path / "sim.mcap"
    assert main(["run", "eight-cups", "--auto", "--env", "simulated", "--planner", "heuristic",
                 "--record", str(path)]) == 0
    steps = len(read_session(str(path)).steps)
    capsys.readouterr()
    assert main(["replay", str(path), "--info"]) == 0
    out = capsys.readouterr().out
    assert f"Duration:          {steps:.3f} s (1 s per step: no simulation clock)" in out
    assert re.search(rf"Topic: /step +\| Type: dishbot.Step +\| Count: +{steps} \| Serialization Format: json", out)
    assert "/tf" not in out                       # no robot log without the Drake world
    assert main(["replay", str(path), "--info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["clock"] == "step" and info["steps"] == steps and info["complete"]
    assert {t["topic"]: t["count"] for t in info["topics"]}["/belief"] == steps + 1
    foreign = tmp_path / "notes.mcap"
    foreign.write_text("not a session")
    assert main(["replay", str(foreign), "--info"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dishbot replay: error: ") and "not an MCAP file" in err and err.count("\n") == 1
    assert main(["replay", str(path), "--info", "--verify"]) == 2
