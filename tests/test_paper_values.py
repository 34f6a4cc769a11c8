"""The paper's stated values live once, in book/data/paper_values.csv, and only there.

A notebook claims a paper value with ``record(..., paper="<id>")``.  These tests hold the
claims to the table without building the book: a static scan of every notebook's
``record`` calls, the regression references (``tests/notebook_references``), and
``record`` itself.  tests/test_book_build.py checks the records of an actual build.
"""
from __future__ import annotations

import ast
import json
import re
from pathlib import Path

import pytest

from saf_core.book.records import (PAPER_VALUES, PAPER_VALUES_ENV, paper_claim_problems,
                                   paper_values, record)

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((REPO / "book").glob("*.ipynb"))
REFERENCES = REPO / "tests" / "notebook_references"
TABLE = paper_values()

# The book's own checks: they test our code (orthogonality, quadrature, drawing, probe
# points, designs, averaging), so none of them may pose as a value the paper states.
SELF_CHECKS = ("orth_err_small", "diag_err_small", "closed_vs_quadrature_below_1e-8",
               "fig1_masses_drawn", "eq2_single_mode_limit", "eq5_roots_agree",
               "eq9_vs_jacobian", "table1_codes", "table1_all_agree", "table2_agreement",
               "eq13_eigenvalues_match", "averaging_slope", "longer_at_least_one_stable",
               "simmap_resimulated_modes_agree", "bounds_match_eq11")
SELF_CHECK_PREFIXES = ("design_", "eig_err_q")


def _record_calls(nb_path):
    """(record name node, paper keyword node or None) for every record(...) call."""
    nb = json.loads(nb_path.read_text())
    for cell in nb["cells"]:
        if cell["cell_type"] != "code":
            continue
        source = "".join(cell["source"])
        source = "\n".join("" if line.lstrip().startswith(("%", "!")) else line
                           for line in source.splitlines())
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "record":
                paper = next((k.value for k in node.keywords if k.arg == "paper"), None)
                yield (node.args[0] if node.args else None), paper


def _claimed_ids(node):
    """Regexes of the table ids a `paper=` expression can name; raise if it names a value."""
    if isinstance(node, ast.Constant) and node.value is None:
        return []
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return [re.escape(node.value)]
    if isinstance(node, ast.JoinedStr):
        return ["".join(re.escape(part.value) if isinstance(part, ast.Constant) else ".+"
                        for part in node.values)]
    if isinstance(node, ast.IfExp):
        return _claimed_ids(node.body) + _claimed_ids(node.orelse)
    raise AssertionError(f"`paper=` must name a row of the paper-values table, got {ast.unparse(node)}")


def _literal_prefix(node):
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr) and node.values and isinstance(node.values[0], ast.Constant):
        return node.values[0].value
    return ""


