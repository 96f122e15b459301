"""The policy graph: the planner's policy as a first-class, inspectable object (section 3.2).

A policy graph of depth T (the planning horizon) and width W has T layers of W nodes; the
root is node 0 of layer 0. Every node has an action (an integer code of `CupsPOMDP`), and
every node of layer t < T-1 has one out-edge per observation code to a node of layer t+1:
`next[t]` is an integer array of shape (W, n_obs).

After a forward pass (`planning.pgi.annotate`) every node carries the statistics of the
paper's policy-graph figure, computed from the particles that reached it:

- `visit[t, q]`: the probability of reaching the node,
- `value[t, q]`: its expected reward, the probability-weighted expected sum of the rewards
  from layer t to the end of the look-ahead (terminal penalty included), so that the root's
  value is the graph's value, and `value / visit` the expected reward given that the node
  is reached,
- `p_dirty`, `p_grasp`, `p_on_table` [t, q, object]: the belief at the node; `p_grasp` is
  the probability that a grasp of the object would succeed now (0 for an object that is no
  longer on the table, where the model's grasp always fails),
- per edge, `edge_prob[t, q, o]` = P(observation o | node reached) and `edge_joint` = the
  probability of traversing the edge.

Exports: `to_json()` (what the console's plan panel and the session files read),
`to_dot()` (Graphviz; only reached nodes and edges with probability > 0) and
`render_text()` (the terminal). `shift(obs_code, rng)` is the online step of section 3.2.3.

Choice (the paper is silent): the W-1 non-root nodes of layer 0 are never reached (a layer-0
node has no in-edges); they are kept so that every layer has the same shape, are never
optimised, and are left out of the dot and text renderings (they are in the JSON with
visit probability 0).
"""

from __future__ import annotations

import numpy as np

from planning.pomdp import CupsPOMDP

FORMAT = "dishbot-policy-graph"
VERSION = 1


def node_id(t: int, q: int) -> str:
    """The name of node q of layer t, as the exports write it: "t.q"."""
    return f"{t}.{q}"


