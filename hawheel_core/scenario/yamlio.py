"""YAML with line marks: parse (``safe_load`` semantics) and a stable, readable dump.

Parsing composes the node tree with ``SafeLoader`` and constructs the data from
it, keeping the tree so that a field path (a pydantic error location such as
``("pedestrians", 1, "velocity")``) can be mapped back to its 1-based line.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from yaml.resolver import Resolver

Loc = tuple[str | int, ...]


class YamlSyntaxError(Exception):
    """A YAML syntax error with its 1-based line (None when unknown)."""

    def __init__(self, line: int | None, message: str, loc: tuple = ()) -> None:
        super().__init__(message)
        self.line = line
        self.message = message
        self.loc = loc
        """Field path of the offending value, when known."""


@dataclass(frozen=True)
class Parsed:
    data: Any
    root: Node | None
    duplicates: tuple[tuple[Loc, int], ...]
    """Keys given twice in one mapping: (path of the repeated key, its line)."""


#: Deepest nesting of collections accepted (a scenario needs about 5).
MAX_DEPTH = 100
#: Most values (YAML nodes: numbers, strings, lists, mappings) in one file, counted while
#: composing so a huge file stops early (20,000 wall vertices need 60,000).
MAX_FILE_NODES = 75_000


class _DepthLimit:
    """Refuses absurd nesting while composing, before Python's recursion limit does."""

    _depth = 0
    _count = 0
    _path: list | None = None

    def compose_node(self, parent: Node | None, index: Any) -> Node:
        if self._path is None:
            self._path = []
        self._depth += 1
        self._count += 1
        if isinstance(index, ScalarNode):
            self._path.append(index.value)
        elif isinstance(index, int) and not isinstance(index, bool):
            self._path.append(index)
        else:
            self._path.append(None)  # a mapping key, or the root
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise YamlSyntaxError(mark.line + 1, f"nested more than {MAX_DEPTH} levels deep")
            if self._count > MAX_FILE_NODES:
                mark = self.peek_event().start_mark
                loc = tuple(p for p in self._path if p is not None)
                raise YamlSyntaxError(mark.line + 1, f"more than {MAX_FILE_NODES} values in the "
                                      "file", loc)
            return Composer.compose_node(self, parent, index)
        finally:
            self._depth -= 1
            self._path.pop()


class _PyLoader(_DepthLimit, yaml.SafeLoader):
    """Pure-Python SafeLoader with the depth limit (used when libyaml is missing)."""


try:
    from yaml._yaml import CParser

    class _CLoader(_DepthLimit, Composer, CParser, SafeConstructor, Resolver):
        """libyaml's scanner and parser (C, faster on big files) with PyYAML's own
        composer (so the depth limit applies: libyaml's composer recurses in C) and the
        safe constructor: ``safe_load`` semantics."""

        def __init__(self, stream: str) -> None:
            CParser.__init__(self, stream)
            Composer.__init__(self)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)

        # CParser defines these in C; take the Python composer's.
        get_single_node = Composer.get_single_node
        compose_document = Composer.compose_document
        compose_scalar_node = Composer.compose_scalar_node
        compose_sequence_node = Composer.compose_sequence_node
        compose_mapping_node = Composer.compose_mapping_node
        check_node = Composer.check_node
        get_node = Composer.get_node

    _Loader: type = _CLoader
except ImportError:  # pragma: no cover - pyyaml without libyaml
    CParser = None
    _Loader = _PyLoader


def _flow_depth_check(text: str) -> None:
    """Refuse deep ``[`` / ``{`` nesting up front: PyYAML's scanner is quadratic in it.

    Linear and approximate (quotes and comments are skipped, escapes are not parsed),
    which only matters for files with over MAX_DEPTH brackets open at once.
    """
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return
    depth, line, quote, comment = 0, 1, "", False
    prev = "\n"
    for ch in text:
        if ch == "\n":
            line += 1
            comment = False
        elif comment:
            pass
        elif quote:
            if ch == quote:
                quote = ""
        elif ch in "'\"" and prev in " \t\n[{,:-":
            quote = ch
        elif ch == "#" and prev in " \t\n":
            comment = True
        elif ch in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                raise YamlSyntaxError(line, f"nested more than {MAX_DEPTH} levels deep")
        elif ch in "]}":
            depth = max(depth - 1, 0)
        prev = ch


def parse_yaml(text: str) -> Parsed:
    """Parse one YAML document; raises YamlSyntaxError with the line."""
    _flow_depth_check(text)
    try:
        return _parse_yaml(text)
    except RecursionError:
        raise YamlSyntaxError(None, "nested too deeply") from None


