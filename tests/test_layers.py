"""The packages' layers: every import (inside functions too) runs down the layers, and no module
imports, directly or through others, itself.

jaxja: config < agents < algos < figures < run < study < cli; the package root (`jaxja`) and
`__main__` sit above all, and nothing inside imports the root. jaxja_envs: its core < render <
adapters < cli; jaxja_envs is below all of jaxja.
"""

from __future__ import annotations

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("jaxja_envs", "jaxja")
# (package, subpackage or module directly under it) -> layer; unnamed ones are layer 0.
LAYERS = {
    "jaxja_envs": {"render": 1, "adapters": 2, "cli": 3, "__main__": 3},
    "jaxja": {"config": 0, "agents": 1, "algos": 2, "figures": 3, "run": 4, "study": 5,
              "cli": 6, "__main__": 7},
}
TOP = 100  # a package root: the public facade, above everything of its package


def modules() -> dict[str, pathlib.Path]:
    found = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            found[name.removesuffix(".__init__")] = path
    return found


def imports_of(name: str, path: pathlib.Path, known: set[str]) -> set[str]:
    """The project's modules that `name` imports anywhere in its file (functions included)."""
    def resolve(target: str) -> str | None:
        while target and target not in known:
            target = target.rpartition(".")[0]
        return target or None

    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = name.split(".")[: len(name.split(".")) - node.level
                                        + (path.name == "__init__.py")]
                base = ".".join(parts + [base] if base else parts)
            subs = [f"{base}.{alias.name}" for alias in node.names]
            # `from pkg import module` imports the module; `from pkg import name` the package
            targets = [s for s in subs if s in known] or [base]
            if len(targets) < len(subs) and targets != [base]:
                targets.append(base)
        else:
            continue
        found |= {r for t in targets if t.split(".")[0] in PACKAGES
                  if (r := resolve(t)) and r != name}
    return found


def layer(name: str) -> tuple[int, int]:
    package, _, rest = name.partition(".")
    rank = PACKAGES.index(package)
    if not rest:
        return rank, TOP
    return rank, LAYERS[package].get(rest.split(".")[0], 0)


GRAPH = {name: imports_of(name, path, set(modules())) for name, path in modules().items()}


def test_the_graph_sees_the_packages():
    assert "jaxja.algos.ppo" in GRAPH and "jaxja_envs.engine" in GRAPH
    assert "jaxja.agents.policy" in GRAPH["jaxja.algos.ppo"]  # a plain import is seen
    assert "jaxja_envs.render.tiles" in GRAPH["jaxja_envs.adapters._host"]  # inside a function


@pytest.mark.parametrize("name", sorted(GRAPH))
def test_imports_run_down_the_layers(name):
    up = sorted(t for t in GRAPH[name] if layer(t) > layer(name))
    assert not up, f"{name} (layer {layer(name)}) imports layers above it: {up}"


def test_no_import_cycles():
    cycles, index, low, stack, on_stack = [], {}, {}, [], set()

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(GRAPH[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while not component or component[-1] != v:
                component.append(stack.pop())
                on_stack.discard(component[-1])
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"


def test_a_cycle_would_be_found(tmp_path):
    """The checker itself: a module importing its package's root is caught as going up."""
    assert layer("jaxja") > layer("jaxja.algos.ppo")
    assert layer("jaxja.run.runner") > layer("jaxja.algos.ppo")
    assert layer("jaxja_envs.render.tiles") > layer("jaxja_envs.engine")
    assert layer("jaxja.config") > layer("jaxja_envs")  # jaxja_envs is below all of jaxja
    path = tmp_path / "m.py"
    path.write_text("def f():\n    from jaxja.run import runner\n")
    assert imports_of("jaxja.algos.m", path, set(GRAPH)) == {"jaxja.run.runner"}
