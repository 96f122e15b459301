"""Occlusion inheritance (params.occlusion_inheritance, objects[].inherited): when an occluder A
of B is gone, an object C that hid A may hide B. One implementation (planning.model.setting_tou)
used by the model, the particle kernels and the exact solvers; off, nothing changes."""

import json

import numpy as np
import pytest

from planning import belief_tree as BT
from planning import exact, kernel_exact as KX, model as M, pgi_exact as X
from planning.actions import Action, Observation
from planning.errors import WorldModelError
from planning.policy_graph import PolicyGraph
from planning.pomdp import CupsPOMDP
from planning.world import WorldModel
from tests.helpers import cup
from tests.test_belief_tree import solve_factored
from tests.test_kernel import _episode


def handoff_json(inherit=True, inherited=True):
    """C in front of A, A in front of B; once A is gone, C touches B along 45 pixels."""
    b = cup("b", x=0.56, per=190, occ={"a": 80},
            mem=[{"occluders": ["a", "c"] if inherit else ["a"], "observed": "clean"}])
    if inherited:
        b["inherited"] = {"a": {"c": 45}}
    return {"name": "handoff", "params": {"occlusion_inheritance": inherit},
            "objects": [cup("c", x=0.40, mem=[{"occluders": [], "observed": "clean"}]),
                        cup("a", x=0.47, y=0.01, occ={"c": 50}, mem=[{"occluders": ["c"], "observed": "dirty"}]),
                        b]}


def handoff(inherit=True, inherited=True) -> WorldModel:
    return WorldModel.from_json(handoff_json(inherit, inherited), source="handoff.json")


def test_the_ratio_of_every_setting():
    w = handoff()
    r = lambda s: M.ratio_of(w, "b", frozenset(s))  # noqa: E731
    assert w.present_occluders("b") == {"a"}               # C counts only once A is gone
    assert r({"a", "c"}) == pytest.approx(80 / 110)       # A in place: C's share is hidden behind A
    assert r({"a"}) == pytest.approx(80 / 110)            # C lifted: A alone
    assert r({"c"}) == pytest.approx(45 / 145)            # A gone: C inherits its share
    assert r(set()) == 0.0
    off = handoff(inherit=False)
    assert off.present_occluders("b") == {"a"}
    assert M.ratio_of(off, "b", frozenset()) == 0.0       # the paper: A's share is just taken away


def test_compiled_slots_are_the_models_ratios():
    w = handoff()
    model = CupsPOMDP(w)
    members = w.object("b").setting_members(True)
    assert members == ("a", "c")
    i = w.index("b")
    for mask in range(4):
        setting = {a for j, a in enumerate(members) if mask >> j & 1}
        assert model.slot_ratio[model.offset[i] + mask] == M.ratio_of(w, "b", frozenset(setting))
    # the observed objects stay those the target really occludes: C does not occlude B
    assert list(model.cand[w.index("c")][model.cand_valid[w.index("c")]]) == [w.index("a")]
    assert M.observed_objects(w, "c") == ["a"]


def test_lifting_c_while_a_hides_b_is_no_new_setting_of_b():
    """Found in a Drake episode: lifting C (which only hides A) showed B in 'another' setting,
    counted as a second independent look, and the robot FINISHed with B dirty. B's view does
    not change while A is in place: one setting, no new information (here and compiled)."""
    w = handoff()
    after = M.observe(w, Action("LIFT", "c"), Observation(True, ("C", "-")))
    assert [e.occluders for e in after.object("b").memory] == [frozenset({"a"})]
    assert M.dirty_probability(after)[2] == M.dirty_probability(w)[2]
    model = CupsPOMDP(w)
    i, j_a, j_c = w.index("b"), 0, 1
    assert model.slot_canon[model.offset[i] + (1 << j_a) + (1 << j_c)] == model.offset[i] + (1 << j_a)
    assert model.slot_canon[model.offset[i] + (1 << j_c)] == model.offset[i] + (1 << j_c)   # A gone: C counts
    s = model.states_from_world(w, 4, np.random.default_rng(0))
    nxt, lik, _ = model.likelihood(s, model.action_index(Action("LIFT", "c")), model.obs_code(Observation(True, ("C", "-"))))
    b_slots = slice(model.offset[i], model.offset[i] + 4)
    assert np.array_equal(nxt.memory[:, b_slots], s.memory[:, b_slots])   # nothing new of B (A is seen anew)


def test_a_setting_named_twice_is_one_line_error():
    d = handoff_json()
    d["objects"][2]["memory"] = [{"occluders": ["a"], "observed": "clean"}, {"occluders": ["a", "c"], "observed": "dirty"}]
    msg = _error(d)
    assert "objects[b].memory[1].occluders" in msg and "appears before" in msg


