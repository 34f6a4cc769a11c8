"""The benchmarks' own machinery: the 40-digit reference of the accuracy rows and the
results files the Performance page renders (the timings themselves are not tested)."""
from __future__ import annotations

import json

import numpy as np
import pytest

import saf_core as saf

mp = pytest.importorskip("mpmath")

from benchmarks import results  # noqa: E402
from benchmarks.exact_reference import exact_sign_run  # noqa: E402

CHAIN = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)
X0 = [0.1, 0.05, 0.0, 0.2]


def test_reference_is_converged_in_its_digits_and_agrees_with_the_simulator():
    X40, n40 = exact_sign_run(CHAIN, 0.02, X0, 20.0, digits=40)
    X30, n30 = exact_sign_run(CHAIN, 0.02, X0, 20.0, digits=30)
    assert n40 == n30 > 10
    np.testing.assert_allclose(X30, X40, rtol=0, atol=1e-25)
    run = saf.simulate(CHAIN, saf.SignForcing(0.02), X0[:2], X0[2:], (0.0, 20.0))
    assert run.n_switches == n40
    np.testing.assert_allclose(np.concatenate([run.x_final, run.v_final]), X40,
                               rtol=0, atol=1e-12)


def test_reference_of_an_unforced_decay_is_the_closed_form():
    """Far from every switch (eps tiny against the motion), one mode decays freely."""
    chain = saf.Chain(masses=[1.0], stiffnesses=[4.0], beta=0.02)
    X, n = exact_sign_run(chain, 1e-300, [1.0, 0.0], 0.5)
    w, zeta = 2.0, 0.02 * 2.0 / 2
    wd = w * np.sqrt(1 - zeta**2)
    x = np.exp(-zeta * w * 0.5) * (np.cos(wd * 0.5) + zeta * w / wd * np.sin(wd * 0.5))
    assert n == 0 and X[0] == pytest.approx(x, rel=1e-12)


def test_results_keep_other_modules_and_write_plain_json(tmp_path, monkeypatch):
    monkeypatch.setattr(results, "RESULTS", tmp_path)
    started = results.context()
    results.record("r.json", "bench_a", started, [results.row("a", 2.0, baseline=4.0)], "cmd a")
    results.record("r.json", "bench_b", started,
                   [results.row("b", np.float64(1.0), spread=(0.5, float("nan")))], "cmd b")
    data = json.loads((tmp_path / "r.json").read_text())
    assert set(data["modules"]) == {"bench_a", "bench_b"}
    a = data["modules"]["bench_a"]
    assert a["rows"][0]["ratio"] == 2.0 and a["command"] == "cmd a"
    assert {"date", "commit", "machine", "load_start", "load_end"} <= set(a)
    assert data["modules"]["bench_b"]["rows"][0]["spread"] == [0.5, None]


def test_no_benchmark_module_defines_a_name_twice():
    """A second ``def median_time`` in bench_slowflow.py once shadowed the first, and
    every row of bench_slowflow and bench_resonant divided tuples (they crashed)."""
    import ast
    from collections import Counter
    from pathlib import Path

    for path in sorted((Path(__file__).resolve().parents[1] / "benchmarks").glob("*.py")):
        tree = ast.parse(path.read_text())
        names = Counter(node.name for node in tree.body
                        if isinstance(node, (ast.FunctionDef, ast.ClassDef)))
        assert [n for n, k in names.items() if k > 1] == [], path.name
