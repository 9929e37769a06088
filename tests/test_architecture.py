"""The package's imports run one way: no module, and no package, imports one that imports it back; and the
layers run in the order the README states."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent / "explorenav"
README = ROOT.parent / "README.md"


def _graph() -> dict[str, set[str]]:
    """module -> the explorenav modules it imports (function-local imports included)."""
    mods = {}
    for p in ROOT.rglob("*.py"):
        name = ".".join(p.relative_to(ROOT.parent).with_suffix("").parts)
        mods[name.removesuffix(".__init__")] = p
    graph = {m: set() for m in mods}
    for name, p in mods.items():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("explorenav"):
                targets = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            graph[name] |= {t for t in targets if t in mods and t != name}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}

    def visit(v: str, path: list[str]) -> list[str] | None:
        state[v] = 1
        for w in sorted(graph.get(v, ())):
            if state.get(w) == 1:
                return [*path, v, w]
            if w not in state and (found := visit(w, [*path, v])):
                return found
        state[v] = 2
        return None

    for v in sorted(graph):
        if v not in state and (found := visit(v, [])):
            return found
    return None


def _package(module: str) -> str:
    return ".".join(module.split(".")[:2])


def test_no_module_imports_cycle():
    assert _cycle(_graph()) is None


def test_no_package_imports_cycle():
    packages: dict[str, set[str]] = {}
    for a, targets in _graph().items():
        packages.setdefault(_package(a), set()).update(_package(b) for b in targets if _package(b) != _package(a))
    assert _cycle(packages) is None


def test_the_cycle_check_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def readme_layers() -> list[list[str]]:
    """The README's import chain, "Imports run one way, lower layers first: a → b, c → ... (", as layers of names."""
    text = " ".join(README.read_text().split())
    chain = re.search(r"Imports run one way, lower layers first: (.*?): each imports", text).group(1)
    return [[re.sub(r"\(.*?\)", "", name).strip() for name in layer.split(",")] for layer in chain.split("→")]


def test_readme_layers_name_every_package():
    named = {n for layer in readme_layers() for n in layer}
    packages = {p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file() or (p.is_dir() and any(p.glob("*.py")))}
    assert packages <= named, sorted(packages - named)
    assert all((ROOT / n).is_dir() or (ROOT / f"{n}.py").is_file() for n in named), named


def test_imports_follow_the_readme_layer_order():
    layer_of = {f"explorenav.{n}": i for i, layer in enumerate(readme_layers()) for n in layer}
    against = []
    for a, targets in _graph().items():
        pa = _package(a)
        for b in targets:
            pb = _package(b)
            if pa in layer_of and pb in layer_of and pa != pb and layer_of[pb] >= layer_of[pa]:
                against.append(f"{a} imports {b}")
    assert not against, against
