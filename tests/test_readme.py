"""The README's quickstart runs as written, and the README stays a user's page."""
from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_quickstart_runs_as_written(capsys):
    (block,) = python_blocks(README.read_text())
    exec(compile(block, "README.md quickstart", "exec"), {"__name__": "__readme__"})
    out = capsys.readouterr().out
    assert "SSS" in out and "fraction" in out


def test_readme_states_no_dates_timings_or_commits():
    text = README.read_text()
    assert len(text.splitlines()) <= 150
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b", text)
    assert "load average" not in text.lower()
    assert not re.search(r"\b\d+(\.\d+)?\s?(ms|µs|us|min)\b", text)     # no timing typed in
    assert not re.search(r"\bcommit [0-9a-f]{7,}\b", text)


def test_readme_links_point_at_files_that_exist():
    text = README.read_text()
    for target in re.findall(r"\]\(([^)#]+)\)", text):
        if "://" not in target:
            assert (README.parent / target).exists(), target