class PolicyGraph:
    def __init__(self, model: CupsPOMDP, actions: np.ndarray, next_: np.ndarray):
        actions = np.asarray(actions, dtype=np.int64)
        if actions.ndim != 2 or actions.shape[0] < 1 or actions.shape[1] < 1:
            raise ValueError(f"actions must have shape (T >= 1, W >= 1), got {actions.shape}")
        T, W = actions.shape
        next_ = np.asarray(next_, dtype=np.int64).reshape(max(T - 1, 0), W, model.n_obs)
        if next_.size and (next_.min() < 0 or next_.max() >= W):
            raise ValueError("edges must point to nodes 0..W-1 of the next layer")
        if actions.min() < 0 or actions.max() >= model.n_actions:
            raise ValueError("actions must be action codes of the model")
        self.model = model
        self.actions = actions
        self.next = next_
        self.clear_statistics()

    # ---- shape --------------------------------------------------------------------------
    @property
    def horizon(self) -> int:
        return self.actions.shape[0]

    @property
    def width(self) -> int:
        return self.actions.shape[1]

    @property
    def n_obs(self) -> int:
        return self.model.n_obs

    @property
    def root_action(self) -> int:
        return int(self.actions[0, 0])

    # ---- construction -------------------------------------------------------------------
    @classmethod
    def random(cls, model: CupsPOMDP, horizon: int, width: int, rng: np.random.Generator,
               action_pool: np.ndarray | None = None) -> "PolicyGraph":
        """Random actions (drawn from `action_pool`, default all actions) and random edges."""
        pool = np.arange(model.n_actions) if action_pool is None else np.asarray(action_pool, dtype=np.int64)
        actions = rng.choice(pool, size=(horizon, width))
        next_ = rng.integers(0, width, size=(max(horizon - 1, 0), width, model.n_obs))
        return cls(model, actions, next_)

    def copy(self) -> "PolicyGraph":
        g = PolicyGraph(self.model, self.actions.copy(), self.next.copy())
        for name in self._STATS:
            v = getattr(self, name)
            setattr(g, name, None if v is None else np.copy(v))
        g.value_se = self.value_se
        g.particles = self.particles
        return g

    def key(self) -> bytes:
        """Equal keys, equal graphs (actions and edges; statistics aside)."""
        return self.actions.tobytes() + self.next.tobytes()

    def with_root(self, action: int, edges: np.ndarray | None = None) -> "PolicyGraph":
        """A copy (statistics cleared) whose root takes `action` and, if given, the root's edges
        `edges` [observations] to the next layer."""
        g = self.copy()
        g.clear_statistics()
        g.actions[0, 0] = action
        if edges is not None:
            g.next[0][0] = edges
        return g

    def shift(self, obs_code: int, rng: np.random.Generator, action_pool: np.ndarray | None = None,
              horizon: int | None = None) -> "PolicyGraph":
        """The graph for the next time step (section 3.2.3): layers 2..T become 1..T-1, the
        root's edge for the real observation `obs_code` gives the new root (it is swapped to
        index 0 of its layer), and a new last layer with random actions (from `action_pool`)
        and random edges into it is added. `horizon` (default: unchanged) lets the look-ahead
        shrink at the end of an episode: layers beyond it are dropped. Statistics are cleared."""
        if self.horizon == 1:
            return self.shift_to(0, rng, action_pool, horizon)
        return self.shift_to(int(self.next[0][0, int(obs_code)]), rng, action_pool, horizon)

    def shift_to(self, node: int, rng: np.random.Generator, action_pool: np.ndarray | None = None,
                 horizon: int | None = None) -> "PolicyGraph":
        """`shift` with node `node` of layer 1 as the new root (for a step the root's edges do
        not cover: an operator's override, a missing observation)."""
        T, W = self.horizon, self.width
        horizon = T if horizon is None else int(horizon)
        if horizon < 1:
            raise ValueError("horizon must be >= 1")
        if T == 1:
            return PolicyGraph.random(self.model, horizon, W, rng, action_pool)
        r = int(node)
        perm = np.arange(W)
        perm[[0, r]] = perm[[r, 0]]  # new index -> old index in old layer 1
        actions = self.actions[1:].copy()
        next_ = self.next[1:].copy()
        actions[0] = actions[0][perm]
        if len(next_):
            next_[0] = next_[0][perm]
        # grow with random layers, then cut to the horizon
        while actions.shape[0] < horizon:
            pool = np.arange(self.model.n_actions) if action_pool is None else np.asarray(action_pool)
            actions = np.vstack([actions, rng.choice(pool, size=(1, W))])
            next_ = np.concatenate([next_, rng.integers(0, W, size=(1, W, self.n_obs))], axis=0)
        actions = actions[:horizon]
        next_ = next_[: horizon - 1]
        return PolicyGraph(self.model, actions, next_)

    # ---- queries ------------------------------------------------------------------------
    def same_policy(self, t: int, a: int, b: int) -> bool:
        """Nodes a and b of layer t have the same action and the same out-edges."""
        if self.actions[t, a] != self.actions[t, b]:
            return False
        if t == self.horizon - 1 or self.actions[t, a] == 0:  # FINISH ends the episode: edges unused
            return True
        return bool(np.array_equal(self.next[t][a], self.next[t][b]))

    def redirect(self, t: int, old: int, new: int) -> int:
        """Point every edge into node `old` of layer t (t >= 1) at node `new`; returns how many."""
        if t < 1:
            return 0
        hit = self.next[t - 1] == old
        self.next[t - 1][hit] = new
        return int(hit.sum())

    def as_plan(self):
        """(root, action_of, next_node) over nodes (t, q): the conditional-plan interface of
        `planning.exact.evaluate_policy`. Past the last layer next_node gives (T, 0), never used."""
        T = self.horizon

        def action_of(n):
            return int(self.actions[n[0], n[1]])

        def next_node(n, obs):
            t, q = n
            return (t + 1, int(self.next[t][q, int(obs)])) if t < T - 1 else (T, 0)

        return (0, 0), action_of, next_node

    def exact_value(self, world) -> float:
        """The exact expected reward of this graph from the world's belief (tiny worlds only)."""
        from planning.exact import evaluate_policy

        return evaluate_policy(world, self.horizon, *self.as_plan())

    def action_name(self, t: int, q: int) -> str:
        return str(self.model.action(self.actions[t, q]))

    def observation_name(self, code: int) -> str:
        return str(self.model.observation(code))

    # ---- statistics ---------------------------------------------------------------------
    _STATS = ("visit", "value", "p_dirty", "p_grasp", "p_on_table", "edge_prob", "edge_joint")

    def clear_statistics(self) -> None:
        for name in self._STATS:
            setattr(self, name, None)
        self.value_se: float | None = None
        self.particles: int | None = None

    @property
    def has_statistics(self) -> bool:
        return self.visit is not None

    @property
    def root_value(self) -> float | None:
        return None if self.value is None else float(self.value[0, 0])

    def reached(self, t: int, q: int) -> bool:
        return self.visit is not None and self.visit[t, q] > 0

    # ---- exports ------------------------------------------------------------------------
    def to_json(self) -> dict:
        """The graph as one JSON object: `root`, `horizon`, `width`, `objects`, `value`,
        `value_se`, `particles` and a flat list `nodes`; each node has `id` ("t.q"), `layer`,
        `index`, `action`, `visit_prob`, `reward` (the expected reward), `reward_per_visit`,
        `p_dirty`/`p_grasp`/`p_on_table` ({object id: probability}), `next` (the target of
        every observation code, the full edge table) and `edges` (those with probability > 0:
        `observation`, `code`, `prob` = P(obs | node), `joint_prob`, `to`)."""
        ids = list(self.model.ids)
        T, W = self.horizon, self.width
        stats = self.has_statistics
        nodes = []
        for t in range(T):
            for q in range(W):
                node = {
                    "id": node_id(t, q), "layer": t, "index": q,
                    "action": self.action_name(t, q),
                    "action_code": int(self.actions[t, q]),
                }
                if stats:
                    v, p = float(self.visit[t, q]), float(self.value[t, q])
                    node.update({
                        "visit_prob": v, "reward": p,
                        "reward_per_visit": (p / v) if v > 0 else None,
                        "p_dirty": _per_object(ids, self.p_dirty[t, q], v),
                        "p_grasp": _per_object(ids, self.p_grasp[t, q], v),
                        "p_on_table": _per_object(ids, self.p_on_table[t, q], v),
                    })
                else:
                    node.update({"visit_prob": None, "reward": None, "reward_per_visit": None})
                edges = []
                if t < T - 1:
                    node["next"] = [node_id(t + 1, int(x)) for x in self.next[t][q]]
                    for o in range(self.n_obs):
                        pr = float(self.edge_prob[t, q, o]) if stats else None
                        if stats and not pr > 0:
                            continue
                        edges.append({
                            "observation": self.observation_name(o), "code": o,
                            "prob": pr,
                            "joint_prob": float(self.edge_joint[t, q, o]) if stats else None,
                            "to": node_id(t + 1, int(self.next[t][q, o])),
                        })
                node["edges"] = edges
                nodes.append(node)
        return {
            "format": FORMAT, "version": VERSION,
            "root": node_id(0, 0), "horizon": T, "width": W, "objects": ids,
            "observations": [self.observation_name(o) for o in range(self.n_obs)],
            "value": self.root_value, "value_se": self.value_se, "particles": self.particles,
            "nodes": nodes,
        }

    def _shown(self, t: int, q: int) -> bool:
        return self.reached(t, q) if self.has_statistics else (t > 0 or q == 0)

    def _ends(self, t: int, q: int) -> bool:
        """Node (t, q) is a FINISH: the episode ends there, its out-edges are never followed."""
        return self.model.action(self.actions[t, q]).kind == "FINISH"

    def _followed(self) -> set[tuple[int, int]]:
        """The shown nodes an edge of the renderings leads to from the root (edges with
        probability > 0, none out of a FINISH node): what `to_dot` and `render_text` draw."""
        live = {(0, 0)} if self._shown(0, 0) else set()
        for t in range(self.horizon - 1):
            for q in [q for (tt, q) in live if tt == t]:
                if self._ends(t, q):
                    continue
                for o in range(self.n_obs):
                    if self.has_statistics and not self.edge_prob[t, q, o] > 0:
                        continue
                    nxt = (t + 1, int(self.next[t][q, o]))
                    if self._shown(*nxt):
                        live.add(nxt)
        return live

    def to_dot(self, name: str = "policy_graph") -> str:
        """Graphviz dot: one box per reached node (action, visit probability P, expected reward
        V, V/P, and the per-object beliefs), edges labelled with the observation and its
        probability; only edges with probability > 0 (all edges when there are no statistics),
        none out of a FINISH node (it ends the episode), and only the nodes an edge leads to."""
        ids = list(self.model.ids)
        T, W = self.horizon, self.width
        stats = self.has_statistics
        lines = [f"digraph {_dot_id(name)} {{", "  rankdir=LR;",
                 '  node [shape=box, fontname="monospace", fontsize=10];',
                 '  edge [fontname="monospace", fontsize=9];']
        live = self._followed()
        for t in range(T):
            shown = [q for q in range(W) if (t, q) in live]
            lines.append(f"  {{ rank=same; {' '.join(_dot_id(node_id(t, q)) for q in shown)} }}" if shown else "")
            for q in shown:
                label = [f"{node_id(t, q)}  {self.action_name(t, q)}"]
                if stats:
                    v, val = self.visit[t, q], self.value[t, q]
                    label.append(f"P={v:.3f}  V={val:+.3f}  V/P={val / v:+.3f}")
                    for title, arr in (("dirty", self.p_dirty), ("grasp", self.p_grasp), ("table", self.p_on_table)):
                        label.append(f"{title}: " + " ".join(f"{i}={x:.2f}" for i, x in zip(ids, arr[t, q])))
                lines.append(f"  {_dot_id(node_id(t, q))} [label={_dot_str(chr(10).join(label))}];")
        for t in range(T - 1):
            for q in range(W):
                if (t, q) not in live or self._ends(t, q):  # FINISH ends the episode: no edges
                    continue
                for o in range(self.n_obs):
                    if stats and not self.edge_prob[t, q, o] > 0:
                        continue
                    lab = self.observation_name(o) + (f" {self.edge_prob[t, q, o]:.2f}" if stats else "")
                    lines.append(f"  {_dot_id(node_id(t, q))} -> {_dot_id(node_id(t + 1, int(self.next[t][q, o])))}"
                                 f" [label={_dot_str(lab)}];")
        lines.append("}")
        return "\n".join(x for x in lines if x) + "\n"

    def render_text(self) -> str:
        """A plain-text rendering for the terminal: layer by layer, every reached node with its
        action, visiting probability, expected reward and reward / visit, the per-object
        beliefs, and its edges with probability > 0 (none out of a FINISH node: it ends the
        episode; a node only FINISH leads to is not shown)."""
        ids = list(self.model.ids)
        T, W = self.horizon, self.width
        stats = self.has_statistics
        head = f"policy graph  horizon {T}  width {W}"
        if stats:
            head += f"  value {self.root_value:+.3f}"
            if self.value_se is not None:
                head += f" (± {self.value_se:.3f} s.e.)"
            if self.particles is not None:
                head += f"  particles {self.particles}"
        out = [head]
        wid = max([len(i) for i in ids] + [4])
        live = self._followed()
        for t in range(T):
            out.append(f"layer {t}")
            for q in range(W):
                if (t, q) not in live:
                    continue
                line = f"  [{node_id(t, q)}] {self.action_name(t, q):<{wid + 5}}"
                if stats:
                    v, val = self.visit[t, q], self.value[t, q]
                    line += f" visit {v:.3f}  reward {val:+.3f}  reward/visit {val / v:+.3f}"
                out.append(line)
                if stats:
                    out.append("        " + " " * wid + " " + " ".join(f"{i:>{wid}}" for i in ids))
                    for title, arr in (("dirty", self.p_dirty), ("grasp", self.p_grasp), ("table", self.p_on_table)):
                        out.append(f"        {title:>{wid}} " + " ".join(f"{x:>{wid}.2f}" for x in arr[t, q]))
                if self._ends(t, q):
                    out.append("        (FINISH ends the episode: no observation edges)")
                elif t < T - 1:
                    for o in range(self.n_obs):
                        if stats and not self.edge_prob[t, q, o] > 0:
                            continue
                        p = f" {self.edge_prob[t, q, o]:.3f}" if stats else ""
                        out.append(f"        {self.observation_name(o):<{2 * self.model.k + 2}}{p} -> "
                                   f"{node_id(t + 1, int(self.next[t][q, o]))}")
        return "\n".join(out) + "\n"


def _per_object(ids, values, visit) -> dict | None:
    if not visit > 0:
        return None
    return {i: float(x) for i, x in zip(ids, values)}


def _dot_id(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _dot_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\l") + '\\l"'
