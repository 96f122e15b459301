"""Policy-graph improvement with particles: the paper's online POMDP planner (section 3.2).

The method is cut along the paper's words (and laurimi/npgi's files):

- `project` - the forward pass: the particle belief is pushed through the graph; every
  particle keeps its weight and, at each layer, sits at the node its sampled observations
  led it to, so each node gets particles in proportion to its visiting probability.
- `improve_nodes` - the backward pass for one layer (Bai et al. 2011, Algorithm 1): for
  every candidate action, every particle of the node is stepped once; from the sampled next
  state, V(s', q') is estimated for EVERY node q' of the next layer by simulating the
  current graph from q' to the end of the look-ahead (terminal penalty at the end); per
  observation the best q' is chosen, then the best action; the change is kept only if it
  does not lower the node's value on the same samples (monotonic acceptance). The
  (particle, action, next node) rows are `RowStates`: edits of the layer's particles that
  cost O(1) in the number of objects n to copy, so a round costs O(n) (2 n + 1 actions), not
  O(n^2) (bitwise the same results as copying full states, `tests/test_rowstates.py`).
- `reseed_redundant` - nodes of a layer that are unreached, or that have the same action and
  edges as another node (their in-edges are redirected to the twin, which does not change
  the graph's value), get a new belief reached by a random action-observation path from the
  root belief (`ParticleBelief.update`) and are re-optimised for it.
- `improve_round` = `project` + backward pass over the layers, last to first.
- `PolicyGraphPlanner` - the `pomdp` planner: 10 rounds for the first belief, then online
  `update` shifts the graph along the real observation's edge and runs 4 rounds.

Common random numbers: a round draws one array U[t, j] of uniforms per layer t and particle
j; particle j uses U[t, j] for its step at layer t whatever node it is at, and the
simulations from every candidate next node use the same U[t+1:, j]. A candidate (action,
edges) at node q is therefore valued on exactly the samples with which the forward pass
values the changed graph, so no accepted change lowers the graph's estimated value under U
(`test_pgi` checks this).

Choices where the paper is silent:
- Candidate actions of a node: FINISH and LIFT/WASH of every object on the table in at least
  one of the node's particles, plus the node's current action (so that keeping it is always
  possible). At the root only legal actions are candidates (the root's particles all share
  the real locations); a root whose action became illegal is replaced unconditionally.
- Ties (within 1e-12) keep the current action and the current edge; edges for observations
  no particle produced keep their current target.
- A re-seeded node gets max(16, particles // width) particles resampled from the belief at
  the end of a random path of LIFT/WASH actions (FINISH is not used: a finished belief has
  nothing left to optimise). The paper says
  "random action-observation path"; by default the path's actions are uniform draws (the
  paper's and npgi's choice). Uniform draws sometimes leave the first graph on eight-cups in a
  poor local optimum (a node for "after the two sure dirty cups are washed" is rarely seeded),
  so an extension is offered behind an option: with weight `path_greedy` an action is drawn
  from a softmax (temperature PATH_TEMPERATURE reward units) of its expected one-step gain.
  Over whole episodes it made no significant difference (re-planning repairs a poor first
  plan), so the default stays the paper's (`path_greedy=0`).
  How the path's observations are drawn (`path_observations`, the paper is silent):
  "belief" samples them from the belief; "uniform" draws them uniformly among those the
  belief can produce after the action; "explore" (the default) re-seeds UNREACHED nodes with
  uniform observations and DUPLICATE nodes with belief-sampled ones. Sampling from the belief
  starves rare but decisive beliefs: on the Drake capture of dirty-behind-clean the belief
  "front cup lifted, back cup seen dirty" has probability ~0.05 on a sampled path, and when
  the first forward pass ends at FINISH every node below the root is unreached. Measured on
  300 planner seeds each (T = 3, W = 3, 200 particles, 10 offline rounds), first action not
  the optimal LIFT of the front cup: belief 8 and 7 (the Drake capture and the built-in
  world), uniform 0 and 0, explore 1 and 1. On tiny worlds at T = 2, W = 5 (16 seeds x 3
  worlds, exact oracle) uniform missed the optimum by more than 0.05 in 4 of 48 cases,
  belief and explore in 0. docs/planner.md has the numbers.
- The reported value and the node statistics come from a final forward pass with fresh
  random numbers (not those the rounds optimised on), so the estimate is not biased upward by
  the optimisation; `value_se` is its standard error over the particles.
- Search additions of issue 16 (the improvement round above is unchanged; docs/planner.md
  measures them against the exact optimum with `dishbot bench optimality`): every graph a
  planning step produces (the start, after every round, root alternatives) valued on one independent evaluation set
  of EVAL_FACTOR x particles and the best kept; in the offline planning a second chain, after
  the first, with the root pinned to the first chain's runner-up root action; at the end of the
  offline planning a final root choice: the kept graph and, for every legal root action, the
  graph with that root and its best edges (chosen on the evaluation set), all valued on one
  fresh set of FINAL_FACTOR x particles with common random numbers (drawn from a jump of the
  planner's stream, so the plans after it are unchanged where it keeps the graph), with pinned
  refinement rounds for the best few roots and paired racing of the close candidates on further
  samples (planning/search.py). Stratified
  (Latin-hypercube) particles and common random numbers, `sampling="stratified"`, are an
  option, off by default: on the section 4.1 experiment they cost reward (docs/planner.md).
- `workers`: threads of the compiled kernel (planning/kernel.py); the results are the same for
  any number (each row writes only its own outputs; reductions are serial).
- The look-ahead is min(horizon, world.steps_left), at least 1.
- The belief after a real step is sampled afresh from the world model (the attribute
  probability of the real history, `CupsPOMDP.states_from_world`).
- Rounds run lazily in `choose()` (10 after `reset`, 4 after `update`), so a Decision's
  `plan_s` is the planning time of that decision; `choose()` twice returns the same decision.
- An executed action other than the root's (an operator override), a missing observation,
  or a world whose objects or geometry changed rebuilds the graph from scratch and runs the
  offline number of rounds.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from planning.policy_graph import PolicyGraph
from planning.pomdp import CupsPOMDP, RowStates, States, effective_sample_size, systematic_resample

DEFAULT_PARTICLES = 200
DEFAULT_HORIZON = 3
DEFAULT_WIDTH = 3
OFFLINE_ROUNDS = 10
ONLINE_ROUNDS = 4
TOL = 1e-12
SIMULATE_CHUNK = 16384  # rows per batch in `simulate` (measured: larger batches cost more per row)
PATH_GREEDY = 0.0  # share of the greedy softmax in the actions of re-seeding paths (0: the paper's uniform paths)
PATH_OBSERVATIONS = "explore"  # how a re-seeding path's observations are drawn: "explore" | "uniform" | "belief"
PATH_TEMPERATURE = 1.0  # its temperature, in reward units
SAMPLING = "iid"  # "iid" | "stratified" (Latin-hypercube particles and common random numbers): the
#   stratified samples are closer to the optimum on tiny worlds but lose 0.5-0.7 reward per episode
#   in the section 4.1 experiment (docs/planner.md, "Ablation of the search changes")
EVAL_FACTOR = 5  # the independent evaluation that keeps the best graph: EVAL_FACTOR x particles (0: off)
ALTERNATIVES = 3  # root alternatives evaluated after each round
FINAL_FACTOR = 100  # the offline plan's final root choice: every legal root action (best edges on the
#                   evaluation set) valued on FINAL_FACTOR x particles fresh samples (0: off)
REFINE_ROOTS = 3  # ... the final choice's pinned refinement: the best REFINE_ROOTS root actions on the fresh samples
REFINE_ROUNDS = 5  # (the kept root included) each get REFINE_ROUNDS improvement rounds with the root pinned (planning/search.py)
RACE_BATCHES = 8  # ... and its racing: up to RACE_BATCHES batches of final_particles paired samples while the
RACE_Z = 2.0  # best candidates are within RACE_Z standard errors of their paired difference
ALTERNATIVE_MARGIN = 1.0  # ... among the candidates within this in-sample value of the best
ELITIST = False  # continue each round from the best graph so far
CROSSFIT = False  # choose a node's action by cross-fitted values (edges chosen on one half, valued on the other)
FRESH_PARTICLES = False  # every round draws a fresh sample of the belief (else one sample per planning step)
PIN_RANK = "sample"  # the pinned chains' runner-ups ranked on "sample" (the planner's particles) | "eval" (the evaluation set)
PIN_CHAINS = True  # the extra chains pin the root to runner-up actions (else: free chains, other random numbers)
CHAINS = 2  # improvement chains of the offline planning (after reset or a rebuild): 1 free + (CHAINS - 1)
#            with the root pinned to a runner-up root action (issue 16: measured in docs/planner.md)
ONLINE_CHAINS = 1  # ... and of an online step (shift + ONLINE_ROUNDS; more would cost its 25 ms budget)


# ---- random numbers ---------------------------------------------------------------------


def random_numbers(model: CupsPOMDP, rng: np.random.Generator, horizon: int, n: int,
                   stratified: bool = False) -> np.ndarray:
    """Common random numbers for a round: U[t, j] are particle j's uniforms at layer t.
    `stratified`: each column U[t, :, c] is a Latin-hypercube sample, (perm(j) + v_j) / n with
    a random permutation and v_j uniform: every U[t, j, c] is still uniform on [0, 1) (the
    samples stay unbiased), but the n values cover [0, 1) evenly, so the share of particles
    whose grasp succeeds (or whose dirt is seen) is within 1/n of its probability."""
    if not stratified:
        return rng.random((horizon, n, 1 + model.k))
    return stratified_uniforms(rng, n, (horizon, 1 + model.k)).transpose(1, 0, 2).copy()


def stratified_uniforms(rng: np.random.Generator, n: int, shape=()) -> np.ndarray:
    """[n, *shape] uniforms, each column a Latin-hypercube sample of n strata (see
    `random_numbers`)."""
    cols = int(np.prod(shape, dtype=np.int64))
    perm = np.argsort(rng.random((cols, n)), axis=1)
    u = (perm + rng.random((cols, n))) / n
    return u.T.reshape((n, *shape))


# ---- forward pass -----------------------------------------------------------------------


@dataclass
class Projection:
    """The particle belief projected through a graph (the forward pass)."""

    states: list[States]  # states[t]: the particles at layer t, before acting
    node: np.ndarray  # [T, P] node of each particle at layer t
    reward: np.ndarray  # [T, P] reward of the step at layer t
    obs: np.ndarray  # [T, P] observation code of the step at layer t
    final: States  # after the last step
    terminal: np.ndarray  # [P] terminal penalty after the last step
    weights: np.ndarray  # [P]

    def returns(self) -> np.ndarray:
        """[T, P] sum of the rewards from layer t on, terminal penalty included."""
        g = np.cumsum(self.reward[::-1], axis=0)[::-1] + self.terminal[None, :]
        return g

    @property
    def value(self) -> float:
        return float(self.weights @ (self.reward.sum(0) + self.terminal))


def project(model: CupsPOMDP, graph: PolicyGraph, states: States, weights: np.ndarray,
            U: np.ndarray, kernel: str = "numpy") -> Projection:
    """Forward pass: every particle starts at the root and follows the graph (weights kept).
    `kernel="numba"` steps the particles with the compiled model (bitwise the same)."""
    if kernel == "numba":  # all layers in one compiled call
        from planning import kernel as K

        layers, node, reward, obs = K.project(model, graph, states, U)
        return Projection(layers[:-1], node, reward, obs, layers[-1], model.terminal_value(layers[-1]), weights)
    step = model.step
    T, P = graph.horizon, len(states)
    node = np.zeros((T, P), dtype=np.int64)
    reward = np.zeros((T, P))
    obs = np.zeros((T, P), dtype=np.int64)
    layers = []
    s = states
    for t in range(T):
        layers.append(s)
        s, obs[t], reward[t] = step(s, graph.actions[t, node[t]], U[t])
        if t < T - 1:
            node[t + 1] = graph.next[t][node[t], obs[t]]
    return Projection(layers, node, reward, obs, s, model.terminal_value(s), weights)


def simulate(model: CupsPOMDP, graph: PolicyGraph, states: States, nodes: np.ndarray, layer: int,
             U: np.ndarray, pid: np.ndarray) -> np.ndarray:
    """Return of each row when it follows the graph from node `nodes[row]` of `layer` to the
    end of the look-ahead (terminal penalty included); row uses the random numbers U[:, pid].
    `states` is consumed: its arrays are reused for the rollout (pass a temporary).
    Rows are independent, so a large batch runs in chunks of SIMULATE_CHUNK rows (the same
    results; the chunks' temporaries stay in the CPU caches)."""
    if len(states) > SIMULATE_CHUNK:
        return np.concatenate([
            simulate(model, graph, states.take(slice(i, i + SIMULATE_CHUNK)), nodes[i:i + SIMULATE_CHUNK],
                     layer, U, pid[i:i + SIMULATE_CHUNK])
            for i in range(0, len(states), SIMULATE_CHUNK)])
    total = np.zeros(len(states))
    live = np.nonzero(~states.done)[0]  # finished particles earn nothing more (terminal 0)
    s = states
    if live.size < len(states):
        s, nodes, pid = states.take(live), nodes[live], pid[live]
    for t in range(layer, graph.horizon):
        # `states` is the caller's temporary, and every later `s` is this loop's own
        s, o, r = model.step(s, graph.actions[t, nodes], U[t][pid], inplace=True)
        total[live] += r
        if t < graph.horizon - 1:
            keep = np.nonzero(~s.done)[0]
            if keep.size < len(live):
                s, o, nodes, pid, live = s.take(keep), o[keep], nodes[keep], pid[keep], live[keep]
            nodes = graph.next[t][nodes, o]
    total[live] += model.terminal_value(s)
    return total


def annotate(model: CupsPOMDP, graph: PolicyGraph, states: States, weights: np.ndarray,
             U: np.ndarray, kernel: str = "numpy") -> Projection:
    """Forward pass that stores the per-node and per-edge statistics on the graph."""
    proj = project(model, graph, states, weights, U, kernel)
    T, W, N, nO = graph.horizon, graph.width, model.n_objects, model.n_obs
    P = len(states)
    G = proj.returns()
    visit = np.zeros((T, W))
    value = np.zeros((T, W))
    p_dirty = np.zeros((T, W, N))
    p_grasp = np.zeros((T, W, N))
    p_table = np.zeros((T, W, N))
    joint = np.zeros((max(T - 1, 0), W, nO))
    rows = np.repeat(np.arange(P), N)
    tgt = np.tile(np.arange(N), P)
    for t in range(T):
        nd, s = proj.node[t], proj.states[t]
        visit[t] = np.bincount(nd, weights=weights, minlength=W)
        value[t] = np.bincount(nd, weights=weights * G[t], minlength=W)
        Z = np.zeros((W, P))
        Z[nd, np.arange(P)] = weights
        if kernel == "numba":
            from planning import kernel as K

            pg = K.grasp_probabilities(model, s)
        else:
            pg = model.grasp_prob(s, rows, tgt).reshape(P, N) * s.on_table
        with np.errstate(invalid="ignore", divide="ignore"):
            inv = np.where(visit[t] > 0, 1.0 / visit[t], 0.0)[:, None]
        p_dirty[t] = Z @ s.dirty * inv
        p_grasp[t] = Z @ pg * inv
        p_table[t] = Z @ s.on_table * inv
        if t < T - 1:
            joint[t] = np.bincount(nd * nO + proj.obs[t], weights=weights, minlength=W * nO).reshape(W, nO)
    graph.visit, graph.value = visit, value
    graph.p_dirty, graph.p_grasp, graph.p_on_table = p_dirty, p_grasp, p_table
    graph.edge_joint = joint
    with np.errstate(invalid="ignore", divide="ignore"):
        graph.edge_prob = np.where(visit[:-1, :, None] > 0, joint / np.where(visit[:-1, :, None] > 0, visit[:-1, :, None], 1.0), 0.0)
    wn = weights / weights.sum()
    graph.value_se = float(np.sqrt(np.sum(wn**2 * (G[0] - wn @ G[0]) ** 2)))
    graph.particles = P
    return proj


# ---- backward pass ----------------------------------------------------------------------


def row_values(model: CupsPOMDP, graph: PolicyGraph, t: int, states: States, j: np.ndarray, aa: np.ndarray,
               pid: np.ndarray, U: np.ndarray, kernel: str = "numba"):
    """The rows of `improve_nodes`: particle states[j[r]] takes action aa[r] at layer t with
    the random numbers U[t, pid[r]]. Returns (obs[R], reward[R], val[R, W']): val[r, c] is
    the return from node c of layer t + 1 following the graph (W' = W), or at the last layer
    the terminal penalty after the step (W' = 1). `kernel="numba"` runs the compiled,
    multi-threaded loop (planning/kernel.py), "numpy" the reference implementation (RowStates
    and `simulate`); they give bitwise the same numbers."""
    T, W, N = graph.horizon, graph.width, model.n_objects
    if kernel == "numba":
        from planning import kernel as K

        return K.values(model, states, j, aa, pid, t, U, graph)
    # rows (particle, candidate action) as edits of the layer's particles: O(1) per row in n
    own = np.where(aa == 0, -1, (aa - 1) % N)
    s1, o, r = model.step(RowStates.of(states, j, own, model.k * (T - t), states.dirty_left()),
                          aa, U[t][pid], inplace=True)
    if t == T - 1:
        return o, r, model.terminal_value(s1)[:, None]
    n = len(j)
    rep = np.repeat(np.arange(n), W)
    start = np.tile(np.arange(W), n)
    return o, r, simulate(model, graph, s1.take(rep), start, t + 1, U, pid[rep]).reshape(n, W)


def improve_nodes(model: CupsPOMDP, graph: PolicyGraph, t: int, states: States, node: np.ndarray,
                  weight: np.ndarray, pid: np.ndarray, U: np.ndarray, mask: np.ndarray,
                  kernel: str = "numba", table: dict | None = None, pin: int | None = None,
                  crossfit: bool = False) -> np.ndarray:
    """Improve the nodes `mask` of layer t for the particles `states` (at nodes `node`, with
    weights `weight`, random numbers U[:, pid]); all candidate actions of all these nodes and
    all next-layer nodes are simulated in one batch (`row_values`). Changes the graph in place
    and returns a bool array: which nodes changed. `table` (a dict, optional) receives the
    values of every candidate, "Q" [W, actions] (-inf for non-candidates; with the best edges
    per action), and those edges, "edges" [W, actions, observations] (None at the last layer),
    as they were before the changes. `pin` (layer 0 only): the root keeps this action (its
    edges are still improved)."""
    if kernel == "numba" and not crossfit:  # the same operations in three compiled calls (kernel.py)
        from planning import kernel as K

        return K.improve_nodes(model, graph, t, states, node, weight, pid, U, mask, table, pin)
    T, W, nA, nO, N = graph.horizon, graph.width, model.n_actions, model.n_obs, model.n_objects
    changed = np.zeros(W, dtype=bool)
    sel = np.nonzero(mask[node] & (weight > 0))[0]
    if sel.size == 0:
        return changed
    nd = node[sel]
    # objects on the table in at least one particle of each node
    on_any = np.bincount((nd[:, None] * N + np.arange(N)[None, :]).ravel(), weights=states.on_table[sel].ravel(),
                         minlength=W * N).reshape(W, N) > 0
    cand = np.zeros((W, nA), dtype=bool)
    cand[:, 0] = True
    cand[:, 1:1 + N] = on_any & model.feasible
    cand[:, 1 + N:] = on_any & model.feasible
    old = graph.actions[t].copy()
    if t > 0:
        cand[np.arange(W), old] = True
    elif pin is not None:
        cand[0] = False
        cand[0, pin] = True
    cand &= mask[:, None]

    jj, aa = np.nonzero(cand[nd])
    j = sel[jj]
    o, r, vals = row_values(model, graph, t, states, j, aa, pid[j], U, kernel)
    q, w = node[j], weight[j]
    qa = q * nA + aa
    last = t == T - 1
    # sums per (node, action) and, before the last layer, per (node, action, observation, fold)
    fold = pid[j] & 1 if crossfit else np.zeros(len(j), dtype=np.int64)
    gkey = qa if last else (qa * nO + o) * 2 + fold
    n_g = W * nA if last else W * nA * nO * 2
    if kernel == "numba":
        from planning import kernel as K

        R, G = K.sums(qa, gkey, w, r, vals, W * nA, n_g)
    else:
        R = np.bincount(qa, weights=w * r, minlength=W * nA)
        G = np.stack([np.bincount(gkey, weights=w * vals[:, c], minlength=n_g) for c in range(vals.shape[1])], axis=1)
    R = R.reshape(W, nA)
    if last:
        Q = R + G[:, 0].reshape(W, nA)
        Q_old_edges = Q_pick = Q
        choice = None
    else:
        G2 = G.reshape(W, nA, nO, 2, W)
        G = G2[:, :, :, 0] + G2[:, :, :, 1]
        old_next = graph.next[t]
        g_old = np.take_along_axis(G, np.broadcast_to(old_next[:, None, :, None], (W, nA, nO, 1)), axis=3)[..., 0]
        g_best = G.max(axis=3)
        keep = g_old >= g_best - TOL
        choice = np.where(keep, old_next[:, None, :], G.argmax(axis=3))
        Q = R + np.where(keep, g_old, g_best).sum(axis=2)
        Q_old_edges = R + g_old.sum(axis=2)
        Q_pick = Q
        if crossfit:
            # cross-fitted values: the edges chosen on one half of the particles (by index parity)
            # valued on the other half, so an action with many observation branches is not
            # favoured by the max over next nodes on the very samples it is valued on
            cnt = np.bincount(gkey, minlength=n_g).reshape(W, nA, nO, 2)
            pick = np.where(cnt > 0, G2.argmax(axis=4), old_next[:, None, :, None])  # [W, nA, nO, 2]
            other = np.take_along_axis(G2, pick[..., ::-1, None], axis=4)[..., 0]  # fold f valued with 1-f's edges
            Q_pick = R + other.sum(axis=(2, 3))
    Q = np.where(cand, Q, -np.inf)
    Q_pick = np.where(cand, Q_pick, -np.inf)
    if table is not None:
        table["Q"], table["edges"], table["Q_in_sample"] = Q_pick, choice, Q
    for qq in np.nonzero(mask)[0]:
        a_old = int(old[qq])
        v_old = Q_old_edges[qq, a_old] if cand[qq, a_old] else -np.inf
        a_new = int(np.argmax(Q_pick[qq]))
        if cand[qq, a_old] and Q_pick[qq, a_old] >= Q_pick[qq, a_new] - TOL:
            a_new = a_old
        # monotonic acceptance: a new action only if its (cross-fitted) value is not below the
        # node's value now; its in-sample value Q is never below the cross-fitted one, so the
        # graph's value under the round's random numbers does not fall. The same action with
        # better edges is always kept (Q >= Q_old_edges).
        if a_new != a_old and not Q_pick[qq, a_new] >= v_old:
            a_new = a_old
            if not cand[qq, a_old]:
                continue
        if not Q[qq, a_new] >= v_old:
            continue
        new_edges = None if choice is None else choice[qq, a_new]
        if a_new != a_old or (new_edges is not None and not np.array_equal(new_edges, graph.next[t][qq])):
            changed[qq] = True
        graph.actions[t, qq] = a_new
        if new_edges is not None:
            graph.next[t][qq] = new_edges
    return changed


def path_action_probabilities(model: CupsPOMDP, states: States, weights: np.ndarray, actions: np.ndarray,
                              greedy: float = 0.0, temperature: float = 1.0) -> np.ndarray:
    """Probabilities of the next action of a random path: with weight 1 - greedy uniform over
    `actions`, with weight `greedy` a softmax (at `temperature`, in reward units) of each
    action's expected one-step gain on the belief, E[r + terminal(s') - terminal(s)] (so a
    successful WASH of a dirty cup counts with the penalty it avoids), from up to 32 evenly
    spaced particles (a systematic subsample, also after a resampling sorted the particles)."""
    uniform = np.full(len(actions), 1.0 / len(actions))
    if greedy <= 0:
        return uniform
    take = np.unique(np.linspace(0, len(states) - 1, min(len(states), 32)).round().astype(np.int64))
    w = weights[take] / weights[take].sum()
    rows = np.repeat(take, len(actions))
    acts = np.tile(np.asarray(actions, dtype=np.int64), len(take))
    s0 = states.take(rows)
    u = np.zeros((len(rows), 1 + model.k))
    s_ok, _, r_ok = model.step(s0, acts, u)  # u = 0: the grasp succeeds whenever it can
    s_ko, _, r_ko = model.step(s0, acts, u + 1.0)  # u = 1: it fails
    tgt = (acts - 1) % model.n_objects
    pg = model.grasp_prob(s0, np.arange(len(rows)), tgt) * s0.on_table[np.arange(len(rows)), tgt]
    gain = (pg * (r_ok + model.terminal_value(s_ok)) + (1 - pg) * (r_ko + model.terminal_value(s_ko))
            - model.terminal_value(s0))
    q = w @ gain.reshape(len(take), len(actions))
    z = np.exp((q - q.max()) / temperature)
    return (1.0 - greedy) * uniform + greedy * z / z.sum()


def belief_update(model: CupsPOMDP, states: States, weights: np.ndarray, action: int, obs: int,
                  rng: np.random.Generator, kernel: str = "numba", ess_threshold: float = 0.1):
    """`ParticleBelief.update` (section 3.2's SIR update, resampling below 0.1 ESS) on arrays:
    returns the new (states, weights), or None when no particle explains the observation."""
    if kernel == "numba":  # the likelihoods, weights and effective sample size in one compiled call
        from planning import kernel as K

        nxt, w, ess = K.belief_weights_update(model, states, weights, action, obs)
        if ess < 0:
            return None
        if ess < ess_threshold * len(w):
            idx = systematic_resample(w, rng)
            return nxt.take(idx), np.full(len(idx), 1.0 / len(idx))
        return nxt, w
    nxt, lik, _ = model.likelihood(states, action, obs)
    w = weights * lik
    if w.sum() <= 0:
        return None
    w /= w.sum()
    if effective_sample_size(w) < ess_threshold * len(w):
        idx = systematic_resample(w, rng)
        return nxt.take(idx), np.full(len(idx), 1.0 / len(idx))
    return nxt, w


@functools.lru_cache(maxsize=64)
def _spread(n: int, most: int) -> np.ndarray:
    """Up to `most` evenly spaced distinct indices of range(n) (read-only, cached per n)."""
    out = np.unique(np.linspace(0, n - 1, min(n, most)).astype(np.int64))
    out.flags.writeable = False
    return out


def random_belief(model: CupsPOMDP, states: States, weights: np.ndarray, length: int, n: int,
                  rng: np.random.Generator, greedy: float = 0.0,
                  temperature: float = 1.0,
                  observations: str = PATH_OBSERVATIONS, kernel: str = "numba") -> tuple[States, np.ndarray]:
    """n equally weighted particles of the belief reached from (states, weights) by a random
    path of `length` LIFT/WASH actions on objects on the table. Actions are drawn by
    `path_action_probabilities` (uniform when greedy = 0); observations uniformly among those
    the belief can produce after the action (`observations="uniform"`), or sampled from the
    belief itself (`"belief"`)."""
    bs, bw = states, weights / weights.sum()
    N = model.n_objects
    if kernel == "numba":
        from planning import kernel as K
    for _ in range(length):
        on = bs.on_table[int(np.argmax(bw))]
        tgt = np.nonzero(on)[0]
        if tgt.size == 0:
            break
        acts = np.concatenate([1 + tgt, 1 + N + tgt])
        pa = path_action_probabilities(model, bs, bw, acts, greedy, temperature)
        a = int(acts[min(np.searchsorted(np.cumsum(pa), rng.random() * pa.sum(), side="right"), len(acts) - 1)])
        if observations == "uniform":
            # which observations the belief can produce (at most 64 evenly spaced particles)
            some = _spread(len(bs), 64)
            if kernel == "numba":
                po = K.observation_distribution(model, bs, bw, a, some)
            else:
                rep = np.repeat(some, model.n_obs)
                codes = np.tile(np.arange(model.n_obs), len(some))
                _, lik, _ = model.likelihood(bs.take(rep), a, codes)
                po = np.bincount(codes, weights=lik * bw[rep], minlength=model.n_obs)
            feas = np.nonzero(po > 1e-9)[0]
            o = int(feas[rng.integers(len(feas))])
        else:
            c = np.cumsum(bw)
            j = int(min(np.searchsorted(c, rng.random() * c[-1], side="right"), len(c) - 1))
            one, u = bs.take(np.array([j])), model.random_numbers(rng, 1)
            _, oo, _ = K.step(model, one, a, u) if kernel == "numba" else model.step(one, a, u)
            o = int(oo[0])
        upd = belief_update(model, bs, bw, a, o, rng, kernel)
        if upd is None:
            break
        bs, bw = upd
    idx = systematic_resample(bw, rng, n)
    return bs.take(idx), np.full(n, 1.0 / n)


def reseed_redundant(model: CupsPOMDP, graph: PolicyGraph, t: int, reached: np.ndarray,
                     root_states: States, root_weights: np.ndarray, n_seed: int,
                     rng: np.random.Generator, path_greedy: float = PATH_GREEDY,
                     path_observations: str = PATH_OBSERVATIONS, kernel: str = "numba",
                     stratified: bool = False, crossfit: bool = False) -> int:
    """Re-seed the redundant nodes of layer t >= 1 (unreached, or the same policy as a lower
    node, whose in-edges are then redirected to that node) and re-optimise them for a belief
    from a random path. Returns how many nodes were re-seeded."""
    W = graph.width
    redundant = ~reached
    for q in range(W):
        if redundant[q]:
            continue
        for p in range(q):
            if not redundant[p] and graph.same_policy(t, p, q):
                redundant[q] = True
                graph.redirect(t, q, p)
                break
    targets = np.nonzero(redundant)[0]
    if targets.size == 0:
        return 0
    parts, ws = [], []
    for q in targets:
        mode = path_observations
        if mode == "explore":  # unreached nodes explore rare beliefs; duplicates follow the belief
            mode = "belief" if reached[q] else "uniform"
        s, w = random_belief(model, root_states, root_weights, t, n_seed, rng, path_greedy, PATH_TEMPERATURE,
                             mode, kernel)
        parts.append(s)
        ws.append(w)
    states = States.concat(parts)
    node = np.repeat(targets, n_seed)
    U = random_numbers(model, rng, graph.horizon, len(states), stratified)
    improve_nodes(model, graph, t, states, node, np.concatenate(ws), np.arange(len(states)), U, redundant, kernel,
                  crossfit=crossfit)
    return int(targets.size)


@dataclass
class RoundResult:
    value_before: float  # the graph's value under the round's random numbers, before
    changed: int  # nodes whose action or edges changed
    reseeded: int  # redundant nodes re-seeded
    U: np.ndarray = field(repr=False, default=None)
    root_q: np.ndarray | None = field(repr=False, default=None)  # [actions] the root's candidates' values
    root_edges: np.ndarray | None = field(repr=False, default=None)  # [actions, obs] their best edges


def improve_round(model: CupsPOMDP, graph: PolicyGraph, states: States, weights: np.ndarray,
                  rng: np.random.Generator, n_seed: int | None = None, reseed: bool = True,
                  U: np.ndarray | None = None, path_greedy: float = PATH_GREEDY,
                  path_observations: str = PATH_OBSERVATIONS, kernel: str = "numba",
                  stratified: bool = False, pin: int | None = None, crossfit: bool = False) -> RoundResult:
    """One improvement round: forward projection, then the backward pass from the last layer
    to the first with re-seeding of redundant nodes. `U` (default: drawn from rng) are the
    round's common random numbers; `pin`: the root's action is kept (see `improve_nodes`)."""
    T, W = graph.horizon, graph.width
    P = len(states)
    if U is None:
        U = random_numbers(model, rng, T, P, stratified)
    n_seed = max(16, P // W) if n_seed is None else n_seed
    proj = project(model, graph, states, weights, U, kernel)
    pid = np.arange(P)
    changed = reseeded = 0
    table: dict = {}
    for t in reversed(range(T)):
        counts = np.bincount(proj.node[t][weights > 0], minlength=W)
        reached = counts > 0
        mask = reached if t > 0 else (np.arange(W) == 0)
        changed += int(improve_nodes(model, graph, t, proj.states[t], proj.node[t], weights, pid, U, mask,
                                     kernel, table if t == 0 else None, pin, crossfit).sum())
        if reseed and t > 0:
            reseeded += reseed_redundant(model, graph, t, reached, states, weights, n_seed, rng, path_greedy,
                                         path_observations, kernel, stratified, crossfit)
    graph.clear_statistics()
    q, edges = table.get("Q"), table.get("edges")
    return RoundResult(proj.value, changed, reseeded, U, None if q is None else q[0],
                       None if edges is None else edges[0])


def root_candidates(model: CupsPOMDP, graph: PolicyGraph, states: States, weights: np.ndarray,
                    U: np.ndarray, kernel: str = "numba", crossfit: bool = True
                    ) -> tuple[np.ndarray, np.ndarray | None]:
    """The value of every legal root action under the current graph: the root takes the
    action, then follows the best existing next-layer node per observation (Bai et al.'s
    candidate values at the root, `improve_nodes`), on the particles (states, weights) with
    the random numbers U. Returns (values [actions], -inf where not a candidate; the best
    edges [actions, observations], None for a one-layer graph). The graph is not changed.
    For the planner's pinned chains (`root_action_values` is the console's list)."""
    g = graph.copy()
    table: dict = {}
    P = len(states)
    improve_nodes(model, g, 0, states, np.zeros(P, dtype=np.int64), weights, np.arange(P), U,
                  np.arange(graph.width) == 0, kernel, table, crossfit=crossfit)
    if "Q" not in table:
        return np.full(model.n_actions, -np.inf), None
    return table["Q"][0], None if table["edges"] is None else table["edges"][0]


def root_alternatives(graph: PolicyGraph, result: RoundResult, margin: float, limit: int) -> list[PolicyGraph]:
    """Graphs that differ from `graph` only at the root: another candidate action with the
    best edges the round found for it, for up to `limit` actions whose in-sample value is
    within `margin` of the best (best first)."""
    if result.root_q is None:
        return []
    q = result.root_q
    order = [int(a) for a in np.argsort(-q, kind="stable")
             if np.isfinite(q[a]) and q[a] >= q.max() - margin and a != graph.root_action][:limit]
    edges = result.root_edges if graph.horizon > 1 else None
    return [graph.with_root(a, None if edges is None else edges[a]) for a in order]


def evaluate(model: CupsPOMDP, graph: PolicyGraph, states: States, weights: np.ndarray, U: np.ndarray) -> float:
    """The graph's estimated value under given random numbers (a forward pass)."""
    return project(model, graph, states, weights, U).value


def root_action_values(model: CupsPOMDP, graph: PolicyGraph, states: States, weights: np.ndarray,
                       U: np.ndarray, with_se: bool = False):
    """[n_actions] the estimated value of taking each legal action at the root and then
    following the current graph: per observation the best node of the next layer (as the
    backward pass values a candidate action), on the particles `states` with the random
    numbers U (common to all actions). NaN where the action is not legal. For the console's
    override list; changes nothing. `with_se`: also the standard error of each estimate over
    the particles (returns (values, se))."""
    T, W, nA, nO = graph.horizon, graph.width, model.n_actions, model.n_obs
    P = len(states)
    acts = np.flatnonzero(model.legal_mask(states.on_table[0]))  # root particles share locations
    rows = np.repeat(np.arange(P), len(acts))
    aa = np.tile(acts, P)
    w = weights[rows]
    s1, o, r = model.step(states.take(rows), aa, U[0][rows], inplace=True)
    Q = np.bincount(aa, weights=w * r, minlength=nA)
    if T == 1:
        tail = model.terminal_value(s1)
        Q = Q + np.bincount(aa, weights=w * tail, minlength=nA)
    else:
        n = len(rows)
        rep = np.repeat(np.arange(n), W)
        vals = simulate(model, graph, s1.take(rep), np.tile(np.arange(W), n), 1, U, rows[rep]).reshape(n, W)
        key = aa * nO + o
        G = np.stack([np.bincount(key, weights=w * vals[:, c], minlength=nA * nO) for c in range(W)], axis=1)
        G = G.reshape(nA, nO, W)
        Q = Q + G.max(axis=2).sum(axis=1)
        tail = vals[np.arange(n), G.argmax(axis=2)[aa, o]]  # each row's return at its observation's best node
    out = np.full(nA, np.nan)
    total = weights.sum()
    out[acts] = Q[acts] / total
    if not with_se:
        return out
    ret = r + tail  # each particle's return under each action
    dev = (ret - out[aa]) * (w / total)
    se = np.full(nA, np.nan)
    se[acts] = np.sqrt(np.bincount(aa, weights=dev * dev, minlength=nA)[acts])
    return out, se
