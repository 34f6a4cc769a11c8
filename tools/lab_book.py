"""Prepare the reading copy of the book that ``make lab`` opens in JupyterLab.

JupyterLab renders the prose with jupyterlab-myst, which knows the MyST roles of the
book except two of the Sphinx build's: ``{glue:text}`` (it would show the glue key, e.g.
``q_c_ratio_1.05:.3f``) and ``{cite}`` (a warning icon: it has no bibliography).  This
script copies ``book/`` to ``_build/lab/`` and, in the copies' markdown only,

* replaces every ``{glue:text}`name:fmt``` by the value the last ``make book`` glued
  (read from its executed notebooks, ``_build/executed/``), formatted as the book
  formats it, or by "*(run the notebook to see this value)*" where there is none;
* replaces every ``{cite}`key``` by the authors of the entry in ``book/references.bib``,
  linked to the bibliography page;
* writes the notebook metadata JupyterLab would otherwise add on opening (the kernel's
  ``language_info``, every cell marked trusted), so that opening a copy does not mark it
  modified.

A copy the reader has changed since it was written is kept, not overwritten (the
hashes of the written copies are in ``_build/lab/.written.json``); the sources in
``book/`` are never touched.

Usage: ``python tools/lab_book.py [--out DIR] [--executed DIR]``.
"""
from __future__ import annotations

import argparse
import ast
import hashlib
import json
import platform
import re
import shutil
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BOOK = REPO / "book"
RUN_ME = "*(run the notebook to see this value)*"
GLUE = re.compile(r"\{glue(?::text)?\}`([^`:]+)(?::([^`]*))?`")
CITE = re.compile(r"\{cite(?::[pt])?\}`([^`]+)`")
#: What an ipykernel of this interpreter reports; JupyterLab writes it into the notebook
#: when the kernel starts, which would mark an unchanged notebook modified.
LANGUAGE_INFO = {"codemirror_mode": {"name": "ipython", "version": 3}, "file_extension": ".py",
                 "mimetype": "text/x-python", "name": "python", "nbconvert_exporter": "python",
                 "pygments_lexer": "ipython3", "version": platform.python_version()}


def glued_values(executed: Path | None, stem: str) -> dict:
    """``{name: value}`` of the glue outputs of an executed notebook (empty if absent)."""
    path = executed / f"{stem}.ipynb" if executed else None
    if path is None or not path.is_file():
        return {}
    values = {}
    for cell in json.loads(path.read_text())["cells"]:
        for out in cell.get("outputs", []):
            book = out.get("metadata", {}).get("scrapbook", {})
            name = book.get("name")
            text = out.get("data", {}).get(book.get("mime_prefix", "") + "text/plain")
            if name and text is not None:
                text = "".join(text) if isinstance(text, list) else text
                try:
                    values[name] = ast.literal_eval(text)
                except (ValueError, SyntaxError):
                    values[name] = text
    return values


def shown(value, fmt: str | None) -> str:
    """A glued value as the book shows it (``{glue:text}`name:fmt```)."""
    if fmt:
        try:
            return format(value, fmt)
        except (TypeError, ValueError):
            pass
    return str(value)


def cite_names(bib: Path) -> dict:
    """``{key: "Surname and Surname"}`` of the entries of a BibTeX file."""
    names = {}
    for key, body in re.findall(r"@\w+\{([^,]+),(.*?)\n\}", bib.read_text(), flags=re.S):
        authors = re.search(r"author\s*=\s*\{(.*?)\}\s*,?\s*\n", body, flags=re.S)
        people = [a.split(",")[0].strip() for a in authors.group(1).split(" and ")] if authors else [key]
        names[key.strip()] = " and ".join(people)
    return names


def reading_copy(nb: dict, values: dict, cites: dict) -> dict:
    def glue(m):
        name, fmt = m.group(1), m.group(2)
        return shown(values[name], fmt) if name in values else RUN_ME

    def cite(m):
        keys = [k.strip() for k in m.group(1).split(",")]
        return "; ".join(f"[{cites.get(k, k)}](bibliography.md)" for k in keys)

    for cell in nb["cells"]:
        cell.setdefault("metadata", {})["trusted"] = True
        if cell["cell_type"] == "markdown":
            text = CITE.sub(cite, GLUE.sub(glue, "".join(cell["source"])))
            cell["source"] = text.splitlines(keepends=True)
    nb["metadata"]["language_info"] = dict(LANGUAGE_INFO)
    return nb


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "_build" / "lab")
    parser.add_argument("--executed", type=Path, default=REPO / "_build" / "executed",
                        help="executed notebooks of the last book build (glued values)")
    args = parser.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    ledger_path = out / ".written.json"
    ledger = json.loads(ledger_path.read_text()) if ledger_path.exists() else {}
    cites = cite_names(BOOK / "references.bib")
    executed = args.executed if args.executed and args.executed.is_dir() else None
    kept = []
    for src in sorted(BOOK.rglob("*")):
        rel = src.relative_to(BOOK)
        if src.is_dir() or {".ipynb_checkpoints", "__pycache__"} & set(rel.parts):
            continue
        dest = out / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        if src.suffix != ".ipynb":
            shutil.copy2(src, dest)
            continue
        if dest.exists() and ledger.get(str(rel)) != _digest(dest.read_text()):
            kept.append(str(rel))   # the reader changed it: keep their copy
            continue
        nb = reading_copy(json.loads(src.read_text()), glued_values(executed, src.stem), cites)
        text = json.dumps(nb, indent=1, ensure_ascii=False) + "\n"
        dest.write_text(text)
        ledger[str(rel)] = _digest(text)
    ledger_path.write_text(json.dumps(ledger, indent=1, sort_keys=True))
    where = f"values from {executed}" if executed else "no build found: values say 'run the notebook'"
    print(f"[lab] reading copy of book/ in {out} ({where})")
    for rel in kept:
        print(f"[lab] kept {rel}: changed since it was written (delete it for a fresh copy)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
