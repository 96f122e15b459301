"""The house rules of docs/architecture.md, checked on the code (issue 23, item 4).

Every module of the five packages is parsed with `ast` and every import is taken - at module
level and inside functions, `from x import y` counted as an import of module `x.y` when `y` is
a module and of `x` otherwise, relative imports resolved - to build the graph of imports
between the project's own modules. The checks:

(a) no import circle between the project's modules (a strongly connected component of more
    than one module, or a module importing itself), except the circles in `PENDING`;
(b) no import upward between the layers console -> sessions -> scene -> planning: scene never
    imports sessions or console, sessions never console, planning none of them, nor pydrake,
    open3d, cv2 or textual (not even inside a function);
(c) motion (the code that steers the arm: `scene.motion` and every module it imports, however
    deep) never imports the simulator's truth: not `scene.truth`, nor any module that asks the
    simulator for what only it knows (`TRUTH_CALLS`: body poses and velocities, contacts, the
    label image, `ground_truth`).

Run against another checkout: `python tests/test_architecture.py /path/to/checkout`.
"""

from __future__ import annotations

import ast
import functools
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planning", "scene", "sessions", "console", "models")
LAYERS = {"planning": 0, "scene": 1, "sessions": 2, "console": 3}   # models: data, no Python logic
PLANNING_NEVER = ("pydrake", "open3d", "cv2", "textual")
MOTION = "scene.motion"
TRUTH = "scene.truth"
# What only the simulator knows: a module of motion's imports that uses one of these reads the truth.
TRUTH_CALLS = ("ground_truth", "EvalBodyPoseInWorld", "EvalBodySpatialVelocityInWorld", "GetFreeBodyPose",
               "get_body_poses_output_port", "get_contact_results_output_port", "label_image_output_port")

# Circles that other changes of issue 23 cut (empty: every circle is cut). Each
# entry is the exact set of modules of one circle; the test fails on any other circle and on
# one of these that has grown (a circle that shrank or went is fine).
PENDING: set[frozenset] = set()


# ----------------------------------------------------------------------------- the graph

def modules(root: Path) -> dict[str, Path]:
    """Every module of the five packages: dotted name -> file."""
    out = {}
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts.pop()
            if any(p.startswith(".") or p == "__pycache__" for p in parts):
                continue
            out[".".join(parts)] = path
    return out


def imports(name: str, path: Path, known: set[str]) -> list[tuple[str, int]]:
    """(imported name, line) of every import in the file, anywhere in it; `from x import y`
    gives `x.y` when that is one of the `known` modules, else `x`."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:
                sub = f"{mod}.{a.name}"
                out.append((sub if sub in known else mod, node.lineno))
    return out


@functools.lru_cache(maxsize=4)
def graph(root: Path = ROOT):
    """(edges: module -> {imported project module: first line}, external: module -> {top-level
    name of a non-project import: first line})."""
    mods = modules(root)
    known = set(mods)
    edges: dict[str, dict[str, int]] = {m: {} for m in mods}
    external: dict[str, dict[str, int]] = {m: {} for m in mods}
    for m, path in mods.items():
        for target, line in imports(m, path, known):
            top = target.split(".")[0]
            if top in PACKAGES:
                # `import scene.perception.kernels` or a name from a package: the longest known prefix
                while target not in known and "." in target:
                    target = target.rpartition(".")[0]
                if target in known and target != m:
                    edges[m].setdefault(target, line)
                elif target == m:
                    edges[m].setdefault(m, line)
            else:
                external[m].setdefault(top, line)
    return edges, external


def circles(edges: dict[str, dict[str, int]]) -> list[frozenset]:
    """The strongly connected components with a circle in them (Tarjan, iterative)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]
    for start in sorted(edges):
        if start in index:
            continue
        work = [(start, iter(sorted(edges[start])))]
        index[start] = low[start] = counter[0]
        counter[0] += 1
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = set()
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.add(w)
                        if w == v:
                            break
                    if len(comp) > 1 or v in edges[v]:
                        out.append(frozenset(comp))
    return out


def chain(edges, comp: frozenset) -> str:
    """One shortest circle through the component's first module, as `a:line -> b:line -> ... -> a`."""
    start = min(comp)
    prev = {start: None}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(edges[v]):
            if w == start:
                path = [v]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])
                path.reverse()
                path.append(start)
                return " -> ".join(f"{a} (line {edges[a][b]})" for a, b in zip(path, path[1:])) + f" -> {start}"
            if w in comp and w not in prev:
                prev[w] = v
                queue.append(w)
    return ", ".join(sorted(comp))


def closure(edges, start: str) -> dict[str, str | None]:
    """Every module `start` imports, however deep: module -> the module that imports it."""
    seen = {start: None}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(edges.get(v, ())):
            if w not in seen:
                seen[w] = v
                queue.append(w)
    return seen


# ----------------------------------------------------------------------------- the checks

