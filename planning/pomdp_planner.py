"""The `pomdp` planner: the paper's online policy-graph improvement (section 3.2), on the exact
belief where the look-ahead allows, and `pomdp-paper`, the paper's algorithm as published.

`ExactPolicyGraphPlanner` keeps a policy graph and improves it with the paper's two passes and
monotonic acceptance, reuses it from step to step (the online shift along the real
observation's edge) and reports it for inspection (the paper's policy-graph figure). Where the
paper estimates every value from particles, it computes values exactly when the graph's belief
tree is small (planning/pgi_exact.py: the exact belief is a product of Bernoullis, an action has
at most 8 outcomes, so a T-step tree has at most 8^(T-1) leaves whatever the number of objects):

- `method="exact"`: values are exact expectations, so the improvement never mistakes noise
  for progress, two plans of equal value are equal, and the value shown for the plan and for
  every root action is the exact value of a graph the planner holds (standard error 0). The
  search adds to the paper's round three changes (docs/planner.md measures each on the corpus of
  beliefs the robot met, `dishbot bench beliefs`): free nodes given to the edges that gain most
  from a node of their own, joint changes of a node and free nodes below it (the paper changes
  one node at a time, so LIFT -> WASH -> WASH cannot become WASH -> WASH -> FINISH), and one
  pinned chain per legal root action from the one-step look-ahead's plan below it. The search
  starts from the paper's heuristic as a graph (planning/heuristics.py), so it never does
  worse in-model than the graph of the heuristic.
- `method="particles"`: planning/particle_planner.py, the particle search of issue 16.
- `method="auto"` (the default): exact when the look-ahead is at most EXACT_MAX_HORIZON.

Graph reuse: after a step, the graph is shifted along the executed action's observation and
improved for the new belief (`online_rounds` rounds and the pinned chains), also when the
objects' positions or occlusion changed (a new geometry is a new belief, not a new problem); a
fresh graph is built only when the set of objects, the parameters or the rewards changed. An
executed action that is not the graph's (an operator's override) or a missing observation
shifts to the node of the next layer that is best for the new belief.

`pomdp-paper` (`paper_planner`) is the paper's algorithm as published: particles,
a random first graph, 10 offline and 4 online rounds, random re-seeding, W = 3; the planner as
it was before issues 16 and 22, kept for comparison.
"""

from __future__ import annotations

import time

import numpy as np

from planning.actions import Action, Observation
from planning.errors import UsageError
from planning.planner import Decision
from planning.policy_graph import PolicyGraph
from planning.pomdp import CupsPOMDP
from planning.world import WorldModel

DEFAULT_HORIZON = 3
EXACT_WIDTH = 8  # the exact method's default width (measured in docs/planner.md: W = 3 cannot hold
#                  the optimal 3-step plan of about 2 % of the beliefs the robot met, W = 5 that of
#                  2 % of those met on generated tables of 11-12 objects; W = 8 holds every one)
PARTICLE_WIDTH = 3  # the particle methods' default width (the paper's)
DEFAULT_PARTICLES = 200
OFFLINE_ROUNDS = 10
ONLINE_ROUNDS = 4
PIN_ROUNDS = 6  # at most this many rounds per pinned chain of the exact search
PATIENCE = 2  # a chain stops when its exact value has not risen for this many rounds
EXACT_MAX_HORIZON = 4  # method "auto": exact up to this look-ahead (8^(T-1) leaves)
METHODS = ("auto", "exact", "particles")


