"""The policy graph as an object (planning/policy_graph.py): shift, statistics and exports."""

import json
import re

import numpy as np
import pytest

from planning.actions import Action
from planning.pgi import annotate, random_numbers
from planning.policy_graph import PolicyGraph, node_id
from planning.pomdp import CupsPOMDP
from planning.world import load_world
from tests.helpers import cup, world


def subtree(g: PolicyGraph, t: int, q: int):
    """The conditional plan below node q of layer t, as nested tuples (index-free)."""
    if t == g.horizon - 1:
        return (int(g.actions[t, q]),)
    return (int(g.actions[t, q]), tuple(subtree(g, t + 1, int(x)) for x in g.next[t][q]))


@pytest.fixture
def model():
    return CupsPOMDP(load_world("worked-example"))


def test_shift_keeps_the_subtree_of_the_real_observation(model):
    rng = np.random.default_rng(4)
    for _ in range(5):
        g = PolicyGraph.random(model, 4, 3, rng)
        for obs in range(model.n_obs):
            child = int(g.next[0][0, obs])
            s = g.shift(obs, np.random.default_rng(1))
            assert s.horizon == 4 and s.width == 3
            # the new root's plan for the next 2 steps is the old child's (last layer is new)
            def cut(tree, depth):
                return (tree[0],) if depth == 1 else (tree[0], tuple(cut(c, depth - 1) for c in tree[1]))
            assert cut(subtree(s, 0, 0), 3) == cut(subtree(g, 1, child), 3)
            # every node of the old layer 1 survives (permuted): same plans for the same steps
            old = sorted(cut(subtree(g, 1, q), 3) for q in range(3))
            new = sorted(cut(subtree(s, 0, q), 3) for q in range(3))
            assert old == new
            assert s.next.min() >= 0 and s.next.max() < 3


def test_shift_can_shrink_the_horizon(model):
    g = PolicyGraph.random(model, 3, 3, np.random.default_rng(0))
    s = g.shift(1, np.random.default_rng(0), horizon=1)
    assert s.horizon == 1 and s.next.shape == (0, 3, model.n_obs)
    assert s.root_action == g.actions[1, g.next[0][0, 1]]
    assert PolicyGraph.random(model, 1, 3, np.random.default_rng(0)).shift(0, np.random.default_rng(0)).horizon == 1


def test_random_last_layer_uses_the_action_pool(model):
    g = PolicyGraph.random(model, 2, 3, np.random.default_rng(0), action_pool=[0])
    s = g.shift(0, np.random.default_rng(2), action_pool=np.array([3]))
    assert (s.actions[1] == 3).all()


def test_same_policy_and_redirect(model):
    a = np.array([[1, 1, 1], [2, 2, 0]])
    nxt = np.zeros((1, 3, model.n_obs), dtype=int)
    nxt[0, 1, :] = 1
    g = PolicyGraph(model, a, nxt)
    assert g.same_policy(1, 0, 1) and not g.same_policy(1, 0, 2)
    assert not g.same_policy(0, 0, 1) and g.same_policy(0, 0, 2)
    assert g.redirect(1, 1, 0) == model.n_obs
    assert (g.next[0] == 0).all()


def test_bad_graphs_are_rejected(model):
    with pytest.raises(ValueError):
        PolicyGraph(model, np.zeros((2, 3), int), np.full((1, 3, model.n_obs), 3))
    with pytest.raises(ValueError):
        PolicyGraph(model, np.full((1, 2), model.n_actions), np.zeros((0, 2, model.n_obs)))


def annotated(world_name="worked-example", P=2000, seed=0):
    w = load_world(world_name)
    m = CupsPOMDP(w)
    rng = np.random.default_rng(seed)
    # LIFT front, then WASH back if seen dirty, else FINISH
    a = np.array([[m.action_index(Action("LIFT", "front"))] * 3,
                  [m.action_index(Action("FINISH")), m.action_index(Action("WASH", "back")), 0]])
    nxt = np.zeros((1, 3, m.n_obs), dtype=int)
    for o in range(m.n_obs):
        if "D" in str(m.observation(o)).split(",")[1:]:
            nxt[0, :, o] = 1
    g = PolicyGraph(m, a, nxt)
    states = m.states_from_world(w, P, rng)
    annotate(m, g, states, np.full(P, 1.0 / P), random_numbers(m, rng, 2, P))
    return w, m, g


