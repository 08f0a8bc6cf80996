"""The scenario edge: YAML files <-> pydantic models -> the frozen core World.

This package is the only part of the core that reads scenario files or imports
pydantic / yaml. Flow: text --(``yamlio``: safe YAML 1.2 load, line marks)-->
data --(``models``: pydantic, unknown keys rejected, every error collected)-->
``Scenario`` --(``checks``: cross-field checks)--> valid ``Scenario``
--(``convert``, once)--> ``world.World``.

Every failure raises :class:`ScenarioError`, whose ``problems`` name each
offending field path and, where the YAML gives it, the line, e.g.
``scenarios/x.yaml:14: pedestrians[1].velocity: expected 2 numbers, got 3``.
Saving is atomic: nothing is written unless the whole scenario is valid, and the
target is replaced in one rename.
"""

from __future__ import annotations

import difflib
import os
import typing
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from hawheel_core.fileio import FileError, atomic_write, read_regular_file
from hawheel_core.scenario.checks import check_scenario
from hawheel_core.scenario.convert import ConversionError, convert, pedestrian_data_dir
from hawheel_core.scenario.errors import Problem, ScenarioError, format_loc
from hawheel_core.scenario.models import Scenario
from hawheel_core.scenario.roundtrip import dump_over
from hawheel_core.scenario.yamlio import LineIndex, Parsed, YamlSyntaxError, dump_yaml, parse_yaml
from hawheel_core.world import World

#: Largest scenario file accepted [bytes].
MAX_BYTES = 8 * 1024 * 1024


#: Most problems listed for one file (the rest are counted in one last line).
MAX_PROBLEMS = 1000


def _problems(findings: list[tuple[tuple[str | int, ...], str]], parsed: Parsed | None,
              source: str) -> list[Problem]:
    """One Problem per finding, the lines from one index of the file (built once)."""
    index = LineIndex(parsed.root if parsed is not None else None)
    out = [Problem(format_loc(loc), index.line(loc), msg, source)
           for loc, msg in findings[:MAX_PROBLEMS]]
    if len(findings) > MAX_PROBLEMS:
        out.append(Problem("", None, f"... and {len(findings) - MAX_PROBLEMS} more problems",
                           source))
    return out


def _model_in(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _keys_at(loc: tuple[str | int, ...]) -> list[str]:
    """Field names of the model at ``loc`` (empty when not a model)."""
    model: type[BaseModel] | None = Scenario
    for part in loc:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part) if model is not None else None
        model = _model_in(field.annotation) if field is not None else None
        if model is None:
            return []
    return list(model.model_fields) if model is not None else []


