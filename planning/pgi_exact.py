"""Policy-graph improvement on the exact belief: the paper's algorithm with exact expectations.

The paper (section 3.2) improves a policy graph with particles: the forward pass pushes
sampled states through the graph, the backward pass values every candidate (action, edges)
of a node on the particles that reach it. Here the same two passes run on the exact belief
(planning/belief_tree.py: a product of Bernoullis beside the observed state, at most 8
outcomes per action): the forward pass is the graph's belief tree, every node holding the
exact beliefs that reach it with their probabilities, and the backward pass values a
candidate by exact expectation over those beliefs and every outcome. Nothing is sampled, so
values are exact, an improvement is a real improvement (the monotonic acceptance needs no
common random numbers), and two plans of equal value are equal, not a coin flip. The belief
tree of a T-step look-ahead has at most 8^(T-1) leaves whatever the number of objects, so this
is the planner's method wherever 8^(T-1) is small (`EXACT_MAX_HORIZON`); beyond it the
particle passes of planning/pgi.py run.

- `forward`: the belief tree of a graph (layer t: beliefs, their node, their probability).
- `node_values`: V_t(b, q), the exact value of following the graph from node q of layer t on
  belief b to the end of the look-ahead (terminal penalty included).
- `improve_nodes`: Bai et al.'s node improvement (the paper's backward pass) for one layer,
  exactly: per node, every candidate action, per observation the best next-layer node, the
  best action; a change is kept only if it raises the node's value (ties keep the node).
- `improve_round`: forward pass, then the layers from the last to the first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planning.belief_tree import Beliefs, expand, terminal
from planning.policy_graph import PolicyGraph
from planning.pomdp import CupsPOMDP

TOL = 1e-9  # values closer than this are equal (exact arithmetic up to rounding)


def _expand(model, beliefs, actions, symbols: bool, kernel: str):
    if kernel == "numba":
        from planning import kernel_exact as KX

        return KX.expand(model, beliefs, actions, symbols)
    return expand(model, beliefs, actions, symbols=symbols)


@dataclass
class Layer:
    beliefs: Beliefs  # [B] the beliefs that reach this layer
    node: np.ndarray  # [B] the node each reaches
    weight: np.ndarray  # [B] the probability of reaching it
    edge: np.ndarray | None = None  # [B] the edge it came through: parent node * n_obs + observation


@dataclass
class Tree:
    layers: list[Layer]
    value: float  # the graph's exact value
    rewards: list[np.ndarray]  # rewards[t][i]: expected reward of layer t's step from belief i
    obs_prob: list[np.ndarray]  # obs_prob[t] [W, n_obs]: P(reach node q and see o at layer t)


def forward(model: CupsPOMDP, graph: PolicyGraph, root: Beliefs, kernel: str = "numba") -> Tree:
    """The graph's belief tree from the root belief (one row) and its exact value. Beliefs that
    reach the same node with the same content are merged (their probabilities added)."""
    T, W = graph.horizon, graph.width
    layers = [Layer(root, np.zeros(1, dtype=np.int64), np.ones(1))]
    rewards, obs_prob = [], []
    value = 0.0
    for t in range(T):
        L = layers[t]
        out = _expand(model, L.beliefs, graph.actions[t, L.node], t < T - 1, kernel)
        w = L.weight[out.row] * out.prob
        value += float(w @ out.reward)
        rewards.append(np.bincount(out.row, weights=out.prob * out.reward, minlength=len(L.node)))
        obs_prob.append(np.bincount(L.node[out.row] * model.n_obs + out.obs, weights=w,
                                    minlength=W * model.n_obs).reshape(W, model.n_obs))
        if t == T - 1:
            value += float(w @ terminal(model, out.beliefs))
            break
        nxt = graph.next[t][L.node[out.row], out.obs]
        layers.append(_merge(out.beliefs, nxt, w, L.node[out.row] * model.n_obs + out.obs))
    return Tree(layers, value, rewards, obs_prob)


def _merge(beliefs: Beliefs, node: np.ndarray, weight: np.ndarray, edge: np.ndarray) -> Layer:
    """Rows with the same edge and belief (so the same node) become one row with the summed
    probability."""
    first: dict[bytes, int] = {}
    idx = np.empty(len(node), dtype=np.int64)
    reps: list[int] = []
    for i, k in enumerate(beliefs.keys()):
        key = int(edge[i]).to_bytes(8, "little", signed=True) + k
        j = first.get(key)
        if j is None:
            j = first[key] = len(reps)
            reps.append(i)
        idx[i] = j
    if len(reps) == len(node):
        return Layer(beliefs, node, weight, edge)
    r = np.asarray(reps, dtype=np.int64)
    return Layer(beliefs.take(r), node[r], np.bincount(idx, weights=weight, minlength=len(r)), edge[r])


def node_values(model: CupsPOMDP, graph: PolicyGraph, beliefs: Beliefs, nodes: np.ndarray, t: int,
                kernel: str = "numba") -> np.ndarray:
    """[B] V_t(beliefs[i], nodes[i]): the exact expected reward of following the graph from node
    nodes[i] of layer t, on belief i, to the end of the look-ahead (terminal penalty included)."""
    if kernel == "numba":
        from planning import kernel_exact as KX

        return KX.node_values(model, graph, beliefs, nodes, t)
    T = graph.horizon
    out = expand(model, beliefs, graph.actions[t, nodes], symbols=t < T - 1)
    if t == T - 1:
        tail = terminal(model, out.beliefs)
    else:
        tail = node_values(model, graph, out.beliefs, graph.next[t][nodes[out.row], out.obs], t + 1, "numpy")
    return np.bincount(out.row, weights=out.prob * (out.reward + tail), minlength=len(nodes))


def candidate_actions(model: CupsPOMDP, on: np.ndarray, group: np.ndarray, n_groups: int) -> np.ndarray:
    """[G, nA] bool: per group of beliefs (on [B, N], group [B]) FINISH, and LIFT/WASH of the
    feasible objects on the table in any of its beliefs."""
    any_on = np.zeros((n_groups, model.n_objects), dtype=bool)
    np.logical_or.at(any_on, group, on)
    any_on &= model.feasible[None, :]
    return np.concatenate([np.ones((n_groups, 1), dtype=bool), any_on, any_on], axis=1)


def candidate_values(model: CupsPOMDP, graph: PolicyGraph, t: int, beliefs: Beliefs, weight: np.ndarray,
                     group: np.ndarray, cand: np.ndarray, old_next: np.ndarray | None, kernel: str = "numba"):
    """Bai et al.'s candidate values, exactly, for G groups of beliefs of layer t (a group is what
    one node would serve: the beliefs that reach a node, or those that come through one edge):
    for group g and candidate action a (cand [G, nA]), every outcome of a from every belief of
    the group, per observation the best node of layer t + 1 (the current edge old_next[g, o]
    kept on ties; old_next None: no current edges), and the value. Returns
    (Q [G, nA], -inf where not a candidate; edges [G, nA, n_obs] or None at the last layer;
    Q_old [G, nA]: the value with the current edges; per_obs [G, nA, n_obs]: each observation's
    share of Q, None at the last layer)."""
    T, W, nA, nO = graph.horizon, graph.width, model.n_actions, model.n_obs
    G_n = cand.shape[0]
    ii, aa = np.nonzero(cand[group])
    if kernel == "numba":
        from planning import kernel_exact as KX

        src, prob, obs, reward, vals = KX.outcomes_with_values(model, graph, beliefs.take(ii), aa, t)
    else:
        out = expand(model, beliefs.take(ii), aa, symbols=t < T - 1)
        src, prob, obs, reward = out.row, out.prob, out.obs, out.reward
        if t == T - 1:
            vals = terminal(model, out.beliefs)[:, None]
        else:
            n = len(src)
            rep = np.repeat(np.arange(n), W)
            vals = node_values(model, graph, out.beliefs.take(rep), np.tile(np.arange(W), n), t + 1,
                               "numpy").reshape(n, W)
    ga = group[ii][src] * nA + aa[src]
    w = weight[ii][src] * prob
    R = np.bincount(ga, weights=w * reward, minlength=G_n * nA).reshape(G_n, nA)
    if t == T - 1:
        Q = R + np.bincount(ga, weights=w * vals[:, 0], minlength=G_n * nA).reshape(G_n, nA)
        return np.where(cand, Q, -np.inf), None, Q, None
    S = np.zeros((G_n * nA * nO, W))
    np.add.at(S, ga * nO + obs, w[:, None] * vals)
    S = S.reshape(G_n, nA, nO, W)
    best = S.max(axis=3)
    if old_next is None:
        choice = S.argmax(axis=3)
        Q = R + best.sum(axis=2)
        return np.where(cand, Q, -np.inf), choice, Q, best
    g_old = np.take_along_axis(S, np.broadcast_to(old_next[:, None, :, None], (G_n, nA, nO, 1)), axis=3)[..., 0]
    keep = g_old >= best - TOL
    choice = np.where(keep, old_next[:, None, :], S.argmax(axis=3))
    per_obs = np.where(keep, g_old, best)
    Q = R + per_obs.sum(axis=2)
    return np.where(cand, Q, -np.inf), choice, R + g_old.sum(axis=2), per_obs


def improve_nodes(model: CupsPOMDP, graph: PolicyGraph, t: int, layer: Layer, mask: np.ndarray,
                  pin: int | None = None, table: dict | None = None, kernel: str = "numba",
                  free_next: list[int] | None = None) -> np.ndarray:
    """Improve the nodes `mask` of layer t for the beliefs that reach them (`layer`), in place.
    Returns which nodes changed. `pin` (layer 0): the root keeps that action, its edges are
    still improved. `table` receives "Q" [W, nA] (each candidate's value with its best edges,
    -inf where not a candidate, as weights of the layer's beliefs: the node's value is
    Q / visit) and "edges" [W, nA, n_obs] (None at the last layer), before the change.

    `free_next` (t < T - 1): free nodes of layer t + 1 (unreached), which a change may use: a
    candidate action is then also valued with, for its observations that gain most, a free node
    of its own re-optimised for the beliefs that observation leads to (the joint change of a node
    and the next-layer nodes below it, which single-node changes cannot reach: LIFT -> WASH ->
    WASH cannot become WASH -> WASH -> FINISH one node at a time). The free nodes a change takes
    are set and removed from the list. Exact, so the graph's value rises by the change's gain."""
    T, W, nA, nO = graph.horizon, graph.width, model.n_actions, model.n_obs
    changed = np.zeros(W, dtype=bool)
    sel = np.nonzero(mask[layer.node] & (layer.weight > 0))[0]
    if sel.size == 0:
        return changed
    cand = candidate_actions(model, layer.beliefs.on[sel], layer.node[sel], W)
    cand[np.setdiff1d(np.arange(W), layer.node[sel])] = False
    if t == 0:  # the root's beliefs are the real one: only legal actions
        cand &= model.legal_mask(layer.beliefs.on[sel[0]])[None, :]
    old = graph.actions[t].copy()
    cand[np.arange(W), old] |= mask & (t > 0)
    if t == 0 and pin is not None:
        cand[0] = False
        cand[0, pin] = True
    cand &= mask[:, None]
    bel, wt, grp = layer.beliefs.take(sel), layer.weight[sel], layer.node[sel]
    Q, choice, Q_old, per_obs = candidate_values(model, graph, t, bel, wt, grp, cand,
                                                 graph.next[t] if t < T - 1 else None, kernel)
    if table is not None:
        table["Q"], table["edges"] = Q, choice
    joint = None
    if free_next and per_obs is not None:
        joint = _free_node_offers(model, graph, t, bel, wt, grp, W, cand, per_obs, kernel)
        if table is not None:  # each candidate's value with the free nodes it would take
            table["Q"] = np.stack([_with_free_nodes(Q[q], joint[0][q], len(free_next))[0] for q in range(W)])
    order = np.nonzero(mask)[0]
    if joint is not None:  # the nodes that gain most from free nodes choose first
        pot = np.array([_with_free_nodes(Q[q], joint[0][q], len(free_next))[0].max() - Q_old[q, old[q]]
                        for q in order])
        order = order[np.argsort(-pot, kind="stable")]
    for q in order:
        if not cand[q].any():
            continue
        a_old = int(old[q])
        v_old = Q_old[q, a_old] if cand[q, a_old] else -np.inf
        a_new = int(np.argmax(Q[q]))
        if cand[q, a_old] and Q[q, a_old] >= Q[q, a_new] - TOL:
            a_new = a_old
        v_new, take = Q[q, a_new], []
        if joint is not None and free_next:
            Qp, gains = _with_free_nodes(Q[q], joint[0][q], len(free_next))
            b = int(np.argmax(Qp))
            if Qp[b] > max(v_new, v_old) + TOL:
                a_new, v_new = b, Qp[b]
                take = [int(o) for o in np.argsort(-gains[b], kind="stable")[:len(free_next)] if gains[b, o] > TOL]
        # monotonic improvement: a change only where it raises the node's value
        if not v_new > v_old + TOL:
            continue
        changed[q] = True
        _set_node(graph, t, q, a_new, None if choice is None else choice[q, a_new], take, q,
                  None if joint is None else joint[1], free_next)
    return changed


def _set_node(graph, t, q, action, edges, take, group, offers, free_next) -> None:
    """Node q of layer t takes `action` and `edges`; for each observation in `take` a node from
    `free_next` (layer t + 1) takes the offer of (group, action, observation) and the edge."""
    graph.actions[t, q] = action
    if edges is None:
        return
    edges = edges.copy()
    for o in take:
        f = free_next.pop(0)
        slot, act, nxt = offers
        j = slot[group, action, o]
        graph.actions[t + 1, f] = act[j]
        if nxt is not None:
            graph.next[t + 1][f] = nxt[j]
        edges[o] = f
    graph.next[t][q] = edges


def _with_free_nodes(q_row: np.ndarray, gains: np.ndarray, n_free: int):
    """Each action's value when its best `n_free` observation gains are taken (free nodes)."""
    g = np.maximum(gains, 0.0)
    top = -np.sort(-g, axis=1)[:, :n_free].sum(axis=1)
    return np.where(np.isfinite(q_row), q_row + top, -np.inf), g


