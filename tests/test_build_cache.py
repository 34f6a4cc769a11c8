"""The book build's execution cache (tools/build_book.py), without building the book.

A prose edit must not change a notebook's key, a code edit must; cached outputs land on the
edited notebook's prose; unchanged staged files keep their modification time (so Sphinx does
not re-read them).
"""
from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path

import nbformat
import pytest

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def bb():
    spec = importlib.util.spec_from_file_location("build_book", REPO / "tools" / "build_book.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def notebook(path: Path, prose: str, code: str) -> Path:
    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell('FIDELITY = "ci"')
    params.metadata["tags"] = ["parameters"]
    nb.cells = [nbformat.v4.new_markdown_cell(prose), params, nbformat.v4.new_code_cell(code)]
    nbformat.write(nb, path)
    return path


def key(bb, path, fidelity="ci", env="e", package="p", inputs=""):
    return bb.cache_key(path, fidelity, env=env, package=package, inputs=inputs)


def test_key_follows_code_not_prose(bb, tmp_path):
    base = key(bb, notebook(tmp_path / "a.ipynb", "Some prose.", "x = 1"))
    assert key(bb, notebook(tmp_path / "b.ipynb", "Other prose, longer.", "x = 1")) == base
    assert key(bb, notebook(tmp_path / "c.ipynb", "Some prose.", "x = 2")) != base
    a = tmp_path / "a.ipynb"
    assert len({base, key(bb, a, fidelity="paper"), key(bb, a, env="e2"), key(bb, a, package="p2"),
                key(bb, a, inputs="records")}) == 5


def test_package_fingerprint_sees_any_file(bb, tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "m.py").write_text("x = 1\n")
    before = bb.package_fingerprint(pkg)
    (pkg / "paper_values.csv").write_text("a,1\n")
    assert bb.package_fingerprint(pkg) != before


def test_cached_outputs_move_onto_edited_prose(bb, tmp_path):
    executed = notebook(tmp_path / "run.ipynb", "Old prose.", "print(1)")
    nb = nbformat.read(executed, as_version=4)
    injected = nbformat.v4.new_code_cell('FIDELITY = "paper"')
    injected.metadata["tags"] = ["injected-parameters"]
    nb.cells.insert(2, injected)
    nb.cells[3].outputs = [nbformat.v4.new_output("stream", name="stdout", text="1\n")]
    nb.metadata["widgets"] = {"state": "kept"}
    nbformat.write(nb, executed)
    fresh = notebook(tmp_path / "fresh.ipynb", "New prose.", "print(1)")
    bb.merge_outputs(fresh, executed, tmp_path / "out.ipynb")
    out = nbformat.read(tmp_path / "out.ipynb", as_version=4)
    assert out.cells[0].source == "New prose."
    assert "injected-parameters" in out.cells[2].metadata["tags"]
    assert out.cells[3].outputs[0]["text"] == "1\n"
    assert out.metadata["widgets"] == {"state": "kept"}
    with pytest.raises(RuntimeError, match="does not match"):
        bb.merge_outputs(notebook(tmp_path / "other.ipynb", "New prose.", "print(2)"), executed,
                         tmp_path / "bad.ipynb")


def test_unchanged_files_keep_their_mtime(bb, tmp_path):
    path = tmp_path / "page.md"
    assert bb.write_if_changed(path, b"text")
    os.utime(path, (1_000_000, 1_000_000))
    assert not bb.write_if_changed(path, b"text")
    assert path.stat().st_mtime == 1_000_000
    assert bb.write_if_changed(path, b"new text") and path.read_bytes() == b"new text"


def test_cache_keeps_one_entry_per_notebook(bb, tmp_path):
    cache = bb.ExecutionCache(tmp_path / "cache")
    run = notebook(tmp_path / "run.ipynb", "p", "x = 1")
    records = tmp_path / "rec.json"
    records.write_text("{}")
    cache.put("ch", "k1", run, records, 3.5)
    assert cache.get("ch", "k1")[2] == 3.5 and cache.get("ch", "k2") is None
    cache.put("ch", "k2", run, records, 4.0)
    assert cache.get("ch", "k1") is None and cache.last_seconds("ch") == 4.0
    disabled = bb.ExecutionCache(tmp_path / "cache", enabled=False)
    assert disabled.get("ch", "k2") is None            # --no-cache: re-execute ...
    assert disabled.get("ch", "k2", fresh=True)[2] == 4.0   # ... then use this run's entry


def test_schedule_starts_the_longest_notebooks_first(bb, tmp_path):
    cache = bb.ExecutionCache(tmp_path / "cache")
    stems = ["01_overview", "03_two_dof", "05_heaviside_4dof", "04_three_dof", "extra"]
    # a fresh build (no entry): the costs of the last build benchmark, unknown ones last
    expected = bb.expected_cpu_seconds()
    fresh = bb.schedule(stems, cache)
    assert fresh == sorted(stems, key=lambda stem: -expected.get(stem, 0.0))
    assert fresh[-1] == "extra" and "05_heaviside_4dof" in expected
    # every notebook measured: the measured times decide
    run = notebook(tmp_path / "run.ipynb", "p", "x = 1")
    for seconds, stem in enumerate(stems, start=1):
        cache.put(stem, "k", run, tmp_path / "none.json", float(seconds))
    assert bb.schedule(stems, cache) == stems[::-1]


def test_expected_costs_come_from_the_build_benchmark(bb, tmp_path):
    stems = list(bb.FALLBACK_ORDER)
    rows = [{"name": f"kernel CPU, {stem}", "value": float(k)} for k, stem in enumerate(stems)]
    results = tmp_path / "book_build.json"
    results.write_text(json.dumps({"modules": {"paper fidelity": {"rows": rows}}}))
    assert bb.expected_cpu_seconds(results) == {stem: float(k) for k, stem in enumerate(stems)}
    # a notebook missing from the benchmark (a new chapter): the fixed order instead
    results.write_text(json.dumps({"modules": {"paper fidelity": {"rows": rows[1:]}}}))
    fallback = bb.expected_cpu_seconds(results)
    assert sorted(fallback, key=lambda stem: -fallback[stem]) == stems
    assert bb.expected_cpu_seconds(tmp_path / "missing.json") == fallback


def test_performance_page_renders_the_results_files(bb, tmp_path):
    """The page shows every row with its value, range, baseline and the run's conditions;
    without results it says so instead of failing the build."""
    import json

    entry = {"date": "D", "commit": "abc123", "machine": {"cores": 2, "cpu": "X", "python": "3"},
             "load_start": [1.5, 1, 1], "load_end": [2.5, 1, 1], "command": "cmd",
             "rows": [{"name": "one run", "value": 0.00123, "unit": "s", "baseline": 2.0,
                       "ratio": 1626.0, "runs": 5, "spread": [0.0011, 0.0015], "note": "n|b"},
                      {"name": "sweep, 2 workers vs 1", "value": 2.0, "unit": "s",
                       "baseline": 3.4, "ratio": 1.7, "runs": 3, "spread": [1.36, 2.21],
                       "note": ""}]}
    (tmp_path / "latest.json").write_text(json.dumps({"modules": {"bench_x": entry}}))
    page = bb.performance_page("# P\n\n<!-- PERFORMANCE -->\n", tmp_path)
    assert "<!-- PERFORMANCE -->" not in page
    assert "| one run | 1.23 ms (1.1 ms – 1.5 ms) | 5 | 2 s | 1.63e+03 | n/b |" in page
    assert "(ratio 1.36–2.21)" in page
    assert "commit `abc123`" in page and "load average 1.5 at the start, 2.5 at the end" in page
    assert "No results committed yet" in page                     # book_build.json absent
    with pytest.raises(SystemExit, match="placeholder"):
        bb.performance_page("# no placeholder\n", tmp_path)
