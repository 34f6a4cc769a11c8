"""Print saf_core's internal import graph (which module imports which), from the source.

Usage: ``python tools/import_graph.py [package_dir]`` (default: ``saf_core`` next to this
folder).  Reads every ``.py`` file with :mod:`ast`; nothing is imported or executed.
Imports inside functions are marked ``(deferred)``; a final line lists cycles.
"""
from __future__ import annotations

import ast
import sys
from pathlib import Path


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def internal_imports(path: Path, root: Path) -> dict[str, bool]:
    """Internal modules imported by ``path`` -> True if some import is at module level."""
    name = module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(), filename=str(path))
    top_level = {id(node) for node in tree.body}
    found: dict[str, bool] = {}
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:   # "from . import x" may name a submodule
                sub = f"{base}.{alias.name}"
                targets.append(sub if (root.parent / (sub.replace(".", "/") + ".py")).exists()
                               or (root.parent / sub.replace(".", "/")).is_dir() else base)
        elif isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        for target in targets:
            if target.split(".")[0] == root.name and target != name:
                found[target] = found.get(target, False) or id(node) in top_level
    return found


def graph(root: Path) -> dict[str, dict[str, bool]]:
    return {module_name(p, root): internal_imports(p, root)
            for p in sorted(root.rglob("*.py")) if "__pycache__" not in p.parts}


def cycles(edges: dict[str, dict[str, bool]]) -> list[list[str]]:
    """Elementary cycles through the graph (tiny graph: a depth-first search suffices)."""
    found = []
    def visit(start, node, path):
        for nxt in edges.get(node, {}):
            if nxt == start:
                found.append(path + [start])
            elif nxt not in path and nxt > start:
                visit(start, nxt, path + [nxt])
    for start in edges:
        visit(start, start, [start])
    return found


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    root = Path(argv[0]) if argv else Path(__file__).resolve().parent.parent / "saf_core"
    edges = graph(root.resolve())
    for mod, deps in edges.items():
        shown = [d if top else f"{d} (deferred)" for d, top in sorted(deps.items())
                 if not (mod == root.name)]
        if mod == root.name:   # the package __init__ re-exports: list it compactly
            shown = sorted(deps)
        print(f"{mod} -> {', '.join(shown) if shown else '-'}")
    # the package itself re-exports everything; its edges are not layering
    inner = {m: {d: t for d, t in deps.items() if d != root.name}
             for m, deps in edges.items() if m != root.name}
    found = cycles(inner)
    print("cycles:", "; ".join(" -> ".join(c) for c in found) if found else "none")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
