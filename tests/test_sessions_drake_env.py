"""DrakeEnvironment's bookkeeping without running Drake: ground-truth rewards, faults, the
observation padding, scenario sources."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from planning.actions import Action, Observation
from planning.world import Rewards, load_world
from sessions.drake_env import DrakeEnvironment, load_scenario_source


@dataclass
class Truth:
    name: str
    dirty: bool
    location: str
    pose: np.ndarray = None


@dataclass
class Outcome:
    ok: bool
    reason: str


def bare_env() -> DrakeEnvironment:
    env = DrakeEnvironment.__new__(DrakeEnvironment)  # no Drake world: only the bookkeeping
    env.rewards = Rewards()
    return env


def test_rewards_come_from_the_ground_truth():
    env = bare_env()
    before = {"a": Truth("a", True, "table"), "b": Truth("b", False, "table"),
              "c": Truth("c", True, "table")}
    washed_dirty = [Truth("a", True, "dishwasher"), Truth("b", False, "table"), Truth("c", True, "table")]
    assert env._reward(Action("WASH", "obj1"), before, washed_dirty) == (5.0, ["a"])
    washed_clean = [Truth("a", True, "table"), Truth("b", False, "dishwasher"), Truth("c", True, "table")]
    assert env._reward(Action("WASH", "obj2"), before, washed_clean) == (-10.0, ["b"])
    nothing = list(before.values())
    assert env._reward(Action("WASH", "obj1"), before, nothing) == (-0.5, [])
    assert env._reward(Action("LIFT", "obj1"), before, washed_dirty) == (-0.5, [])
    assert env._reward(Action("FINISH"), before, nothing) == (0.0, [])
    # two objects went in with one WASH (one knocked in): both count
    both = [Truth("a", True, "dishwasher"), Truth("b", False, "dishwasher"), Truth("c", True, "table")]
    assert env._reward(Action("WASH", "obj1"), before, both)[0] == -5.0
    # dirty objects not in the dishwasher - on the table or the floor - cost -5 each at the end
    end = [Truth("a", True, "dishwasher"), Truth("b", False, "table"), Truth("c", True, "floor")]
    assert env._terminal(end) == -5.0
    assert env._terminal(nothing) == -10.0


def test_faults_are_aborts_and_surprises_not_failed_grasps():
    f = DrakeEnvironment._fault
    assert f(Outcome(True, "in the dishwasher"), [{"event": "washed", "id": "obj1"}]) is None
    assert f(Outcome(False, "grasp failed: nothing held after raising"), []) is None
    assert f(Outcome(False, "no IK solution for the hand at [0.5, 0.1, 0.2]"), []) == \
        "no IK solution for the hand at [0.5, 0.1, 0.2]"
    text = f(Outcome(True, "lifted and put back"),
             [{"event": "moved", "id": "obj2", "distance_m": 0.061}, {"event": "vanished", "id": "obj3"},
              {"event": "hidden", "id": "obj4"}])
    assert text == "obj2 moved 6 cm; obj3 vanished"


def test_observations_are_padded_to_k_symbols():
    env = bare_env()
    env._world = load_world("worked-example")
    assert env._padded(Observation(True, ())) == Observation(True, ("-", "-"))
    assert env._padded(Observation(False, ("D",))) == Observation(False, ("D", "-"))
    assert env._padded(Observation(True, ("D", "C"))) == Observation(True, ("D", "C"))
    assert env._padded(None) is None


def test_scenario_sources(tmp_path):
    from scene.scenario import ScenarioError

    scenario, name, data = load_scenario_source("dirty-behind-clean")
    assert name == "dirty-behind-clean" and "objects" in data["yaml"]
    again, name2, _ = load_scenario_source(data)
    assert again == scenario and name2 == "dirty-behind-clean"
    with pytest.raises(ScenarioError):
        load_scenario_source({"name": "x"})
    with pytest.raises(ScenarioError):
        load_scenario_source(str(tmp_path / "missing.yaml"))
