"""Machine-readable results of the book's notebooks, and their regression check.

Each notebook of the book calls :func:`record` for the quantities it reproduces
(stability codes, thresholds, amplitudes, basin fractions, ...).  A recorded value is

* glued with myst-nb (when myst-nb is importable) so that the prose can show it
  with ``{glue:text}`name```, never typed by hand, and
* appended to a JSON file named by the environment variable ``SAF_BOOK_RECORDS``
  (the book's build script sets it to one file per notebook), together with the
  tolerance that fits the quantity.

:func:`compare_records` checks a fresh set of records against reference records
(the book's tests keep those under ``tests/notebook_references/``).

The values the paper states are kept once, in ``book/data/paper_values.csv`` (id, paper
item, readable name, value as JSON, the words of the paper it stands in); see
:func:`paper_values`.  A record claims one of them with ``paper="<id>"``: the value is
taken from that table, never typed into a notebook, and an id the table lacks is an error.

Kinds of tolerance
------------------
``"exact"``
    Strings, integers, booleans (and lists of them) must be equal.
``"abs"``
    ``|value - ref| <= tol`` elementwise.
``"rel"``
    ``|value - ref| <= tol * |ref|`` elementwise.
``"stat"``
    A statistical estimate with standard error ``stderr`` from ``n`` samples:
    ``|value - ref| <= tol * sqrt(stderr**2 + stderr_ref**2 + 1/n**2)`` elementwise, i.e.
    ``tol`` counts standard errors; the ``1/n`` floor keeps a fraction of exactly 0 or 1
    (zero standard error) from demanding exact equality of a count.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

#: Environment variable naming the JSON file that :func:`record` appends to.
RECORDS_ENV = "SAF_BOOK_RECORDS"

#: Environment variable naming another paper-values table (default: the book's).
PAPER_VALUES_ENV = "SAF_BOOK_PAPER_VALUES"
PAPER_VALUES = Path(__file__).resolve().parents[2] / "book" / "data" / "paper_values.csv"
PAPER_COLUMNS = ("id", "item", "name", "value", "stands_in")


def paper_values(path=None) -> dict[str, dict]:
    """The values the paper states: ``{id: {"item", "name", "value", "stands_in"}}``.

    Read from ``path``, else ``$SAF_BOOK_PAPER_VALUES``, else ``book/data/paper_values.csv``
    of this checkout.  ``value`` is parsed from JSON (a number, string, bool or list).

    Examples
    --------
    >>> from saf_core.book.records import paper_values
    >>> paper_values()["fig10_q_tilde"]["value"]
    1.67
    >>> paper_values()["fig6_code_SUU"]["item"]
    'Fig 6'
    """
    import csv

    path = Path(path or os.environ.get(PAPER_VALUES_ENV) or PAPER_VALUES)
    if not path.is_file():
        raise ValueError(f"paper-values table not found: {path}")
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) != PAPER_COLUMNS:
            raise ValueError(f"{path}: columns must be {PAPER_COLUMNS}, got {reader.fieldnames}")
        table = {}
        for row in reader:
            pid = row["id"]
            if not pid or pid in table:
                raise ValueError(f"{path}: empty or repeated id {pid!r}")
            try:
                value = json.loads(row["value"])
            except json.JSONDecodeError as exc:
                raise ValueError(f"{path}: value of {pid!r} is not JSON: {row['value']!r}") from exc
            if not row["stands_in"].strip():
                raise ValueError(f"{path}: {pid!r} does not say which words of the paper it stands in")
            table[pid] = {"item": row["item"], "name": row["name"], "value": value,
                          "stands_in": row["stands_in"]}
    return table

KINDS = ("exact", "abs", "rel", "stat")


def _plain(value):
    """JSON-ready copy of ``value`` (numpy scalars/arrays to Python numbers/lists)."""
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        x = float(value)
        if not math.isfinite(x):
            return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
        return x
    if isinstance(value, str):
        return value
    raise ValueError(f"`value` must be a number, string, bool or array of them, got {type(value).__name__}")


def record(name: str, value, *, kind: str = "exact", tol: float | None = None,
           stderr=None, n: int | None = None, item: str = "", paper=None,
           check: bool = True, display: bool = False, note: str = ""):
    """Record a reproduced quantity for the prose (glue) and for the regression test.

    Parameters
    ----------
    name : str
        Identifier, unique within the notebook; also the glue key used in the prose.
    value : number, str, bool or array_like
        The computed quantity.
    kind : {"exact", "abs", "rel", "stat"}
        How the regression test compares it with the reference (see the module notes).
    tol : float, optional
        Tolerance: absolute (``"abs"``), relative (``"rel"``) or a number of standard
        errors (``"stat"``).  Required for every kind but ``"exact"``.
    stderr : float or array_like, optional
        Standard error of a ``"stat"`` value (same shape as ``value``).
    n : int, optional
        Sample count behind a ``"stat"`` value.
    item : str
        The paper item it reproduces ("Table 1", "Fig 2", "Eq 8", ...), for the
        book's reproduction-status page.
    paper : str, optional
        Id of the value the paper states for it, in the paper-values table (see
        :func:`paper_values`); the record keeps that id and the table's value.  Only for
        values, codes and claims that stand in the paper: never for the book's own checks.
    check : bool
        ``False`` for values shown in the prose but not held to a reference (e.g. numbers
        that depend on which of many admissible chains the inverse design returns).
    display : bool
        Passed to ``myst_nb.glue``: whether the glued value also shows in the cell output.
    note : str
        Free text kept in the JSON file (e.g. what the paper states).

    Returns
    -------
    value
        The value, unchanged, so that ``x = record("x", compute())`` reads naturally.

    Examples
    --------
    >>> import json, os, tempfile
    >>> from saf_core.book.records import record, RECORDS_ENV
    >>> path = os.path.join(tempfile.mkdtemp(), "nb.json")
    >>> os.environ[RECORDS_ENV] = path
    >>> record("code", "SSU", item="Fig 6", paper="fig6_code_SSU")
    'SSU'
    >>> record("A1", 0.0637, kind="rel", tol=1e-9)
    0.0637
    >>> sorted(json.load(open(path)))
    ['A1', 'code']
    >>> del os.environ[RECORDS_ENV]
    """
    if not isinstance(name, str) or not name:
        raise ValueError("`name` must be a non-empty string")
    if kind not in KINDS:
        raise ValueError(f"`kind` must be one of {KINDS}, got {kind!r}")
    if kind != "exact":
        if tol is None or not (float(tol) >= 0 and math.isfinite(float(tol))):
            raise ValueError(f"`tol` must be a non-negative number for kind {kind!r}")
    if kind == "stat" and (stderr is None or n is None or int(n) < 1):
        raise ValueError("`stderr` and a positive `n` are required for kind 'stat'")
    if paper is not None:
        if not isinstance(paper, str):
            raise TypeError("`paper` must be the id of a row of the paper-values table, "
                            f"got {type(paper).__name__}")
        table = paper_values()
        if paper not in table:
            raise ValueError(f"`paper` id {paper!r} is not in the paper-values table")
    entry = {"value": _plain(value), "kind": kind}
    if tol is not None:
        entry["tol"] = float(tol)
    if stderr is not None:
        entry["stderr"] = _plain(stderr)
    if n is not None:
        entry["n"] = int(n)
    if item:
        entry["item"] = str(item)
    if paper is not None:
        entry["paper"] = table[paper]["value"]
        entry["paper_id"] = paper
    if not check:
        entry["check"] = False
    if note:
        entry["note"] = note

    path = os.environ.get(RECORDS_ENV)
    if path:
        path = Path(path)
        data = json.loads(path.read_text()) if path.exists() else {}
        data[name] = entry
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
        tmp.replace(path)
    _glue(name, _for_prose(entry["value"]), display)
    return value


def _for_prose(plain):
    """What the prose shows: Python scalars as they are, lists as short comma-separated text."""
    if isinstance(plain, list):
        return ", ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in plain)
    return plain


def _glue(name, value, display):
    try:
        from myst_nb import glue
    except ImportError:  # plain Python (tests, scripts): nothing to glue into
        return
    glue(name, value, display=display)


def _as_array(value):
    return np.asarray([np.nan if v is None else float(v) for v in np.ravel(np.asarray(value, dtype=object))])


def compare_entry(computed: dict, reference: dict) -> str | None:
    """Compare one computed record with its reference; return a message if they disagree.

    The tolerance and kind are the reference's (the test decides what is close enough).

    Examples
    --------
    >>> from saf_core.book.records import compare_entry
    >>> ref = {"value": 0.5, "kind": "abs", "tol": 1e-3}
    >>> compare_entry({"value": 0.5004}, ref) is None
    True
    >>> compare_entry({"value": 0.51}, ref)
    'value 0.51 differs from reference 0.5 by more than abs tol 0.001'
    """
    kind = reference.get("kind", "exact")
    got, want = computed.get("value"), reference.get("value")
    if kind == "exact":
        return None if got == want else f"value {got!r} != reference {want!r}"
    if got is None or want is None or np.shape(got) != np.shape(want):
        return f"value {got!r} not comparable with reference {want!r}"
    a, b = _as_array(got), _as_array(want)
    if np.any(np.isnan(a) != np.isnan(b)):
        return f"value {got!r} and reference {want!r} differ in which entries are undefined"
    ok = ~np.isnan(b)
    tol = float(reference["tol"])
    if kind == "abs":
        bound = np.full(b.shape, tol)
    elif kind == "rel":
        bound = tol * np.abs(b)
    else:
        n = int(reference.get("n") or computed.get("n") or 1)
        s1 = _as_array(computed.get("stderr", 0.0)) * np.ones(b.shape)
        s2 = _as_array(reference.get("stderr", 0.0)) * np.ones(b.shape)
        bound = tol * np.sqrt(s1**2 + s2**2 + 1.0 / n**2)
    if np.all(np.abs(a[ok] - b[ok]) <= bound[ok]):
        return None
    return f"value {got!r} differs from reference {want!r} by more than {kind} tol {tol:g}"


def compare_records(computed: dict, reference: dict) -> list[str]:
    """All disagreements between a notebook's records and its references.

    Every reference name must have been recorded; extra computed names are ignored
    (a new quantity needs a reference before it is checked).
    """
    problems = []
    for name, ref in sorted(reference.items()):
        if name not in computed:
            problems.append(f"{name}: not recorded")
            continue
        msg = compare_entry(computed[name], ref)
        if msg:
            problems.append(f"{name}: {msg}")
    return problems


def load_records(directory) -> dict[str, dict]:
    """All records written by a build: ``{notebook stem: {name: entry}}``."""
    directory = Path(directory)
    return {p.stem: json.loads(p.read_text()) for p in sorted(directory.glob("*.json"))}


def paper_claim_problems(records: dict[str, dict], table: dict | None = None) -> list[str]:
    """Records that claim a paper value the paper-values table does not hold.

    ``records`` is ``{notebook: {name: entry}}`` (as :func:`load_records` returns) or
    the references of ``tests/notebook_references``; an entry claims a paper value when
    it has ``paper`` or ``source == "paper"``.  The claim must name a table id
    (``paper_id``) and carry exactly the table's value.

    Examples
    --------
    >>> from saf_core.book.records import paper_claim_problems
    >>> paper_claim_problems({"nb": {"q": {"value": 1.67, "paper": 1.67, "paper_id": "fig10_q_tilde"}}})
    []
    >>> paper_claim_problems({"nb": {"x": {"value": 4, "paper": 4}}})
    ['nb/x: claims paper value 4 without a paper-values id']
    """
    table = paper_values() if table is None else table
    problems = []
    for page, entries in sorted(records.items()):
        for name, entry in sorted(entries.items()):
            claimed = entry.get("paper", entry["value"] if entry.get("source") == "paper" else None)
            if "paper" not in entry and entry.get("source") != "paper":
                continue
            pid = entry.get("paper_id")
            if pid is None:
                problems.append(f"{page}/{name}: claims paper value {claimed!r} without a paper-values id")
            elif pid not in table:
                problems.append(f"{page}/{name}: paper id {pid!r} is not in the paper-values table")
            elif claimed != table[pid]["value"]:
                problems.append(f"{page}/{name}: claims {claimed!r} but the table states "
                                f"{table[pid]['value']!r} for {pid!r}")
    return problems


def records_frame(directory):
    """Records that name a paper item, one row each, as a pandas DataFrame.

    Columns: ``item``, ``page``, ``quantity`` (record name), ``paper_id`` (row of the
    paper-values table, or empty), ``paper`` (value stated by the paper or empty),
    ``computed``, ``difference`` (computed minus paper for numbers, else empty) and
    ``agrees`` (computed within the record's own tolerance of the paper value; empty
    where the paper states none).
    """
    import pandas as pd

    columns = ["item", "page", "quantity", "paper_id", "paper", "computed", "difference", "agrees"]
    rows = []
    for page, entries in load_records(directory).items():
        for name, entry in entries.items():
            if not entry.get("item"):
                continue
            agrees, difference = "", ""
            if "paper" in entry:
                ref = dict(entry, value=entry["paper"])
                if entry.get("kind") == "stat":
                    ref["stderr"] = 0.0
                agrees = "yes" if compare_entry(entry, ref) is None else "no"
                difference = _difference(entry["value"], entry["paper"])
            rows.append({"item": entry["item"], "page": page, "quantity": name,
                         "paper_id": entry.get("paper_id", ""),
                         "paper": format_value(entry.get("paper", "")),
                         "computed": format_value(entry["value"]),
                         "difference": difference, "agrees": agrees})
    return pd.DataFrame(rows, columns=columns)


def paper_status(records: dict[str, dict], table: dict | None = None):
    """One row per value of the paper-values table, next to the records that claim it.

    ``records`` is ``{notebook: {name: entry}}`` (:func:`load_records`).  Columns: ``id``,
    ``item``, ``name``, ``stands_in``, ``paper`` (shown), ``computed`` (the claiming
    records' values, shown, distinct ones joined by "; "), ``difference`` (computed minus
    paper where both are numbers, the largest over the records), ``agrees`` (``"yes"``,
    ``"no"``, ``"k of n"``, or empty when no record claims the value), ``pages`` (notebooks
    of the claiming records) and ``quantities`` (their record names).  Rows keep the
    table's order, which follows the paper.

    Examples
    --------
    >>> from saf_core.book.records import paper_status
    >>> recs = {"nb": {"q": {"value": 1.67, "kind": "rel", "tol": 1e-9,
    ...                      "paper": 1.67, "paper_id": "fig10_q_tilde"}}}
    >>> row = paper_status(recs).set_index("id").loc["fig10_q_tilde"]
    >>> row["computed"], row["agrees"], row["pages"]
    ('1.67', 'yes', 'nb')
    """
    import pandas as pd

    table = paper_values() if table is None else table
    claims: dict[str, list] = {pid: [] for pid in table}
    for page, entries in records.items():
        for name, entry in entries.items():
            if entry.get("paper_id") in claims:
                claims[entry["paper_id"]].append((page, name, entry))
    rows = []
    for pid, row in table.items():
        found = claims[pid]
        shown = list(dict.fromkeys(format_value(e["value"]) for _, _, e in found))
        verdicts = []
        diffs = []
        for _, _, entry in found:
            ref = dict(entry, value=row["value"])
            if entry.get("kind") == "stat":
                ref["stderr"] = 0.0
            verdicts.append(compare_entry(entry, ref) is None)
            diffs.append(_difference(entry["value"], row["value"]))
        if not verdicts:
            agrees = ""
        elif all(verdicts):
            agrees = "yes"
        elif not any(verdicts):
            agrees = "no"
        else:
            agrees = f"{sum(verdicts)} of {len(verdicts)}"
        diffs = [d for d in diffs if d]
        rows.append({"id": pid, "item": row["item"], "name": row["name"],
                     "stands_in": row["stands_in"], "paper": format_value(row["value"]),
                     "computed": "; ".join(shown), "difference": max(diffs, key=_magnitude) if diffs else "",
                     "agrees": agrees, "pages": ", ".join(dict.fromkeys(p for p, _, _ in found)),
                     "quantities": ", ".join(n for _, n, _ in found)})
    return pd.DataFrame(rows, columns=["id", "item", "name", "stands_in", "paper", "computed",
                                       "difference", "agrees", "pages", "quantities"])


def _magnitude(shown: str) -> float:
    return abs(float(shown.split()[-1]))


def _difference(value, paper) -> str:
    """Computed minus paper, shown, for numbers and lists of numbers; empty otherwise."""
    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if number(value) and number(paper):
        return f"{value - paper:.2g}"
    if (isinstance(value, list) and isinstance(paper, list) and len(value) == len(paper)
            and all(number(v) and number(p) for v, p in zip(value, paper))):
        return f"max {max(abs(v - p) for v, p in zip(value, paper)):.2g}"
    return ""


def format_value(value) -> str:
    """A recorded value as the book's tables print it: floats to 6 significant digits,
    lists element by element, anything else by ``str``.

    Examples
    --------
    >>> format_value([2.0247123456, 1, "SSU"])
    '[2.02471, 1, SSU]'
    """
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return str(value)
