"""End-to-end in the Drake world: the paper's three robot demonstrations, and a Drake session
that replays and verifies. Slow (each runs physics, rendering and perception)."""

from __future__ import annotations

import pytest

from planning.actions import Action
from sessions.reader import read_session
from sessions.setup import open_episode
from sessions.verify import verify_session

pytestmark = pytest.mark.slow


@pytest.fixture
def run(drake_world):
    """An episode run to its end in the scenario's shared world (reset to the run's seed)."""
    return lambda scenario, planner, **kw: _run(drake_world(scenario), scenario, planner, **kw)


def _run(world, scenario: str, planner: str, *, steps: int = 10, params=None, record=None, seed: int = 0):
    episode = open_episode(env="drake", source=scenario, planner=planner, params=params or {},
                           seed=seed, steps=steps, record=record, world=world)
    ids = dict(episode.env.track_truth())  # tracked id -> true object, at the start
    with episode:
        episode.run_auto()
    truth_of = lambda action: ids.get(action.target)  # noqa: E731
    return episode, truth_of


def truth(final: dict, key: str) -> list[str]:
    """The simulator's names of a final-summary list, which holds the robot's ids (issue 25)."""
    assert set(final[key]) <= set(final["names"]), final
    return [final["names"][i] for i in final[key]]


def test_heuristic_washes_both_unoccluded_dirty_cups(run):
    episode, truth_of = run("two-dirty-unoccluded", "heuristic")
    final = episode.final_summary()
    assert sorted(truth(final, "in_dishwasher")) == ["cup1", "cup2"], [r.summary_line() for r in episode.records]
    assert final["dirty_on_table"] == []
    washes = [r for r in episode.records if r.action.kind == "WASH"]
    assert len(washes) == 2 and all(r.grasp for r in washes)
    assert episode.records[-1].action == Action("FINISH")
    assert episode.total_reward == pytest.approx(10.0)


def test_pomdp_lifts_the_front_cup_and_washes_the_dirty_one_heuristic_finishes(run):
    episode, truth_of = run("dirty-behind-clean", "pomdp", params={"horizon": 3})
    lines = [r.summary_line() for r in episode.records]
    first = episode.records[0]
    assert first.action.kind == "LIFT" and truth_of(first.action) == "front", lines
    assert first.grasp and first.observation.symbols[0] == "D", lines  # the back cup seen dirty
    assert first.lifted_png is not None and first.lifted_png.startswith(b"\x89PNG")
    washed = [truth_of(r.action) for r in episode.records if r.action.kind == "WASH" and r.grasp]
    assert "back" in washed, lines
    final = episode.final_summary()
    assert "back" in truth(final, "in_dishwasher") and "front" not in truth(final, "in_dishwasher"), lines

    heuristic, _ = run("dirty-behind-clean", "heuristic")
    assert [r.action for r in heuristic.records] == [Action("FINISH")]
    assert truth(heuristic.final_summary(), "dirty_on_table") == ["back"]


def test_history_heuristic_turns_to_the_other_cup_after_a_failed_grasp(run, monkeypatch):
    # seen, the straws make their cup known infeasible before any attempt (grasping.straws_name):
    # the heuristic washes cup1 and FINISHes
    seen, truth_of = run("straws", "heuristic-history", steps=4)
    assert [(r.action.kind, truth_of(r.action)) for r in seen.records] == [("WASH", "cup1"), ("FINISH", None)]
    # unseen (perception misses a cup's straws now and then; here its straw finder is off), the
    # palm lands on them: a failed grasp to turn from
    from scene.perception import shape

    monkeypatch.setattr(shape, "_add_straws", lambda out, frame, z0: None)
    history, truth_of = run("straws", "heuristic-history", steps=4)
    lines = [r.summary_line() for r in history.records]
    first, second = history.records[0], history.records[1]
    assert first.action.kind == "WASH" and truth_of(first.action) == "straws", lines
    assert first.grasp is False, lines
    assert second.action.kind == "WASH" and truth_of(second.action) == "cup1", lines

    # the plain heuristic tried the same cup again (9 times in 10 steps, issue 24) until the
    # hand's sensing of the blocked descent made it known infeasible: now it turns too
    plain, truth_of = run("straws", "heuristic", steps=4)
    lines = [r.summary_line() for r in plain.records]
    first, second = plain.records[0], plain.records[1]
    assert truth_of(first.action) == "straws" and first.grasp is False, lines
    straws = next(o for o in first.world_after["objects"] if o["id"] == first.action.target)
    assert straws["infeasible"].startswith("blocked by what the hand felt"), straws
    assert straws["grasps"]["failure"] == 0                      # shown, not counted
    assert truth_of(second.action) == "cup1", lines


def test_drake_session_replays_and_verifies(tmp_path, run):
    path = tmp_path / "drake.mcap"
    episode, _ = run("dirty-behind-clean", "heuristic-history", steps=3, record=str(path))
    session = read_session(str(path))
    assert session.warnings == [] and session.complete
    assert session.initial_frame_png is not None and session.initial_frame_png.startswith(b"\x89PNG")
    assert all(r.frame_png is not None for r in session.steps)
    assert session.meta["scenario_data"]["yaml"]
    result = verify_session(session)
    assert result.ok, str(result.difference)
