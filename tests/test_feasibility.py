"""Feasibility is knowledge (docs/world-model.md): an object whose LIFT/WASH is known infeasible
(`ObjectModel.infeasible`) has no legal LIFT/WASH in any planner, still counts as on the table
and occludes, and an environment asked to act on it does not."""

from dataclasses import replace

import numpy as np
import pytest

from planning.actions import Action, Observation
from planning.errors import WorldModelError
from planning.exact import solve
from planning.model import legal_actions, observe
from planning.planner import make_planner
from planning.pomdp import CupsPOMDP
from planning.simulation import SimulatedEnvironment
from planning.world import WorldModel
from tests.helpers import cup, world

REASON = "out of reach: no IK solution for any grasp (tilt 0-30 deg) of the target at [0.8, 0.3, 0.07]"


def two_dirty(infeasible_b: str | None = REASON) -> WorldModel:
    """b is the sure dirty, unoccluded cup every planner would wash first - unless it cannot."""
    a = cup("a", occ={"c": 60}, per=200, mem=[{"occluders": ["c"], "observed": "dirty"}])
    b = cup("b", y=0.2, mem=[{"occluders": [], "observed": "dirty"}])
    if infeasible_b:
        b["infeasible"] = infeasible_b
    c = cup("c", x=0.6, mem=[{"occluders": [], "observed": "clean"}])
    return world(a, b, c)


def test_json_round_trip_and_validation():
    w = two_dirty()
    assert w.object("b").infeasible == REASON and w.object("a").infeasible is None
    assert not w.object("b").actionable and w.object("b").on_table
    d = w.to_json()
    assert d["objects"][1]["infeasible"] == REASON
    assert "infeasible" not in d["objects"][0]                 # optional: written only when set
    assert WorldModel.from_json(d).object("b").infeasible == REASON
    bad = two_dirty().to_json()
    bad["objects"][1]["infeasible"] = 3
    with pytest.raises(WorldModelError, match=r"objects\[b\]\.infeasible"):
        WorldModel.from_json(bad, source="w.json")


def test_not_a_legal_action_anywhere():
    w = two_dirty()
    legal = legal_actions(w)
    assert Action("WASH", "b") not in legal and Action("LIFT", "b") not in legal
    assert Action("WASH", "a") in legal and Action("FINISH") in legal
    m = CupsPOMDP(w)
    mask = m.legal_mask(np.ones(3, dtype=bool))
    assert sorted(map(str, (m.action(i) for i in np.nonzero(mask)[0]))) == sorted(map(str, legal))
    # the object still occludes and is observed: its memory and occluder relations are intact
    assert m.feasible.tolist() == [True, False, True]


@pytest.mark.parametrize("name", ["heuristic", "heuristic-history", "pomdp", "pomcp"])
def test_planners_never_choose_it(name):
    feasible, blocked = two_dirty(None), two_dirty()
    # one step ahead WASH:b is the strictly best action (exact: -0.70 against WASH:a's -5.19; at
    # T = 2 the two WASHes tie, both cups get washed in either order)
    p = make_planner(name, horizon=1)
    p.reset(feasible, 0)
    assert p.choose().action == Action("WASH", "b")              # the obvious choice when it can
    for seed in range(3):
        p = make_planner(name, horizon=2)
        p.reset(blocked, seed)
        act = p.choose().action
        assert act.target != "b", (name, seed, act)
        assert act in legal_actions(blocked)


def test_exact_solver_respects_it():
    m = CupsPOMDP(two_dirty())
    assert any(m.action(a).target == "b" for a in solve(two_dirty(None), 2).q)
    sol = solve(two_dirty(), 2)
    assert m.action(sol.action).target != "b"
    assert all(m.action(a).target != "b" for a in sol.q)


@pytest.mark.parametrize("name", ["pomdp", "pomcp", "heuristic"])
def test_rechecked_every_step_a_freed_object_becomes_legal(name):
    """Washing a neighbour can free a blocked cup: the planner takes the new world's flag."""
    blocked = two_dirty("blocked by c: every reachable grasp ... comes closer than 5 mm to c (2 mm)")
    p = make_planner(name, horizon=2)
    p.reset(blocked, 0)
    act = p.choose().action
    assert act.target != "b"
    after = observe(blocked, act, Observation(True, ("C", "-")) if act.kind != "FINISH" else None)
    freed = after.with_objects([replace(o, infeasible=None) for o in after.objects])
    p.update(act, Observation(True, ("C", "-")) if act.kind != "FINISH" else None, freed)
    assert p.choose().action == Action("WASH", "b")


def test_simulated_environment_refuses_without_reward_or_counts():
    w = two_dirty()
    env = SimulatedEnvironment(w, seed=0)
    r = env.execute(Action("WASH", "b"))
    assert r.info["infeasible"] == REASON and r.observation is None and r.grasp is None and r.reward == 0.0
    after = env.world_model()
    assert after.step == 1 and after.object("b").on_table
    assert (after.object("b").grasp_success, after.object("b").grasp_failure) == (0, 0)
    assert env.execute(Action("WASH", "a")).observation is not None      # the others still work


def test_the_episode_refuses_it_naming_the_reason():
    from planning.planner import make_planner as mk
    from sessions.episode import Episode
    from sessions.errors import EpisodeError

    w = two_dirty()
    episode = Episode(SimulatedEnvironment(w, seed=0), mk("heuristic"), seed=0, steps=3)
    assert Action("WASH", "b") not in episode.legal_actions()
    with pytest.raises(EpisodeError, match="known infeasible"):
        episode.step(Action("WASH", "b"), chooser="operator")
    assert episode.step(Action("WASH", "a"), chooser="operator").action == Action("WASH", "a")
