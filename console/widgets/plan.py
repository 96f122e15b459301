"""The plan panel: the next action, its expected value, and the policy graph, browsable.

The graph (a `PolicyGraph.to_json()` dict) is shown as a tree from the root node: each node
line gives its action, visiting probability and expected reward; its children are its
out-edges, one per observation (with the edge's probability), each leading to the node of
the next layer. Nodes of a layered graph are shared between paths, so children are built
lazily when a node is expanded; the depth is the horizon, so the tree is finite.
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

    def show(self, plan: PlanView | None, *, note: str = "") -> None:
        head = self.query_one("#plan-head", Static)
        tree = self.query_one("#plan-tree", Tree)
        tree.clear()
        self._graph = {}
        if plan is None:
            head.update(Text(note or "no plan", style="italic"))
            tree.root.set_label("policy graph: -")
            return
        line = Text()
        line.append("next ", style="bold")
        line.append(plan.action, style="bold reverse")
        line.append(f"   value {_fmt(plan.value)}")
        if plan.chooser and plan.chooser != "planner":
            line.append(f"   taken by {plan.chooser}", style="yellow")
        if note:
            line.append(f"\n{note}", style="italic")
        head.update(line)
        if not plan.graph:
            tree.root.set_label("policy graph: none (this planner has no graph)")
            return
        root_id, self._graph = graph_nodes(plan.graph)
        root = self._graph.get(root_id)
        title = f"policy graph  T={plan.graph.get('horizon', '?')} W={plan.graph.get('width', '?')}"
        if plan.graph.get("particles"):
            title += f"  {plan.graph['particles']} particles"
        tree.root.set_label(title)
        if root is None:
            return
        first = tree.root.add(node_label(root), data=root_id)
        self._fill(first, expand_depth=2)
        tree.root.expand()

    def _fill(self, tree_node: TreeNode, expand_depth: int = 0) -> None:
        node = self._graph.get(tree_node.data)
        if node is None or tree_node.children:
            return
        beliefs = belief_lines(node)
        if beliefs:
            holder = tree_node.add(Text("belief at this node", style="dim italic"), data=None)
            for line in beliefs:
                holder.add_leaf(line)
        for edge in node.get("edges", []):
            target = self._graph.get(edge["to"])
            leaf = target is None or (not target.get("edges") and not belief_lines(target))
            child = tree_node.add(edge_label(edge, target), data=edge["to"], allow_expand=not leaf)
            if expand_depth > 1 and not leaf:
                self._fill(child, expand_depth - 1)
        if expand_depth > 0:
            tree_node.expand()

    def on_tree_node_expanded(self, event: Tree.NodeExpanded) -> None:
        self._fill(event.node)