def _free_node_offers(model, graph, t, bel, wt, grp, n_groups, cand, per_obs, kernel):
    """For every (group g of layer t's beliefs, candidate a, observation o): the value its
    beliefs would have at a free node of layer t + 1 re-optimised for them alone, against their
    value now (per_obs, at the best existing node). Returns (gains [G, nA, nO], (slot [G, nA,
    nO] -> offer index, each offer's action, each offer's edges or None))."""
    W, nA, nO = n_groups, model.n_actions, model.n_obs
    ii, aa = np.nonzero(cand[grp])
    out = _expand(model, bel.take(ii), aa, True, kernel)
    key = (grp[ii][out.row] * nA + aa[out.row]) * nO + out.obs
    w = wt[ii][out.row] * out.prob
    keys, g = np.unique(key, return_inverse=True)
    gc = candidate_actions(model, out.beliefs.on, g, len(keys))
    Qb, ch, _, _ = candidate_values(model, graph, t + 1, out.beliefs, w, g, gc, None, kernel)
    gains = np.zeros((W, nA, nO))
    gains.reshape(-1)[keys] = Qb.max(axis=1) - per_obs.reshape(-1)[keys]
    best = Qb.argmax(axis=1)
    slot = np.full(W * nA * nO, -1, dtype=np.int64)
    slot[keys] = np.arange(len(keys))
    offers = (slot.reshape(W, nA, nO), best, None if ch is None else ch[np.arange(len(keys)), best])
    return gains, offers


