"""Pilot tests of the operator console on the simulated environment (real planner, real env)."""

from __future__ import annotations

import asyncio
import threading

from console.app import OperatorApp
from planning.actions import Action
from sessions.reader import read_session
from sessions.setup import open_episode

from tests.helpers import run_async

SIZE = (120, 40)


def make_app(tmp_path, world="eight-cups", planner="heuristic", seed=0, steps=10, wrap=None):
    record = str(tmp_path / "session.mcap")
    episode = open_episode(env="simulated", source=world, planner=planner, params={},
                           seed=seed, steps=steps, record=record)
    if wrap is not None:
        episode.planner = wrap(episode.planner)
    return OperatorApp(episode, planner=planner, params={}, record_path=record), record


async def settle(app, pilot):
    await app.workers.wait_for_complete()
    await pilot.pause()
    await app.workers.wait_for_complete()
    await pilot.pause()


def cell(app, row: str, column: str) -> str:
    return str(app.query_one("#belief").get_cell(row, column))


@run_async
async def test_approve_advances_a_step_and_the_belief_table_changes(tmp_path):
    app, record = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        planned = app.decision.action
        assert planned.kind == "WASH"  # eight-cups: a cup seen dirty in plain view
        before = cell(app, planned.target, "location")
        await pilot.press("a")
        await settle(app, pilot)
        assert len(app.records) == 1
        assert app.records[0].action == planned
        assert app.records[0].chooser == "operator-approve"
        after = cell(app, planned.target, "location")
        assert (before, after) == ("table", "dishwasher")
        assert (planned.target, "location") in app.query_one("#belief").changed
        assert "step 1/10 operator  reward +5.00" in app.query_one("#status").plain
        assert app.decision is not None  # the next step is already planned
    assert read_session(record).steps[0].chooser == "operator-approve"


@run_async
async def test_override_records_the_operators_action(tmp_path):
    app, record = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        await pilot.press("o")
        await settle(app, pilot)
        options = app.screen.query_one("#override-list")
        labels = [str(options.get_option_at_index(i).id) for i in range(options.option_count)]
        target = labels.index("LIFT:cup2")
        offset = target - options.highlighted
        for _ in range(abs(offset)):
            await pilot.press("down" if offset > 0 else "up")
        await pilot.press("enter")
        await settle(app, pilot)
        assert [str(r.action) for r in app.records] == ["LIFT:cup2"]
        assert app.records[0].chooser == "operator-override"
        assert app.records[0].decision["action"] != "LIFT:cup2"  # what was overridden is kept
        await pilot.press("q")
        await pilot.press("y")
        await pilot.pause()
    session = read_session(record)
    assert [(str(s.action), s.chooser) for s in session.steps] == [("LIFT:cup2", "operator-override")]


@run_async
async def test_auto_runs_to_the_end(tmp_path):
    app, record = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        await pilot.press("space")
        for _ in range(40):
            await settle(app, pilot)
            if app.done:
                break
        assert app.done
        assert {r.chooser for r in app.records} == {"planner"}
        assert app.records[-1].action == Action("FINISH") or len(app.records) == 10
        assert "episode finished" in app.query_one("#log").lines_text[-1]
        # the summary on screen, the same text as printed after quitting
        from console.widgets.dialogs import SummaryScreen

        await pilot.pause()
        assert isinstance(app.screen, SummaryScreen)
        assert app.screen.text == app.summary_text()
        assert f"total reward {app.records[-1].total_reward:+.2f}" in app.screen.text
        await pilot.press("escape")
        await pilot.pause()
        await pilot.press("a")  # nothing left to do: refused, visibly
        await pilot.pause()
        assert "the episode is over" in app.query_one("#log").lines_text[-1]


@run_async
async def test_quitting_closes_the_session_file(tmp_path):
    app, record = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        await pilot.press("a")
        await settle(app, pilot)
        await pilot.press("q")
        await pilot.pause()
        await pilot.press("n")  # stay
        await pilot.pause()
        assert app.is_running and not app.closed
        await pilot.press("q")
        await pilot.pause()
        await pilot.press("y")
        await pilot.pause()
    assert app.closed and app.episode.recorder.closed
    session = read_session(record)
    assert session.complete and session.summary is not None
    assert len(session.steps) == 1 and session.summary["ended"] == "closed"


class GatedPlanner:
    """Wraps a real planner; `choose` waits for the test to open the gate (a slow planner)."""

    def __init__(self, inner):
        self.inner = inner
        self.name = inner.name
        self.gate = threading.Event()

    def reset(self, world, seed):
        self.inner.reset(world, seed)

    def choose(self):
        assert self.gate.wait(120), "test never opened the gate"  # long: a loaded machine is slow
        return self.inner.choose()

    def update(self, action, observation, world):
        self.inner.update(action, observation, world)


@run_async
async def test_keys_while_planning_are_queued_or_refused_visibly(tmp_path):
    app, record = make_app(tmp_path, wrap=GatedPlanner)
    planner = app.episode.planner
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert app.busy == "planning"
        await pilot.press("a")
        await pilot.press("r")
        await pilot.pause()
        log = app.query_one("#log").lines_text
        assert any("approve queued" in line for line in log)
        assert any("replan refused" in line for line in log)
        planner.gate.set()
        await settle(app, pilot)
        assert len(app.records) == 1 and app.records[0].chooser == "operator-approve"


