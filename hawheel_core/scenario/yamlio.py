"""YAML with line marks: parse (safe, YAML 1.2 semantics) and a stable, readable dump.

Parsing runs ruamel.yaml.clib's C event parser under a small composer of our own
(iterative, so the depth and size caps act before any recursion), resolves and
constructs with ruamel.yaml's safe resolver and constructor, and keeps the node tree
so that a field path (a pydantic error location such as ``("pedestrians", 1,
"velocity")``) can be mapped back to its 1-based line. Dumping is ruamel.yaml's
pure-Python safe emitter.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import Any

from _ruamel_yaml import CParser  # ruamel.yaml.clib's libyaml parser (C)
from ruamel.yaml import YAML
from ruamel.yaml.composer import ComposerError
from ruamel.yaml.constructor import SafeConstructor
from ruamel.yaml.emitter import Emitter
from ruamel.yaml.error import MarkedYAMLError, YAMLError
from ruamel.yaml.events import (
    AliasEvent,
    MappingEndEvent,
    MappingStartEvent,
    ScalarEvent,
    SequenceEndEvent,
    SequenceStartEvent,
    StreamEndEvent,
)
from ruamel.yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from ruamel.yaml.representer import SafeRepresenter
from ruamel.yaml.resolver import Resolver, VersionedResolver
from ruamel.yaml.tag import Tag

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



#: One Tag object per tag: ruamel.yaml makes a new one per scalar and decodes its URI again
#: at each comparison.
_TAGS: dict[str, Tag] = {}


def _shared(tag: Tag) -> Tag:
    return _TAGS.setdefault(tag.suffix, tag) if tag.handle is None else tag


class _Resolver(Resolver):
    """ruamel.yaml's YAML 1.2 implicit tags (the parse side)."""

    processing_version = (1, 2)

    def resolve(self, kind: Any, value: Any, implicit: Any) -> Tag:
        return _shared(Resolver.resolve(self, kind, value, implicit))


class _DumpResolver(VersionedResolver):
    """The same tags on the dump side (ruamel's dumper builds its own resolver)."""

    processing_version = (1, 2)

    def resolve(self, kind: Any, value: Any, implicit: Any) -> Tag:
        return _shared(VersionedResolver.resolve(self, kind, value, implicit))


class _Constructor(SafeConstructor):
    """ruamel.yaml's safe constructor (``safe_load`` semantics). A key given twice keeps
    its last value; ``_find_duplicates`` reports it with its line."""

    def __init__(self) -> None:
        SafeConstructor.__init__(self, loader=self)
        self._resolver = _Resolver()

    def check_mapping_key(self, node: Any, key_node: Any, mapping: Any, key: Any,
                          value: Any) -> bool:
        return True


class _Frame:
    """An open collection while composing: its node and, in a mapping, the key read."""

    __slots__ = ("node", "key")

    def __init__(self, node: Node) -> None:
        self.node = node
        self.key: Node | None = None

    def add(self, child: Node) -> None:
        if isinstance(self.node, SequenceNode):
            self.node.value.append(child)
        elif self.key is None:
            self.key = child
        else:
            self.node.value.append((self.key, child))
            self.key = None


def _top_key(stack: list[_Frame], ev: Any) -> Loc:
    """The top-level key under which ``ev`` lies (``()`` when there is none)."""
    if not stack or not isinstance(stack[0].node, MappingNode):
        return ()
    key = stack[0].key
    if len(stack) == 1 and key is None:  # ev is a top-level key
        return (ev.value,) if isinstance(ev, ScalarEvent) else ()
    return (key.value,) if isinstance(key, ScalarNode) else ()


class _Composer:
    """The node tree of one document from the parser's events, built without recursion:
    nesting over MAX_DEPTH levels and more than MAX_FILE_NODES values are refused at the
    line where they start."""

    def __init__(self, parser: Any, resolver: _Resolver) -> None:
        self.parser = parser
        self.resolve = resolver.resolve
        self.anchors: dict[Any, Node] = {}

    def compose(self) -> Node | None:
        """The single document's root node (None for an empty stream)."""
        p = self.parser
        p.get_event()  # stream start
        if p.check_event(StreamEndEvent):
            return None
        p.get_event()  # document start
        root = self._document()
        p.get_event()  # document end
        if not p.check_event(StreamEndEvent):
            raise ComposerError("expected a single document in the stream", root.start_mark,
                                "but found another document", p.get_event().start_mark)
        return root

    def _document(self) -> Node:
        stack: list[_Frame] = []
        count = 0
        while True:
            ev = self.parser.get_event()
            kind = type(ev)
            if kind is SequenceEndEvent or kind is MappingEndEvent:
                node = stack.pop().node
                node.end_mark = ev.end_mark
            else:
                count += 1
                if count > MAX_FILE_NODES:
                    raise YamlSyntaxError(ev.start_mark.line + 1, f"more than {MAX_FILE_NODES} "
                                          "values in the file", _top_key(stack, ev))
                if kind is AliasEvent:
                    node = self._alias(ev)
                else:
                    if len(stack) >= MAX_DEPTH:
                        raise YamlSyntaxError(ev.start_mark.line + 1,
                                              f"nested more than {MAX_DEPTH} levels deep")
                    node = self._node(ev)
                    if kind is not ScalarEvent:
                        stack.append(_Frame(node))
                        continue
            if not stack:
                return node
            stack[-1].add(node)

    def _alias(self, ev: AliasEvent) -> Node:
        if ev.anchor not in self.anchors:
            raise ComposerError(None, None, f"found undefined alias {ev.anchor!r}",
                                ev.start_mark)
        return self.anchors[ev.anchor]

    def _node(self, ev: Any) -> Node:
        """A scalar, or a collection still to be filled, with its resolved tag."""
        kind = {ScalarEvent: ScalarNode, SequenceStartEvent: SequenceNode,
                MappingStartEvent: MappingNode}[type(ev)]
        anchor = ev.anchor
        if anchor is not None and anchor in self.anchors:
            raise ComposerError(f"found duplicate anchor {anchor!r}; first occurrence",
                                self.anchors[anchor].start_mark, "second occurrence",
                                ev.start_mark)
        tag = ev.ctag
        if tag is None or str(tag) == "!":
            tag = self.resolve(kind, ev.value if kind is ScalarNode else None, ev.implicit)
        if kind is ScalarNode:
            node: Node = ScalarNode(tag, ev.value, ev.start_mark, ev.end_mark, style=ev.style)
        else:
            node = kind(tag, [], ev.start_mark, None, flow_style=ev.flow_style)
        if anchor is not None:
            self.anchors[anchor] = node
        return node


