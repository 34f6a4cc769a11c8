"""The book builds warning-free and its notebooks reproduce the reference values.

Every notebook is executed by papermill at ci fidelity (see tests/_book_build.py) and the
values it records with ``saf_core.book.records.record`` are compared with
``tests/notebook_references/<notebook>.json``, each with the tolerance kept in the
reference (exact codes, relative tolerances for closed forms, standard errors for
sampled fractions).  Entries the paper states are checked against the paper's value.
"""
from __future__ import annotations

import json
import re

import pytest

from _book_build import REFERENCES, build_book, chapter_notebooks
from saf_core.book.records import (compare_entry, compare_records, load_records, paper_claim_problems,
                                   paper_values)


@pytest.fixture(scope="module")
def book():
    build = build_book()
    assert build.returncode == 0, "book build failed:\n" + build.log[-6000:]
    return build


def test_build_has_no_warnings(book):
    # jupyter-book runs with -W --keep-going; check the log too, so a warning that
    # did not fail the build (e.g. from papermill) is still noticed.
    warnings = [line for line in book.log.splitlines() if re.search(r"WARNING|ERROR", line)
                and "KeyboardInterrupt caught in kernel" not in line]
    assert warnings == []


def test_every_notebook_timed_and_shown(book):
    timings = book.timings
    assert timings["fidelity"] == "ci"
    assert set(chapter_notebooks()) <= set(timings["seconds"])
    page = (book.html / "book" / "execution_times.html").read_text()
    for name, seconds in timings["seconds"].items():
        assert name in page and f"{seconds:.1f}" in page
        html = (book.html / "book" / f"{name}.html").read_text()
        assert f"in {seconds:.1f} s" in html