@run_async
async def test_quit_while_busy_waits_for_the_step_and_closes(tmp_path):
    app, record = make_app(tmp_path, wrap=GatedPlanner)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("q")
        await pilot.pause()
        await pilot.press("y")
        await pilot.pause()
        assert app.quit_pending and not app.closed  # the worker still holds the episode
        app.episode.planner.gate.set()
        for _ in range(200):  # the app exits by itself once the worker has finished
            if app.closed:
                break
            await asyncio.sleep(0.01)
    assert app.closed
    assert read_session(record).summary is not None


@run_async
async def test_too_small_terminal_says_so(tmp_path):
    app, _ = make_app(tmp_path)
    async with app.run_test(size=(70, 20)) as pilot:
        await settle(app, pilot)
        message = app.query_one("#too-small")
        assert message.display and "terminal too small: 70x20" in str(message.render())
        assert not app.query_one("#top").display or not app.query_one("#top").region.height


@run_async
async def test_the_policy_graph_is_browsable(tmp_path):
    app, _ = make_app(tmp_path, world="worked-example", planner="pomdp")
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        graph = app.decision.graph.to_json()
        tree = app.query_one("#plan-tree")
        root = tree.root.children[0]
        assert str(app.decision.action) in str(root.label) and root.data == graph["root"]
        root_node = next(n for n in graph["nodes"] if n["id"] == graph["root"])
        assert f"P={root_node['visit_prob']:.2f}" in str(root.label)
        edges = [c for c in root.children if c.data is not None]
        assert [str(c.label).split(" ")[0] for c in edges] == [e["observation"] for e in root_node["edges"]]
        # a node of the last layer is filled on demand: its belief (and its edges, none here)
        deep = next(c for e in edges for c in e.children if c.data is not None)
        assert not deep.children and deep.allow_expand
        deep.expand()
        await pilot.pause()
        target = next(n for n in graph["nodes"] if n["id"] == deep.data)
        assert target["layer"] == graph["horizon"] - 1
        (belief,) = deep.children
        lines = [str(c.label) for c in belief.children]
        assert lines[0] == "P(dirty) " + " ".join(f"{k}={v:.2f}" for k, v in target["p_dirty"].items())
        assert "value" in str(app.query_one("#plan-head").render())


@run_async
async def test_finish_asks_and_records_finish(tmp_path):
    app, record = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        await pilot.press("f")
        await pilot.press("n")  # cancelled: nothing happens
        await settle(app, pilot)
        assert app.records == []
        await pilot.press("f")
        await pilot.press("y")
        await settle(app, pilot)
        assert [(str(r.action), r.chooser) for r in app.records] == [("FINISH", "operator-override")]
        assert app.done


class FailingPlanner(GatedPlanner):
    """A planner whose choose() raises a user-facing error (as for a bad parameter)."""

    def choose(self):
        from planning.errors import UsageError

        raise UsageError("the planner cannot plan this (test)")


@run_async
async def test_a_planner_error_is_a_message_not_a_crash(tmp_path):
    app, _ = make_app(tmp_path, wrap=FailingPlanner)
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        assert app.is_running and app.busy is None and app.decision is None
        log = app.query_one("#log").lines_text
        assert "planning failed: the planner cannot plan this (test)" in log[-1]
        await pilot.press("a")
        await pilot.pause()
        assert "no plan to approve" in app.query_one("#log").lines_text[-1]


@run_async
async def test_keys_while_the_robot_moves_are_refused_visibly(tmp_path):
    app, _ = make_app(tmp_path)
    env = app.episode.env
    gate = threading.Event()
    execute = env.execute

    def slow_execute(action):  # the robot takes its time
        assert gate.wait(120), "test never opened the gate"
        return execute(action)

    env.execute = slow_execute
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        await pilot.press("a")
        await pilot.pause()
        assert app.busy.startswith("acting")
        await pilot.press("a")  # a double tap must not approve the next, unseen plan
        await pilot.press("o")
        await pilot.pause()
        log = app.query_one("#log").lines_text
        assert any("approve refused: the robot is moving" in line for line in log)
        assert any("override refused: the robot is moving" in line for line in log)
        gate.set()
        await settle(app, pilot)
        assert len(app.records) == 1 and app.queued is None and app.decision is not None


@run_async
async def test_every_panel_has_room_at_80x24(tmp_path):
    app, _ = make_app(tmp_path, world="worked-example")
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(app, pilot)
        assert not app.query_one("#too-small").display
        for panel in ("#camera", "#status", "#plan", "#belief", "#log", "#reward"):
            region = app.query_one(panel).region
            assert region.height >= 3 and region.width >= 20, (panel, region)
            assert region.right <= 80 and region.bottom <= 23, (panel, region)  # footer below
        # both objects' rows are visible in the belief table
        table = app.query_one("#belief")
        assert table.row_count == 2 and table.region.height >= table.row_count + 3
