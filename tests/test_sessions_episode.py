"""The episode loop on the simulated dynamics: steps, rewards, choosers, determinism, Ctrl-C."""

from __future__ import annotations

import pytest

from planning.actions import Action
from planning.planner import make_planner
from planning.simulation import run_episode
from planning.world import load_world
from sessions.episode import Episode
from sessions.errors import EpisodeError
from sessions.reader import read_session
from sessions.setup import build_simulated, child_seeds, open_episode


def test_episode_matches_the_planning_cores_runner():
    """Same world, seeds and planner: the Episode and planning.simulation.run_episode agree."""
    for seed in range(5):
        env, _ = build_simulated("eight-cups", seed=seed, steps=10)
        episode = Episode(env, make_planner("heuristic-history"), seed=seed, steps=10)
        episode.run_auto()
        env_seed, planner_seed = child_seeds(seed)
        ref = run_episode(load_world("eight-cups"), make_planner("heuristic-history"),
                          env_seed, planner_seed, steps=10)
        assert episode.total_reward == pytest.approx(ref.total_reward)
        assert [str(r.action) for r in episode.records] == [s["action"] for s in ref.steps]
        assert episode.final_summary() == ref.final
        assert sum(r.reward for r in episode.records) == pytest.approx(episode.total_reward)
        assert episode.done and len(episode.records) <= 10


def test_world_before_and_after_chain_and_step_counts():
    episode = open_episode(env="simulated", source="eight-cups", planner="heuristic",
                           params={}, seed=1, steps=4)
    episode.run_auto()
    recs = episode.records
    assert 1 <= len(recs) <= 4
    for a, b in zip(recs, recs[1:]):
        assert a.world_after == b.world_before
    assert [r.world_after["step"] for r in recs] == list(range(1, len(recs) + 1))
    assert recs[-1].done and not any(r.done for r in recs[:-1])


def test_operator_override_is_recorded_with_the_proposal(tmp_path):
    path = tmp_path / "op.mcap"
    episode = open_episode(env="simulated", source="worked-example", planner="heuristic",
                           params={}, seed=0, steps=10, record=str(path))
    proposal = episode.plan()
    assert proposal.action == Action("FINISH")  # the heuristic sees no dirt
    assert Action("LIFT", "front") in episode.legal_actions()
    rec = episode.step(Action("LIFT", "front"), chooser="operator-override")
    assert rec.chooser == "operator-override"
    assert rec.decision["action"] == "FINISH"
    assert rec.reward == pytest.approx(-0.5)
    assert episode.decision is None
    with pytest.raises(EpisodeError, match="not legal"):
        episode.step(Action("WASH", "nonexistent"), chooser="operator")
    with pytest.raises(EpisodeError, match="chooser"):
        episode.step(chooser="robot")
    last = episode.step(Action("FINISH"), chooser="operator")
    assert last.decision is None and episode.done
    with pytest.raises(EpisodeError, match="over"):
        episode.step()
    episode.close()
    episode.close()  # idempotent
    session = read_session(str(path))
    assert [r.chooser for r in session.steps] == ["operator-override", "operator"]
    assert session.summary["ended"] == "done"


def test_same_seed_same_episode_other_seed_other_world():
    def actions(seed):
        ep = open_episode(env="simulated", source="eight-cups", planner="heuristic-history",
                          params={}, seed=seed, steps=10)
        ep.run_auto()
        return [(str(r.action), str(r.observation), r.reward) for r in ep.records]

    assert actions(7) == actions(7)
    assert len({tuple(actions(s)) for s in range(6)}) > 1


class _InterruptingEnv:
    """Wraps an environment; raises KeyboardInterrupt (Ctrl-C) in the given step."""

    def __init__(self, env, at: int):
        self.env, self.at, self.n = env, at, 0

    @property
    def done(self):
        return self.env.done

    def world_model(self):
        return self.env.world_model()

    def execute(self, action):
        self.n += 1
        if self.n == self.at:
            raise KeyboardInterrupt
        return self.env.execute(action)

    def final_summary(self):
        return self.env.final_summary()


def test_ctrl_c_closes_the_session_cleanly(tmp_path):
    from sessions.recorder import Recorder

    path = tmp_path / "int.mcap"
    env, meta = build_simulated("eight-cups", seed=2, steps=10)
    # a planner that never finishes early, so the interrupt falls inside the episode
    meta = {**meta, "seed": 2, "steps": 10, "planner": {"name": "heuristic", "params": {}}}
    episode = Episode(_InterruptingEnv(env, at=3), make_planner("heuristic"), seed=2,
                      steps=10, recorder=Recorder(str(path), meta))
    first = episode.plan().action
    with pytest.raises(KeyboardInterrupt):
        with episode:
            episode.step(first, chooser="operator")
            episode.step(Action("LIFT", "cup2"), chooser="operator")
            episode.step(Action("LIFT", "cup3"), chooser="operator")
    session = read_session(str(path))
    assert session.complete and session.warnings == []
    assert len(session.steps) == 2
    assert session.summary["ended"] == "interrupted"
