"""Reading YAML and JSON files that may be hostile: capped, linear-time, and with one reading only.

Rules (each broken rule is a :class:`FileFormatError`, an :class:`~planner.errors.InputError`, with the
file and line):

- the path must be a regular file (not a folder, FIFO, socket or device such as ``/dev/zero``) of at
  most :data:`MAX_FILE_BYTES` bytes; both are checked on the open file before anything is read, and a
  FIFO is opened without blocking;
- the bytes must be UTF-8 (a leading byte-order mark is allowed) without control characters other than
  tab, line feed and carriage return (NUL included);
- nesting deeper than :data:`MAX_DEPTH` collections is refused (YAML and JSON);
- YAML: the tree as expanded through anchors and aliases may hold at most :data:`MAX_NODES` nodes and
  :data:`MAX_DEPTH` levels, measured while composing (each anchored node's size is counted once and
  reused at each alias, so the check is linear in the file's size, "billion laughs" included); an alias
  inside its own anchor (a cycle) is refused;
- YAML scalars are read by one rule, YAML 1.2's core schema, and a plain scalar that YAML 1.1 would read
  otherwise is refused as ambiguous: ``010`` (octal 8 in 1.1), ``1:30`` (sexagesimal 90), ``0x1f``,
  ``0b11``, ``0o7``, ``1_000``, ``yes``/``no``/``on``/``off``/``y``/``n``. Write ``10``, ``"1:30"``,
  ``true``. Plain ``1e-3`` is a number (as in 1.2). Dates are text;
- explicit YAML tags (``!!float abc``, ``!!binary``, ``!!python/...``) are refused: write plain values;
- integers may have at most :data:`MAX_INT_DIGITS` digits (longer ones cost quadratic time to convert
  and overflow a float anyway); write a float such as ``1e30``;
- JSON: ``NaN``/``Infinity`` are refused (not JSON), duplicate keys are refused.
"""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import yaml

from planner.errors import InputError

__all__ = [
    "MAX_DEPTH",
    "MAX_FILE_BYTES",
    "MAX_INT_DIGITS",
    "MAX_NODES",
    "FileFormatError",
    "load_json",
    "load_yaml",
    "read_document",
    "read_text_file",
]

MAX_FILE_BYTES = 1024 * 1024
"""Largest accepted file [bytes] (1 MiB: some 20 000 waypoints)."""

MAX_NODES = 200_000
"""Largest accepted number of YAML nodes (scalars and collections), counted after alias expansion."""

MAX_DEPTH = 32
"""Deepest accepted nesting of collections (the format needs 4: file, waypoints, waypoint, matrix row)."""

MAX_INT_DIGITS = 18
"""Longest accepted integer literal [digits]."""


class FileFormatError(InputError):
    """A file that cannot be read as plain data, or whose content does not validate (the waypoint and
    obstacle files' errors derive from it).

    Attributes:
        item: what is wrong (``"waypoint 3"``, ``"obstacle 'table'"``, a key), else the file name.
        index: the entry's index (from 0), or None.
        line: the 1-based line, or None.
        source: the file name or ``"<string>"``.
    """

    _ITEM_IS_SOURCE = True  # with no item given, the file itself is the item

    def __init__(self, message: str, *, item: str | None = None, index: int | None = None,
                 line: int | None = None, source: str | None = None) -> None:  # fmt: skip
        super().__init__(message, item=source if item is None and self._ITEM_IS_SOURCE else item)
        self.index = index
        self.line = line
        self.source = source


def _fail(source: str, line: int | None, message: str) -> FileFormatError:
    where = source if line is None else f"{source}, line {line}"
    return FileFormatError(f"{where}: {message}", line=line, source=source)


def _long_int(digits: int) -> str:
    return f"integer of {digits} digits, more than the {MAX_INT_DIGITS} allowed (write a float, e.g. 1e30)"


# ------------------------------------------------------------------------------------------- bytes


