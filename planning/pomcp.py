"""POMCP (Silver and Veness 2010) on the dirty-cups generative model: a baseline planner.

UCT search over action-observation histories. Every simulation samples a state from the
current belief, descends the search tree choosing actions by UCB1, adds one new history
node where it leaves the tree, continues with a rollout policy to the end of the
look-ahead, and backs the return up along its path. The look-ahead is min(T, steps left
in the episode) steps and charges the terminal penalty (`CupsPOMDP.terminal_value`) at
its end, exactly as the policy-graph planner and the exact solver do. The model is
`planning.pomdp.CupsPOMDP`, used only through its generative `step`.

Choices where the POMCP paper or the project's spec is silent (all parameters):

- Batched simulations. Single-particle Python simulations cost ~170 us per model step,
  a batch of 64 costs ~5 us per simulation, so `batch` simulations run side by side:
  at each depth every simulation still in the tree picks its action by UCB1 at its own
  node (simulations sharing a node pick one after another with "virtual visits", so a
  batch spreads over the node's actions as sequential UCT would), then ONE vectorised
  `step` advances the whole batch, rollouts included; the returns are backed up after
  the batch. `batch=1` is textbook sequential POMCP.
- The belief at the root is sampled from the world model handed to `reset` / `update`,
  not from the particles a previous search left at the node: in this model the world
  model is the exact sufficient statistic of the history (locations, grasp counts and
  the observation memory are observed; dirtiness is independent per object given the
  memory, `model.dirty_probability`), so this is exact, never runs out of particles,
  and follows the world the Drake loop's perception reports. Every history node still
  keeps its POMCP particle belief (the states the simulations brought to it; only the
  dirtiness varies inside a node, the rest of the state is fixed by the history), see
  `node_belief`; it is what the search believed about that history.
- `choose()` called twice without an `update` searches on (more simulations on the same tree).
- A world after `update` with other objects, occlusions, parameters or rewards (the Drake
  loop's perception may report them) compiles a new model and starts a new tree.
- Tree reuse: after the real (action, observation) the matching child becomes the root,
  with its statistics, if it exists and its history state agrees with the new world
  model (same locations, grasp counts and memory); otherwise the tree is rebuilt. The
  reused statistics were gathered for a look-ahead one step shorter (the rolling horizon
  extends one layer deeper); new simulations dilute them.
- Rollout policy `random` (default): uniformly random among the legal actions (FINISH,
  LIFT and WASH of objects on the table). `finish` ends the rollout at once (the leaf is
  valued by the terminal penalty, as if the episode ended there). `heuristic`: the domain
  rollout policy peers are usually run with, the paper's greedy heuristic with grasp history
  (`planning.heuristics.heuristic_actions`: WASH the object the simulated history has seen
  dirty with the highest grasp probability, FINISH when none) in every rollout state; the
  experiment's `pomcp-heuristic` rows use it (docs/planner.md has the comparison).
- UCB1 with exploration constant `exploration` (default 10.0, about the spread of one WASH's
  rewards, +5 / -10); untried legal actions first, in random order. The chosen action is
  the root action with the highest mean return (ties to the lower action index); its value
  is the Decision's value. Measured (60 paired runs per setting, 2000 simulations, seed 0):
  on eight-cups c = 5 / 10 / 20 with random rollouts gave 9.7 / 9.5 / 8.1 mean total reward
  and with `finish` rollouts 10.2 / 9.9 / 8.0 (differences to c = 5 random within +-1.8, only
  c = 20 about significantly worse); on worked-example all settings gave -3.2 to -3.35.
  The mean-return backup makes UCT slow to find a narrow good branch: on worked-example
  the exact optimum LIFT:front is found reliably only from about 20 000 simulations (2000 are
  not enough, so POMCP there mostly FINISHes); a clean cup hiding two (tests) needs c = 20
  and ~60 000.
- Budget: `simulations` (default `DEFAULT_SIMULATIONS` when there is no time budget) and/or
  `time_budget_s` (wall time of the search in `choose`; checked after each batch, at
  least one batch runs). With a simulation count alone the search is deterministic for
  a seed; with a time budget the number of simulations depends on the machine.
"""

from __future__ import annotations

import time

import numpy as np

from planning.actions import Action, Observation
from planning.errors import UsageError
from planning.heuristics import heuristic_actions
from planning.model import dirty_probability
from planning.planner import Decision
from planning.pomdp import CupsPOMDP, States
from planning.world import WorldModel

DEFAULT_SIMULATIONS = 2000
DEFAULT_EXPLORATION = 10.0
DEFAULT_BATCH = 64
ROLLOUTS = ("random", "finish", "heuristic")


