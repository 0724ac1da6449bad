"""Reading the user's input files without hanging, exhausting memory or silently misreading them.

One reader for every text input (robot, cycle and stiffness-config YAML; poses, cycle and
measurement CSV), :func:`read_text_file`, and one YAML loader on top of it, :func:`read_yaml_file`
/ :func:`parse_yaml_text`:

- only regular files are opened (a FIFO, ``/dev/zero`` or a directory is refused from its
  ``stat``, and the file is opened non-blocking), and no more than a stated number of bytes is read;
- the text must be UTF-8; the error names the byte offset and line of the first bad byte;
- YAML is read by a subclass of the safe loader (nothing is constructed but plain data) after a
  pass over its events that refuses, before any object is built: nesting deeper than
  :data:`MAX_YAML_DEPTH`, aliases expanding to more than :data:`MAX_ALIAS_NODES` nodes (an
  825-byte "billion laughs" document) and recursive aliases;
- a key given twice in one mapping is refused (YAML would keep the last one silently).

Every refusal is an :class:`rpmap.errors.RpmapError` of one line naming the file.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from rpmap.errors import InputFileError, RobotFileError

#: Largest YAML input (robot, cycle, config file, robot text stored in a result file), bytes.
MAX_YAML_BYTES = 1 << 20
#: Largest CSV input (poses, sampled cycle, measurements), bytes.
MAX_CSV_BYTES = 256 << 20
#: Deepest nesting of YAML collections (the shipped files nest 4 deep).
MAX_YAML_DEPTH = 64
#: Most nodes that aliases may add to a YAML document when expanded.
MAX_ALIAS_NODES = 100_000
#: Longest description of a value in an error message, characters.
MAX_DESCRIBED_CHARS = 60

#: YAML 1.1 (PyYAML) reads 1e6 and 1.0e-2 as strings (its floats need a dot); every user means a
#: number. Robot and cycle files accept them through :func:`exponent_number` (surrounding
#: whitespace stripped), and their JSON Schemas through this pattern.
EXPONENT_FLOAT_PATTERN = r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+"
_YAML11_EXPONENT_FLOAT = re.compile(EXPONENT_FLOAT_PATTERN)

_BOM = "\ufeff"


def read_text_file(path: str | Path, max_bytes: int) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes`` bytes (a leading BOM dropped).

    Raises
    ------
    InputFileError
        For a missing or unreadable file, anything but a regular file (FIFO, device, directory),
        a file larger than ``max_bytes``, or bytes that are not UTF-8 (naming the byte offset).
    """
    name = str(path)
    try:
        info = os.stat(name)
    except FileNotFoundError:
        raise InputFileError(name, "no such file") from None
    except OSError as e:
        raise InputFileError(name, f"cannot be read: {e.strerror}") from None
    if not stat.S_ISREG(info.st_mode):
        raise InputFileError(name, f"cannot be read: not a regular file ({_file_kind(info)})")
    if info.st_size > max_bytes:
        raise InputFileError(name, f"too large: {info.st_size} bytes (at most {max_bytes})")
    try:
        # non-blocking: a FIFO swapped in after the stat must not hang the open
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as e:
        raise InputFileError(name, f"cannot be read: {e.strerror}") from None
    with os.fdopen(fd, "rb") as f:
        try:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise InputFileError(name, "cannot be read: not a regular file")
            raw = f.read(max_bytes + 1)
        except OSError as e:
            raise InputFileError(name, f"cannot be read: {e.strerror}") from None
    if len(raw) > max_bytes:
        raise InputFileError(name, f"too large: more than {max_bytes} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw.count(b"\n", 0, e.start) + 1
        raise InputFileError(
            name,
            f"not UTF-8 text: byte 0x{raw[e.start]:02x} at byte offset {e.start} (line {line})",
        ) from None
    return text[1:] if text.startswith(_BOM) else text


def _file_kind(info: os.stat_result) -> str:
    mode = info.st_mode
    for test, kind in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return kind
    return "a special file"


def read_yaml_file(path: str | Path) -> tuple[Any, str]:
    """Read and parse a YAML input file; returns (data, text).

    Raises
    ------
    RobotFileError
        ``PATH: what`` for every problem of :func:`read_text_file` and :func:`parse_yaml_text`.
    """
    try:
        text = read_text_file(path, MAX_YAML_BYTES)
    except InputFileError as e:
        raise RobotFileError(e.path, "", e.message) from None
    return parse_yaml_text(text, str(path)), text


if TYPE_CHECKING:
    from yaml import SafeLoader as _SafeBase
else:  # libyaml's loader when PyYAML was built with it
    _SafeBase = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class BoundedSafeLoader(_SafeBase):
    """The safe loader (libyaml's when available) refusing duplicate keys in any mapping.

    Depth and alias expansion are bounded before composing, by :func:`parse_yaml_text`.
    """

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        if isinstance(node, yaml.MappingNode):
            first_line: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # "<<: *defaults": explicit keys override merged ones, by design
                key = self.construct_object(key_node, deep=True)
                try:
                    seen = first_line.get(key)
                except TypeError:
                    continue  # unhashable: the base constructor says so
                line = key_node.start_mark.line + 1
                if seen is not None:
                    raise _DuplicateKey(line, seen, key)
                first_line[key] = line
        return super().construct_mapping(node, deep=deep)


class _DuplicateKey(Exception):
    def __init__(self, line: int, first_line: int, key: Any) -> None:
        self.line, self.first_line, self.key = line, first_line, key


class _Refused(Exception):
    def __init__(self, line: int, message: str) -> None:
        self.line, self.message = line, message


def parse_yaml_text(text: str, path: str = "<yaml>") -> Any:
    """Parse YAML text with :class:`BoundedSafeLoader`, after bounding depth and aliases.

    Raises
    ------
    RobotFileError
        ``PATH: invalid YAML: line L, column C: problem`` for syntax errors and tags that would
        construct objects; ``PATH: line L: ...`` for nesting deeper than :data:`MAX_YAML_DEPTH`,
        aliases beyond :data:`MAX_ALIAS_NODES`, a recursive alias or a duplicate key.
    """
    try:
        _check_events(text)
        loader = BoundedSafeLoader(text)
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()
    except _Refused as e:
        raise RobotFileError(path, "", f"line {e.line}: {e.message}") from None
    except _DuplicateKey as e:
        raise RobotFileError(
            path,
            "",
            f"line {e.line}: duplicate key {describe_value(e.key)} (first given on line "
            f"{e.first_line})",
        ) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise RobotFileError(path, "", f"invalid YAML: {where}{problem}") from None
    except (ValueError, OverflowError) as e:
        # e.g. an integer of more than 4 300 digits (Python's int/str conversion limit)
        raise RobotFileError(path, "", f"invalid YAML: {str(e).split(';')[0]}") from None


def _check_events(text: str) -> None:
    """One pass over the YAML events: refuse deep nesting and alias bombs before composing.

    Keeps, per open collection, the number of nodes it holds with aliases expanded, and per
    anchor the size of its node; an alias adds that size. Nothing is built.
    """
    parser = _SafeBase(text)
    open_nodes: list[list[Any]] = []  # [anchor, expanded node count] per open collection
    open_anchors: set[str] = set()
    anchored_size: dict[str, int] = {}
    alias_nodes = 0
    try:
        while (event := parser.get_event()) is not None:
            if isinstance(event, yaml.CollectionStartEvent):
                if len(open_nodes) >= MAX_YAML_DEPTH:
                    raise _Refused(
                        event.start_mark.line + 1,
                        f"nested more than {MAX_YAML_DEPTH} levels deep",
                    )
                open_nodes.append([event.anchor, 1])
                if event.anchor is not None:
                    open_anchors.add(event.anchor)
                continue
            if isinstance(event, yaml.CollectionEndEvent):
                anchor, size = open_nodes.pop()
                if anchor is not None:
                    anchored_size[anchor] = size
                    open_anchors.discard(anchor)
            elif isinstance(event, yaml.ScalarEvent):
                size = 1
                if event.anchor is not None:
                    anchored_size[event.anchor] = 1
            elif isinstance(event, yaml.AliasEvent):
                if event.anchor in open_anchors:
                    raise _Refused(
                        event.start_mark.line + 1,
                        f"alias *{event.anchor} refers to a node that contains it",
                    )
                size = anchored_size.get(event.anchor, 1)  # undefined: the composer says so
                alias_nodes += size
                if alias_nodes > MAX_ALIAS_NODES:
                    raise _Refused(
                        event.start_mark.line + 1,
                        f"aliases expand to more than {MAX_ALIAS_NODES} nodes",
                    )
            else:
                continue
            if open_nodes:
                open_nodes[-1][1] += size
    except yaml.YAMLError as e:
        # PyYAML >= 6.0.5's C scanner has its own nesting limit and reaches it while reading ahead
        if "maximum nesting depth" not in str(e):
            raise
        mark = getattr(e, "problem_mark", None)
        line = mark.line + 1 if mark is not None else 1
        raise _Refused(line, f"nested more than {MAX_YAML_DEPTH} levels deep") from None
    finally:
        parser.dispose()


def exponent_number(value: Any) -> Any:
    """``1e-2`` read by YAML 1.1 as the string ``"1e-2"`` → the float it means; else unchanged."""
    if isinstance(value, str) and _YAML11_EXPONENT_FLOAT.fullmatch(value.strip()):
        return float(value)
    return value


def describe_value(value: Any) -> str:
    """``repr(value)`` for error messages, cut to at most :data:`MAX_DESCRIBED_CHARS` characters.

    Lists, tuples and mappings are written item by item and only as far as the limit, so the cost
    is bounded too: an aliased value of 10⁹ nodes costs as much as a short one.
    """
    limit = MAX_DESCRIBED_CHARS
    text = _repr_prefix(value, limit + 1)
    return text if len(text) <= limit else text[: limit - 3] + "..."


_BRACKETS: dict[type, tuple[str, str]] = {list: ("[", "]"), tuple: ("(", ")"), dict: ("{", "}")}


def _repr_prefix(value: Any, limit: int) -> str:
    """``repr(value)`` if shorter than ``limit`` characters, else a prefix of it of ≥ ``limit``."""
    if type(value) in (list, tuple, dict):
        is_dict = type(value) is dict
        opening, closing = _BRACKETS[type(value)]
        parts = [opening]
        length = 1
        for i, item in enumerate(value.items() if is_dict else value):
            if length >= limit:
                return "".join(parts)
            if i:
                parts.append(", ")
                length += 2
            pieces = (item[0], item[1]) if is_dict else (item,)
            for j, piece in enumerate(pieces):
                if j:
                    parts.append(": ")
                    length += 2
                text = _repr_prefix(piece, limit - length)
                parts.append(text)
                length += len(text)
        if type(value) is tuple and len(value) == 1:
            parts.append(",")
        parts.append(closing)
        return "".join(parts)
    if isinstance(value, str) and len(value) > limit:
        return repr(value[:limit])
    if isinstance(value, int) and value.bit_length() > 256:
        return f"<an integer of about {int(value.bit_length() * 0.30103)} digits>"
    return repr(value)