def split_edges(model: CupsPOMDP, graph: PolicyGraph, t: int, layer: Layer, free: list[int],
                kernel: str = "numba", free_next: list[int] | None = None) -> int:
    """Give the free nodes of layer t >= 1 (unreached) to the edges of layer t - 1 that gain the
    most from a node of their own: for every edge (node p of layer t - 1, observation o) that
    beliefs come through, the value of its beliefs at a node re-optimised for them alone (which
    may itself take free nodes of layer t + 1, `free_next`, as in `improve_nodes`), against
    their value at the node the edge points to now; the edge with the largest gain gets the first
    free node and is redirected to it, and so on. Each split raises the graph's exact value by its
    gain. Returns how many edges were split."""
    if not free or layer.edge is None:
        return 0
    nO = model.n_obs
    ok = layer.weight > 0
    edges, group = np.unique(layer.edge[ok], return_inverse=True)
    G = len(edges)
    sel = np.nonzero(ok)[0]
    bel, wt = layer.beliefs.take(sel), layer.weight[sel]
    cand = candidate_actions(model, bel.on, group, G)
    Q, choice, _, per_obs = candidate_values(model, graph, t, bel, wt, group, cand, None, kernel)
    joint = None
    if free_next and per_obs is not None:
        joint = _free_node_offers(model, graph, t, bel, wt, group, G, cand, per_obs, kernel)
    now = np.bincount(group, weights=wt * node_values(model, graph, bel, layer.node[sel], t, kernel), minlength=G)
    used = np.zeros(G, dtype=bool)
    done = 0
    for q in free:
        F = len(free_next) if (joint is not None and free_next) else 0
        best = (TOL, None, None, [])
        for g in np.nonzero(~used)[0]:
            a = int(np.argmax(Q[g]))
            v, take = Q[g, a], []
            if F:
                Qp, gains = _with_free_nodes(Q[g], joint[0][g], F)
                b = int(np.argmax(Qp))
                if Qp[b] > v + TOL:
                    a, v = b, Qp[b]
                    take = [int(o) for o in np.argsort(-gains[b], kind="stable")[:F] if gains[b, o] > TOL]
            if v - now[g] > best[0]:
                best = (v - now[g], int(g), a, take)
        _, g, a, take = best
        if g is None:
            break
        _set_node(graph, t, q, a, None if choice is None else choice[g, a], take, g,
                  None if joint is None else joint[1], free_next)
        p, o = divmod(int(edges[g]), nO)
        graph.next[t - 1][p, o] = q
        used[g] = True
        done += 1
    return done


