"""The package's structure: imports run one way (no circles, down the layers), studies in a wing.

The import graph is read from the source with ``ast``; every ``import`` counts, those inside
functions and under ``TYPE_CHECKING`` included (docs/architecture.md, "The house").
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PKG = "flexarm"


def _modules() -> dict[str, Path]:
    mods = {}
    for path in sorted((SRC / PKG).rglob("*.py")):
        name = ".".join(path.relative_to(SRC).with_suffix("").parts)
        mods[name.removesuffix(".__init__")] = path
    return mods


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports (anywhere in the file)."""
    mods = _modules()
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    parts = parts[: len(parts) - node.level + 1]
                    base = ".".join([*parts, base] if base else parts)
                subs = [f"{base}.{a.name}" for a in node.names]
                # ``from flexarm import outputs`` imports the module, not the package's names
                names = subs if all(s in mods for s in subs) else [base, *subs]
            for name in names:
                while name and name not in mods:
                    name = name.rpartition(".")[0]
                if name and name != mod:
                    edges[mod].add(name)
    return edges


def circles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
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

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_the_package_has_no_import_circle():
    """Imports run one way: no module imports (through others) a module that imports it."""
    assert circles(import_graph()) == []


def test_the_circle_finder_finds_a_circle():
    """The check can fail: a two-module loop and a self-contained chain."""
    assert circles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
    assert circles({"a": {"b"}, "b": set()}) == []


#: The layers, in the order a run flows through them (docs/architecture.md, "The house"): a
#: module may import its own layer and those before it.  The Result is a data type below the
#: runner (the runner fills it; it imports no core); outputs derives from a run's states with
#: the kernels and hands the Result its lazy groups, so the runner can use it.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("base", ("exceptions", "_version", "_types", "_validate", "_io", "_cache", "_jit", "_schema")),
    ("spec", ("spec", "config", "tasks", "tasks.specs", "urdf", "spatial.spec")),
    ("model", ("beam", "model", "spatial", "spatial.chain", "spatial.dynamics", "spatial.urdf")),
    (
        "kernels",
        ("_aot", "_linalg", "kinematics", "dynamics", "modal", "tasks.compiled", "spatial.tasks"),
    ),
    ("strategies", ("strategies", "strategies.*", "shaping")),
    ("step", ("step",)),
    ("schemes", ("schemes", "schemes.*")),
    ("result", ("results",)),
    ("outputs", ("outputs", "limits")),
    ("runner", ("runner",)),
    ("edges", ("metrics", "plotting", "report", "spatial.plotting")),
    (
        "studies",
        (
            "studies",
            "studies.*",
            "spatial.run",
            "spatial.replay",
            "spatial.validate",
            "spatial.compare",
            "spatial.optimal",
        ),
    ),
    ("cli", ("cli", "", "_compile", "_warmup")),
)

#: The one import against the flow: the model-file reader checks ``simulation.scheme`` against
#: the scheme registry's names (``flexarm.schemes`` imports nothing heavy).
UPWARD = {("flexarm.spec", "flexarm.schemes")}


def layer_of(module: str) -> int:
    """The index in :data:`LAYERS` of a module of the package."""
    rel = module.removeprefix(PKG).removeprefix(".")
    for i, (_, members) in enumerate(LAYERS):
        for m in members:
            if rel == m or (m.endswith(".*") and rel.startswith(m[:-1])):
                return i
    raise AssertionError(f"{module} is in no layer: add it to LAYERS")


def test_every_module_has_a_layer_and_imports_run_down_them():
    """Imports run down the layers, but for the one named upward import."""
    edges = import_graph()
    upward = {(m, d) for m, deps in edges.items() for d in deps if layer_of(d) > layer_of(m)}
    assert upward == UPWARD


def test_the_layer_check_can_fail():
    """A kernel importing the runner would run upward."""
    assert layer_of("flexarm.kinematics") < layer_of("flexarm.runner")
    assert layer_of("flexarm.strategies.qp") < layer_of("flexarm.step")
