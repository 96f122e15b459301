"""The particle policy-graph planner: the paper's online planner (section 3.2) on particles, with
the search additions of issue 16 (docs/planner.md).

`ParticlePolicyGraphPlanner` drives the particle passes of planning/pgi.py: 10 improvement rounds
for the first belief, then online `update` shifts the graph along the real observation's edge
and runs 4 rounds. Issue 16's additions (every graph a planning step produces valued on one
independent evaluation set of EVAL_FACTOR x particles and the best kept; in the offline planning
a second chain with the root pinned to the first chain's runner-up; the offline plan's final
root choice, planning/search.py) are on by default and off in `pomdp-paper`, the paper's
algorithm as published (planning/pomdp_planner.py). `PolicyGraphPlanner` (the `pomdp` planner)
uses this class where the exact belief tree is too large (planning/pgi_exact.py).

Choices where the paper is silent are listed in planning/pgi.py's docstring.
"""

from __future__ import annotations

import os
import time

import numpy as np

from planning.actions import Action, Observation
from planning.errors import UsageError
from planning.model import dirty_probability
from planning.pgi import (ALTERNATIVE_MARGIN, ALTERNATIVES, CHAINS, CROSSFIT, DEFAULT_HORIZON, DEFAULT_PARTICLES,
                          DEFAULT_WIDTH, ELITIST, EVAL_FACTOR, FINAL_FACTOR, FRESH_PARTICLES, OFFLINE_ROUNDS,
                          ONLINE_CHAINS, ONLINE_ROUNDS, PATH_GREEDY, PATH_OBSERVATIONS, PIN_CHAINS, PIN_RANK,
                          RACE_BATCHES, RACE_Z, REFINE_ROOTS, REFINE_ROUNDS, SAMPLING, TOL, RoundResult, annotate,
                          evaluate, improve_round, project, random_numbers, root_action_values, root_alternatives,
                          root_candidates, stratified_uniforms)
from planning.planner import Decision
from planning.policy_graph import PolicyGraph
from planning.pomdp import CupsPOMDP
from planning.world import WorldModel


def graph_key(graph: PolicyGraph) -> bytes:
    return graph.key()


def _geometry(world: WorldModel):
    return world.geometry_key()


