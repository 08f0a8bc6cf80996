"""The one error type of the scenario edge: every problem of a file, one per line."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One offending field of a scenario."""

    path: str
    """Field path, e.g. ``pedestrians[1].velocity`` ("" for the file as a whole)."""
    line: int | None
    """1-based line in the YAML source, or None when unknown."""
    message: str
    source: str = ""
    """The file (or ``<upload>``) the problem was found in."""

    def __str__(self) -> str:
        where = self.source
        if self.line is not None:
            where = f"{where}:{self.line}" if where else f"line {self.line}"
        parts = [p for p in (where, self.path, self.message) if p]
        return ": ".join(parts)


class ScenarioError(ValueError):
    """A bad scenario: ``.problems`` lists every offending field (never empty)."""

    def __init__(self, problems: list[Problem], source: str = "") -> None:
        if not problems:
            problems = [Problem("", None, "invalid scenario", source)]
        self.problems = list(problems)
        self.source = source
        super().__init__("\n".join(str(p) for p in self.problems))


def format_loc(loc: tuple[str | int, ...]) -> str:
    """``("pedestrians", 1, "velocity")`` -> ``pedestrians[1].velocity``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out