def read_text_file(
    path: str | os.PathLike[str], *, max_bytes: int = MAX_FILE_BYTES, what: str = "file"
) -> str:
    """The text of a regular UTF-8 file of at most ``max_bytes`` bytes, checked as the module says.

    Raises:
        InputError: a missing or unreadable path; FileFormatError: not a regular file, too large, not
            UTF-8, or a control character (with its line).
    """
    source = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise InputError(f"cannot read {what} {source!r}: {exc.strerror}", item=source) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = "a folder" if stat.S_ISDIR(info.st_mode) else "a device, FIFO or socket"
            raise _fail(source, None, f"is {kind}; expected a regular file")
        if info.st_size > max_bytes:
            raise _fail(source, None, f"is {info.st_size} bytes, more than the {max_bytes} allowed")
        chunks = []
        size = 0
        while True:  # read at most max_bytes + 1: a file growing while read is caught too
            chunk = os.read(fd, max_bytes + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > max_bytes:
                raise _fail(source, None, f"is more than the {max_bytes} bytes allowed")
    except OSError as exc:
        raise InputError(f"cannot read {what} {source!r}: {exc.strerror}", item=source) from None
    finally:
        os.close(fd)
    return decode_text(b"".join(chunks), source)


def decode_text(data: bytes, source: str) -> str:
    """UTF-8 text of ``data`` (a leading BOM dropped), checked for control characters."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        byte = data[exc.start]
        raise _fail(source, line, f"not UTF-8 text (byte 0x{byte:02x} at offset {exc.start})") from None
    return check_text(text.removeprefix("\ufeff"), source)


_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f\x80-\x9f\u2028\u2029\ud800-\udfff\ufeff\ufffe\uffff]")


def check_text(text: str, source: str) -> str:
    """Refuse control characters (NUL included) other than tab, LF and CR; return ``text``."""
    m = _CONTROL.search(text)
    if m is not None:
        line = text.count("\n", 0, m.start()) + 1
        code = ord(m.group())
        raise _fail(source, line, f"control character U+{code:04X} (only tab and newlines are allowed)")
    return text


# -------------------------------------------------------------------------------------------- JSON

_JSON_STRING = re.compile(r'"(?:[^"\\\n]|\\.)*"')


def _json_depth_check(text: str, source: str, max_depth: int) -> None:
    """Refuse nesting deeper than ``max_depth`` in linear time (strings blanked out first)."""
    blank = _JSON_STRING.sub(lambda m: "x" * len(m.group()), text)
    codes = np.frombuffer(blank.encode("utf-32-le"), dtype=np.uint32)
    step = np.zeros(codes.shape, dtype=np.int64)
    step[(codes == ord("[")) | (codes == ord("{"))] = 1
    step[(codes == ord("]")) | (codes == ord("}"))] = -1
    depth = np.cumsum(step)
    if depth.size and depth.max() > max_depth:
        at = int(np.argmax(depth > max_depth))
        line = text.count("\n", 0, at) + 1
        raise _fail(source, line, f"nesting deeper than {max_depth} levels")


def _line_of(text: str, literal: str) -> int | None:
    at = text.find(literal)
    return None if at < 0 else text.count("\n", 0, at) + 1


class _DuplicateKey(Exception):
    pass


def load_json(
    text: str, source: str = "<string>", *, max_depth: int = MAX_DEPTH, allow_nan: bool = False
) -> Any:
    """Parse JSON text under the module's rules (no duplicate keys, no NaN/Infinity unless ``allow_nan``
    (as Python's json writes them), capped depth and integer length)."""
    check_text(text, source)
    _json_depth_check(text, source, max_depth)

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in items:
            if key in out:
                raise _DuplicateKey(key)
            out[key] = value
        return out

    def parse_int(s: str) -> int:
        digits = len(s.lstrip("-"))
        if digits > MAX_INT_DIGITS:
            raise _fail(source, _line_of(text, s), _long_int(digits))
        return int(s)

    def parse_constant(s: str) -> float:
        if allow_nan:
            return float(s)
        raise _fail(source, _line_of(text, s), f"{s} is not a JSON number (and not finite)")

    try:
        return json.loads(text, object_pairs_hook=pairs, parse_int=parse_int, parse_constant=parse_constant)
    except json.JSONDecodeError as exc:
        raise _fail(source, exc.lineno, f"invalid JSON: {exc.msg}") from None
    except _DuplicateKey as exc:
        key = exc.args[0]
        message = f"duplicate key {key!r} in a JSON object (JSON would keep the last one)"
        raise _fail(source, _line_of(text, json.dumps(key)), message) from None
    except RecursionError:  # unreachable after the depth check; kept so no raw error can escape
        raise _fail(source, None, f"nesting deeper than {max_depth} levels") from None


# -------------------------------------------------------------------------------------------- YAML

_AMBIGUOUS = "tag:orientation-planner,2026:ambiguous"
_LONG_INT = "tag:orientation-planner,2026:long-int"
_FLOAT = r"[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
_RESOLVERS: list[tuple[str, str, Any]] = [
    # YAML 1.1 readings that YAML 1.2 does not share: refused (first, so they win)
    (_AMBIGUOUS, r"^(?:y|Y|yes|Yes|YES|n|N|no|No|NO|on|On|ON|off|Off|OFF)$", "yYnNoO"),
    (_AMBIGUOUS, r"^[-+]?0[0-9_]+(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)?$", "-+0"),
    (_AMBIGUOUS, r"^[-+]?0[xXbBoO][0-9a-fA-F_]*$", "-+0"),
    (_AMBIGUOUS, r"^[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?$", "-+0123456789"),
    (_AMBIGUOUS, r"^[-+]?[0-9_.]*_[0-9_.]*(?:[eE][-+]?[0-9]+)?$", "-+0123456789._"),
    (_AMBIGUOUS, r"^=$", "="),
    # YAML 1.2 core schema
    ("tag:yaml.org,2002:null", r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""]),
    ("tag:yaml.org,2002:bool", r"^(?:true|True|TRUE|false|False|FALSE)$", "tTfF"),
    (_LONG_INT, rf"^[-+]?[1-9][0-9]{{{MAX_INT_DIGITS},}}$", "-+123456789"),
    ("tag:yaml.org,2002:int", r"^[-+]?(?:0|[1-9][0-9]*)$", "-+0123456789"),
    ("tag:yaml.org,2002:float", rf"^{_FLOAT}$", "-+0123456789."),
    ("tag:yaml.org,2002:float", r"^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$", "-+."),
]


class _Resolver(yaml.resolver.BaseResolver):
    yaml_implicit_resolvers: ClassVar[dict] = {}


for _tag, _regexp, _first in _RESOLVERS:
    _Resolver.add_implicit_resolver(_tag, re.compile(_regexp), list(_first))


class _PyEvents(yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser):
    """The pure-Python event source, where PyYAML was built without libyaml."""

    def __init__(self, stream: str) -> None:
        yaml.reader.Reader.__init__(self, stream)
        yaml.scanner.Scanner.__init__(self)
        yaml.parser.Parser.__init__(self)


try:  # libyaml's parser, some 20x faster than the pure-Python one
    from yaml.cyaml import CParser as _CParser
except ImportError:  # PyYAML built without libyaml
    _CParser = None
_Events: Any = _CParser or _PyEvents


class _Loader(yaml.composer.Composer, yaml.constructor.SafeConstructor, _Resolver, _Events):
    """A safe loader that composes under caps (see the module docstring) and resolves by YAML 1.2.

    The events come from libyaml where PyYAML was built with it (else from the pure-Python parser); the
    composition, with its counting, and the construction are PyYAML's Python classes.
    """

    def __init__(self, stream: str, source: str, max_nodes: int, max_depth: int) -> None:
        _Events.__init__(self, stream)
        yaml.composer.Composer.__init__(self)
        yaml.constructor.SafeConstructor.__init__(self)
        _Resolver.__init__(self)
        self.source = source
        self.max_nodes = max_nodes
        self.max_depth = max_depth
        self.level = 0
        self.measure: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded nodes, expanded depth)

    def fail(self, mark: Any, message: str) -> FileFormatError:
        return _fail(self.source, None if mark is None else mark.line + 1, message)

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            node = self.anchors.get(event.anchor)
            if node is not None and id(node) not in self.measure:
                raise self.fail(event.start_mark, f"alias *{event.anchor} inside its own anchor (a cycle)")
        elif getattr(event, "tag", None) not in (None, "!"):
            raise self.fail(event.start_mark, f"explicit tag {event.tag} is not allowed: write plain values")
        self.level += 1
        opens = isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent))
        if opens and self.level > self.max_depth:
            raise self.fail(event.start_mark, f"nesting deeper than {self.max_depth} levels")
        try:
            node = super().compose_node(parent, index)
        finally:
            self.level -= 1
        if id(node) not in self.measure:
            self.measure[id(node)] = self._measure(node)
        size, depth = self.measure[id(node)]
        if self.level + depth > self.max_depth:
            message = f"nesting deeper than {self.max_depth} levels (through aliases)"
            raise self.fail(event.start_mark, message)
        if size > self.max_nodes:
            raise self.fail(event.start_mark, f"more than {self.max_nodes} nodes (counted through aliases)")
        return node

    def _measure(self, node: Any) -> tuple[int, int]:
        if isinstance(node, yaml.ScalarNode):
            if node.tag == _AMBIGUOUS:
                message = (
                    f"ambiguous plain value {node.value!r}: YAML 1.1 and 1.2 read it differently; "
                    "quote it for text or write a plain decimal number"
                )
                raise self.fail(node.start_mark, message)
            if node.tag == _LONG_INT:
                raise self.fail(node.start_mark, _long_int(len(node.value.lstrip("+-"))))
            return 1, 0
        children = (
            [n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode) else node.value
        )
        size, depth = 1, 0
        for child in children:
            s, d = self.measure[id(child)]
            size += s
            depth = max(depth, d)
            if size > self.max_nodes:  # stop adding: the caller reports the excess
                break
        return size, depth + 1