class SearchTree:
    """History nodes as rows of arrays: per node and action the visit count and the sum of
    returns; children in a dict keyed by (node, action, observation)."""

    def __init__(self, n_actions: int, n_obs: int, capacity: int = 1024):
        self.A, self.O = n_actions, n_obs
        self.size = 0
        self.visits = np.zeros((capacity, n_actions), dtype=np.int64)
        self.value_sum = np.zeros((capacity, n_actions))
        self.legal = np.zeros((capacity, n_actions), dtype=bool)
        self.children: dict[int, int] = {}
        self.history: list[States | None] = []  # per node: one state with the node's history
        self._belief_nodes: list[np.ndarray] = []  # particle belief: node id per particle ...
        self._belief_dirty: list[np.ndarray] = []  # ... and its dirtiness row

    def add(self, legal: np.ndarray, history_state: States | None) -> int:
        if self.size == len(self.visits):
            grow = len(self.visits)
            self.visits = np.concatenate([self.visits, np.zeros((grow, self.A), dtype=np.int64)])
            self.value_sum = np.concatenate([self.value_sum, np.zeros((grow, self.A))])
            self.legal = np.concatenate([self.legal, np.zeros((grow, self.A), dtype=bool)])
        node = self.size
        self.legal[node] = legal
        self.history.append(history_state)
        self.size += 1
        return node

    def key(self, node, action, obs):
        return (node * self.A + action) * self.O + obs

    def q(self, node: int) -> np.ndarray:
        n = self.visits[node]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 0, self.value_sum[node] / np.maximum(n, 1), np.nan)

    def add_particles(self, nodes: np.ndarray, dirty: np.ndarray) -> None:
        if len(nodes):
            self._belief_nodes.append(nodes)
            self._belief_dirty.append(dirty)

    def particles(self, node: int) -> np.ndarray:
        """The dirtiness rows of the particles that simulations brought to `node`."""
        if not self._belief_nodes:
            return np.zeros((0, 0), dtype=bool)
        nodes = np.concatenate(self._belief_nodes)
        dirty = np.concatenate(self._belief_dirty)
        self._belief_nodes, self._belief_dirty = [nodes], [dirty]
        return dirty[nodes == node]