def annotate(model: CupsPOMDP, graph: PolicyGraph, root: Beliefs) -> Tree:
    """The exact forward pass, with the paper's per-node statistics stored on the graph (visit
    probability, expected reward, P(dirty) / P(grasp) / P(on table) per object, edge
    probabilities); `value_se` is 0 and `particles` None: the values are exact."""
    tree = forward(model, graph, root)
    T, W, N, nO = graph.horizon, graph.width, model.n_objects, model.n_obs
    visit = np.zeros((T, W))
    value = np.zeros((T, W))
    p_dirty = np.zeros((T, W, N))
    p_grasp = np.zeros((T, W, N))
    p_table = np.zeros((T, W, N))
    # V_t(b) for the tree's beliefs, from the last layer up
    for t in range(T):
        L = tree.layers[t]
        visit[t] = np.bincount(L.node, weights=L.weight, minlength=W)
        v = node_values(model, graph, L.beliefs, L.node, t)
        value[t] = np.bincount(L.node, weights=L.weight * v, minlength=W)
        B = len(L.node)
        rows = np.repeat(np.arange(B), N)
        tgt = np.tile(np.arange(N), B)
        pg = model.grasp_prob(L.beliefs, rows, tgt).reshape(B, N) * L.beliefs.on
        Z = np.zeros((W, B))
        Z[L.node, np.arange(B)] = L.weight
        with np.errstate(invalid="ignore", divide="ignore"):
            inv = np.where(visit[t] > 0, 1.0 / visit[t], 0.0)[:, None]
        p_dirty[t] = Z @ L.beliefs.p * inv
        p_grasp[t] = Z @ pg * inv
        p_table[t] = Z @ L.beliefs.on * inv
    joint = np.stack(tree.obs_prob[:-1]) if T > 1 else np.zeros((0, W, nO))
    graph.visit, graph.value = visit, value
    graph.p_dirty, graph.p_grasp, graph.p_on_table = p_dirty, p_grasp, p_table
    graph.edge_joint = joint
    with np.errstate(invalid="ignore", divide="ignore"):
        graph.edge_prob = np.where(visit[:-1, :, None] > 0,
                                   joint / np.where(visit[:-1, :, None] > 0, visit[:-1, :, None], 1.0), 0.0)
    graph.value_se = 0.0
    graph.particles = None
    return tree