def _positive_int(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise UsageError(f"{name} must be a whole number >= 1, got {value!r}")
    return int(value)


class ParticlePolicyGraphPlanner:
    """Online policy-graph improvement with particles (section 3.2) and the search additions of
    issue 16: `PolicyGraphPlanner(method="particles")` and `pomdp-paper` run it."""

    name = "pomdp"
    method = "particles"

    def __init__(self, horizon: int = DEFAULT_HORIZON, width: int = DEFAULT_WIDTH,
                 particles: int = DEFAULT_PARTICLES, offline_rounds: int = OFFLINE_ROUNDS,
                 online_rounds: int = ONLINE_ROUNDS, seed: int = 0, reseed: bool = True,
                 path_greedy: float = PATH_GREEDY, path_observations: str = PATH_OBSERVATIONS,
                 kernel: str = "numba", sampling: str = SAMPLING,
                 eval_particles: int | None = None, alternatives: int = ALTERNATIVES,
                 final_particles: int | None = None, refine_roots: int = REFINE_ROOTS,
                 refine_rounds: int = REFINE_ROUNDS, race_batches: int = RACE_BATCHES, race_z: float = RACE_Z,
                 pin_rank: str = PIN_RANK,
                 elitist: bool = ELITIST, chains: int = CHAINS, online_chains: int = ONLINE_CHAINS,
                 crossfit: bool = CROSSFIT,
                 fresh_particles: bool = FRESH_PARTICLES, pin_chains: bool = PIN_CHAINS,
                 workers: int | None = None):
        self.horizon = _positive_int("horizon", horizon)
        self.width = _positive_int("width", width)
        self.particles = _positive_int("particles", particles)
        if isinstance(offline_rounds, bool) or int(offline_rounds) < 0 or int(online_rounds) < 0:
            raise UsageError("the numbers of rounds must be >= 0")
        self.offline_rounds = int(offline_rounds)
        self.online_rounds = int(online_rounds)
        self.seed = int(seed)
        self.reseed = bool(reseed)
        if not 0.0 <= float(path_greedy) <= 1.0:
            raise UsageError(f"path_greedy must be in [0, 1], got {path_greedy!r}")
        self.path_greedy = float(path_greedy)
        if path_observations not in ("uniform", "belief", "explore"):
            raise UsageError("path_observations must be 'belief', 'uniform' or 'explore', "
                             f"got {path_observations!r}")
        self.path_observations = path_observations
        if kernel not in ("numba", "numpy"):
            raise UsageError(f"kernel must be 'numba' or 'numpy', got {kernel!r}")
        if kernel == "numba":
            from planning import kernel as K

            if not K.available():  # a broken installation: say so, do not fall back silently
                raise UsageError("the planner's compiled kernel needs the numba package, which is not "
                                 "installed (it is a dependency in pyproject.toml: rerun "
                                 "scripts/bootstrap.sh); kernel='numpy' is the slower reference")
        self.kernel = kernel
        if sampling not in ("stratified", "iid"):
            raise UsageError(f"sampling must be 'stratified' or 'iid', got {sampling!r}")
        self.sampling = sampling
        self.stratified = sampling == "stratified"
        if eval_particles is None:
            eval_particles = EVAL_FACTOR * self.particles
        if isinstance(eval_particles, bool) or int(eval_particles) < 0:
            raise UsageError(f"eval_particles must be a whole number >= 0, got {eval_particles!r}")
        self.eval_particles = int(eval_particles)
        if final_particles is None:
            final_particles = FINAL_FACTOR * self.particles
        if isinstance(final_particles, bool) or int(final_particles) < 0:
            raise UsageError(f"final_particles must be a whole number >= 0, got {final_particles!r}")
        self.final_particles = int(final_particles)
        for name, value in (("refine_roots", refine_roots), ("refine_rounds", refine_rounds)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise UsageError(f"{name} must be a whole number >= 0, got {value!r}")
        self.refine_roots, self.refine_rounds = int(refine_roots), int(refine_rounds)
        self.race_batches = _positive_int("race_batches", race_batches)
        if isinstance(race_z, bool) or not isinstance(race_z, (int, float)) or not 0 <= race_z < np.inf:
            raise UsageError(f"race_z must be a number >= 0, got {race_z!r}")
        self.race_z = float(race_z)
        self.last_final: dict | None = None  # what the last final root choice did (planning/search.py)
        if pin_rank not in ("sample", "eval"):
            raise UsageError(f"pin_rank must be 'sample' or 'eval', got {pin_rank!r}")
        self.pin_rank = pin_rank
        self.alternatives = int(alternatives)
        self.elitist = bool(elitist)
        self.chains = _positive_int("chains", chains)
        self.online_chains = _positive_int("online_chains", online_chains)
        self.crossfit = bool(crossfit)
        self.fresh_particles = bool(fresh_particles)
        self.pin_chains = bool(pin_chains)
        # threads of the compiled kernel (default: the machine's cores); results do not depend on it
        self.workers = (os.cpu_count() or 1) if workers is None else _positive_int("workers", workers)
        self.model: CupsPOMDP | None = None
        self.graph: PolicyGraph | None = None
        self.world: WorldModel | None = None
        self._decision: Decision | None = None
        self._pending = 0
        self._rebuilt = False
        self.history: list[RoundResult] = []

    # ---- the Planner interface ----------------------------------------------------------
    def reset(self, world: WorldModel, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(self.seed if seed is None else seed)
        self.model = CupsPOMDP(world)
        self._geometry = _geometry(world)
        self._set_world(world)
        self._rebuild()

    def choose(self) -> Decision:
        if self.graph is None:
            raise RuntimeError("PolicyGraphPlanner.choose() before reset()")
        if self._decision is not None and self._pending == 0:
            return self._decision
        t0 = time.perf_counter()
        if self.kernel == "numba":
            from planning import kernel as K

            K.set_workers(self.workers)
        rounds = self._pending
        results = self.improve(rounds)
        model, graph = self.model, self.graph
        annotate(model, graph, self.states, self.weights,
                 random_numbers(model, self.rng, graph.horizon, len(self.states), self.stratified), self.kernel)
        plan_s = time.perf_counter() - t0
        self._decision = Decision(
            action=model.action(graph.root_action), value=graph.root_value, plan_s=plan_s, graph=graph,
            info={"rounds": rounds, "particles": self.particles, "horizon": graph.horizon,
                  "width": graph.width, "value_se": graph.value_se, "rebuilt": self._rebuilt,
                  "changed": [r.changed for r in results], "reseeded": [r.reseeded for r in results]},
        )
        return self._decision

    def update(self, action: Action, observation: Observation | None, world: WorldModel) -> None:
        if self.graph is None:
            raise RuntimeError("PolicyGraphPlanner.update() before reset()")
        geometry = _geometry(world)
        if geometry != self._geometry:
            self.model = CupsPOMDP(world)
            self._geometry = geometry
            self._set_world(world)
            self._rebuild()
            return
        model = self.model
        executed = model.action_index(action)
        self._set_world(world)
        if executed != self.graph.root_action or observation is None or action.kind == "FINISH":
            self._rebuild()
            return
        self.graph = self.graph.shift(model.obs_code(observation), self.rng, self._action_pool(),
                                      horizon=self._look_ahead())
        self._pending = self.online_rounds
        self._decision = None
        self._rebuilt = False

    def action_values(self) -> dict[Action, tuple[float, float]]:
        """Each legal action's estimated value now, with the current graph below it
        (`root_action_values`, on the current particles), and its standard error over the
        particles. Its random numbers come from a copy of the planner's generator, so asking
        changes no later plan."""
        if self.graph is None:
            raise RuntimeError("PolicyGraphPlanner.action_values() before reset()")
        model, graph = self.model, self.graph
        rng = np.random.Generator(type(self.rng.bit_generator)())
        rng.bit_generator.state = self.rng.bit_generator.state
        values, se = root_action_values(model, graph, self.states, self.weights,
                                        random_numbers(model, rng, graph.horizon, len(self.states)), with_se=True)
        return {model.action(a): (float(values[a]), float(se[a])) for a in np.flatnonzero(np.isfinite(values))}

    # ---- internals ----------------------------------------------------------------------
    def improve(self, rounds: int) -> list[RoundResult]:
        """Run improvement rounds on the current graph and belief. With `eval_particles` > 0
        the graph kept is the best one seen (the starting graph, the graph after every round
        and its root alternatives) under an independent evaluation: a fixed set of
        `eval_particles` fresh particles and random numbers, the same for every graph of this
        planning step (so they are compared on equal samples, and not on the samples they
        were optimised on)."""
        out = []
        if self.model.n_objects == 0:  # an empty table: FINISH is the only action, nothing to improve
            rounds = 0
        ev = self._evaluation_set() if self.eval_particles > 0 and rounds > 0 else None
        best = best_v = None
        seen: set[bytes] = set()
        if ev is not None:
            best, best_v = self.graph.copy(), self._evaluate(self.graph, ev)
            seen.add(graph_key(self.graph))
        chains = (self.chains if self._rebuilt else self.online_chains) if rounds > 0 and ev is not None else 1
        # chain 0 is the paper's improvement on the planner's own random stream; the other chains
        # start after it (so chain 0 is the same whatever the number of chains, and the graph kept
        # is the best under the same evaluation set of a superset of graphs)
        starts = [(self.graph, None)]
        for c in range(chains):
            if c == 1:
                start = starts[0][0]
                if self.pin_chains:  # the runner-up root actions of chain 0's graph, pinned
                    starts += self._pinned_starts(start, chains - 1, ev)
                else:  # independent chains from the same graph, each with its own random numbers
                    starts += [(start.copy(), None) for _ in range(chains - 1)]
            if c >= len(starts):
                break
            graph, pin = starts[c]
            rng = self.rng if c == 0 else self._chain_rng(c)
            for i in range(rounds):
                if self.fresh_particles and (i > 0 or c > 0):  # a fresh sample of the belief every round
                    self._set_world(self.world, rng)
                res = self._round(graph, rng, pin)
                if c == 0:
                    out.append(res)
                if ev is None:
                    continue
                alts = [] if pin is not None else root_alternatives(graph, res, ALTERNATIVE_MARGIN,
                                                                    self.alternatives)
                for g in [graph] + alts:
                    key = graph_key(g)
                    if key in seen:  # evaluated already: the same value
                        continue
                    seen.add(key)
                    v = self._evaluate(g, ev)
                    if v > best_v + TOL:
                        best, best_v = g.copy(), v
                if self.elitist and c == 0:
                    graph.actions[:], graph.next[:] = best.actions, best.next
        if best is not None and self._rebuilt and self.final_particles > 0 and self.model.n_actions > 1:
            best = self._final_root(best, ev)
        if best is not None:
            self.graph = best
        self.history.extend(out)
        self._pending = 0
        return out

    def _chain_rng(self, c: int) -> np.random.Generator:
        """Chain c's own random stream, drawn from the planner's (so the same for a seed
        whichever process runs the chain)."""
        return np.random.default_rng(self.rng.integers(2**63))

    def _pinned_starts(self, graph: PolicyGraph, n: int, ev=None) -> list[tuple[PolicyGraph, int]]:
        """Starts of the pinned chains: `graph` with the root set to the runner-up root actions
        (by `root_candidates` on the belief, or on the evaluation set `ev` with pin_rank="eval")
        and their best edges."""
        if self.pin_rank == "eval" and ev is not None:
            states, U = ev
            q, edges = root_candidates(self.model, graph, states, np.full(len(states), 1.0 / len(states)),
                                       U[: graph.horizon], self.kernel, self.crossfit)
        else:
            U = random_numbers(self.model, self.rng, graph.horizon, len(self.states), self.stratified)
            q, edges = root_candidates(self.model, graph, self.states, self.weights, U, self.kernel,
                                       self.crossfit)
        best = int(np.argmax(q))
        order = [int(a) for a in np.argsort(-q, kind="stable") if np.isfinite(q[a]) and a != best][:n]
        return [(graph.with_root(a, None if edges is None else edges[a]), a) for a in order]

    def _final_root(self, graph: PolicyGraph, ev) -> PolicyGraph:
        """The offline plan's final root choice (planning/search.py)."""
        from planning import search

        return search.final_choice(self, graph, ev)

    def _evaluation_set(self, P: int | None = None, rng: np.random.Generator | None = None):
        P = self.eval_particles if P is None else P
        rng = self.rng if rng is None else rng
        u = stratified_uniforms(rng, P, (self.model.n_objects,)) if self.stratified else None
        states = self.model.states_from_world(self.world, P, rng, dirty_p=self._dirty_p, uniforms=u)
        U = random_numbers(self.model, rng, self._look_ahead(), P, self.stratified)
        return states, U

    def _round(self, graph: PolicyGraph, rng: np.random.Generator, pin: int | None = None) -> RoundResult:
        """One of the paper's improvement rounds on `graph` (in place) with the planner's
        particles and options; `pin`: the root keeps this action."""
        return improve_round(self.model, graph, self.states, self.weights, rng,
                             reseed=self.reseed, path_greedy=self.path_greedy,
                             path_observations=self.path_observations, kernel=self.kernel,
                             stratified=self.stratified, pin=pin, crossfit=self.crossfit)

    def _sample_returns(self, graph: PolicyGraph, ev) -> np.ndarray:
        """[P] the return of every sample of `ev` = (states, U) following `graph` from the root
        (rewards summed layer by layer, then the terminal penalty: the kernel's order)."""
        states, U = ev
        if self.kernel == "numba":
            from planning import kernel as K

            return K.returns(self.model, states, U[: graph.horizon], graph)
        p = project(self.model, graph, states, np.full(len(states), 1.0 / len(states)), U[: graph.horizon])
        return p.reward.sum(0) + p.terminal

    def _evaluate(self, graph: PolicyGraph, ev) -> float:
        if self.kernel == "numba":
            return float(np.mean(self._sample_returns(graph, ev)))
        states, U = ev
        return evaluate(self.model, graph, states, np.full(len(states), 1.0 / len(states)), U[: graph.horizon])

    def _look_ahead(self) -> int:
        return max(1, min(self.horizon, self.world.steps_left))

    def _action_pool(self) -> np.ndarray:
        on = np.array([o.on_table for o in self.world.objects], dtype=bool)
        return np.nonzero(self.model.legal_mask(on))[0]

    def _set_world(self, world: WorldModel, rng: np.random.Generator | None = None) -> None:
        self.world = world
        # the belief's P(dirty) per object, once per world (the evaluation sets of this step reuse it)
        self._dirty_p = dirty_probability(world)
        rng = self.rng if rng is None else rng
        u = stratified_uniforms(rng, self.particles, (self.model.n_objects,)) if self.stratified else None
        self.states = self.model.states_from_world(world, self.particles, rng, dirty_p=self._dirty_p, uniforms=u)
        self.weights = np.full(self.particles, 1.0 / self.particles)

    def _rebuild(self) -> None:
        self.graph = PolicyGraph.random(self.model, self._look_ahead(), self.width, self.rng, self._action_pool())
        self._pending = self.offline_rounds
        self._decision = None
        self._rebuilt = True


# ---- measurement ------------------------------------------------------------------------


def step_times(world: WorldModel, *, particles: int = DEFAULT_PARTICLES, horizon: int = DEFAULT_HORIZON,
               width: int = DEFAULT_WIDTH, episodes: int = 3, seed: int = 0) -> dict:
    """Wall and CPU (process) time of `choose()` in simulated episodes (section 4.1 dynamics):
    the first decision of an episode is the offline initialisation (10 rounds), the others
    are online steps (shift + 4 rounds). Returns lists of seconds and the total rewards."""
    from planning.seeds import run_seeds
    from planning.loop import play
    from planning.simulation import SimulatedEnvironment

    out = {"offline_s": [], "offline_cpu_s": [], "online_s": [], "online_cpu_s": [], "rewards": []}
    for ep in range(episodes):
        env_seed, plan_seed = run_seeds(seed, ep)
        env = SimulatedEnvironment(world, env_seed)
        planner = ParticlePolicyGraphPlanner(horizon=horizon, width=width, particles=particles)
        for turn in play(env, planner, world, plan_seed):
            first = turn.now is None
            out["offline_s" if first else "online_s"].append(turn.choose_s)
            out["offline_cpu_s" if first else "online_cpu_s"].append(turn.choose_cpu_s)
        out["rewards"].append(env.total_reward)
    return out