def test_washing_a_leaves_b_in_a_new_setting_seen_through_c():
    w = handoff()
    after = M.observe(w, Action("WASH", "a"), Observation(True, ("D", "-")))
    assert after.present_occluders("b") == {"c"}
    assert M.ratio_of(after, "b") == pytest.approx(45 / 145)
    off = M.observe(handoff(False), Action("WASH", "a"), Observation(True, ("D", "-")))
    assert M.ratio_of(off, "b") == 0.0


def test_off_the_field_is_kept_and_ignored_bitwise():
    plain, kept = handoff(False, inherited=False), handoff(False, inherited=True)
    a, b = CupsPOMDP(plain), CupsPOMDP(kept)
    for f in ("occ", "offset", "pow2", "cand", "slot_ratio", "slot_grasp_prior", "slot_p_dd", "slot_p_cc"):
        assert getattr(a, f).tobytes() == getattr(b, f).tobytes(), f
    assert exact.solve(plain, 3).q == exact.solve(kept, 3).q
    assert kept.geometry_key() != plain.geometry_key()     # the planners' caches tell them apart
    assert WorldModel.from_json(kept.to_json()).to_json() == kept.to_json()


def test_on_it_changes_the_exact_values():
    on, off = exact.solve(handoff(), 3), exact.solve(handoff(False), 3)
    assert on.q != off.q
    # with inheritance B stays partly hidden after A is washed: its dirt is seen less surely
    # and grasping it is less likely to succeed, so every plan is worth less
    assert on.value < off.value


@pytest.mark.parametrize("inherit", [True, False])
def test_factored_exact_and_its_kernel_agree_with_the_enumeration(inherit):
    w = handoff(inherit)
    for T in (1, 2, 3):
        sol = exact.solve(w, T)
        q = solve_factored(w, T)
        for a in q:
            assert q[a] == pytest.approx(sol.q[a], abs=1e-10), (T, a)
    model = CupsPOMDP(w)
    root = BT.root_belief(model, w)
    rng = np.random.default_rng(2)
    for _ in range(3):
        g = PolicyGraph.random(model, 3, 3, rng)
        want = exact.evaluate_policy(w, 3, *g.as_plan())
        for kernel in ("numpy", "numba"):
            assert X.forward(model, g, root, kernel).value == pytest.approx(want, abs=1e-10)
    for layer in X.forward(model, g, root, "numpy").layers:
        acts = rng.integers(0, model.n_actions, len(layer.node))
        a, b = BT.expand(model, layer.beliefs, acts, True), KX.expand(model, layer.beliefs, acts, True)
        assert np.array_equal(a.obs, b.obs)
        np.testing.assert_allclose(a.prob, b.prob, rtol=0, atol=1e-12)


def test_particle_kernel_is_bitwise_the_numpy_model_with_inheritance():
    kw = dict(horizon=3, particles=60, offline_rounds=3, online_rounds=2)
    assert _episode(handoff(), 3, kernel="numba", **kw) == _episode(handoff(), 3, kernel="numpy", **kw)


def _error(data) -> str:
    with pytest.raises(WorldModelError) as e:
        WorldModel.from_json(json.loads(json.dumps(data)), source="w.json")
    return str(e.value)


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["objects"][2].update(memory=[], inherited={"c": {"a": 5}}), "objects[b].inherited.c: 'c' is not one of"),
    (lambda d: d["objects"][2].update(memory=[], inherited={"a": {"zz": 5}}), "objects[b].inherited.a.zz: unknown object id"),
    (lambda d: d["objects"][2].update(memory=[], inherited={"a": {"c": 500}}), "objects[b].inherited.a.c"),
    (lambda d: d["objects"][2].update(memory=[], inherited={"a": {"c": -1}}), "objects[b].inherited.a.c"),
    (lambda d: d["objects"][2].update(memory=[], inherited={"a": {"b": 5}}), "objects[b].inherited.a.b: an inherited"),
    (lambda d: d["objects"][2].update(memory=[], inherited={"a": ["c"]}), "objects[b].inherited.a: expected an object"),
    (lambda d: d["objects"][0].update(occluders={"b": 3}), "mutual occlusion"),
    (lambda d: d["params"].update(occlusion_inheritance=False), "objects[b].memory[0].occluders: 'c' is an inherited"),
])
def test_bad_inherited_fields_are_one_line_errors(edit, words):
    d = handoff_json()
    edit(d)
    msg = _error(d)
    assert words in msg and "\n" not in msg


def test_at_most_eight_members():
    objs = [cup(f"o{i}", x=0.3 + 0.01 * i) for i in range(10)]
    objs.append(cup("b", x=0.6, occ={"o0": 5}))
    objs[-1]["inherited"] = {"o0": {f"o{i}": 1 for i in range(1, 9)}}
    assert "at most 8 occluders and inherited occluders" in _error({"objects": objs})