# ---- the search --------------------------------------------------------------------------


def policy_graph_of(model: CupsPOMDP, root: Beliefs, horizon: int, width: int, policy,
                    root_action: int | None = None, kernel: str = "numba") -> PolicyGraph:
    """A graph that follows `policy(beliefs) -> actions` as far as W nodes a layer allow: layer
    by layer, the W actions the policy takes with the most probability become the nodes, and
    every edge goes to the node of the action the policy takes after that observation (or, if
    that action did not make the layer, to the layer's most probable node)."""
    W, nO = width, model.n_obs
    actions = np.zeros((horizon, W), dtype=np.int64)
    next_ = np.zeros((max(horizon - 1, 0), W, nO), dtype=np.int64)
    a0 = int(policy(root)[0]) if root_action is None else int(root_action)
    actions[0, :] = a0
    layer = Layer(root, np.zeros(1, dtype=np.int64), np.ones(1))
    for t in range(horizon - 1):
        out = _expand(model, layer.beliefs, actions[t, layer.node], True, kernel)
        w = layer.weight[out.row] * out.prob
        want = np.asarray(policy(out.beliefs), dtype=np.int64)
        mass = np.bincount(want, weights=w, minlength=model.n_actions)
        top = [int(a) for a in np.argsort(-mass, kind="stable")[:W] if mass[a] > 0]
        actions[t + 1, :] = top[0]
        actions[t + 1, :len(top)] = top
        node_of = {a: i for i, a in enumerate(top)}
        child_node = np.array([node_of.get(int(a), 0) for a in want], dtype=np.int64)
        src_node = layer.node[out.row]
        # per (node, observation) the node most of its probability wants
        score = np.zeros((W, nO, W))
        np.add.at(score, (src_node, out.obs, child_node), w)
        next_[t] = np.where(score.sum(2) > 0, score.argmax(2), 0)
        layer = _merge(out.beliefs, next_[t][src_node, out.obs], w, src_node * nO + out.obs)
    return PolicyGraph(model, actions, next_)


