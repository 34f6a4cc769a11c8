"""The code a reader sees on the book's pages, checked statically on the notebook sources.

A cell the reader sees is any code cell the build keeps (not tagged ``remove-cell`` or
``remove-input``); ``hide-input`` and ``hide-cell`` cells are collapsed but a click away.
On every page:

* a visible cell uses no name that only a removed cell defines (the reader could not
  find where it comes from);
* no visible line is longer than 88 characters (the code column cuts it off);
* no visible cell that is not collapsed is longer than 15 lines;
* no visible cell carries regression bookkeeping: ``record(...)`` with a kind, a
  tolerance or a standard error belongs in a removed cell;
* no visible cell ends in an expression whose value is noise on the page (a bare
  ``record(...)``, a comparison, a boolean expression);
* no visible cell picks a value by fidelity (``{...}[FIDELITY]``): the reader would see
  the quick preview's grids beside the paper's; study sizes come from
  ``saf_core.book.study_sizes``.

The notebooks' ``parameters`` cell is removed by the build (``tools/build_book.py``) and is
exempt: the fidelity it sets is stated in words on each page.
"""
from __future__ import annotations

import ast
import json
import symtable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((REPO / "book").glob("*.ipynb"))
MAX_LINE, MAX_LINES = 88, 15
REMOVED = {"remove-cell", "remove-input"}
COLLAPSED = {"hide-input", "hide-cell"}
BOOKKEEPING = {"kind", "tol", "stderr"}


def python_source(cell) -> str:
    """The cell's code with IPython magics and shell escapes blanked (line numbers kept)."""
    source = "".join(cell["source"])
    return "\n".join("" if line.lstrip().startswith(("%", "!")) else line
                     for line in source.splitlines())


def bound_and_used(source: str) -> tuple[set[str], set[str]]:
    """Names a cell binds at the notebook's top level, and the global names it reads
    (in its own top level or inside its functions, lambdas and comprehensions)."""
    top = symtable.symtable(source, "<cell>", "exec")
    bound = {s.get_name() for s in top.get_symbols()
             if s.is_assigned() or s.is_imported() or s.is_namespace()}
    used = {s.get_name() for s in top.get_symbols() if s.is_referenced()}
    tables = list(top.get_children())
    while tables:
        table = tables.pop()
        used |= {s.get_name() for s in table.get_symbols() if s.is_global() and s.is_referenced()}
        tables.extend(table.get_children())
    return bound, used


def _is_record(node) -> bool:
    func = getattr(node, "func", None)
    return isinstance(node, ast.Call) and (getattr(func, "id", None) == "record"
                                           or getattr(func, "attr", None) == "record")


def problems(nb: dict) -> list[str]:
    """Every breach of the rules above in one notebook, as readable lines."""
    cells = []
    for index, cell in enumerate(nb["cells"]):
        tags = set(cell.get("metadata", {}).get("tags", []))
        if cell["cell_type"] == "code" and "parameters" not in tags:
            cells.append((index, tags, python_source(cell)))
    removed_names, visible_names = {}, set()
    for index, tags, source in cells:
        bound, _ = bound_and_used(source)
        if tags & REMOVED:
            for name in bound:
                removed_names.setdefault(name, index)
        else:
            visible_names |= bound
    found = []
    for index, tags, source in cells:
        if tags & REMOVED:
            continue
        where = f"cell {index}"
        _, used = bound_and_used(source)
        hidden = sorted(n for n in used if n in removed_names and n not in visible_names)
        if hidden:
            found.append(f"{where} uses {', '.join(hidden)}, defined only in removed cell(s) "
                         f"{sorted({removed_names[n] for n in hidden})}")
        lines = source.rstrip().splitlines()
        found += [f"{where} line {k}: {len(line)} characters" for k, line in
                  enumerate(lines, start=1) if len(line) > MAX_LINE]
        if len(lines) > MAX_LINES and not tags & COLLAPSED:
            found.append(f"{where}: {len(lines)} lines and not collapsed (hide-input)")
        tree = ast.parse(source)
        for node in ast.walk(tree):
            if _is_record(node) and BOOKKEEPING & {k.arg for k in node.keywords}:
                found.append(f"{where} line {node.lineno}: record(...) with "
                             f"{', '.join(sorted(BOOKKEEPING & {k.arg for k in node.keywords}))}")
        for node in ast.walk(tree):
            if (isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Name)
                    and node.slice.id == "FIDELITY"):
                found.append(f"{where} line {node.lineno}: a value picked by `[FIDELITY]`")
        last = tree.body[-1] if tree.body else None
        if isinstance(last, ast.Expr) and (_is_record(last.value) or isinstance(
                last.value, (ast.Compare, ast.BoolOp))):
            found.append(f"{where}: ends in `{ast.unparse(last.value)[:60]}`, shown as output")
    return found


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_visible_cells_show_the_science(path):
    assert problems(json.loads(path.read_text())) == []


def _nb(*cells):
    return {"cells": [{"cell_type": "code", "metadata": {"tags": list(tags)},
                       "source": source.splitlines(keepends=True)} for tags, source in cells]}


def test_the_checks_catch_each_breach():
    nb = _nb(((), "import numpy as np\n"),
             (("remove-cell",), "import pandas as pd\nfrom math import pi\nN = 3\n"),
             ((), "def f(x):\n    return pd.DataFrame([x * pi])\n"),
             ((), "y = [np.zeros(N) for _ in range(2)]\n"),
             (("hide-input",), "x = 1\n" * 16),
             ((), "z = 2\n" * 16),
             ((), "w = '" + "a" * 90 + "'\n"),
             ((), "record('a', 1.0, kind='abs', tol=0.1)\n"),
             ((), "x == 1\n"),
             (("remove-cell",), "record('b', N == 3)\n"),
             (("hide-input",), "n = {'ci': 2, 'paper': 5}[FIDELITY]\n"))
    found = problems(nb)
    assert found[0] == "cell 2 uses pd, pi, defined only in removed cell(s) [1]"
    assert found[1] == "cell 3 uses N, defined only in removed cell(s) [1]"
    assert found[2:] == ["cell 5: 16 lines and not collapsed (hide-input)",
                         "cell 6 line 1: 96 characters",
                         "cell 7 line 1: record(...) with kind, tol",
                         "cell 7: ends in `record('a', 1.0, kind='abs', tol=0.1)`, shown as output",
                         "cell 8: ends in `x == 1`, shown as output",
                         "cell 10 line 1: a value picked by `[FIDELITY]`"]


def test_names_defined_in_a_visible_cell_are_fine():
    nb = _nb((("hide-input",), "import numpy as np\n"), (("remove-cell",), "import numpy as np\n"),
             ((), "a = np.pi\nfor k in range(2):\n    a += k\nprint(a)\n"))
    assert problems(nb) == []
