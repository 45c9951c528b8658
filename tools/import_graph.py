#!/usr/bin/env python
"""The package's import graph, and its cycles (none allowed: `make imports`, tests/test_import_graph.py).

Every import counts, at module level or inside a function (a lazy import still
ties the two modules together; it only hides the cycle until run time).
`adapters/` is read as `equitac_sdk.adapters`, as it is installed. An import of
`a.b.c` counts as an edge to the deepest module of the tree it names; the
parents that Python initialises on the way are not counted (every module
would otherwise sit in a cycle with its package's `__init__`).

    python tools/import_graph.py              # cycles (exit 1 if any), module and package counts
    python tools/import_graph.py --packages   # the subpackage-level graph, one line per package
    python tools/import_graph.py --dot F.dot  # the module graph for graphviz
"""
from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TREES = {"equitac_sdk": ("equitac_sdk",), "adapters": ("equitac_sdk", "adapters")}


def module_files(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> source file, for the package and adapters/."""
    modules = {}
    for folder, prefix in TREES.items():
        for path in sorted((root / folder).rglob("*.py")):
            parts = list(prefix) + list(path.relative_to(root / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


def _deepest(name: str, modules) -> str | None:
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_edges(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the package modules it imports (anywhere in its body)."""
    edges: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    stem = ".".join(base + ([node.module] if node.module else []))
                else:
                    stem = node.module or ""
                targets = [f"{stem}.{a.name}" for a in node.names]
            else:
                continue
            for target in targets:
                hit = _deepest(target, modules)
                if hit is not None and hit != module:
                    edges[module].add(hit)
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan, iterative), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    counter = 0
    for start in sorted(edges):
        if start in index:
            continue
        work = [(start, iter(sorted(edges[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    top = stack.pop()
                    on_stack.discard(top)
                    component.append(top)
                    if top == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return sorted(found)


def package_of(module: str) -> str:
    """The first-level room a module lives in: equitac_sdk.bench.angles.runner -> bench.angles."""
    parts = module.split(".")[1:]
    if not parts:
        return "equitac_sdk"
    return ".".join(parts[:2]) if parts[0] in {"bench", "adapters", "sim"} and len(parts) > 2 else parts[0]


def package_edges(edges: dict[str, set[str]]) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for source, targets in edges.items():
        a = package_of(source)
        out.setdefault(a, set())
        for target in targets:
            b = package_of(target)
            if b != a:
                out[a].add(b)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--packages", action="store_true", help="print the package-level graph")
    parser.add_argument("--dot", metavar="FILE", help="write the module graph as graphviz dot")
    args = parser.parse_args(argv)
    modules = module_files()
    edges = import_edges(modules)
    if args.packages:
        for package, targets in sorted(package_edges(edges).items()):
            print(f"{package:28s} -> {', '.join(sorted(targets)) or '-'}")
    if args.dot:
        lines = ["digraph imports {"] + [f'  "{a}" -> "{b}";' for a in sorted(edges) for b in sorted(edges[a])]
        Path(args.dot).write_text("\n".join(lines + ["}"]) + "\n")
    found = cycles(edges)
    n_edges = sum(len(t) for t in edges.values())
    print(f"{len(modules)} modules, {n_edges} imports between them, {len(found)} cycle(s)")
    for component in found:
        print("cycle: " + " <-> ".join(component))
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