def _count_nodes_first(text: str) -> None:
    """Refuse a file of more than MAX_FILE_NODES values before composing it.

    libyaml counts the parse events in C (cheap next to composing a node); only a file
    with more events than the cap is walked again event by event (stopping at the cap)
    to name the top-level key and the line where the cap is passed.
    """
    if CParser is None or len(text) < MAX_FILE_NODES:  # fewer characters than the cap
        return
    if CParser(text).raw_parse() <= MAX_FILE_NODES:
        return
    parser = CParser(text)
    count, depth, key, expect_key, top_is_map = 0, 0, None, False, False
    starts = (yaml.SequenceStartEvent, yaml.MappingStartEvent)
    while parser.check_event():
        ev = parser.get_event()
        if isinstance(ev, (yaml.ScalarEvent, yaml.AliasEvent, *starts)):
            count += 1
            if depth == 1 and top_is_map:
                if expect_key:
                    key = ev.value if isinstance(ev, yaml.ScalarEvent) else None
                expect_key = not expect_key
            if count > MAX_FILE_NODES:
                raise YamlSyntaxError(ev.start_mark.line + 1, f"more than {MAX_FILE_NODES} "
                                      "values in the file", () if key is None else (key,))
        if isinstance(ev, starts):
            depth += 1
            if depth == 1:
                top_is_map = expect_key = isinstance(ev, yaml.MappingStartEvent)
        elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            depth -= 1


def _parse_yaml(text: str) -> Parsed:
    loader = None
    try:
        _count_nodes_first(text)
        loader = _Loader(text)  # the reader checks the characters here
        root = loader.get_single_node()
        dups: list[tuple[Loc, int]] = []
        if root is not None:
            _check_size(root)
            _find_duplicates(root, (), dups, set())
        data = None if root is None else loader.construct_document(root)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = None if mark is None else mark.line + 1
        msg = ", ".join(s for s in (exc.context, exc.problem) if s) or str(exc)
        msg = f"YAML syntax error: {msg}"
        raise YamlSyntaxError(line, msg) from None
    except yaml.YAMLError as exc:  # ReaderError (binary garbage) and friends
        line = None
        if getattr(exc, "position", None) is not None:
            line = text.count("\n", 0, exc.position) + 1
        reason = getattr(exc, "reason", None) or str(exc).splitlines()[0]
        raise YamlSyntaxError(line, f"not readable YAML: {reason}") from None
    finally:
        if loader is not None:
            loader.dispose()
    return Parsed(data, root, tuple(dups))


#: Most nodes a document may hold once its aliases are expanded (a "billion laughs"
#: file is tiny on disk but would make validation iterate for ever).
MAX_NODES = 200_000