def _positive_int(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise UsageError(f"{name} must be a whole number >= 1, got {value!r}")
    return int(value)


def _same_problem(a: WorldModel, b: WorldModel) -> bool:
    """The same objects (ids), parameters and rewards: the graph carries over."""
    return sorted(a.ids) == sorted(b.ids) and a.params == b.params and a.rewards == b.rewards


def policy_graph_planner(horizon: int = DEFAULT_HORIZON, width: int | None = None,
                         particles: int = DEFAULT_PARTICLES, method: str = "auto",
                         offline_rounds: int = OFFLINE_ROUNDS, online_rounds: int = ONLINE_ROUNDS,
                         seed: int = 0, workers: int | None = 1, kernel: str = "numba"):
    """The `pomdp` planner: `ExactPolicyGraphPlanner`, or where the look-ahead is longer than
    EXACT_MAX_HORIZON (method "auto") or with method "particles", the particle planner
    (planning/particle_planner.py). `width` None: the method's default (EXACT_WIDTH, or the
    paper's 3 with particles); `particles` is for the particle method."""
    horizon = _positive_int("horizon", horizon)
    if method not in METHODS:
        raise UsageError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if method == "auto":
        method = "exact" if horizon <= EXACT_MAX_HORIZON else "particles"
    if method == "exact":
        return ExactPolicyGraphPlanner(horizon=horizon, width=EXACT_WIDTH if width is None else width,
                                       offline_rounds=offline_rounds, online_rounds=online_rounds, seed=seed,
                                       kernel=kernel)
    from planning.particle_planner import ParticlePolicyGraphPlanner

    return ParticlePolicyGraphPlanner(horizon=horizon, width=PARTICLE_WIDTH if width is None else width,
                                      particles=particles, offline_rounds=offline_rounds,
                                      online_rounds=online_rounds, seed=seed, kernel=kernel, workers=workers)


def paper_planner(horizon: int = DEFAULT_HORIZON, width: int = PARTICLE_WIDTH, particles: int = DEFAULT_PARTICLES,
                  offline_rounds: int = OFFLINE_ROUNDS, online_rounds: int = ONLINE_ROUNDS, seed: int = 0,
                  workers: int | None = 1, kernel: str = "numba"):
    """`pomdp-paper`: the paper's online policy-graph improvement as published (section 3.2) -
    particles, a random first graph, 10 offline rounds, then per step the shift and 4 rounds,
    random re-seeding along paths whose observations are sampled from the belief; W = 3. The
    planner as it was before issues 16 and 22, kept for comparison."""
    from planning.particle_planner import ParticlePolicyGraphPlanner

    planner = ParticlePolicyGraphPlanner(
        horizon=horizon, width=width, particles=particles, offline_rounds=offline_rounds,
        online_rounds=online_rounds, seed=seed, kernel=kernel, workers=workers,
        path_observations="belief", sampling="iid", eval_particles=0, alternatives=0, chains=1,
        final_particles=0, refine_roots=0, race_batches=1)
    planner.name = "pomdp-paper"
    return planner


class ExactPolicyGraphPlanner:
    """The `pomdp` planner on the exact belief (module docstring)."""

    name = "pomdp"
    method = "exact"

    def __init__(self, horizon: int = DEFAULT_HORIZON, width: int = EXACT_WIDTH,
                 offline_rounds: int = OFFLINE_ROUNDS, online_rounds: int = ONLINE_ROUNDS,
                 pin_rounds: int = PIN_ROUNDS, patience: int = PATIENCE, tie_break: bool = True,
                 restart: bool = True,
                 seed: int = 0, kernel: str = "numba"):
        self.horizon = _positive_int("horizon", horizon)
        self.width = _positive_int("width", width)
        for name, value in (("offline_rounds", offline_rounds), ("online_rounds", online_rounds)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise UsageError(f"{name} must be a whole number >= 0, got {value!r}")
        self.offline_rounds, self.online_rounds = int(offline_rounds), int(online_rounds)
        self.pin_rounds = _positive_int("pin_rounds", pin_rounds)
        self.patience = _positive_int("patience", patience)
        self.tie_break = bool(tie_break)
        self.restart = bool(restart)
        self.seed = int(seed)
        if kernel not in ("numba", "numpy"):
            raise UsageError(f"kernel must be 'numba' or 'numpy', got {kernel!r}")
        if kernel == "numba":
            from planning import kernel as K

            if not K.available():
                raise UsageError("the planner's compiled kernel needs the numba package, which is not "
                                 "installed (rerun scripts/bootstrap.sh); kernel='numpy' is the slower reference")
        self.kernel = kernel
        self.model: CupsPOMDP | None = None
        self.graph: PolicyGraph | None = None
        self.world: WorldModel | None = None
        self.root = None
        self._decision: Decision | None = None
        self._pending = 0
        self._rebuilt = False
        self._values: dict[int, float] | None = None
        self.last_search = None

    # ---- the Planner interface ----------------------------------------------------------
    def reset(self, world: WorldModel, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(self.seed if seed is None else seed)
        self._set_world(world)
        self._rebuild()

    def choose(self) -> Decision:
        if self.graph is None:
            raise RuntimeError("PolicyGraphPlanner.choose() before reset()")
        if self._decision is not None and self._pending == 0:
            return self._decision
        from planning import pgi_exact as X

        t0 = time.perf_counter()
        rounds = self._pending
        n_rounds = 0
        tie = None
        start = "fresh" if self._rebuilt else "reused"
        if self.model.n_actions > 1 and rounds > 0:
            res = X.search(self.model, self.root, self.graph, rounds, self.rng, self.patience, self.kernel)
            if not self._rebuilt and self.restart:
                # the shifted graph is one start; the heuristic's graph for the new belief is
                # another (a shifted graph can sit in a local optimum the fresh one avoids):
                # improved alike, the better exact value is kept (ties keep the shifted one)
                fresh = X.search(self.model, self.root, self._heuristic_graph(), rounds, self.rng, self.patience,
                                 self.kernel)
                if fresh.value > res.value + X.TOL:
                    res, start = fresh, "fresh start won"
            self.graph, n_rounds = res.graph, res.rounds
            self.last_search = res
            if self.tie_break:
                tie = self._break_tie(res)
        X.annotate(self.model, self.graph, self.root)
        value = float(self.graph.root_value)
        self._values = None  # the root actions' values: computed when asked (`action_values`)
        self._pending = 0
        plan_s = time.perf_counter() - t0
        self._decision = Decision(
            action=self.model.action(self.graph.root_action), value=value, plan_s=plan_s, graph=self.graph,
            info={"method": "exact", "rounds": n_rounds, "horizon": self.graph.horizon, "width": self.graph.width,
                  "value_se": 0.0, "rebuilt": self._rebuilt, "reused": not self._rebuilt, "start": start,
                  **({"tie": tie} if tie else {})})
        return self._decision

    def _break_tie(self, res) -> dict | None:
        """Root actions of equal T-step value are equal in the look-ahead but not in the
        episode, which goes on after it: the one whose gain comes first is better there (trying
        the cup most likely to be grasped before the one that just slipped, not the other way
        round). Among the legal root actions whose value (`res.root_values`: the exact value of a
        graph the search built with it) is within TOL of the graph's, take the one with the best
        one-step value (expected reward and terminal penalty of that step alone), with its own
        graph (improvement rounds with the root pinned to it); kept only if that graph's exact
        value is the graph's within TOL. Returns what was tied, or None."""
        from planning import exact
        from planning import pgi_exact as X

        best = float(res.value)
        tied = [a for a, v in res.root_values.items() if v >= best - X.TOL]
        if len(tied) < 2:
            return None
        q1 = exact.solve_factored(self.world, 1).q
        first = max(tied, key=lambda a: (q1.get(a, -np.inf), -a))
        root = self.graph.root_action
        info = {"actions": sorted(str(self.model.action(a)) for a in tied), "chose": str(self.model.action(first))}
        if first == root or q1.get(first, -np.inf) <= q1.get(root, -np.inf) + X.TOL:
            info["chose"] = str(self.model.action(root))
            return info
        graph = self.graph.with_root(first)
        value, _, _ = X.refine(self.model, graph, self.root, self.pin_rounds, self.rng, pin=first,
                               patience=self.patience, kernel=self.kernel)
        if value >= best - X.TOL:
            self.graph = graph
        else:
            info["chose"] = str(self.model.action(root))
        return info

    def update(self, action: Action, observation: Observation | None, world: WorldModel) -> None:
        if self.graph is None:
            raise RuntimeError("PolicyGraphPlanner.update() before reset()")
        if not _same_problem(self.world, world):
            self._set_world(world)
            self._rebuild()
            return
        old_model, old_graph = self.model, self.graph
        executed = old_model.action_index(action)
        self._set_world(world)
        graph = _remap(old_graph, old_model, self.model)
        pool = self._action_pool()
        horizon = self._look_ahead()
        if action.kind == "FINISH":
            self._rebuild()
            return
        if executed == old_graph.root_action and observation is not None and graph.horizon > 1:
            graph = graph.shift(old_model.obs_code(observation), self.rng, pool, horizon=horizon)
        else:  # an override, or no observation: the next layer's node best for the new belief
            graph = graph.shift_to(self._best_next(graph), self.rng, pool, horizon=horizon)
        self.graph = graph
        self._pending = self.online_rounds
        self._decision = None
        self._rebuilt = False

    def action_values(self) -> dict[Action, tuple[float, float]]:
        """Each legal root action's value now, (value, standard error 0): the exact value of the
        best graph found with that action at the root - the decision's own graph for its action,
        and for every action a chain of improvement rounds with the root pinned to it
        (`pgi_exact.pinned_values`; a lower bound on the action's optimal value, within 0.1 of it
        on every belief of the corpus, docs/planner.md). Computed once per decision, on a random
        stream drawn from a jump of the planner's, so asking changes no later plan."""
        from planning import pgi_exact as X

        d = self.choose()
        if self._values is None:
            rng = np.random.Generator(self.rng.bit_generator.jumped())
            pinned = X.pinned_values(self.model, self.root, self.graph.horizon, self.graph.width, rng,
                                     self.pin_rounds, self.patience, kernel=self.kernel)
            values = {a: v for a, (v, _) in pinned.items()}
            root = self.graph.root_action
            values[root] = max(values.get(root, -np.inf), float(d.value))
            self._values = values
        return {self.model.action(a): (float(v), 0.0) for a, v in self._values.items()}

    # ---- internals ----------------------------------------------------------------------
    def _set_world(self, world: WorldModel) -> None:
        from planning.belief_tree import root_belief

        self.world = world
        self.model = CupsPOMDP(world)
        self.root = root_belief(self.model, world)

    def _look_ahead(self) -> int:
        return max(1, min(self.horizon, self.world.steps_left))

    def _action_pool(self) -> np.ndarray:
        return np.nonzero(self.model.legal_mask(self.root.on[0]))[0]

    def _rebuild(self) -> None:
        """A fresh graph: the paper's heuristic, as a graph (planning/heuristics.py)."""
        from planning import pgi_exact as X

        T, W = self._look_ahead(), self.width
        if self.model.n_objects == 0:  # an empty table: FINISH is the only action
            self.graph = PolicyGraph(self.model, np.zeros((T, W), dtype=np.int64),
                                     np.zeros((T - 1, W, self.model.n_obs), dtype=np.int64))
        else:
            self.graph = self._heuristic_graph()
        self._pending = self.offline_rounds
        self._decision = None
        self._rebuilt = True

    def _heuristic_graph(self) -> PolicyGraph:
        """The paper's heuristic for the current belief, as a graph (planning/heuristics.py)."""
        from planning import pgi_exact as X

        return X.policy_graph_of(self.model, self.root, self._look_ahead(), self.width,
                                 X.heuristic_policy(self.model), kernel=self.kernel)

    def _best_next(self, graph: PolicyGraph) -> int:
        """The node of layer 1 whose plan is worth most on the current belief."""
        from planning import pgi_exact as X

        if graph.horizon < 2:
            return 0
        W = graph.width
        b = self.root.take(np.zeros(W, dtype=np.int64))
        v = X.node_values(self.model, graph, b, np.arange(W), 1, self.kernel)
        return int(np.argmax(v))


def _remap(graph: PolicyGraph, old: CupsPOMDP, new: CupsPOMDP) -> PolicyGraph:
    """The graph on the new model (the same objects, maybe in another order): action codes
    follow the object ids."""
    if list(old.ids) == list(new.ids):
        return PolicyGraph(new, graph.actions.copy(), graph.next.copy())
    n = old.n_objects
    pos = np.array([new.ids.index(i) for i in old.ids], dtype=np.int64)
    code = np.concatenate([[0], 1 + pos, 1 + n + pos])
    return PolicyGraph(new, code[graph.actions], graph.next.copy())


WARM_METHODS = ("exact", "particles")


def warm(methods=WARM_METHODS) -> None:
    """Compile (or load from numba's cache) every kernel the planners use, with one tiny plan
    and one online step of each method: the first call after a kernel changed compiles for
    minutes on a busy machine, so ./test.sh does it once before the test workers start.
    `methods`: a part of WARM_METHODS (their kernels are disjoint - kernel_exact.py and
    kernel.py - so ./test.sh warms them in processes side by side)."""
    from planning import kernel as K
    from planning.loop import play
    from planning.simulation import SimulatedEnvironment
    from planning.world import load_world

    if not K.available():
        return
    unknown = set(methods) - set(WARM_METHODS)
    if unknown:
        raise ValueError(f"warm: unknown method(s) {sorted(unknown)} (choose from {', '.join(WARM_METHODS)})")
    world = load_world("worked-example")
    make = {"exact": lambda: ExactPolicyGraphPlanner(offline_rounds=1, online_rounds=1, pin_rounds=1),
            "particles": lambda: policy_graph_planner(method="particles", particles=8, offline_rounds=1,
                                                      online_rounds=1)}
    for planner in (make[m]() for m in WARM_METHODS if m in methods):
        for i, _ in enumerate(play(SimulatedEnvironment(world, 0), planner, world, 0)):
            if i == 1:  # the plan and one online step
                break
