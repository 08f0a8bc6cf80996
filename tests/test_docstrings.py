"""Docstrings say what and which thesis section in a few lines; figures live in docs.

Every ``hawheel_core`` module opens with a docstring of at most 15 lines; no docstring
or comment in ``hawheel_core`` quotes timings ("12 ms", "~3x faster", "1.1 -> 0.6 s
CPU"), session history or commit hashes: those go to ``docs/performance.md`` (with the
command) and to commit messages (issue 19).
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parent.parent / "hawheel_core"
MODULES = sorted(CORE.rglob("*.py"))
#: Module docstrings still over the limit, with why (to be emptied).
PENDING: dict[str, str] = {
}
MAX_LINES = 15
FIGURE = re.compile(
    r"\b\d+(?:\.\d+)?\s*(?:ms|µs|us|ns)\b"          # 12 ms, 40 us
    r"|\d(?:\.\d+)?\s*x\s+(?:faster|slower)\b"        # 3x faster
    r"|\bx faster\b"
    r"|\d+(?:\.\d+)?\s*s (?:CPU|wall)\b"             # 0.6 s CPU
    r"|\d+(?:\.\d+)?\s*->\s*\d+(?:\.\d+)?\s*s\b"     # 1.1 -> 0.62 s
    r"|% CPU|\bsession \d"
    r"|\b(?=[0-9a-f]*\d)(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b"  # a commit hash
)


def _docstrings(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            doc = ast.get_docstring(node)
            if doc:
                yield getattr(node, "lineno", 1), doc


def _rel(path: Path) -> str:
    return path.relative_to(CORE).as_posix()


@pytest.mark.parametrize("path", MODULES, ids=_rel)
def test_module_docstring_is_short(path: Path) -> None:
    doc = ast.get_docstring(ast.parse(path.read_text()))
    assert doc, f"{_rel(path)} has no module docstring"
    n = len(doc.strip().splitlines())
    if _rel(path) in PENDING:
        pytest.xfail(PENDING[_rel(path)])
    assert n <= MAX_LINES, f"{_rel(path)}: {n} lines (move details to docs/internals.md)"


@pytest.mark.parametrize("path", MODULES, ids=_rel)
def test_no_figures_or_history_in_docstrings_and_comments(path: Path) -> None:
    src = path.read_text()
    found = [f"line {line}: {m.group(0)!r}" for line, doc in _docstrings(ast.parse(src))
             for m in FIGURE.finditer(doc)]
    found += [f"line {tok.start[0]}: {m.group(0)!r}"
              for tok in tokenize.generate_tokens(io.StringIO(src).readline)
              if tok.type == tokenize.COMMENT for m in FIGURE.finditer(tok.string)]
    assert not found, f"{_rel(path)}: figures belong in docs/performance.md: {found}"


def test_the_checks_find_what_they_look_for() -> None:
    for text in ("12 ms", "~3x faster", "1.1 -> 0.62 s", "2.97 s CPU", "as of 7ab6124",
                 "session 3"):
        assert FIGURE.search(text), text
    for text in ("thesis 4.4.1", "eq. 4.7", "tau = 0.2 s", "v_max [m/s]", "sha256",
                 "within 1e-9 cells", "2 pi k / n", "decade", "1.3 x the start speed"):
        assert not FIGURE.search(text), text
    assert set(PENDING) <= {_rel(p) for p in MODULES}