def test_parameters_cell_injected_and_hidden(book):
    import nbformat

    for stem in chapter_notebooks():
        nb = nbformat.read(book.root / "_build" / "staging" / "book" / f"{stem}.ipynb", as_version=4)
        injected = [c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", [])]
        assert len(injected) == 1, stem
        assert "remove-cell" in injected[0].metadata["tags"]
        assert 'FIDELITY = "ci"' in injected[0].source


@pytest.mark.parametrize("stem", chapter_notebooks())
def test_notebook_matches_references(book, stem):
    computed = load_records(book.records).get(stem)
    assert computed, f"{stem} recorded nothing"
    ref_file = REFERENCES / f"{stem}.json"
    assert ref_file.exists(), f"no reference values for {stem}: run tools/update_references.py"
    problems = compare_records(computed, json.loads(ref_file.read_text()))
    assert problems == []


def test_built_records_claim_only_table_values(book):
    # Every record that states a paper value names a row of book/data/paper_values.csv and
    # carries exactly that row's value (see tests/test_paper_values.py for the static scan).
    records = load_records(book.records)
    assert any("paper_id" in e for entries in records.values() for e in entries.values())
    assert paper_claim_problems(records) == []


def test_status_page_parts_and_paper_rows(book):
    # The status page: (a) paper values, (b) differences, (c) beyond, (d) self-checks, in
    # that order; (a) shows every claimed paper value by its readable name, not record keys.
    from html import escape

    page = next(p for p in book.pages() if p.name == "reproduction_status.html").read_text()
    starts = [page.index(f'id="status-{part}"') for part in ("paper", "differ", "beyond", "self")]
    assert starts == sorted(starts)
    part_a, part_b = page[starts[0]:starts[1]], page[starts[1]:starts[2]]
    table = paper_values()
    claimed = {e["paper_id"] for entries in load_records(book.records).values()
               for e in entries.values() if "paper_id" in e}
    assert claimed
    for pid in claimed:
        assert escape(table[pid]["name"], quote=False) in part_a, pid
    assert "fig6_only_stable_modes" not in part_a and "appB_code" not in part_a
    # the sign changes of eq 9 along q1 = 1.14 computed on the page
    assert re.search(r"0\.8\d\d", part_b) and re.search(r"1\.36\d", part_b)


def test_compare_detects_each_kind_of_difference():
    # The comparison itself: each kind fails just outside its tolerance and passes inside.
    assert compare_entry({"value": "SSU"}, {"value": "SSU"}) is None
    assert compare_entry({"value": "SSS"}, {"value": "SSU"}) is not None
    assert compare_entry({"value": 1.0 + 9e-10}, {"value": 1.0, "kind": "rel", "tol": 1e-9}) is None
    assert compare_entry({"value": 1.0 + 2e-9}, {"value": 1.0, "kind": "rel", "tol": 1e-9}) is not None
    assert compare_entry({"value": [0.1, 0.2]}, {"value": [0.1, 0.2005], "kind": "abs", "tol": 1e-3}) is None
    assert compare_entry({"value": [0.1, 0.2]}, {"value": [0.1, 0.21], "kind": "abs", "tol": 1e-3}) is not None
    # stat: 4 standard errors of combined sqrt(0.01**2 + 0.01**2 + 1/100**2) = 0.0173...
    ref = {"value": 0.5, "kind": "stat", "tol": 4, "stderr": 0.01, "n": 100}
    assert compare_entry({"value": 0.56, "stderr": 0.01}, ref) is None
    assert compare_entry({"value": 0.58, "stderr": 0.01}, ref) is not None
    assert compare_records({}, {"x": {"value": 1}}) == ["x: not recorded"]


def test_no_warnings_in_notebook_outputs(book):
    # A warning printed by saf_core while a chapter runs ends up on the page.
    import nbformat

    found = []
    for stem in chapter_notebooks():
        nb = nbformat.read(book.root / "_build" / "staging" / "book" / f"{stem}.ipynb", as_version=4)
        for cell in nb.cells:
            for out in cell.get("outputs", []):
                if out.get("output_type") == "stream" and out.get("name") == "stderr":
                    found.append((stem, out["text"].strip().splitlines()[0][:200]))
    assert found == []


def test_book_structure(book):
    """Numbered chapters and figures, notebook downloads, the API and bibliography pages."""
    captions = {}
    for number, stem in enumerate(chapter_notebooks(), start=1):
        html = (book.html / "book" / f"{stem}.html").read_text()
        assert f'<h1><span class="section-number">{number}. </span>' in html, f"{stem} is not chapter {number}"
        assert f"../_sources/book/{stem}.ipynb" in html, f"{stem}: no notebook download link"
        assert (book.html / "_sources" / "book" / f"{stem}.ipynb").exists()
        captions[stem] = len(re.findall(r'<span class="caption-number">Fig\. \d+\.\d+ </span>', html))
    assert all(n >= 1 for n in captions.values()) and sum(captions.values()) >= 15, captions
    api = (book.html / "book" / "api.html").read_text()
    for name in ("saf_core.model.chain.Chain", "saf_core.averaging.slowflow.SlowFlow",
                 "saf_core.resonance.screen.stability_code", "saf_core.book.records.record",
                 "saf_core.book.widgets.frame_slider"):
        assert f'id="{name}"' in api, name
    bib = (book.html / "book" / "bibliography.html").read_text()
    assert "Choudhury" in bib and "Self-excited oscillations in multi-degree-of-freedom systems" in bib


#: The thresholds each static slider is about (slider description -> labels it must hold).
SLIDER_THRESHOLDS = {
    "03_two_dof": {"q": {"0.5", "2"}},                                   # Table 2 (2-DOF)
    "04_three_dof": {"q₁": {"0.5", "2"}, "q₂": {"0.5", "2"}},            # Tables 1, 2
    "05_heaviside_4dof": {"q̃₂": {"1", "2"}, "q̃₄": {"1", "2"}},          # Table 3
    "06_appendices": {"q̃": {"1.00", "2.00"}},                           # eq. 18
}


def _slider_labels(book, stem) -> dict[str, list[str]]:
    """Description -> option labels of every selection slider saved with the page."""
    import nbformat

    nb = nbformat.read(book.root / "_build" / "staging" / "book" / f"{stem}.ipynb", as_version=4)
    state = nb.metadata.get("widgets", {}).get("application/vnd.jupyter.widget-state+json", {})
    return {model["state"]["description"]: model["state"]["_options_labels"]
            for model in state.get("state", {}).values()
            if model.get("model_name") == "SelectionSliderModel"}


@pytest.mark.parametrize("stem", sorted(SLIDER_THRESHOLDS))
def test_every_slider_holds_its_thresholds(book, stem):
    labels = _slider_labels(book, stem)
    for description, thresholds in SLIDER_THRESHOLDS[stem].items():
        assert thresholds <= set(labels[description]), (stem, description, labels[description])


def test_slider_readouts_show_the_frames_values(book):
    """Chapter 8's frames print their ratio in full in the title (``{ratio}``); the readout
    must be that value, not a rounding of it ("1.06" for the frame of 1.065)."""
    (labels,) = _slider_labels(book, "08_near_resonance").values()
    assert labels and all(repr(float(label)) == label for label in labels), labels


def test_performance_page_shows_the_committed_results(book):
    html = (book.html / "book" / "performance.html").read_text()
    results = json.loads((REFERENCES.parent.parent / "benchmarks" / "results"
                          / "latest.json").read_text())
    for module in results["modules"].values():
        assert module["commit"] in html and module["rows"][0]["name"] in html