def myopic_policy(model: CupsPOMDP, kernel: str = "numba"):
    """The best action of a one-step look-ahead (its expected reward plus the expected penalty
    after it), on exact beliefs: the optimal policy of the last step."""
    nA = model.n_actions

    def policy(b: Beliefs) -> np.ndarray:
        B = len(b)
        legal = np.stack([model.legal_mask(b.on[i]) for i in range(B)])
        rows, acts = np.nonzero(legal)
        out = _expand(model, b.take(rows), acts, False, kernel)
        q = np.full(B * nA, -np.inf)
        v = np.bincount(out.row, weights=out.prob * (out.reward + terminal(model, out.beliefs)), minlength=len(rows))
        q[rows * nA + acts] = v
        return q.reshape(B, nA).argmax(1)

    return policy


def heuristic_policy(model: CupsPOMDP, history: bool = True):
    """The paper's heuristic (planning/heuristics.py) as a policy on exact beliefs."""
    from planning.heuristics import heuristic_actions

    def policy(b: Beliefs) -> np.ndarray:
        return heuristic_actions(model, b, np.arange(len(b)), history=history)

    return policy


def free_nodes(graph: PolicyGraph, t: int, layer: Layer) -> list[int]:
    """The redundant nodes of layer t >= 1: unreached by the layer's beliefs, or with the same
    action and edges as a lower reached node (their in-edges are redirected to that twin, which
    leaves every value unchanged)."""
    W = graph.width
    reached = np.zeros(W, dtype=bool)
    reached[np.unique(layer.node[layer.weight > 0])] = True
    free = [q for q in range(W) if not reached[q]]
    for q in range(W):
        if not reached[q]:
            continue
        for p in range(q):
            if reached[p] and p not in free and graph.same_policy(t, p, q):
                graph.redirect(t, q, p)
                free.append(q)
                break
    return free


