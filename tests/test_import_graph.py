"""The import graph inside ``hiercontrol/``: no circle, and no import from a floor to a higher one.

Every ``hiercontrol/**/*.py`` is parsed with ``ast`` (nothing is imported); an edge is any
``import hiercontrol...`` or ``from hiercontrol... import`` (relative ones too), at module level
or inside a function, except under ``if TYPE_CHECKING:`` (annotations only, never run). The
floors are the table of docs/architecture.md: a module may import its own floor and the floors
below, never one above. A new top-level module or package must be given a floor in
:data:`FLOORS`.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "hiercontrol"

#: floor of each top-level module or package of hiercontrol (0 is the ground floor)
FLOORS = {
    # containers, the timing model, helpers without a layer
    "types": 0,
    "rates": 0,
    "versions": 0,
    # the checkpoint format: written by training, read by deployment
    "checkpoint": 0,
    "overrides": 0,
    "assets": 0,
    "xp": 0,
    # the four layer contracts
    "interfaces": 1,
    # the robot model (Pinocchio registry, MuJoCo spec)
    "robots": 2,
    # the four layers
    "joint_laws": 3,
    "references": 3,
    "estimators": 3,
    "policies": 3,
    # the safety supervisor beside them (it reads what they produce)
    "supervisor": 3,
    # the multi-rate scheduler and the simulated world
    "controller": 4,
    "sim": 4,
    "terrains": 4,
    # the composition root: deployment from names and checkpoints, the exporters
    "deploy": 5,
    # the batched environment and PPO
    "training": 6,
    # closed-loop runs: episode, course, grid, run assembly; the control-tick benchmark
    "evaluation": 7,
    "bench": 7,
    # argument parsing, and the public one-call API beside it
    "cli": 8,
    "api": 8,
}
#: upward edges known and owned elsewhere, each with why it is not fixed here; the strict xfail
#: below fails once an edge is gone, so the entry is removed with it
KNOWN_UPWARD: dict[tuple[str, str], str] = {}
#: named explicitly: the layers never reach up to these
LAYERS = ("types", "interfaces", "rates", "robots", "joint_laws", "references", "estimators",
          "policies")  # fmt: skip
UPPER = ("controller", "deploy", "evaluation", "training", "cli")


def _modules() -> dict[str, tuple[Path, bool]]:
    """Dotted name -> (file, is a package ``__init__``)."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST, annotations: bool = False):
    """Import nodes, skipping ``if TYPE_CHECKING:`` bodies unless ``annotations``."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if not annotations and isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def import_graph(annotations: bool = False) -> dict[str, set[str]]:
    """Module -> the hiercontrol modules it imports (the deepest existing module named);
    ``annotations``: the ``if TYPE_CHECKING:`` imports count too."""
    mods = _modules()

    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for mod, (path, is_pkg) in mods.items():
        pkg = mod if is_pkg else mod.rpartition(".")[0]
        targets = set()
        for node in _imports(ast.parse(path.read_text(), str(path)), annotations):
            if isinstance(node, ast.Import):
                targets |= {resolve(a.name) for a in node.names if a.name.startswith("hiercontrol")}
                continue
            if node.level:  # relative: from .x import y
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                name = ".".join([*base, *([node.module] if node.module else [])])
            else:
                name = node.module or ""
            if name.split(".")[0] != "hiercontrol":
                continue
            for alias in node.names:  # ``from pkg import submodule`` imports the submodule
                full = f"{name}.{alias.name}"
                targets.add(full if full in mods else resolve(name))
        targets.discard(mod)
        targets.discard(None)
        graph[mod] = targets
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def _top(mod: str) -> str:
    return mod.split(".")[1] if "." in mod else ""


def test_the_graph_sees_function_level_and_relative_imports():
    graph = import_graph()
    # function-level: the CLI imports the library inside its commands
    assert "hiercontrol.evaluation.run_setup" in graph["hiercontrol.cli.run"]
    assert "hiercontrol.deploy.export" in graph["hiercontrol.cli.evaluate"]
    # ``from pkg import sub`` is an edge to the submodule
    assert "hiercontrol.policies.observation" in graph["hiercontrol.controller"]


def test_no_import_cycles():
    graph = import_graph()
    found = _cycles(graph)
    lines = [f"{a} -> {b}" for comp in found for a in comp for b in sorted(graph[a] & set(comp))]
    assert not found, "import cycles:\n" + "\n".join(lines)


def test_no_import_cycles_even_through_annotations():
    graph = import_graph(annotations=True)
    found = _cycles(graph)
    assert not found, f"import cycles (TYPE_CHECKING imports counted): {found}"


def test_deployment_imports_nothing_of_training():
    bad = [
        f"{a} -> {b}"
        for a, targets in sorted(import_graph(annotations=True).items())
        if _top(a) == "deploy"
        for b in sorted(targets)
        if _top(b) == "training"
    ]
    assert not bad, "\n".join(bad)


def test_every_module_is_on_a_floor():
    unplaced = sorted({_top(m) for m in import_graph() if _top(m) and _top(m) not in FLOORS})
    assert not unplaced, f"give these a floor in FLOORS (and docs/architecture.md): {unplaced}"


def _upward() -> list[tuple[str, str]]:
    return [
        (a, b)
        for a, targets in sorted(import_graph().items())
        for b in sorted(targets)
        if _top(a) in FLOORS and _top(b) in FLOORS and FLOORS[_top(b)] > FLOORS[_top(a)]
    ]


def test_no_import_from_a_higher_floor():
    up = [
        f"{a} (floor {FLOORS[_top(a)]}) -> {b} (floor {FLOORS[_top(b)]})"
        for a, b in _upward()
        if (a, b) not in KNOWN_UPWARD
    ]
    assert not up, "imports up the floors:\n" + "\n".join(up)


@pytest.mark.skipif(not KNOWN_UPWARD, reason="no known upward edge")
@pytest.mark.xfail(strict=True, reason="; ".join(KNOWN_UPWARD.values()))
def test_no_known_upward_edge_is_left():
    left = [f"{a} -> {b}" for a, b in _upward() if (a, b) in KNOWN_UPWARD]
    assert not left, "\n".join(left)


def test_the_layers_never_import_the_scheduler_deployment_evaluation_training_or_cli():
    assert max(FLOORS[k] for k in LAYERS) < min(FLOORS[k] for k in UPPER)
    bad = [
        f"{a} -> {b}"
        for a, targets in sorted(import_graph().items())
        if _top(a) in LAYERS
        for b in sorted(targets)
        if _top(b) in UPPER
    ]
    assert not bad, "\n".join(bad)
