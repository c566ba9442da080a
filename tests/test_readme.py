"""The README runs as written (every Python snippet, verbatim, in a fresh interpreter); docs stay short."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
README = ROOT / "README.md"
SNIPPETS = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def test_the_readme_is_a_front_page_and_the_docs_read_in_an_afternoon():
    assert len(README.read_text().split()) <= 1200
    assert len(SNIPPETS) >= 3
    words = {p.name: len(p.read_text().split()) for p in (ROOT / "docs").glob("*.md")}
    assert sum(words.values()) <= 25_000 and words["results.md"] <= 6_000, words


@pytest.mark.parametrize("code", SNIPPETS, ids=[s.splitlines()[-1][:40] for s in SNIPPETS])
def test_a_readme_snippet_runs_verbatim(code, tmp_path):
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert not any(tmp_path.iterdir())  # nothing written where the user stands