def reseed(model: CupsPOMDP, graph: PolicyGraph, t: int, prev: Layer, free: list[int], rng: np.random.Generator,
           kernel: str = "numba") -> int:
    """The paper's re-seeding, exactly: each free node of layer t >= 1 is re-optimised for a
    belief one random step off the tree: a belief of layer t - 1 (drawn by its probability), a
    random LIFT/WASH other than its node's action, a random outcome of it. Returns how many."""
    W = graph.width
    seeds, nodes = [], []
    cw = np.cumsum(prev.weight)
    for q in free:
        i = min(int(np.searchsorted(cw, rng.random() * cw[-1], side="right")), len(cw) - 1)
        b = prev.beliefs.take([i])
        legal = np.nonzero(model.legal_mask(b.on[0]))[0]
        legal = legal[(legal != graph.actions[t - 1, prev.node[i]]) & (legal != 0)]
        if legal.size == 0:
            continue
        a = int(legal[rng.integers(legal.size)])
        out = _expand(model, b, [a], True, kernel)
        j = int(rng.integers(len(out.row)))
        seeds.append(out.beliefs.take([j]))
        nodes.append(q)
    if not nodes:
        return 0
    mask = np.zeros(W, dtype=bool)
    mask[nodes] = True
    layer = Layer(Beliefs.concat(seeds), np.asarray(nodes, dtype=np.int64), np.ones(len(nodes)))
    improve_nodes(model, graph, t, layer, mask, kernel=kernel)
    return len(nodes)


@dataclass
class RoundResult:
    value: float  # the graph's exact value before the round
    changed: int  # nodes changed by the backward pass and edges split
    reseeded: int  # free nodes re-seeded at random
    root_q: np.ndarray | None  # [nA] the root's candidates' values (best edges), -inf for non-candidates


def improve_round(model: CupsPOMDP, graph: PolicyGraph, root: Beliefs, rng: np.random.Generator | None = None,
                  pin: int | None = None, split: bool = True, joint: bool = True,
                  kernel: str = "numba") -> RoundResult:
    """One improvement round on the exact belief: the forward pass, then from the last layer to
    the first the backward pass (`improve_nodes`); at every layer t >= 1 its free nodes go first
    to the edges that gain most from a node of their own (`split_edges`), then (`joint`) to the
    changes of layer t - 1 that need them, and, with `rng`, the rest are re-seeded from random
    one-step beliefs (`reseed`, the paper's). `pin`: the root keeps this action. Never lowers the
    graph's exact value."""
    tree = forward(model, graph, root, kernel)
    W = graph.width
    changed = reseeded = 0
    table: dict = {}
    free_next: list[int] = []
    for t in reversed(range(graph.horizon)):
        L = tree.layers[t]
        reached = np.bincount(L.node[L.weight > 0], minlength=W) > 0
        mask = reached if t > 0 else (np.arange(W) == 0)
        n_free = len(free_next)
        changed += int(improve_nodes(model, graph, t, L, mask, pin, table if t == 0 else None, kernel,
                                     free_next if joint else None).sum())
        free = free_nodes(graph, t, L) if t > 0 else []
        if split and free:
            n = split_edges(model, graph, t, L, free, kernel, free_next if joint else None)
            changed += n
            free = free[n:]
        changed += n_free - len(free_next)
        if rng is not None and free_next:
            reseeded += reseed(model, graph, t + 1, L, free_next, rng, kernel)
        free_next = free
    q = table.get("Q")
    return RoundResult(tree.value, changed, reseeded, None if q is None else q[0])