class POMCPPlanner:
    """POMCP behind the common planner interface (`planning.planner.Planner`)."""

    name = "pomcp"

    def __init__(self, horizon: int = 3, simulations: int | None = None,
                 time_budget_s: float | None = None, exploration: float = DEFAULT_EXPLORATION,
                 seed: int = 0, rollout: str = "random", batch: int = DEFAULT_BATCH,
                 reuse: bool = True):
        if int(horizon) != horizon or horizon < 1:
            raise UsageError(f"pomcp: horizon must be a whole number >= 1, got {horizon!r}")
        if simulations is not None and (int(simulations) != simulations or simulations < 1):
            raise UsageError(f"pomcp: simulations must be a whole number >= 1, got {simulations!r}")
        if time_budget_s is not None and not (np.isfinite(time_budget_s) and time_budget_s > 0):
            raise UsageError(f"pomcp: time_budget_s must be a positive number of seconds, got {time_budget_s!r}")
        if not (np.isfinite(exploration) and exploration >= 0):
            raise UsageError(f"pomcp: exploration must be >= 0, got {exploration!r}")
        if rollout not in ROLLOUTS:
            raise UsageError(f"pomcp: unknown rollout policy {rollout!r} (choose from {', '.join(ROLLOUTS)})")
        if int(batch) != batch or batch < 1:
            raise UsageError(f"pomcp: batch must be a whole number >= 1, got {batch!r}")
        self.horizon = int(horizon)
        self.time_budget_s = None if time_budget_s is None else float(time_budget_s)
        if simulations is None and self.time_budget_s is None:
            simulations = DEFAULT_SIMULATIONS
        self.simulations = None if simulations is None else int(simulations)
        self.exploration = float(exploration)
        self.rollout = rollout
        self.batch = int(batch)
        self.reuse = bool(reuse)
        self.seed = seed
        self.world: WorldModel | None = None
        self.model: CupsPOMDP | None = None
        self.tree: SearchTree | None = None
        self.root: int | None = None
        self._reused = False

    # ---- the planner interface ----------------------------------------------------------
    def reset(self, world: WorldModel, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(self.seed if seed is None else seed)
        self.world = world
        self.model = CupsPOMDP(world)
        self._new_tree()

    def choose(self) -> Decision:
        if self.world is None:
            raise RuntimeError("POMCPPlanner.choose() before reset()")
        t0 = time.perf_counter()
        m, world = self.model, self.world
        depth = min(self.horizon, world.steps_left)
        base = m.states_from_world(world, 1, self.rng)
        if depth == 0:  # the episode is over: nothing left to plan
            return Decision(Action("FINISH"), float(m.terminal_value(base)[0]), time.perf_counter() - t0,
                            info={"simulations": 0, "depth": 0, "nodes": self.tree.size, "reused": self._reused,
                                  "root_visits": {}, "q": {}, "rollout": self.rollout,
                                  "exploration": self.exploration})
        p_dirty = dirty_probability(world)
        tree, root = self.tree, self.root
        if root is None:
            root = self.root = tree.add(m.legal_mask(base.on_table[0]), base)
        done = 0
        while True:
            n = self.batch if self.simulations is None else min(self.batch, self.simulations - done)
            if n <= 0:
                break
            self._simulate(base, p_dirty, n, depth)
            done += n
            if self.time_budget_s is not None and time.perf_counter() - t0 >= self.time_budget_s:
                break
        q = tree.q(root)
        legal = tree.legal[root] & (tree.visits[root] > 0)
        best = int(np.flatnonzero(legal)[np.argmax(q[legal])])
        plan_s = time.perf_counter() - t0
        info = {
            "simulations": done,
            "depth": depth,
            "nodes": tree.size,
            "reused": self._reused,
            "root_visits": {str(m.action(a)): int(tree.visits[root, a]) for a in np.flatnonzero(tree.legal[root])},
            "q": {str(m.action(a)): float(q[a]) for a in np.flatnonzero(legal)},
            "rollout": self.rollout,
            "exploration": self.exploration,
        }
        return Decision(m.action(best), float(q[best]), plan_s, graph=None, info=info)

    def update(self, action: Action, observation: Observation | None, world: WorldModel) -> None:
        if self.world is None:
            raise RuntimeError("POMCPPlanner.update() before reset()")
        if _geometry(world) != _geometry(self.world):  # other objects or occlusions: a new model
            self.reset(world, int(self.rng.integers(2**63)))
            return
        m, tree, root = self.model, self.tree, self.root
        self.world = world
        self._reused = False
        if self.reuse and root is not None and observation is not None and action.kind != "FINISH":
            child = tree.children.get(tree.key(root, m.action_index(action), m.obs_code(observation)))
            if child is not None and _same_history(tree.history[child], m.states_from_world(world, 1, self.rng)):
                self.root = child
                self._reused = True
                return
        self._new_tree()

    # ---- inspection -----------------------------------------------------------------------
    def node_belief(self, node: int | None = None) -> dict:
        """The POMCP particle belief of a history node (default: the root): the number of
        particles the simulations brought to it and P(dirty) per object."""
        node = self.root if node is None else node
        d = self.tree.particles(node)
        return {"particles": int(len(d)),
                "p_dirty": d.mean(0) if len(d) else np.full(self.model.n_objects, np.nan)}

    # ---- the search -------------------------------------------------------------------------
    def _new_tree(self) -> None:
        self.tree = SearchTree(self.model.n_actions, self.model.n_obs)
        self.root = None
        self._reused = False

    def _sample(self, base: States, p_dirty: np.ndarray, n: int) -> States:
        """n states from the belief: the history part of `base`, dirtiness sampled per object."""
        rows = np.zeros(n, dtype=np.int64)
        s = base.take(rows)
        s.dirty = self.rng.random((n, self.model.n_objects)) < p_dirty[None, :]
        return s

    def _ucb(self, nodes: np.ndarray, extra: np.ndarray, virtual: np.ndarray) -> np.ndarray:
        """UCB1 scores [len(nodes), A, V]: for V virtual extra visits v = 0..V-1 of each action,
        log of the node's visits counted with `extra` pending simulations. Untried legal
        actions score above every tried one (in random order), illegal ones -inf."""
        tree, c = self.tree, self.exploration
        n_a = tree.visits[nodes].astype(float)  # [G, A]
        q = np.where(n_a > 0, tree.value_sum[nodes] / np.maximum(n_a, 1.0), 0.0)
        log_n = np.log(np.maximum(n_a.sum(1) + extra, 1.0))[:, None, None]
        n_v = n_a[:, :, None] + virtual[None, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            score = q[:, :, None] + c * np.sqrt(log_n / n_v)
        untried = n_v == 0
        score[untried] = 1e12 + self.rng.random(int(untried.sum()))
        score[~tree.legal[nodes]] = -np.inf
        return score

    def _select(self, nodes: np.ndarray) -> np.ndarray:
        """UCB1 actions for simulations at `nodes` (one each); the visits are counted at once.

        k simulations at one node choose as k sequential UCT simulations would if the
        returns came in only afterwards ("virtual visits"): each counts the earlier picks as
        visits with unchanged means. Because a score only falls with more visits, that greedy
        sequence is the k best entries of the table score[action, v] (v = 0..k-1 extra
        visits), taken here in one step (with log N fixed at the group's end count)."""
        tree = self.tree
        out = np.empty(len(nodes), dtype=np.int64)
        order = np.argsort(nodes, kind="stable")
        uniq, start, count = np.unique(nodes[order], return_index=True, return_counts=True)
        single = count == 1
        if single.any():  # one simulation at the node: plain UCB1, vectorised over nodes
            g = uniq[single]
            a = np.argmax(self._ucb(g, np.ones(len(g)), np.zeros(1))[:, :, 0], axis=1)
            out[order[start[single]]] = a
            tree.visits[g, a] += 1
        for node, s0, cnt in zip(uniq[~single].tolist(), start[~single].tolist(), count[~single].tolist()):
            score = self._ucb(np.array([node]), np.array([cnt]), np.arange(cnt, dtype=float))[0]
            flat = np.argpartition(-score.ravel(), cnt - 1)[:cnt]
            picks = np.bincount(flat // cnt, minlength=tree.A)
            out[order[s0:s0 + cnt]] = np.repeat(np.arange(tree.A), picks)
            tree.visits[node] += picks
        return out

    def _rollout_actions(self, states: States, rows: np.ndarray) -> np.ndarray:
        if self.rollout == "finish":
            return np.zeros(len(rows), dtype=np.int64)
        if self.rollout == "heuristic":
            return heuristic_actions(self.model, states, rows, history=True)
        on = states.on_table[rows] & self.model.feasible
        legal = np.concatenate([np.ones((len(rows), 1), dtype=bool), on, on], axis=1)
        k = np.floor(self.rng.random(len(rows)) * legal.sum(1)).astype(np.int64)
        return np.argmax(np.cumsum(legal, axis=1) > k[:, None], axis=1)

    def _simulate(self, base: States, p_dirty: np.ndarray, n: int, depth: int) -> None:
        m, tree = self.model, self.tree
        states = self._sample(base, p_dirty, n)
        node = np.full(n, self.root, dtype=np.int64)
        in_tree = np.ones(n, dtype=bool)
        rewards = np.zeros((n, depth))
        path = []  # per depth: (depth, simulation rows, nodes, actions) of the in-tree steps
        for d in range(depth):
            live = ~states.done
            if not live.any():
                break
            actions = np.zeros(n, dtype=np.int64)
            t_rows = np.flatnonzero(live & in_tree)
            r_rows = np.flatnonzero(live & ~in_tree)
            if t_rows.size:
                actions[t_rows] = self._select(node[t_rows])
                path.append((d, t_rows, node[t_rows], actions[t_rows]))
            if r_rows.size:
                actions[r_rows] = self._rollout_actions(states, r_rows)
            states, obs, rew = m.step(states, actions, m.random_numbers(self.rng, n))
            rewards[:, d] = rew  # finished simulations get 0 from `step`
            if not t_rows.size:
                continue
            # move the in-tree simulations to their child history nodes (one new node each)
            go = t_rows[actions[t_rows] != 0]  # FINISH ends a history
            in_tree[t_rows[actions[t_rows] == 0]] = False
            if d + 1 == depth or not go.size:
                in_tree[go] = False
                continue
            keys = ((node[go] * tree.A + actions[go]) * tree.O + obs[go]).tolist()
            for row, key in zip(go.tolist(), keys):
                child = tree.children.get(key)
                if child is None:
                    h = states.take([row])
                    child = tree.add(m.legal_mask(h.on_table[0]), h)
                    tree.children[key] = child
                    in_tree[row] = False  # the rollout starts at the new node
                node[row] = child
            tree.add_particles(node[go], states.dirty[go])
        ret = np.cumsum((rewards[:, ::-1]), axis=1)[:, ::-1] + m.terminal_value(states)[:, None]
        for d, rows, nodes, acts in path:
            np.add.at(tree.value_sum, (nodes, acts), ret[rows, d])


def _geometry(world: WorldModel):
    """What the compiled model depends on besides the history: objects, occlusion, feasibility,
    parameters."""
    return world.geometry_key()


def _same_history(a: States, b: States) -> bool:
    """Do two single states share the observed part (locations, grasp counts, memory)?"""
    return (np.array_equal(a.on_table, b.on_table) and np.array_equal(a.n_succ, b.n_succ)
            and np.array_equal(a.n_fail, b.n_fail) and np.array_equal(a.memory, b.memory)
            and np.array_equal(a.done, b.done))
