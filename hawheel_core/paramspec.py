"""One declaration per parameter: default, unit and bounds in the dataclass field.

``param(0.2, unit="s", ge=0.01)`` is a ``dataclasses.field`` whose metadata holds a
:class:`Spec`. A frozen parameter set derives from :class:`ParamSet`, whose
``__post_init__`` checks every declared bound (and ``Literal`` choice) on construction and
on ``dataclasses.replace``. The scenario file's pydantic models and its JSON Schema are
built from the same metadata (``scenario.models``), so nothing is declared twice.
"""

from __future__ import annotations

import dataclasses
import numbers
import typing
from dataclasses import dataclass
from typing import Any, Literal

#: Key of the :class:`Spec` in a field's metadata.
SPEC = "hawheel_param"


@dataclass(frozen=True)
class Spec:
    """Unit and bounds of one parameter (None: no such bound)."""

    unit: str = ""
    """SI unit ("m", "m/s", "rad", "s", ...); "" for a count or a pure number."""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    nonzero: str | None = None
    """Reason the value must not be 0 (None: 0 allowed)."""
    min_length: int | None = None
    """Shortest text (string parameters)."""

    def bounds(self) -> dict[str, float]:
        """The numeric bounds given, pydantic's names (``ge``, ``gt``, ``le``, ``lt``)."""
        return {k: v for k in ("ge", "gt", "le", "lt") if (v := getattr(self, k)) is not None}

    def violation(self, v: Any) -> str | None:
        """Why number or text ``v`` breaks this spec, or None (NaN breaks every bound)."""
        if isinstance(v, str):
            if self.min_length is not None and len(v) < self.min_length:
                return f"must have at least {self.min_length} character(s)"
            return None
        for k, b in self.bounds().items():
            ok = {"ge": v >= b, "gt": v > b, "le": v <= b, "lt": v < b}[k]
            if not ok:
                op = {"ge": ">=", "gt": ">", "le": "<=", "lt": "<"}[k]
                return f"must be {op} {b:g}"
        if self.nonzero is not None and v == 0:
            return f"must not be 0 ({self.nonzero})"
        return None


def param(default: Any = dataclasses.MISSING, *, unit: str = "",
          ge: float | None = None, gt: float | None = None,
          le: float | None = None, lt: float | None = None,
          nonzero: str | None = None, min_length: int | None = None,
          default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field with its unit and bounds (the meaning goes in the field's docstring)."""
    spec = Spec(unit=unit, ge=ge, gt=gt, le=le, lt=lt, nonzero=nonzero, min_length=min_length)
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata={SPEC: spec})
    return dataclasses.field(default=default, metadata={SPEC: spec})


def spec_of(f: dataclasses.Field) -> Spec:
    """The :class:`Spec` of a field (an empty one when it was declared without ``param``)."""
    return f.metadata.get(SPEC, Spec())


def _choices(tp: Any) -> tuple | None:
    """The allowed values of a ``Literal`` (or ``Literal | None``) annotation, else None."""
    if typing.get_origin(tp) is Literal:
        return typing.get_args(tp)
    args = typing.get_args(tp)
    if type(None) in args:
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return _choices(inner[0])
    return None


_CHECKS: dict[type, tuple[tuple[str, Spec, tuple | None], ...]] = {}


def _checks(cls: type) -> tuple[tuple[str, Spec, tuple | None], ...]:
    if cls not in _CHECKS:
        hints = typing.get_type_hints(cls)
        _CHECKS[cls] = tuple(
            (f.name, spec_of(f), _choices(hints.get(f.name)))
            for f in dataclasses.fields(cls)
            if SPEC in f.metadata or _choices(hints.get(f.name)) is not None)
    return _CHECKS[cls]


def check(obj: Any) -> None:
    """ValueError naming the first field of ``obj`` outside its declared bounds."""
    cls = type(obj)
    for name, spec, choices in _checks(cls):
        v = getattr(obj, name)
        if v is None:
            continue
        if choices is not None:
            if v not in choices:
                raise ValueError(f"{cls.__name__}.{name} = {v!r}: must be one of "
                                 + ", ".join(repr(c) for c in choices))
            continue
        values = v if isinstance(v, tuple) else (v,)
        for x in values:
            if isinstance(x, bool) or not isinstance(x, numbers.Real | str):
                continue
            why = spec.violation(x)
            if why is not None:
                unit = f" [{spec.unit}]" if spec.unit else ""
                raise ValueError(f"{cls.__name__}.{name} = {v!r}: {why}{unit}")


class ParamSet:
    """Base of the frozen parameter sets: every declared bound is checked on construction
    (and so on ``dataclasses.replace``)."""

    __slots__ = ()

    def __post_init__(self) -> None:
        check(self)


__all__ = ["SPEC", "ParamSet", "Spec", "check", "param", "spec_of"]
