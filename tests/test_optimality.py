"""The planner against the exact optimum: the two failure classes of issue 16 as regression
cases, and `dishbot bench optimality` (planning/optimality.py)."""

import json

import numpy as np

from console.cli import main
from planning import exact
from planning.optimality import bench_worlds, tiny_world
from planning.particle_planner import ParticlePolicyGraphPlanner
from planning.planner import make_planner
from planning.pomdp import CupsPOMDP
from tests.helpers import cup, world

REWARDS = {"wash_clean": -5.0, "lift": -1.0, "failed_grasp": -1.0}
# the planner as it was before issue 16 (the paper's algorithm alone: i.i.d. samples, the graph
# of the last round kept, no root alternatives): shows that the worlds below exhibit the failures
BEFORE = dict(sampling="iid", eval_particles=0, alternatives=0, chains=1)


def failed_grasps():
    # two cups seen dirty, both with failed grasps; one in the dishwasher already. The optimal
    # graph WASHes cup1 and needs, in its later layers, the retries of the cups whose grasps
    # failed (nodes that only rare re-seeding paths create; noise re-seeded them away)
    return world(cup("cup1", x=0.42, y=-0.004, per=178, succ=1, fail=3, mem=[{"occluders": [], "observed": "dirty"}]),
                 cup("cup2", x=0.54, y=0.002, per=188, occ={"cup1": 76}, fail=1,
                     mem=[{"occluders": ["cup1"], "observed": "dirty"}]),
                 cup("cup3", x=0.66, y=-0.071, per=208, occ={"cup2": 51}, loc="dishwasher", succ=1, fail=1,
                     mem=[{"occluders": ["cup2"], "observed": "dirty"}]),
                 rewards=REWARDS, episode_steps=10, step=0)


def wash_or_lift():
    # WASH the visible dirty cup2 (optimum 2.427) or LIFT cup1 to see the cup it hides, seen
    # clean through 32 % occlusion (2.243): two near-equal first actions at T = 3
    return world(cup("cup1", x=0.42, y=-0.159, per=157, succ=1, fail=1, mem=[{"occluders": [], "observed": "clean"}]),
                 cup("cup2", x=0.54, y=0.004, per=168, mem=[{"occluders": [], "observed": "dirty"}]),
                 cup("cup3", x=0.54, y=-0.162, per=155, occ={"cup1": 50},
                     mem=[{"occluders": ["cup1"], "observed": "clean"}]),
                 rewards=REWARDS, episode_steps=10, step=4)


def plans(w, seeds, **kw):
    """(first action, gap to the optimum) of the planner's first graph for every seed, T = 3."""
    sol = exact.solve(w, 3)
    model = CupsPOMDP(w)
    out = []
    for s in seeds:
        p = ParticlePolicyGraphPlanner(horizon=3, seed=s, workers=1, **kw)
        p.reset(w, s)
        d = p.choose()
        out.append((str(d.action), sol.value - d.graph.exact_value(w)))
    assert str(model.action(sol.action)) == ("WASH:cup1" if w.objects[2].location == "dishwasher" else "WASH:cup2")
    return out


def test_later_layer_nodes_of_failed_grasps_are_kept():
    w = failed_grasps()
    now = plans(w, range(10))
    before = plans(w, range(10), **BEFORE)
    assert all(a == "WASH:cup1" for a, _ in now + before)  # the first action was right already
    gap_now, gap_before = np.mean([g for _, g in now]), np.mean([g for _, g in before])
    assert gap_before > 0.12  # measured 0.184: the failure the issue describes
    assert gap_now <= 0.07, [round(g, 3) for _, g in now]  # measured 0.021 (0.038 with sampling='stratified')
    assert min(g for _, g in now) >= -1e-9  # nothing beats the optimum


def test_near_equal_first_actions_settle_on_the_better_one():
    w = wash_or_lift()
    now = [a for a, _ in plans(w, range(10))]
    before = [a for a, _ in plans(w, range(10), **BEFORE)]
    assert before.count("WASH:cup2") <= 3  # measured 2 of 10: LIFT instead of WASH
    assert now.count("WASH:cup2") >= 7, now  # measured 7 of 10 (8 with sampling='stratified')


