"""Write tests/notebook_references/ from the records of a ci-fidelity book build.

Run ``python tools/build_book.py --fidelity ci --no-html`` (or ``make book``) first, then
``python tools/update_references.py [NOTEBOOK ...]``.  Review the diff before keeping it:
the references are what ``make test`` holds the notebooks to.

Each reference keeps the record's kind and tolerance.  Where a record states the paper's
value (``paper="<id>"``, an id of ``book/data/paper_values.csv``) the reference value *is*
the paper's value and keeps that id, so the test checks the computation against the paper
rather than against an earlier run; ``make test`` also checks that every such reference
holds exactly the table's value.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def reference_from(entries: dict) -> dict:
    out = {}
    for name, entry in sorted(entries.items()):
        if entry.get("check") is False:
            continue  # shown in the prose only
        ref = {k: v for k, v in entry.items() if k in ("value", "kind", "tol", "stderr", "n", "item")}
        if "paper" in entry:
            ref["value"] = entry["paper"]
            ref["source"] = "paper"
            ref["paper_id"] = entry["paper_id"]
            if ref.get("kind") == "stat":
                ref["stderr"] = 0.0
        else:
            ref["source"] = "ci build"
        out[name] = ref
    return out


def main(argv=None) -> int:
    from saf_core.book.records import load_records

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("notebooks", nargs="*", help="notebook stems (default: all recorded)")
    ap.add_argument("--records", type=Path, default=REPO / "_build" / "records")
    args = ap.parse_args(argv)
    records = load_records(args.records)
    if not records:
        raise SystemExit(f"no records in {args.records}: build the book first")
    target = REPO / "tests" / "notebook_references"
    target.mkdir(parents=True, exist_ok=True)
    for stem, entries in records.items():
        if args.notebooks and stem not in args.notebooks:
            continue
        if stem == "reproduction_status":
            continue
        (target / f"{stem}.json").write_text(json.dumps(reference_from(entries), indent=1, sort_keys=True) + "\n")
        print(f"wrote {target / (stem + '.json')} ({len(entries)} values)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
