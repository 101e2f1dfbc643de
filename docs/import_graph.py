"""Print the import graph of the installed packages etpc, etpc.io, etpc.design, etpc.testbed.

Parses every module with :mod:`ast` (nothing is imported), resolves relative imports, and maps
the source folders to their installed names as pyproject.toml's ``package-dir`` does
(``design/`` -> ``etpc.design``, ``testbed/`` -> ``etpc.testbed``). Prints a Markdown table of
the internal imports of each module (lazy ones, inside a function, marked ``*``) and a Mermaid
graph of the edges between layers; docs/architecture.md includes that output.

Usage: ``python docs/import_graph.py [REPO_ROOT]``
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

__all__ = ["module_map", "edges", "layer_of", "cycles", "main"]

FOLDERS = {"etpc": "etpc", "design": "etpc.design", "testbed": "etpc.testbed"}
LAYERS = ("etpc.testbed", "etpc.design", "etpc.io", "etpc")
#: Height of each layer: an edge from a lower to a higher one is "upward".
RANK = {"etpc": 0, "etpc.io": 1, "etpc.design": 2, "etpc.testbed": 2}


def module_map(root: Path) -> dict[str, Path]:
    """Installed module name -> source file, for every module of the three source folders."""
    out = {}
    for folder, package in FOLDERS.items():
        for path in sorted((root / folder).rglob("*.py")):
            parts = list(path.relative_to(root / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([package, *parts])] = path
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The longest known module that ``name`` starts with."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        candidate = ".".join(parts[:i])
        if candidate in modules:
            return candidate
    return None


def _targets(node: ast.Import | ast.ImportFrom, here: str, is_package: bool,
             modules: dict[str, Path]) -> set[str]:
    """Internal modules one import statement names ("from m import x": m.x if a module, else m)."""
    if isinstance(node, ast.Import):
        found = {_resolve(alias.name, modules) for alias in node.names}
    else:
        base = node.module or ""
        if node.level:
            pkg = here.split(".") if is_package else here.split(".")[:-1]
            pkg = pkg[: len(pkg) - (node.level - 1)]
            base = ".".join(pkg + ([base] if base else []))
        found = {f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules
                 else _resolve(base, modules) for alias in node.names}
    return {t for t in found if t is not None and t != here}


def edges(root: Path) -> dict[str, dict[str, bool]]:
    """module -> {imported internal module: lazy}; lazy means only inside a function."""
    modules = module_map(root)
    graph: dict[str, dict[str, bool]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        is_package = path.name == "__init__.py"
        lazy_nodes = {id(n) for f in ast.walk(tree)
                      if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                      for n in ast.walk(f)}
        out: dict[str, bool] = {}
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                lazy = id(node) in lazy_nodes
                for target in _targets(node, name, is_package, modules):
                    out[target] = out.get(target, True) and lazy
        graph[name] = out
    return graph


def layer_of(module: str) -> str:
    """The layer a module belongs to (the first of :data:`LAYERS` it lies under)."""
    return next(layer for layer in LAYERS if module == layer or module.startswith(layer + "."))


def cycles(graph: dict[str, dict[str, bool]], lazy: bool = True) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan); ``lazy=False``
    keeps only the imports made when a module is imported."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w, is_lazy in graph[v].items():
            if is_lazy and not lazy:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def _node(layer: str) -> str:
    label = "etpc (core)" if layer == "etpc" else layer
    return f'{layer.replace(".", "_")}["{label}"]'


def main(argv: list[str]) -> int:
    root = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parents[1]
    graph = edges(root)
    print("| module | imports (internal; `*` = only inside a function) |")
    print("| --- | --- |")
    for name in sorted(graph):
        listed = ", ".join(f"{t}{'*' if lazy else ''}"
                           for t, lazy in sorted(graph[name].items()))
        print(f"| `{name}` | {listed or '–'} |")
    layer_edges: dict[tuple[str, str], bool] = {}
    for src, deps in graph.items():
        for dst, lazy in deps.items():
            a, b = layer_of(src), layer_of(dst)
            if a != b:
                layer_edges[(a, b)] = layer_edges.get((a, b), True) and lazy
    print()
    print("```mermaid")
    print("graph TD")
    for (a, b), lazy in sorted(layer_edges.items()):
        arrow = "-.->" if lazy else "-->"
        print(f"  {_node(a)} {arrow} {_node(b)}")
    print("```")
    upward = [f"{src} -> {dst}{' (lazy)' if lazy else ''}" for src, deps in sorted(graph.items())
              for dst, lazy in sorted(deps.items())
              if RANK[layer_of(dst)] > RANK[layer_of(src)]]
    print()
    print("Upward edges:", ", ".join(upward) or "none")
    for label, lazy in (("at import time", False), ("counting lazy imports", True)):
        found = ["{" + ", ".join(c) + "}" for c in cycles(graph, lazy)]
        print(f"Cycles {label}:", "; ".join(found) or "none")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