def test_generator_is_seeded_and_valid():
    a, b = bench_worlds(5, seed=3), bench_worlds(5, seed=3)
    assert [w.to_json() for w in a] == [w.to_json() for w in b]
    assert [w.to_json() for w in bench_worlds(5, seed=4)] != [w.to_json() for w in a]
    sizes = {len(tiny_world(np.random.default_rng([0, i])).objects) for i in range(40)}
    assert sizes == {2, 3, 4}


def test_bench_optimality_json(capsys):
    assert main(["bench", "optimality", "--worlds", "2", "--seeds", "1", "--horizons", "1,2", "--workers", "1",
                 "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert (r["worlds"], r["seeds"]) == (2, 1)
    assert [p["horizon"] for p in r["per_horizon"]] == [1, 2]
    for p in r["per_horizon"]:
        assert {"horizon", "mean_gap", "max_gap", "first_action_optimal"} <= set(p)
        assert p["mean_gap"] >= -1e-9 and p["max_gap"] >= p["mean_gap"] - 1e-12 and 0 <= p["first_action_optimal"] <= 1
    json.dumps(r, allow_nan=False)


def test_bench_optimality_bad_arguments(capsys):
    assert main(["bench", "optimality", "--worlds", "0"]) == 2
    assert "--worlds: must be a whole number in 1..10000, got '0'" in capsys.readouterr().err
    assert main(["bench", "optimality", "--horizons", "5"]) == 2
    assert "up to 4, got 5" in capsys.readouterr().err


def test_final_root_choice_replaces_a_poor_root_and_leaves_the_planner_stream_alone():
    # the offline plan's last step (PolicyGraphPlanner._final_root): every legal root action with
    # its best edges, valued on final_particles fresh samples; a graph whose root is FINISH (a dirty
    # cup in view) must give way, and the planner's own random stream must not move
    w = wash_or_lift()
    sol = exact.solve(w, 2)
    p = ParticlePolicyGraphPlanner(horizon=2, seed=0, workers=1, offline_rounds=1)
    p.reset(w, 0)
    p.choose()
    g = p.graph.copy()
    g.actions[0, 0] = 0  # FINISH
    assert sol.q[0] < sol.value - 1.0
    state = p.rng.bit_generator.state
    kept = p._final_root(g, p._evaluation_set())
    assert kept.root_action != 0
    assert kept.exact_value(w) > g.exact_value(w) + 1.0
    assert sol.q[kept.root_action] >= sol.value - 0.25  # the best first actions are within 0.2 (2.427, 2.243)
    p2 = ParticlePolicyGraphPlanner(horizon=2, seed=0, workers=1, offline_rounds=1)
    p2.reset(w, 0)
    p2.choose()
    p2._evaluation_set()
    assert p.rng.bit_generator.state == p2.rng.bit_generator.state  # the final choice drew nothing from it
    assert state != p.rng.bit_generator.state  # (the evaluation set itself did)


def near_tie():
    # two cups seen clean and one never seen (P(dirty) = the prior): at T = 1 FINISH (-3.269)
    # and WASH of the unseen cup (-3.311) are 0.042 apart, a coin flip on 20000 paired samples
    return world(cup("cup1", x=0.42, y=-0.082, per=187, mem=[{"occluders": [], "observed": "clean"}]),
                 cup("cup2", x=0.54, y=0.003, per=218),
                 cup("cup3", x=0.66, y=0.162, per=173, fail=1, mem=[{"occluders": [], "observed": "clean"}]),
                 rewards={"wash_clean": -10.0, "lift": -0.5, "failed_grasp": -0.5}, episode_steps=10, step=0)


def test_racing_settles_a_near_tie_at_the_root():
    # planning/search.py: while the best two roots are within race_z standard errors of their
    # paired difference, further batches of samples are drawn; one batch (race_batches=1, the
    # final choice before racing) picks the worse root in some seeds
    w = near_tie()
    sol = exact.solve(w, 1)
    model = CupsPOMDP(w)
    q = sorted(sol.q.values(), reverse=True)
    assert str(model.action(sol.action)) == "FINISH" and 0.03 < q[0] - q[1] < 0.06

    def optimal(**kw):
        out = []
        for s in range(10):
            p = ParticlePolicyGraphPlanner(horizon=1, seed=s, workers=1, **kw)
            p.reset(w, s)
            out.append(sol.q[p.choose().graph.root_action] >= sol.value - 1e-9)
        return out

    assert sum(optimal(race_batches=1)) <= 8  # the world shows the coin flip (7 of 10 measured)
    assert all(optimal())


def test_race_adds_paired_batches_only_while_the_best_are_indistinguishable():
    from planning.search import race

    rng = np.random.default_rng(0)

    def batch(means, n=2000):  # paired samples: a common noise term plus a small private one
        common = rng.normal(0.0, 3.0, n)
        return [common + m + rng.normal(0.0, 3.0, n) for m in means]

    means = [0.0, 0.05, -2.0]
    best, info = race(batch(means), lambda idx: batch([means[i] for i in idx]), batches=60, z=2.0)
    assert best == 1 and 3 < info["batches"] < 60 and info["left"] == 1
    calls = []
    best, info = race(batch([0.0, -1.0]), lambda idx: calls.append(idx) or batch([0.0] * len(idx)), 40, 2.0)
    assert best == 0 and info["batches"] == 1 and not calls  # a clear choice stops at once
    same = batch([0.0])[0]
    best, info = race([same, same.copy()], lambda idx: [same, same.copy()], batches=3, z=2.0)
    assert best == 0 and info == {"batches": 3, "left": 2}  # a tie keeps the first (the kept graph)


def test_refinement_builds_lower_layers_for_another_root():
    # "the lower layers do not support the optimal root": a graph whose layers below the root were
    # built (10 rounds, root pinned) for a poor first action; swapping its root alone (refine_roots=0)
    # keeps a poor first action in some cases; pinned refinement rounds for the best roots
    # (planning/search.py) find an optimal first action in all of them
    from planning import search
    from planning.pgi import improve_round
    from planning.policy_graph import PolicyGraph

    cases = [(failed_grasps(), "WASH:cup2"), (failed_grasps(), "LIFT:cup2"), (wash_or_lift(), "FINISH")]
    found = {0: 0, 3: 0}
    for w, poor in cases:
        sol = exact.solve(w, 3)
        model = CupsPOMDP(w)
        a = next(i for i in range(model.n_actions) if str(model.action(i)) == poor)
        assert sol.q[a] < sol.value - 0.1
        for seed in range(3):
            p = ParticlePolicyGraphPlanner(horizon=3, seed=seed, workers=1, offline_rounds=0)
            p.reset(w, seed)
            g = PolicyGraph.random(p.model, 3, p.width, p.rng, p._action_pool())
            g.actions[0, 0] = a
            for _ in range(10):
                improve_round(p.model, g, p.states, p.weights, p.rng, pin=a)
            ev = p._evaluation_set()
            for k in found:
                p.refine_roots = k
                found[k] += sol.q[search.final_choice(p, g, ev).root_action] >= sol.value - 1e-9
    assert found[0] <= 7 and found[3] == 9, found  # measured 5 and 9 of 9


def test_final_choice_options_are_checked():
    import pytest

    from planning.errors import UsageError

    for kw, msg in ((dict(refine_roots=-1), "refine_roots must be a whole number >= 0, got -1"),
                    (dict(refine_rounds=1.5), "refine_rounds must be a whole number >= 0, got 1.5"),
                    (dict(race_batches=0), "race_batches must be a whole number >= 1, got 0"),
                    (dict(race_z=float("nan")), "race_z must be a number >= 0, got nan")):
        with pytest.raises(UsageError, match=msg.replace(".", r"\.")):
            ParticlePolicyGraphPlanner(**kw)