def _pydantic_findings(exc: ValidationError) -> list[tuple[tuple[str | int, ...], str]]:
    out = []
    for err in exc.errors(include_url=False):
        msg, kind = err["msg"], err["type"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        loc = tuple(err["loc"])
        if len(out) >= MAX_PROBLEMS:  # counted, not listed: no need to word it
            out.append((loc, msg))
            continue
        if kind == "extra_forbidden":
            msg = "unknown key"
            near = difflib.get_close_matches(str(loc[-1]), _keys_at(loc[:-1]), n=1)
            if near:
                msg += f" (did you mean {near[0]!r}?)"
        elif kind == "missing":
            msg = "required field missing"
        elif kind == "literal_error":
            got = repr(err["input"])
            msg = f"{msg}, got {got if len(got) <= 60 else got[:57] + '...'}"
        elif kind in ("model_type", "dict_type", "model_attributes_type"):
            msg = f"expected a mapping (key: value), got {type(err['input']).__name__}"
        elif kind in ("list_type", "tuple_type"):
            msg = f"expected a list, got {type(err['input']).__name__}"
        out.append((loc, msg))
    return out


def _validate(data: Any, parsed: Parsed | None, source: str) -> Scenario:
    dups: list[Problem] = []
    if parsed is not None:
        dups = [Problem(format_loc(loc), line, "key given twice (the last one wins in YAML)",
                        source) for loc, line in parsed.duplicates]
    if not isinstance(data, dict):
        kind = "empty" if data is None else type(data).__name__
        finding = ((), f"expected a mapping of scenario keys at the top level, got {kind}")
        raise ScenarioError(dups + _problems([finding], parsed, source), source)
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        problems = _problems(_pydantic_findings(exc), parsed, source)
        raise ScenarioError(dups + problems, source) from None
    problems = dups + _problems(check_scenario(scenario), parsed, source)
    if problems:
        raise ScenarioError(problems, source)
    return scenario


def validate_data(data: dict, source: str = "<data>") -> Scenario:
    """Validate already-parsed data (e.g. JSON from the workbench); no line numbers."""
    return _validate(data, None, source)


def _parse(text: str, source: str) -> tuple[Scenario, Parsed]:
    try:
        parsed = parse_yaml(text)
    except YamlSyntaxError as exc:
        raise ScenarioError([Problem(format_loc(exc.loc), exc.line, exc.message, source)],
                            source) from None
    return _validate(parsed.data, parsed, source), parsed


def parse_scenario(text: str | bytes, source: str = "<upload>") -> Scenario:
    """Parse and validate YAML text (an upload, a string)."""
    return _parse(_decode(text, source), source)[0]


def _decode(text: str | bytes, source: str) -> str:
    if isinstance(text, str):
        return text
    if len(text) > MAX_BYTES:
        raise ScenarioError([Problem("", None, f"file larger than {MAX_BYTES} bytes", source)],
                            source)
    try:
        return text.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = text.count(b"\n", 0, exc.start) + 1
        raise ScenarioError(
            [Problem("", line, f"not UTF-8 text (byte {exc.start})", source)], source
        ) from None


def _read(path: str | os.PathLike) -> str:
    src = str(path)
    try:
        raw = read_regular_file(path, MAX_BYTES)
    except FileError as exc:
        raise ScenarioError([Problem("", None, exc.reason, src)], src) from None
    return _decode(raw, src)


def load_scenario(path: str | os.PathLike) -> Scenario:
    """Read and validate a scenario file."""
    return _parse(_read(path), str(path))[0]


def to_world(scenario: Scenario, base_dir: str | os.PathLike | None = None) -> World:
    """Convert once to the frozen core World.

    ``base_dir`` resolves relative paths inside the scenario (ROS map, replay
    CSVs); default the current directory. Use :func:`load_world` for a file.
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    try:
        return convert(scenario, base)
    except ConversionError as exc:
        raise ScenarioError(_problems(exc.findings, None, "<scenario>"), "<scenario>") from None


def load_world(path: str | os.PathLike) -> World:
    """Load, validate and convert a scenario file (paths relative to the file)."""
    src = str(path)
    scenario, parsed = _parse(_read(path), src)
    try:
        return convert(scenario, Path(path).resolve().parent)
    except ConversionError as exc:
        raise ScenarioError(_problems(exc.findings, parsed, src), src) from None


def _plain(value: Any) -> Any:
    if isinstance(value, BaseModel):
        return _explicit(value)
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def _explicit(model: BaseModel) -> dict[str, Any]:
    """Fields that were given (in the file or by assignment) or differ from their default.

    Unlike ``exclude_unset`` this keeps an edit inside a section the file did not
    have (``s.mpc.v_max = 0.5`` on a file without ``mpc``).
    """
    out: dict[str, Any] = {}
    for name, field in type(model).model_fields.items():
        value = getattr(model, name)
        if name in model.model_fields_set or value != field.get_default(
                call_default_factory=True):
            out[name] = _plain(value)
    return out


def scenario_to_data(scenario: Scenario) -> dict[str, Any]:
    """Plain data (JSON types) of what the file holds: the fields given or changed.

    ``validate_data(scenario_to_data(s)) == s``; an editor edits this dict.
    """
    return _explicit(scenario)


def dump_scenario(scenario: Scenario, template: str | None = None) -> str:
    """Stable, readable YAML of a scenario: the fields given or changed, in model order.

    With ``template`` (the text the scenario was read from), that text's comments,
    key order and layout are kept and only what changed is rewritten
    (``roundtrip.dump_over``); if that text would not read back as ``scenario``, a
    fresh dump is returned instead.
    """
    data = _explicit(scenario)
    if template is not None:
        text = dump_over(data, template)
        if text is not None:
            try:
                if _parse(text, "<dump>")[0] == scenario:
                    return text
            except ScenarioError:
                pass
    return dump_yaml(data)


def save_scenario(scenario: Scenario, path: str | os.PathLike,
                  template: str | None = None) -> str:
    """Validate, then write atomically (temp file in the same directory, fsync, rename).

    ``template``: the text the scenario was read from, whose comments and layout
    are kept (see ``dump_scenario``). On any error nothing is written, an existing
    file is left byte-identical, no temporary file is left behind, and
    :class:`ScenarioError` names the path. Returns the text written.
    """
    src = str(path)
    text = dump_scenario(scenario, template)
    _parse(text, src)  # never write what we could not read back
    try:
        atomic_write(path, text)
    except FileError as exc:
        raise ScenarioError([Problem("", None, f"cannot save: {exc.reason}", src)],
                            src) from None
    return text


def scenario_json_schema() -> dict:
    """JSON Schema (draft 2020-12) of the scenario format, for editors."""
    schema = Scenario.model_json_schema(mode="validation")
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


__all__ = [
    "MAX_BYTES",
    "Problem",
    "Scenario",
    "ScenarioError",
    "dump_scenario",
    "load_scenario",
    "load_world",
    "parse_scenario",
    "pedestrian_data_dir",
    "save_scenario",
    "scenario_json_schema",
    "scenario_to_data",
    "to_world",
    "validate_data",
]