def test_statistics_of_a_hand_made_graph():
    w, m, g = annotated()
    assert g.visit[0, 0] == pytest.approx(1.0)
    assert g.visit[0, 1:].sum() == 0
    assert g.visit[1].sum() == pytest.approx(1.0)
    # edges out of the root: probabilities of the reached node sum to 1 and match the visits
    assert g.edge_prob[0, 0].sum() == pytest.approx(1.0)
    assert g.edge_joint[0, 0] @ (g.next[0][0] == 1) == pytest.approx(g.visit[1, 1])
    # P(grasp front) at the root is the plain-view prior 0.917; the back cup's belief is the prior
    assert g.p_grasp[0, 0, 0] == pytest.approx(0.917, abs=1e-3)
    assert g.p_dirty[0, 0, 0] == pytest.approx(0.0834, abs=0.02)
    # a node reached only by 'back seen dirty' believes back dirty much more than the root
    assert g.p_dirty[1, 1, 1] > 0.9 > g.p_dirty[0, 0, 1]
    # the value is the graph's exact value within sampling error
    assert g.root_value == pytest.approx(g.exact_value(w), abs=4 * g.value_se + 1e-9)
    # node values add up: the root's value = expected first reward + the next layer's values
    assert g.value[0, 0] == pytest.approx(-0.5 + g.value[1].sum(), abs=1e-9)


def test_json_export_has_what_the_issue_lists():
    w, m, g = annotated()
    data = json.loads(json.dumps(g.to_json()))
    assert data["root"] == "0.0" and data["horizon"] == 2 and data["width"] == 3
    nodes = {n["id"]: n for n in data["nodes"]}
    assert len(nodes) == 6
    root = nodes["0.0"]
    assert root["action"] == "LIFT:front"
    for key in ("visit_prob", "reward", "reward_per_visit", "p_dirty", "p_grasp", "p_on_table", "edges", "next"):
        assert key in root
    assert set(root["p_dirty"]) == {"front", "back"}
    assert sum(e["prob"] for e in root["edges"]) == pytest.approx(1.0)
    assert all(e["prob"] > 0 for e in root["edges"])
    assert all(re.fullmatch(r"[SF],[CD-],[CD-]", e["observation"]) for e in root["edges"])
    assert {e["to"] for e in root["edges"]} <= {"1.0", "1.1"}
    assert len(root["next"]) == m.n_obs
    assert nodes["0.1"]["visit_prob"] == 0 and nodes["0.1"]["p_dirty"] is None
    assert nodes["1.1"]["edges"] == []  # the last layer has no edges
    assert root["reward_per_visit"] == pytest.approx(root["reward"] / root["visit_prob"])


def test_dot_has_only_reached_nodes_and_positive_edges():
    w, m, g = annotated()
    dot = g.to_dot()
    assert dot.startswith("digraph") and dot.rstrip().endswith("}")
    n_edges = int((g.edge_prob[0, 0] > 0).sum())
    assert dot.count("->") == n_edges
    assert '"0.0"' in dot and '"0.1"' not in dot and '"1.2"' not in dot
    assert "LIFT:front" in dot and "WASH:back" in dot and "V/P=" in dot and "dirty: front=" in dot
    for o in np.nonzero(g.edge_prob[0, 0] > 0)[0]:
        assert m.observation(o).__str__() in dot


def test_text_rendering():
    w, m, g = annotated()
    text = g.render_text()
    assert text.startswith("policy graph  horizon 2  width 3  value")
    assert "[0.0] LIFT:front" in text and "[1.1] WASH:back" in text and "[0.1]" not in text
    assert "reward/visit" in text and "dirty" in text and "grasp" in text and "table" in text
    assert "S,D,-" in text


def test_exports_without_statistics():
    m = CupsPOMDP(load_world("single-cup"))
    g = PolicyGraph.random(m, 2, 2, np.random.default_rng(0))
    data = g.to_json()
    assert data["value"] is None and data["nodes"][0]["visit_prob"] is None
    assert len(data["nodes"][0]["edges"]) == m.n_obs
    assert g.to_dot().count("->") == m.n_obs  # all edges of the root (layer 0 has only the root shown)
    assert "policy graph  horizon 2" in g.render_text()


def test_node_id():
    assert node_id(2, 1) == "2.1"