@dataclass
class SearchResult:
    graph: PolicyGraph
    value: float  # its exact value
    root_values: dict[int, float]  # per legal root action: the exact value of the best graph found with it
    rounds: int  # improvement rounds run in all (chains included)


def refine(model: CupsPOMDP, graph: PolicyGraph, root: Beliefs, rounds: int, rng: np.random.Generator | None,
           pin: int | None = None, patience: int = 2, kernel: str = "numba", split: bool = True,
           joint: bool = True) -> tuple[float, int, RoundResult | None]:
    """Improvement rounds on `graph` (in place) until its exact value has not risen for
    `patience` rounds in a row, at most `rounds`. Returns (exact value after, rounds run, the
    last round's result). `rng` None (no re-seeding), `split` and `joint` switch parts of the
    round off (`improve_round`; scripts/belief_ablation.py measures each)."""
    res = None
    value = forward(model, graph, root, kernel).value
    still = n = 0
    while n < rounds and still < patience:
        res = improve_round(model, graph, root, rng, pin, split=split, joint=joint, kernel=kernel)
        n += 1
        v = forward(model, graph, root, kernel).value
        still = still + 1 if not v > value + TOL else 0
        value = max(value, v)
    return value, n, res


def search(model: CupsPOMDP, root: Beliefs, start: PolicyGraph, rounds: int, rng: np.random.Generator,
           patience: int = 2, kernel: str = "numba") -> SearchResult:
    """The exact planner's search: improvement rounds on a copy of `start` until its exact value
    has not risen for `patience` rounds (at most `rounds`). Reports every legal root action's
    value as the last round found it (with its best edges and the free nodes it could take: the
    exact value of a graph the planner could build, so a lower bound on the action's optimum)."""
    graph = start.copy()
    value, n_rounds, res = refine(model, graph, root, rounds, rng, patience=patience, kernel=kernel)
    legal = np.nonzero(model.legal_mask(root.on[0]))[0]
    values: dict[int, float] = {}
    if res is not None and res.root_q is not None:
        values = {int(a): float(res.root_q[a]) for a in legal if np.isfinite(res.root_q[a])}
    values[graph.root_action] = value
    return SearchResult(graph, value, values, n_rounds)


def pinned_values(model: CupsPOMDP, root: Beliefs, horizon: int, width: int, rng: np.random.Generator,
                  rounds: int = 6, patience: int = 2, actions=None, kernel: str = "numba"
                  ) -> dict[int, tuple[float, PolicyGraph]]:
    """For every legal root action (or `actions`), a pinned chain: a graph that takes it at the
    root and the one-step look-ahead's action below, improved with the root pinned until its
    value has not risen for `patience` rounds (at most `rounds`), each chain on its own stream
    drawn from `rng` (so the chains do not depend on each other or on their order). Returns
    {action: (exact value, graph)}: what the console's override list shows for each action."""
    legal = [int(a) for a in np.nonzero(model.legal_mask(root.on[0]))[0]] if actions is None else list(actions)
    streams = rng.integers(2**63, size=model.n_actions)
    below = myopic_policy(model, kernel)
    out = {}
    for a in legal:
        g = policy_graph_of(model, root, horizon, width, below, root_action=a, kernel=kernel)
        v, _, _ = refine(model, g, root, rounds, np.random.default_rng(streams[a]), pin=a, patience=patience,
                         kernel=kernel)
        out[a] = (v, g)
    return out