def _check_size(root: Node) -> None:
    sizes: dict[int, int] = {}
    active: set[int] = set()

    def size(node: Node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in active:
            raise YamlSyntaxError(node.start_mark.line + 1, "recursive alias (an anchor inside "
                                  "itself)")
        active.add(key)
        if isinstance(node, MappingNode):
            n = 1 + sum(size(k) + size(v) for k, v in node.value)
        elif isinstance(node, SequenceNode):
            n = 1 + sum(size(v) for v in node.value)
        else:
            n = 1
        active.discard(key)
        if n > MAX_NODES:
            raise YamlSyntaxError(node.start_mark.line + 1,
                                  f"more than {MAX_NODES} values once aliases are expanded")
        sizes[key] = n
        return n

    size(root)


def _key(node: Node) -> Any:
    return node.value if isinstance(node, ScalarNode) else None


_INT_TAG = "tag:yaml.org,2002:int"
#: Longest integer literal read (a 64-bit integer has 19 digits; a huge one would take
#: quadratic time to convert, and Python refuses over 4,300 digits).
MAX_INT_CHARS = 100


def _find_duplicates(node: Node, loc: Loc, out: list, seen: set[int]) -> None:
    if id(node) in seen:  # aliases may share nodes
        return
    seen.add(id(node))
    if isinstance(node, MappingNode):
        keys: set[Any] = set()
        for k, v in node.value:
            name = _key(k)
            if name is not None and name in keys:
                out.append((loc + (name,), k.start_mark.line + 1))
            keys.add(name)
            _find_duplicates(v, loc + (name,), out, seen)
    elif isinstance(node, SequenceNode):
        for i, item in enumerate(node.value):
            _find_duplicates(item, loc + (i,), out, seen)
    elif node.tag == _INT_TAG and len(node.value) > MAX_INT_CHARS:
        raise YamlSyntaxError(node.start_mark.line + 1, f"integer of {len(node.value)} "
                              f"characters; at most {MAX_INT_CHARS}", loc)


class LineIndex:
    """Field path -> 1-based line, for one parsed file: each mapping's keys are indexed
    once (on first use), so looking up k errors costs O(k depth), not O(k file size)."""

    def __init__(self, root: Node | None) -> None:
        self.root = root
        self._maps: dict[int, dict[str, tuple[Node, Node]]] = {}

    def _keys(self, node: MappingNode) -> dict[str, tuple[Node, Node]]:
        keys = self._maps.get(id(node))
        if keys is None:
            keys = {}
            for k, v in node.value:
                name = _key(k)
                if name is not None:
                    keys.setdefault(str(name), (k, v))
            self._maps[id(node)] = keys
        return keys

    def line(self, loc: Loc) -> int | None:
        """1-based line of the deepest node along ``loc`` (the parent when a key is missing)."""
        if self.root is None:
            return None
        node: Node = self.root
        line = node.start_mark.line + 1
        for part in loc:
            if isinstance(node, MappingNode):
                hit = self._keys(node).get(str(part))
                if hit is None:
                    return line
                node, line = hit[1], hit[0].start_mark.line + 1
            elif isinstance(node, SequenceNode) and isinstance(part, int):
                if not 0 <= part < len(node.value):
                    return line
                node = node.value[part]
                line = node.start_mark.line + 1
            else:
                return line
        return line


def line_of(root: Node | None, loc: Loc) -> int | None:
    """1-based line of the deepest node along ``loc`` (one look-up; see LineIndex)."""
    return LineIndex(root).line(loc)


# --- dumping ----------------------------------------------------------------------------------


class _FlowList(list):
    """A list dumped in flow style ([1, 2])."""


class _FlowDict(dict):
    """A small mapping dumped in flow style ({id: p1, position: [1, 2]})."""


class _Dumper(yaml.SafeDumper):
    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        # Indent block sequences under their key (the pyyaml default does not).
        super().increase_indent(flow, False)


def _repr_flow(dumper: yaml.SafeDumper, data: _FlowList) -> yaml.Node:
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)


def _repr_str(dumper: yaml.SafeDumper, data: str) -> yaml.Node:
    if "\n" in data:
        return dumper.represent_scalar("tag:yaml.org,2002:str", data, style="|")
    return dumper.represent_scalar("tag:yaml.org,2002:str", data)


def _repr_flow_dict(dumper: yaml.SafeDumper, data: _FlowDict) -> yaml.Node:
    return dumper.represent_mapping("tag:yaml.org,2002:map", data, flow_style=True)


_Dumper.add_representer(_FlowList, _repr_flow)
_Dumper.add_representer(_FlowDict, _repr_flow_dict)
_Dumper.add_representer(str, _repr_str)

#: Lists of points with at most this many vertices go on one line.
_FLOW_POINTS = 6


def _scalar(x: Any) -> bool:
    return x is None or isinstance(x, bool | int | float | str)


#: Items of a list that are small flat mappings go on one line up to this width.
_FLOW_DICT_CHARS = 90


def _flat(v: Any) -> bool:
    return _scalar(v) or (isinstance(v, list) and all(
        _scalar(e) or (isinstance(e, list) and all(_scalar(f) for f in e)) for e in v))


def _flowify(x: Any, in_list: bool = False) -> Any:
    """Short coordinate lists in flow style, everything else in block style.

    Integral floats are written as integers (``20`` for ``20.0``): the models read
    them back as the same float.
    """
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return int(x)
    if isinstance(x, dict):
        out = {k: _flowify(v) for k, v in x.items()}
        flat = in_list and all(_flat(v) for v in x.values()) and not any(
            isinstance(v, str) and "\n" in v for v in x.values())
        if flat and len(yaml.dump(out, Dumper=_Dumper, default_flow_style=True, width=10**6,
                                  sort_keys=False)) <= _FLOW_DICT_CHARS:
            return _FlowDict(out)
        return out
    if isinstance(x, list):
        if all(_scalar(v) and not isinstance(v, str) for v in x):
            return _FlowList(_flowify(v) for v in x)
        if all(isinstance(v, list) and all(_scalar(e) for e in v) for v in x):
            inner = [_FlowList(_flowify(e) for e in v) for v in x]
            return _FlowList(inner) if len(x) <= _FLOW_POINTS else inner
        return [_flowify(v, in_list=True) for v in x]
    return x


def dump_yaml(data: Any) -> str:
    """Stable YAML: keys in the given order, short coordinate lists in flow style."""
    text = yaml.dump(
        _flowify(data), Dumper=_Dumper, sort_keys=False, default_flow_style=False,
        allow_unicode=True, width=100, indent=2,
    )
    return text
