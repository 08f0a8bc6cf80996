"""Writing a scenario over the text a person wrote: keep comments, key order and layout.

``dump_yaml`` writes a clean file from data alone; ``dump_over(data, template)``
instead loads the template with ruamel.yaml's round-trip loader and changes that
document in place until it equals ``data``: deleted keys removed, changed values merged
recursively, new keys inserted after their predecessor in model order; sequences merged
by position; a scalar equal to the old one keeps its node (``1`` stays ``1``, quoting
as written); new values in ``dump_yaml``'s style. Unchanged parts come out
byte-identical, so a git diff of a save shows only the edit. The caller re-parses the
result and falls back to ``dump_yaml`` when it does not validate to the same scenario.

Details: ``docs/internals.md`` (Round-trip saving).
"""

from __future__ import annotations

import difflib
import io
import json
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq
from ruamel.yaml.error import YAMLError
from ruamel.yaml.util import load_yaml_guess_indent

from hawheel_core.scenario.yamlio import dump_yaml


def _yaml(template: str) -> YAML:
    y = YAML(typ="rt")
    y.preserve_quotes = True
    y.width = 4096  # never re-wrap lines the author wrote
    _, seq_indent, offset = load_yaml_guess_indent(template)
    y.indent(mapping=2, sequence=seq_indent or 2, offset=offset or 0)
    return y


def _new(value: Any) -> Any:
    """``value`` as round-trip nodes in ``dump_yaml``'s style."""
    if not isinstance(value, dict | list):
        return value
    return YAML(typ="rt").load(dump_yaml({"v": value}))["v"]


def _new_item(value: Any) -> Any:
    """``value`` as a round-trip sequence item in ``dump_yaml``'s style."""
    if not isinstance(value, dict | list):
        return value
    return YAML(typ="rt").load(dump_yaml({"v": [value]}))["v"][0]


def _same_scalar(old: Any, new: Any) -> bool:
    if isinstance(old, dict | list) or isinstance(new, dict | list):
        return False
    if isinstance(old, bool) != isinstance(new, bool):
        return False
    if isinstance(old, str) != isinstance(new, str):
        return False
    try:
        return bool(old == new)
    except Exception:  # pragma: no cover - exotic scalar types
        return False


def _merge(old: Any, new: Any) -> Any:
    """``new`` expressed by reusing ``old``'s nodes where they agree."""
    if isinstance(old, CommentedMap) and isinstance(new, dict):
        _merge_map(old, new)
        return old
    if isinstance(old, CommentedSeq) and isinstance(new, list):
        _merge_seq(old, new)
        return old
    if _same_scalar(old, new):
        return old
    return _new(new)


def _merge_map(dst: CommentedMap, src: dict) -> None:
    for key in [k for k in dst if k not in src]:
        del dst[key]
    prev: Any = None
    for key, value in src.items():
        if key in dst:
            merged = _merge(dst[key], value)
            if merged is not dst[key]:
                dst[key] = merged
        else:
            pos = 0 if prev is None else list(dst).index(prev) + 1
            dst.insert(pos, key, _new(value))
        prev = key


def _key(value: Any) -> str:
    """A hashable image of plain or round-trip data; numbers equal as floats (1 == 1.0)."""
    def plain(v: Any) -> Any:
        if isinstance(v, dict):
            return {str(k): plain(x) for k, x in v.items()}
        if isinstance(v, list):
            return [plain(x) for x in v]
        if isinstance(v, bool) or not isinstance(v, int | float):
            return v if isinstance(v, bool | str) or v is None else str(v)
        return float(v)
    return json.dumps(plain(value), sort_keys=True)


def _merge_seq(dst: CommentedSeq, src: list) -> None:
    """Items equal to an old item keep their node (and its comment); edited runs of
    items are merged position by position; deletions and insertions shift the rest."""
    ops = difflib.SequenceMatcher(None, [_key(v) for v in dst], [_key(v) for v in src],
                                  autojunk=False).get_opcodes()
    shift = 0  # items inserted minus deleted so far (dst indices move by it)
    for tag, i0, i1, j0, j1 in ops:
        if tag == "equal":
            continue
        a, n_old, n_new = i0 + shift, i1 - i0, j1 - j0
        for k in range(min(n_old, n_new)):
            merged = _merge(dst[a + k], src[j0 + k])
            if merged is not dst[a + k]:
                dst[a + k] = merged
        for _ in range(n_old - n_new):
            del dst[a + n_new]
        for k in range(n_old, n_new):
            dst.insert(a + k, _new_item(src[j0 + k]))
        shift += n_new - n_old


def dump_over(data: dict, template: str) -> str | None:
    """YAML text of ``data`` reusing ``template``'s comments and layout.

    None when the template is not a YAML mapping (the caller then dumps afresh).
    """
    try:
        y = _yaml(template)
        doc = y.load(template)
    except (YAMLError, ValueError, TypeError):
        return None
    if not isinstance(doc, CommentedMap):
        return None
    _merge_map(doc, data)
    out = io.StringIO()
    y.dump(doc, out)
    return out.getvalue()


__all__ = ["dump_over"]