def _flow_depth_check(text: str) -> None:
    """Refuse deep ``[`` / ``{`` nesting up front: libyaml's scanner is quadratic in it.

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


def _parse_yaml(text: str) -> Parsed:
    parser = None
    try:
        parser = CParser(text)  # the reader checks the characters here
        constructor = _Constructor()
        composer = _Composer(parser, constructor._resolver)
        root = composer.compose()
        dups: list[tuple[Loc, int]] = []
        if root is not None:
            if composer.anchors:  # without anchors no node is shared: the count is the size
                _check_size(root)
            _find_duplicates(root, (), dups, set())
        data = None if root is None else constructor.construct_document(root)
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = None if mark is None else mark.line + 1
        msg = ", ".join(s for s in (exc.context, exc.problem) if s) or str(exc)
        msg = f"YAML syntax error: {msg}"
        raise YamlSyntaxError(line, msg) from None
    except YAMLError as exc:  # ReaderError (binary garbage) and friends
        line = None
        if getattr(exc, "position", None) is not None:
            line = text.count("\n", 0, exc.position) + 1
        reason = getattr(exc, "reason", None) or str(exc).splitlines()[0]
        raise YamlSyntaxError(line, f"not readable YAML: {reason}") from None
    finally:
        if parser is not None:
            parser.dispose()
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


class _Emitter(Emitter):
    def increase_indent(self, flow: bool = False, sequence: bool | None = None,
                        indentless: bool = False) -> None:
        # Indent block sequences under their key (``- - [x, y]`` for lists of lists).
        super().increase_indent(flow, sequence, False)

    def analyze_scalar(self, scalar: str) -> Any:
        # libyaml (the parser) ends a plain scalar at '?' or ':' in flow context (YAML 1.1)
        analysis = super().analyze_scalar(scalar)
        if "?" in scalar or ":" in scalar:
            analysis.allow_flow_plain = False
        return analysis

    def choose_scalar_style(self) -> Any:
        # ruamel writes any requested ``|`` block; libyaml refuses some (a tab leading a
        # line): those go double-quoted, as the analysis says
        if self.analysis is None:
            self.analysis = self.analyze_scalar(self.event.value)
        block_ok = self.analysis.allow_block
        style = super().choose_scalar_style()
        if style in ("|", ">") and not block_ok:
            self.analysis.allow_block = False
            return '"'
        return style


class _Representer(SafeRepresenter):
    """The safe representer: flow lists and mappings where marked, ``|`` blocks for
    multi-line strings, shared Tag objects."""

    def represent_scalar(self, tag: Any, value: Any, style: Any = None,
                         anchor: Any = None) -> ScalarNode:
        if isinstance(tag, str):
            tag = _TAGS.get(tag) or _shared(Tag(suffix=tag))
        return super().represent_scalar(tag, value, style, anchor)

    def represent_str(self, data: str) -> ScalarNode:
        return self.represent_scalar("tag:yaml.org,2002:str", data,
                                     style="|" if "\n" in data else None)

    def represent_flow_list(self, data: _FlowList) -> SequenceNode:
        return self.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)

    def represent_flow_dict(self, data: _FlowDict) -> MappingNode:
        return self.represent_mapping("tag:yaml.org,2002:map", data, flow_style=True)


_Representer.add_representer(_FlowList, _Representer.represent_flow_list)
_Representer.add_representer(_FlowDict, _Representer.represent_flow_dict)
_Representer.add_representer(str, _Representer.represent_str)


def _dumper(flow: bool, width: int) -> YAML:
    """ruamel.yaml's pure-Python safe dumper: keys in the given order, 2-space indent."""
    y = YAML(typ="safe", pure=True)
    y.Representer = _Representer
    y.Resolver = _DumpResolver
    y.Emitter = _Emitter
    y.default_flow_style = flow
    y.allow_unicode = True
    y.width = width
    y.indent(mapping=2, sequence=2, offset=0)
    y.sort_base_mapping_type_on_output = False
    return y


def _dump(data: Any, flow: bool = False, width: int = 100) -> str:
    out = io.StringIO()
    _dumper(flow, width).dump(data, out)
    return out.getvalue()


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
        if flat and len(_dump(out, flow=True, width=10**6)) <= _FLOW_DICT_CHARS:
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
    return _dump(_flowify(data))
