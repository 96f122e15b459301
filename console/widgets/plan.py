"""The plan panel: the next action, its expected value, and the policy graph, browsable.

The head gives the proposal and its value - the planner's estimate from the decision's root
action values, the same number the override list shows - with its standard error and what
it means: the expected reward of the look-ahead, counting the world's penalty (-5) for each
dirty object still on the table at its end, beside the value of FINISH now (so that a
negative value reads as "better than stopping by so much").

The graph (a `PolicyGraph.to_json()` dict) is shown as a tree from the root node: each node
line gives its action, visiting probability and expected reward V from that node to the end
of the look-ahead (the same penalty counted); its children are its out-edges, one per
observation (with the edge's probability), each leading to the node of the next layer. A
FINISH node has none: FINISH ends the episode. Nodes of a layered graph are shared between
paths, so children are built lazily when a node is expanded; the depth is the horizon, so
the tree is finite.
"""

from __future__ import annotations

from typing import Any

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Static, Tree
from textual.widgets.tree import TreeNode

from console.widgets.view import PlanView


def _fmt(value: Any, spec: str = "+.2f") -> str:
    return "-" if value is None else format(float(value), spec)


def graph_nodes(graph: dict) -> tuple[Any, dict[Any, dict]]:
    """(root id, {id: node}) from a policy graph's JSON."""
    nodes = {n["id"]: n for n in graph["nodes"]}
    return graph["root"], nodes


def node_label(node: dict) -> Text:
    """`[t.q] ACTION  P=visit  V=expected reward  V/P=reward given reached`."""
    text = Text()
    text.append(f"[{node['id']}] ", style="dim")
    text.append(str(node["action"]), style="bold")
    text.append(f"  P={_fmt(node.get('visit_prob'), '.2f')}", style="cyan")
    text.append(f"  V={_fmt(node.get('reward'))}", style="green")
    if node.get("reward_per_visit") is not None:
        text.append(f"  V/P={_fmt(node['reward_per_visit'])}", style="dim green")
    return text


def belief_lines(node: dict) -> list[Text]:
    """The belief at a node, one line each for P(dirty), P(grasp), P(on table) per object."""
    lines = []
    for name, key in (("P(dirty)", "p_dirty"), ("P(grasp)", "p_grasp"), ("P(table)", "p_on_table")):
        values = node.get(key)
        if values:
            lines.append(Text(f"{name} " + " ".join(f"{k}={float(v):.2f}" for k, v in values.items()),
                              style="dim"))
    return lines


def node_edges(node: dict) -> list[dict]:
    """The observation edges shown under a node: none after FINISH (it ends the episode; the
    graph's edge table still has entries there, never followed)."""
    return [] if node.get("action") == "FINISH" else list(node.get("edges") or [])


def value_text(value: float | None, se: float | None) -> str:
    """`+2.52 ± 0.04`, `+2.52` without a standard error, `-` without a value."""
    if value is None:
        return "-"
    return f"{value:+.2f}" + ("" if se is None else f" ± {se:.2f}")


def value_notes(plan: PlanView) -> list[str]:
    """What the proposal's value means, longest first (the panel shows the longest that fits):
    the reward the look-ahead counts, the penalty at its end, and FINISH now for comparison."""
    steps = "the look-ahead" if plan.horizon is None else (
        "the next step" if plan.horizon == 1 else f"the next {plan.horizon} steps")
    short_steps = "look-ahead" if plan.horizon is None else f"{plan.horizon}-step"
    penalty = "" if plan.dirty_left is None else f"{plan.dirty_left:+g}"
    finish = "" if plan.finish_value is None or plan.action == "FINISH" else f"{plan.finish_value:+.2f}"
    if plan.value is None:
        return []
    tail_long = f"; FINISH now: {finish}" if finish else ""
    tail = f"; FINISH now {finish}" if finish else ""
    tail_short = f"; FINISH {finish}" if finish else ""
    if penalty:
        return [f"value: the expected reward of {steps}, {penalty} for each dirty object still on the "
                f"table after them{tail_long}",
                f"value: expected reward of {steps}, {penalty} per dirty object left after them{tail}",
                f"= {short_steps} reward, {penalty} per dirty object left{tail}",
                f"{short_steps} reward, {penalty}/dirty left{tail}",
                f"{short_steps} reward, {penalty}/dirty left{tail_short}"]
    return [f"value: the expected reward of {steps}{tail_long}", f"= {short_steps} reward{tail}",
            f"{short_steps} reward{tail_short}"]


