"""Pilot tests of the operator's decisions: the override list opens on the proposal and says
what each action is worth, FINISH is confirmed however it is chosen, `r` says it replanned
and with which seed (simulated environment, real planners)."""

from __future__ import annotations

from console.app import OperatorApp
from console.widgets.dialogs import Confirm
from console.widgets.override import OverrideDialog
from sessions.reader import read_session
from sessions.setup import open_episode

from tests.helpers import run_async

SIZE = (120, 40)


def make_app(tmp_path, world="worked-example", planner="pomdp", seed=0):
    record = str(tmp_path / "session.mcap")
    episode = open_episode(env="simulated", source=world, planner=planner, params={},
                           seed=seed, steps=10, record=record)
    return OperatorApp(episode, planner=planner, params={}, record_path=record), record


async def settle(app, pilot):
    for _ in range(2):
        await app.workers.wait_for_complete()
        await pilot.pause()


async def open_override(app, pilot) -> OverrideDialog:
    await pilot.press("o")
    await settle(app, pilot)
    assert isinstance(app.screen, OverrideDialog)
    return app.screen


def plain(renderable) -> str:
    from rich.console import Console

    console = Console(width=100, record=True, file=open("/dev/null", "w"))
    console.print(renderable)
    return console.export_text().strip()


def option_ids(dialog) -> list[str]:
    options = dialog.query_one("#override-list")
    return [str(options.get_option_at_index(i).id) for i in range(options.option_count)]


async def move_to(pilot, dialog, action: str) -> None:
    options = dialog.query_one("#override-list")
    offset = option_ids(dialog).index(action) - options.highlighted
    for _ in range(abs(offset)):
        await pilot.press("down" if offset > 0 else "up")


@run_async
async def test_the_override_list_opens_on_the_proposal_with_values_and_beliefs(tmp_path):
    app, _ = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        proposed = str(app.decision.action)
        assert proposed == "LIFT:front"  # the worked example: look behind the front cup
        dialog = await open_override(app, pilot)
        options = dialog.query_one("#override-list")
        assert option_ids(dialog)[options.highlighted] == proposed
        assert option_ids(dialog) == [str(a) for a in app.episode.legal_actions()]
        by_action = {c.action: c for c in dialog.choices}
        assert by_action[proposed].proposed and sum(c.proposed for c in dialog.choices) == 1
        # every legal action has the planner's estimate, and its object's belief
        assert all(c.value is not None for c in dialog.choices)
        back = by_action["LIFT:back"]
        rows = {r.id: r for r in app._snapshot()[0].rows}
        assert (back.p_dirty, back.p_grasp, back.ratio) == (rows["back"].p_dirty, rows["back"].p_grasp,
                                                           rows["back"].ratio)
        assert back.ratio > 0.5 and by_action["FINISH"].p_dirty is None
        # what the operator reads: the numbers are on the highlighted line
        line = plain(options.get_option_at_index(options.highlighted).prompt)
        assert line.split()[:2] == [proposed, f"{by_action[proposed].value:+.2f}"] and line.endswith("<-")
        # enter on the proposal approves it (not an override)
        await pilot.press("enter")
        await settle(app, pilot)
        assert [(str(r.action), r.chooser) for r in app.records] == [(proposed, "operator-approve")]


@run_async
async def test_finish_from_the_override_list_asks_first(tmp_path):
    app, record = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        dialog = await open_override(app, pilot)
        await move_to(pilot, dialog, "FINISH")
        await pilot.press("enter")
        await pilot.pause()
        assert isinstance(app.screen, Confirm) and "FINISH" in app.screen.question
        await pilot.press("n")  # cancelled: nothing happened
        await settle(app, pilot)
        assert app.records == [] and not app.done
        dialog = await open_override(app, pilot)
        await move_to(pilot, dialog, "FINISH")
        await pilot.press("enter")
        await pilot.pause()
        await pilot.press("y")
        await settle(app, pilot)
        assert [(str(r.action), r.chooser) for r in app.records] == [("FINISH", "operator-override")]
        assert app.done
    assert read_session(record).steps[0].decision["action"] == "LIFT:front"  # what was overridden


@run_async
async def test_replan_says_so_with_its_seed_and_is_recorded(tmp_path):
    app, record = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        await pilot.press("r")
        await settle(app, pilot)
        seeds = list(app.episode.replan_seeds)
        assert len(seeds) == 1
        line = app.query_one("#log").lines_text[-1]
        assert line.startswith(f"replanned with planner seed {seeds[0]}: {app.decision.action}")
        assert "before:" in line
        await pilot.press("r")
        await settle(app, pilot)
        assert len(app.episode.replan_seeds) == 2 and app.episode.replan_seeds[1] != seeds[0]
        await pilot.press("a")
        await settle(app, pilot)
        await pilot.press("q")
        await pilot.press("y")
        await pilot.pause()
    from sessions.verify import verify_session

    session = read_session(record)
    assert len(session.steps[0].decision["replans"]) == 2
    assert verify_session(session).ok  # the replans are re-run with their seeds


@run_async
async def test_the_command_palette_offers_the_consoles_actions(tmp_path):
    app, _ = make_app(tmp_path, world="eight-cups", planner="heuristic")
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        titles = [c.title for c in app.get_system_commands(app.screen)]
        for title in ("Approve the plan", "Override", "Replan", "Finish the episode", "Save the camera frame"):
            assert title in titles
        await pilot.press("ctrl+p")
        await pilot.pause()
        for key in "approve the":
            await pilot.press("space" if key == " " else key)
        await pilot.pause(0.3)
        await pilot.press("enter")
        await settle(app, pilot)
        assert [r.chooser for r in app.records] == ["operator-approve"]


@run_async
async def test_approving_a_proposed_finish_asks_first(tmp_path):
    app, _ = make_app(tmp_path, planner="heuristic")  # the heuristic finishes the worked example
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        assert str(app.decision.action) == "FINISH"
        await pilot.press("a")
        await pilot.pause()
        assert isinstance(app.screen, Confirm)
        await pilot.press("n")
        await settle(app, pilot)
        assert app.records == []
        await pilot.press("a")
        await pilot.pause()
        await pilot.press("y")
        await settle(app, pilot)
        assert [(str(r.action), r.chooser) for r in app.records] == [("FINISH", "operator-approve")]


@run_async
async def test_a_full_disk_mid_episode_shows_the_step_and_says_recording_stopped(tmp_path, monkeypatch):
    """The step is shown (the robot did it), the log says the recording stopped and where the
    steps are, and the console goes on (unrecorded) instead of crashing."""
    from tests.test_sessions_safefile import _fail_writes_after

    app, record = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(app, pilot)
        _fail_writes_after(monkeypatch, 0)
        await pilot.press("a")
        await settle(app, pilot)
        assert len(app.records) == 1 and len(app.episode.records) == 1
        text = "\n".join(app.query_one("#log").lines_text)
        assert "recording failed: " in text and "No space left on device" in text, text
        assert "session.mcap.partial" in text
        await pilot.press("a")  # goes on, unrecorded
        await settle(app, pilot)
        if len(app.records) == 1 and isinstance(app.screen, Confirm):  # the plan was FINISH: confirm it
            await pilot.press("y")
            await settle(app, pilot)
        assert len(app.records) == 2
        assert app.episode.record_error is not None