# ---- perception's prediction (scene.perception.inheritance) -------------------------------

def _synthetic(names, eye_z=0.3):
    from scene.perception.synthetic import Cylinder, render

    cyl = {"b": Cylinder("b", 0.50, 0.0), "a": Cylinder("a", 0.41, 0.005), "c": Cylinder("c", 0.32, -0.04)}
    return render([cyl[n] for n in names], eye=(0.0, 0.0, eye_z))


def _named(frame):
    from scene.perception.groundtruth import match
    from scene.perception.inheritance_bench import _truth_with_tou
    from scene.perception.params import PerceptionParams
    from scene.perception.perceive import perceive

    pp = PerceptionParams(seed=0)
    p = perceive(frame, pp)
    t, tou = _truth_with_tou(frame, frame, pp)
    return p, match(p, t), tou


def test_the_prediction_is_what_the_camera_sees_after_the_removal():
    """A ray-cast scene (scene.perception.synthetic): C hides part of A, A hides B; predicted from
    the frame with A, C's TOU on B is within 15 % of the label image's and perception's once A is
    gone (75 and 69 px; predicted 72 with the frustum prior, 66 with the fitted cup: B is a
    cylinder, wider at its foot than the cup's frustum B's colour fits)."""
    from scene.perception.inheritance import predict

    before = _synthetic("bac")
    p, name, tou = _named(before)
    assert ("c", "b") not in tou and ("a", "b") in tou and ("c", "a") in tou
    pred = {name[b]: {name[a]: {name[c]: n for c, n in cs.items()} for a, cs in by.items()}
            for b, by in predict(p, before).items()}
    assert set(pred) == {"b"} and set(pred["b"]) == {"a"} and set(pred["b"]["a"]) == {"c"}
    after = _synthetic("bc")
    p1, name1, tou1 = _named(after)
    seen = next(o for i, o in enumerate(p1.objects) if name1[i] == "b")
    seen_tou = seen.occluders[next(i for i, n in name1.items() if n == "c")]
    assert tou1[("c", "b")] > 40
    for want in (tou1[("c", "b")], seen_tou):
        assert abs(pred["b"]["a"]["c"] - want) <= 0.15 * want


def test_no_inheritance_predicted_where_the_camera_sees_none():
    from scene.perception.inheritance import predict

    before = _synthetic("bac", eye_z=0.4)          # a higher camera: C's top stays below B
    p, name, _ = _named(before)
    assert predict(p, before) == {}
    assert ("c", "b") not in _named(_synthetic("bc", eye_z=0.4))[2]


def test_the_tracker_hands_inheritance_to_the_world_model_only_when_asked():
    from planning.world import ModelParams
    from scene.perception.params import PerceptionParams
    from scene.perception.tracker import Tracker

    frame = _synthetic("bac")
    off = Tracker(PerceptionParams(seed=0), name="t")
    off.observe(frame)
    on = Tracker(PerceptionParams(seed=0), name="t", model_params=ModelParams(occlusion_inheritance=True))
    on.observe(frame)
    w_off, w_on = off.world_model(), on.world_model()
    assert all(not o.inherited for o in w_off.objects) and "inherited" not in json.dumps(off.world_json())
    back = next(o for o in w_on.objects if o.inherited)
    (a, by), = back.inherited.items()
    (c, n), = by.items()
    assert a in back.occluders and c not in back.occluders and n > 40
    # the setting it was seen in names the inherited occluder, and the model reads it back
    assert w_on.present_occluders(back.id) == {a} and back.remembered({a}) is not None
    gone = M.observe(w_on, Action("WASH", a), Observation(True, ("C", "-")))
    assert M.ratio_of(gone, back.id) > 0.1 and M.ratio_of(w_off, back.id, frozenset()) == 0.0


@pytest.mark.parametrize("planner", ["pomdp", "pomdp-paper", "heuristic", "heuristic-history", "pomcp"])
def test_every_planner_runs_an_episode_with_inheritance(planner):
    from planning.planner import make_planner
    from planning.simulation import run_episode

    kw = {"particles": 60} if planner != "heuristic" and planner != "heuristic-history" else {}
    r = run_episode(handoff(), make_planner(planner, **kw), env_seed=1, planner_seed=1)
    assert r.steps and np.isfinite(r.total_reward)


def test_the_paper_view_and_the_paired_measurement():
    from planning.inheritance_effect import measure, paper_view

    view = paper_view(handoff())
    assert not view.params.occlusion_inheritance
    assert [e.occluders for e in view.object("b").memory] == [frozenset({"a"})]
    WorldModel.from_json(view.to_json())                  # a valid world model of the paper's
    r = measure({"handoff": handoff()}, runs=2, planner="heuristic")
    assert r["worlds"]["handoff"]["inherited"] == 1 and r["pooled"]["runs"] == 2