def circle_problems(root: Path = ROOT, pending=PENDING) -> list[str]:
    edges, _ = graph(root)
    out = []
    for comp in circles(edges):
        if any(comp <= p for p in pending):
            continue
        grown = [p for p in pending if p < comp]
        what = "a pending circle has grown" if grown else "an import circle"
        out.append(f"{what} ({len(comp)} modules: {', '.join(sorted(comp))}): {chain(edges, comp)}")
    return out


def layer_problems(root: Path = ROOT) -> list[str]:
    edges, external = graph(root)
    out = []
    for m in sorted(edges):
        layer = LAYERS.get(m.split(".")[0])
        if layer is None:
            continue
        for target, line in sorted(edges[m].items()):
            t = LAYERS.get(target.split(".")[0])
            if t is not None and t > layer:
                out.append(f"{m} (line {line}) imports {target}: an import upward "
                           f"({m.split('.')[0]} may import only {', '.join(k for k, v in LAYERS.items() if v <= layer)})")
        if m.split(".")[0] == "planning":
            for name, line in sorted(external[m].items()):
                if name in PLANNING_NEVER:
                    out.append(f"{m} (line {line}) imports {name}: planning imports no Drake, open3d, OpenCV or Textual")
    return out


def truth_calls(path: Path) -> dict[str, int]:
    """The `TRUTH_CALLS` names a file uses or defines: name -> first line."""
    out: dict[str, int] = {}
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        name = (node.attr if isinstance(node, ast.Attribute) else node.id if isinstance(node, ast.Name)
                else node.name if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) else None)
        if name in TRUTH_CALLS:
            out.setdefault(name, node.lineno)
    return out


def truth_problems(root: Path = ROOT) -> list[str]:
    edges, _ = graph(root)
    files = modules(root)
    if MOTION not in edges:
        return [f"{MOTION} is missing: the check needs the module that steers the arm"]
    reach = closure(edges, MOTION)
    out = []
    for m in sorted(reach):
        calls = truth_calls(files[m])
        if m != TRUTH and not calls:
            continue
        path = [m]
        while reach[path[-1]] is not None:
            path.append(reach[path[-1]])
        path.reverse()
        via = " -> ".join(f"{a} (line {edges[a][b]})" for a, b in zip(path, path[1:])) + f" -> {m}" \
            if len(path) > 1 else m
        what = "the truth module" if m == TRUTH else \
            "simulator truth (" + ", ".join(f"{k} line {v}" for k, v in sorted(calls.items(), key=lambda kv: kv[1])) + ")"
        out.append(f"motion reads the simulator's truth: {via} uses {what}")
    return out


def test_the_graph_sees_imports_inside_functions_and_relative_ones(tmp_path):
    pkg = tmp_path / "scene"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from scene import b\n    from .c import X\n")
    (pkg / "b.py").write_text("import scene.a\n")
    (pkg / "c.py").write_text("X = 1\n")
    (pkg / "sub").mkdir()
    (pkg / "sub" / "__init__.py").write_text("from ..c import X\n")
    edges, _ = graph(tmp_path)
    assert edges["scene.a"] == {"scene.b": 2, "scene.c": 3}
    assert edges["scene.b"] == {"scene.a": 1} and edges["scene.sub"] == {"scene.c": 1}
    assert circles(edges) == [frozenset({"scene.a", "scene.b"})]
    assert chain(edges, frozenset({"scene.a", "scene.b"})) == "scene.a (line 2) -> scene.b (line 1) -> scene.a"
    assert circle_problems(tmp_path, pending={frozenset({"scene.a", "scene.b"})}) == []
    assert circle_problems(tmp_path, pending={frozenset({"scene.a", "scene.b", "scene.c"})}) == []   # shrunk: fine
    (pkg / "c.py").write_text("X = 1\nimport scene.b\n")                                          # b -> a -> c -> b
    graph.cache_clear()
    grown = circle_problems(tmp_path, pending={frozenset({"scene.a", "scene.b"})})
    assert len(grown) == 1 and grown[0].startswith("a pending circle has grown (3 modules")
    other = circle_problems(tmp_path, pending={frozenset({"scene.x", "scene.y"})})
    assert len(other) == 1 and other[0].startswith("an import circle (3 modules: scene.a, scene.b, scene.c)")


def test_no_import_circle_but_the_pending_ones():
    problems = circle_problems()
    assert not problems, "\n".join(problems)


def test_no_import_upward_between_the_layers():
    problems = layer_problems()
    assert not problems, "\n".join(problems)


def test_motion_never_imports_the_simulators_truth():
    problems = truth_problems()
    assert not problems, "\n".join(problems)


if __name__ == "__main__":   # python tests/test_architecture.py [CHECKOUT]
    where = Path(sys.argv[1]).resolve() if len(sys.argv) > 1 else ROOT
    found = circle_problems(where) + layer_problems(where) + truth_problems(where)
    print("\n".join(found) or "ok")
    sys.exit(1 if found else 0)
