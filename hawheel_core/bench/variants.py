"""Named MPC variants in one benchmark run: ``hawheel bench --mpc NAME:KEY=VALUE,...``.

A variant is a planner of the bench run under its own name, the MPC with some
``MpcParams`` fields overridden, on the same seeds as every other planner, so its table
column, records and plots sit beside the default's. ``parse_variant`` reads the text and
checks it against the parameters' declarations (name, type, bounds, choices); the bench
applies it to each episode's world (``runner.job_scene``).
"""

from __future__ import annotations

import dataclasses
import difflib
import re
import typing
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from hawheel_core.params import MpcParams

#: What a variant's name may look like (a table column and a file-name part).
NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,31}")
#: Fields the bench sets itself (the line reference; the QP wall cap, ``--realtime``).
FIXED = ("reference", "time_limit")
#: The planners a variant may be of: the MPC and the search chairs that fall back on it.
BASES = ("mpc", "search_mpc", "search_mpc_strict", "search_mpc_smooth", "search_guided")


@dataclass(frozen=True)
class MpcVariant:
    """A bench planner: ``base`` with some MPC parameters overridden."""

    name: str
    """Its name in the run (records, tables, plots)."""
    overrides: tuple[tuple[str, Any], ...]
    """(``MpcParams`` field, value) pairs."""
    base: str = "mpc"
    """The planner it runs (``BASES``)."""

    def apply(self, mp: MpcParams) -> MpcParams:
        """``mp`` with the overrides."""
        return dataclasses.replace(mp, **dict(self.overrides))


def _field_types() -> dict[str, Any]:
    hints = typing.get_type_hints(MpcParams)
    return {f.name: hints[f.name] for f in dataclasses.fields(MpcParams)}


def _value(key: str, text: str, tp: Any) -> Any:
    """``text`` as a value of ``key``'s type ``tp``; ValueError saying why not."""
    t = text.strip()
    if tp is bool:
        if t.lower() not in ("true", "false"):
            raise ValueError(f"{key} must be true or false, got {t!r}")
        return t.lower() == "true"
    if tp is int:
        try:
            return int(t)
        except ValueError:
            raise ValueError(f"{key} must be a whole number, got {t!r}") from None
    if tp is float:
        try:
            return float(t)
        except ValueError:
            raise ValueError(f"{key} must be a number, got {t!r}") from None
    return t  # a mode name: MpcParams checks the choice


def parse_overrides(pairs: Iterable[str]) -> dict[str, Any]:
    """``KEY=VALUE`` texts (``mpc.KEY`` also) as checked ``MpcParams`` overrides;
    ValueError naming the key and the rule it breaks."""
    types = _field_types()
    out: dict[str, Any] = {}
    for pair in pairs:
        key, eq, text = pair.partition("=")
        key = key.strip().removeprefix("mpc.")
        if not eq or not key or not text.strip():
            raise ValueError(f"{pair.strip()!r}: expected KEY=VALUE")
        if key not in types:
            near = difflib.get_close_matches(key, types, n=3)
            hint = f" (did you mean {', '.join(near)}?)" if near else ""
            raise ValueError(f"{key}: not an MPC parameter{hint}")
        if key in FIXED:
            raise ValueError(f"{key}: set by the bench itself, not by a variant")
        out[key] = _value(key, text, types[key])
    try:
        dataclasses.replace(MpcParams(), **out)
    except (TypeError, ValueError) as exc:
        raise ValueError(str(exc)) from None
    return out


def from_record(name: str, saved: dict[str, Any]) -> MpcVariant:
    """The variant of a bench record (its ``planner`` name and ``variant`` field:
    ``{"base": ..., "mpc": {field: value}}``), checked as :func:`parse_variant` checks
    text; ValueError saying what is wrong."""
    base = str(saved.get("base", "mpc"))
    mpc = saved.get("mpc", {})
    if base not in BASES or not isinstance(mpc, dict):
        raise ValueError(f"variant {name}: expected base one of {', '.join(BASES)} and a "
                         "table of MPC parameters")
    over = parse_overrides(f"{k}={str(v).lower() if isinstance(v, bool) else v}"
                           for k, v in mpc.items())
    return MpcVariant(name, tuple(over.items()), base)


def parse_variant(text: str, taken: Iterable[str] = ()) -> MpcVariant:
    """``NAME:KEY=VALUE,KEY=VALUE`` (or ``NAME@BASE:...`` for a search chair's MPC) as a
    variant; ``taken``: names already used in the run. ValueError saying what is wrong."""
    head, colon, body = text.partition(":")
    name, _, base = head.strip().partition("@")
    base = base or "mpc"
    if not colon or not body.strip():
        raise ValueError(f"{text!r}: expected NAME:KEY=VALUE[,KEY=VALUE...]")
    if not NAME_RE.fullmatch(name):
        raise ValueError(f"{name!r}: a variant's name is a letter, then up to 31 letters, "
                         "digits, '_', '-' or '.'")
    if name in BASES or name in ("orca", "sf", "straight", "oracle"):
        raise ValueError(f"{name!r} names a bench planner: give the variant its own name")
    if name in set(taken):
        raise ValueError(f"{name!r}: another variant of the run has this name")
    if base not in BASES:
        raise ValueError(f"{name}@{base}: a variant runs one of {', '.join(BASES)}")
    over = parse_overrides(p for p in body.split(",") if p.strip())
    return MpcVariant(name, tuple(over.items()), base)


__all__ = ["BASES", "FIXED", "MpcVariant", "from_record", "parse_overrides", "parse_variant"]