def edge_label(edge: dict, target: dict | None) -> Text:
    text = Text()
    text.append(f"{edge['observation']}", style="magenta")
    if edge.get("prob") is not None:
        text.append(f" ({float(edge['prob']):.2f})", style="dim")
    text.append(" -> ")
    if target is None:
        text.append(f"n{edge['to']} (missing)", style="red")
    else:
        text.append_text(node_label(target))
    return text


class PlanPanel(Vertical):
    DEFAULT_CSS = """
    PlanPanel { height: 1fr; }
    PlanPanel #plan-head { height: auto; }
    PlanPanel Tree { height: 1fr; }
    """

    def compose(self) -> ComposeResult:
        yield Static("no plan yet", id="plan-head")
        tree: Tree[Any] = Tree("policy graph", id="plan-tree")
        tree.show_root = True
        yield tree

    def on_mount(self) -> None:
        self._graph: dict[Any, dict] = {}
        self._plan: PlanView | None = None
        self._note = ""

    def on_resize(self) -> None:
        self._head()
        self._tree_title()

    def _tree_title(self) -> None:
        """The tree's root line: the graph's shape, and what V is where it fits (the graph's
        own forward-pass estimate, node by node - not the head's value)."""
        plan = self._plan
        if plan is None or not plan.graph:
            return
        title = f"policy graph  T={plan.graph.get('horizon', '?')} W={plan.graph.get('width', '?')}"
        if plan.graph.get("particles"):
            title += f"  {plan.graph['particles']} particles"
        explained = title + "  (V: its own estimate of the reward from the node on)"
        tree = self.query_one("#plan-tree", Tree)
        tree.root.set_label(explained if len(explained) + 2 <= self.size.width - 2 else title)

    def show(self, plan: PlanView | None, *, note: str = "") -> None:
        tree = self.query_one("#plan-tree", Tree)
        tree.clear()
        self._graph = {}
        self._plan, self._note = plan, note
        self._head()
        if plan is None:
            tree.root.set_label("policy graph: -")
            return
        if not plan.graph:
            tree.root.set_label("policy graph: none (this planner has no graph)")
            return
        root_id, self._graph = graph_nodes(plan.graph)
        root = self._graph.get(root_id)
        self._tree_title()
        if root is None:
            return
        first = tree.root.add(node_label(root), data=root_id)
        self._fill(first, expand_depth=2)
        tree.root.expand()

    def _head(self) -> None:
        """The proposal, its value and what the value means (the longest note that fits)."""
        head = self.query_one("#plan-head", Static)
        plan, note = self._plan, self._note
        if plan is None:
            head.update(Text(note or "no plan", style="italic"))
            return
        line = Text()
        line.append("next ", style="bold")
        line.append(plan.action, style="bold reverse")
        line.append(f"   value {value_text(plan.value, plan.value_se)}")
        if plan.chooser and plan.chooser != "planner":
            line.append(f"   taken by {plan.chooser}", style="yellow")
        width = max(1, head.content_region.width or self.size.width - 2)
        lines = 2 if self.size.height >= 12 else 1  # a tall panel spares a second line
        notes = value_notes(plan)
        fitting = [n for n in notes if len(n) <= width * lines]
        if notes:
            line.append("\n" + (fitting[0] if fitting else notes[-1]), style="dim")
        if note:
            line.append(f"\n{note}", style="italic")
        head.update(line)

    def _fill(self, tree_node: TreeNode, expand_depth: int = 0) -> None:
        node = self._graph.get(tree_node.data)
        if node is None or tree_node.children:
            return
        beliefs = belief_lines(node)
        if beliefs:
            holder = tree_node.add(Text("belief at this node", style="dim italic"), data=None)
            for line in beliefs:
                holder.add_leaf(line)
        for edge in node_edges(node):
            target = self._graph.get(edge["to"])
            leaf = target is None or (not node_edges(target) and not belief_lines(target))
            child = tree_node.add(edge_label(edge, target), data=edge["to"], allow_expand=not leaf)
            if expand_depth > 1 and not leaf:
                self._fill(child, expand_depth - 1)
        if expand_depth > 0:
            tree_node.expand()

    def on_tree_node_expanded(self, event: Tree.NodeExpanded) -> None:
        self._fill(event.node)