def load_yaml(
    text: str, source: str = "<string>", *, max_nodes: int = MAX_NODES, max_depth: int = MAX_DEPTH
) -> tuple[Any, yaml.Node]:
    """Parse one YAML document under the module's rules; returns the data and its root node (whose
    marks give the lines). An empty document raises."""
    check_text(text, source)
    loader = _Loader(text, source, max_nodes, max_depth)
    try:
        node = loader.get_single_node()
        if node is None:
            raise _fail(source, None, "empty file")
        data = loader.construct_document(node)
    except FileFormatError:
        raise
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = None if mark is None else mark.line + 1
        raise _fail(source, line, f"invalid YAML: {exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:  # ReaderError and the like: no marks
        raise _fail(source, None, f"invalid YAML: {exc}") from None
    except (ValueError, TypeError, OverflowError) as exc:  # a constructor refusing a resolved scalar
        raise _fail(source, None, f"invalid YAML value: {exc}") from None
    except RecursionError:  # unreachable under the depth cap; kept so no raw error escapes
        raise _fail(source, None, f"nesting deeper than {max_depth} levels") from None
    finally:
        loader.dispose()
    return data, node


def is_json_path(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is read as JSON (a ``.json`` suffix) rather than YAML."""
    return Path(path).suffix.lower() == ".json"


def read_document(
    path: str | os.PathLike[str], *, what: str, error: Any = None
) -> tuple[str, str]:
    """The text of a file read by :func:`read_text_file` and its format (``"json"`` for a ``.json``
    suffix, else ``"yaml"``); a refusal is re-raised as ``error(message, line=..., source=...)`` (a
    :class:`FileFormatError` subclass of the caller's, e.g. ``WaypointFileError``)."""
    try:
        text = read_text_file(path, what=what)
    except FileFormatError as exc:
        if error is None or isinstance(exc, error):
            raise
        raise error(str(exc), line=exc.line, source=str(path)) from None
    return text, "json" if is_json_path(path) else "yaml"