@pytest.mark.parametrize("nb_path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_paper_claims_are_table_ids(nb_path):
    for name, paper in _record_calls(nb_path):
        if paper is None:
            continue
        label = ast.unparse(name) if name is not None else "?"
        for pattern in _claimed_ids(paper):
            assert any(re.fullmatch(pattern, pid) for pid in TABLE), \
                f"{nb_path.stem}: record({label}) claims paper id /{pattern}/, not in {PAPER_VALUES.name}"


@pytest.mark.parametrize("nb_path", NOTEBOOKS, ids=lambda p: p.stem)
def test_self_checks_do_not_claim_paper_values(nb_path):
    for name, paper in _record_calls(nb_path):
        prefix = _literal_prefix(name)
        if prefix in SELF_CHECKS or prefix.startswith(SELF_CHECK_PREFIXES):
            assert paper is None, f"{nb_path.stem}: self-check {prefix!r} carries paper="


def test_static_scan_catches_a_typed_paper_value(tmp_path):
    # The scan above must fail on the two ways a value could slip past the table.
    nb = {"cells": [{"cell_type": "code", "source": ['record("x", 4, item="Fig 1", paper=4)\n']}]}
    path = tmp_path / "nb.ipynb"
    path.write_text(json.dumps(nb))
    ((_, paper),) = _record_calls(path)
    with pytest.raises(AssertionError, match="must name a row"):
        _claimed_ids(paper)
    nb["cells"][0]["source"] = ['record(f"c_{k}", c, paper=f"fig99_code_{k}")\n']
    path.write_text(json.dumps(nb))
    ((_, paper),) = _record_calls(path)
    assert not any(re.fullmatch(p, pid) for p in _claimed_ids(paper) for pid in TABLE)


def test_references_claim_only_table_values():
    refs = {p.stem: json.loads(p.read_text()) for p in sorted(REFERENCES.glob("*.json"))}
    assert refs, "no notebook references"
    assert paper_claim_problems(refs) == []
    claimed = {e["paper_id"] for entries in refs.values() for e in entries.values() if "paper_id" in e}
    assert claimed <= set(TABLE)
    for stem, entries in refs.items():
        for name, entry in entries.items():
            assert ("paper_id" in entry) == (entry.get("source") == "paper"), f"{stem}/{name}"


def test_claim_problems_names_each_fault():
    table = {"q": {"value": 1.67}}
    ok = {"nb": {"a": {"value": 1.67, "paper": 1.67, "paper_id": "q"}}}
    assert paper_claim_problems(ok, table) == []
    bad = {"nb": {"typed": {"value": 4, "paper": 4},
                  "unknown": {"value": 1, "paper": 1, "paper_id": "nope"},
                  "drifted": {"value": 1.6, "source": "paper", "paper_id": "q"}}}
    problems = paper_claim_problems(bad, table)
    assert len(problems) == 3
    assert any("typed" in p and "without a paper-values id" in p for p in problems)
    assert any("unknown" in p and "'nope' is not in" in p for p in problems)
    assert any("drifted" in p and "table states 1.67" in p for p in problems)


def test_table_rows_are_complete():
    for pid, row in TABLE.items():
        assert row["item"] and row["name"] and row["stands_in"].strip(), pid
        assert re.fullmatch(r"[A-Za-z0-9_.]+", pid), pid
    # a few values read straight from the paper's text
    assert TABLE["fig10_q_tilde"]["value"] == 1.67
    assert TABLE["fig10_x0"]["value"] == [0.03, -0.03]
    assert TABLE["eq8_bistable_interval"]["value"] == [0.5, 2.0]
    assert TABLE["fig9_code_USU"]["value"] == "USU"
    assert TABLE["fig8b_point"]["value"] == [1.55, 1.55]


@pytest.mark.parametrize("text, match", [
    ("id,item,value\nx,Fig 1,1\n", "columns must be"),
    ("id,item,name,value,stands_in\nx,Fig 1,X,1,w\nx,Fig 1,X,2,w\n", "repeated id"),
    ("id,item,name,value,stands_in\nx,Fig 1,X,not json,w\n", "not JSON"),
    ("id,item,name,value,stands_in\nx,Fig 1,X,1, \n", "stands in"),
])
def test_bad_table_is_rejected(tmp_path, text, match):
    path = tmp_path / "values.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        paper_values(path)


def test_record_accepts_only_table_ids(monkeypatch, tmp_path):
    monkeypatch.setenv(PAPER_VALUES_ENV, str(PAPER_VALUES))
    monkeypatch.setenv("SAF_BOOK_RECORDS", str(tmp_path / "nb.json"))
    with pytest.raises(ValueError, match="`paper` id 'no_such_row'"):
        record("x", 1.0, paper="no_such_row")
    with pytest.raises(TypeError, match="`paper` must be the id"):
        record("x", 4, paper=4)
    record("q", 1.67, kind="rel", tol=1e-9, item="Fig 10", paper="fig10_q_tilde")
    entry = json.loads((tmp_path / "nb.json").read_text())["q"]
    assert entry["paper"] == 1.67 and entry["paper_id"] == "fig10_q_tilde"
    assert paper_claim_problems({"nb": {"q": entry}}) == []
