"""Reading a YAML mapping key by key, with errors that name the file, the key path and the value.

The checks are explicit functions rather than a schema library: the messages are the product
(``robots/crosshead.yaml: legs[2].l1: must be > 0 m, got -0.1``). Beside each check stands the
JSON Schema of what it accepts (:func:`number_schema` for :meth:`Node.number`, ...), from which
:mod:`rpmap.robot.json_schema` and :mod:`rpmap.forces.cycle_schema` assemble the files' schemas.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Set
from pathlib import Path
from typing import Any

import numpy as np

from rpmap.errors import RobotFileError
from rpmap.inputfile import (
    EXPONENT_FLOAT_PATTERN,
    MAX_YAML_BYTES,
    describe_value,
    exponent_number,
    parse_yaml_text,
    read_yaml_file,
)

#: Largest magnitude :meth:`Node.number` accepts (infinity aside): beyond it lies a unit error.
MAX_MAGNITUDE = 1e12


def read_yaml(path: str | Path, text: str | None = None) -> tuple[Any, str]:
    """Parse a robot file, or robot ``text`` stored elsewhere, with the bounded safe loader.

    Returns (data, text). Tags that would construct Python objects, duplicate keys, alias bombs,
    deep nesting, special files and non-UTF-8 bytes are one-line errors
    (:mod:`rpmap.inputfile`).
    """
    if text is None:
        return read_yaml_file(path)
    if len(text) > MAX_YAML_BYTES:
        raise RobotFileError(str(path), "", f"too large: more than {MAX_YAML_BYTES} characters")
    return parse_yaml_text(text, str(path)), text


class Node:
    """A value in a YAML document together with where it came from."""

    def __init__(self, value: Any, path: str, key_path: str = "") -> None:
        self.value = value
        self.path = path
        self.key_path = key_path

    def error(self, message: str) -> RobotFileError:
        return RobotFileError(self.path, self.key_path or "(top level)", message)

    def child_path(self, key: str | int) -> str:
        if isinstance(key, int):
            return f"{self.key_path}[{key}]"
        return f"{self.key_path}.{key}" if self.key_path else key

    # -- containers -------------------------------------------------------------------------
    def mapping(
        self, allowed: Set[str], required: Set[str] = frozenset()
    ) -> dict[str, Node]:
        """The node as a mapping; unknown keys and missing required keys are errors."""
        if not isinstance(self.value, Mapping):
            raise self.error(f"must be a mapping, got {describe_value(self.value)}")
        for key in self.value:
            if not isinstance(key, str):
                raise self.error(f"keys must be strings, got {describe_value(key)}")
            if key not in allowed:
                raise RobotFileError(
                    self.path,
                    self.child_path(key),
                    f"unknown key (allowed here: {', '.join(sorted(allowed))})",
                )
        for key in sorted(required):
            if key not in self.value:
                raise RobotFileError(self.path, self.child_path(key), "missing required key")
        return {k: Node(v, self.path, self.child_path(k)) for k, v in self.value.items()}

    def items(self, maximum: int | None = None) -> list[Node]:
        if not isinstance(self.value, list) or not self.value:
            raise self.error(f"must be a non-empty list, got {describe_value(self.value)}")
        if maximum is not None and len(self.value) > maximum:
            raise self.error(f"at most {maximum} entries, got {len(self.value)}")
        return [Node(v, self.path, self.child_path(i)) for i, v in enumerate(self.value)]

    # -- scalars ----------------------------------------------------------------------------
    def string(self, choices: tuple[str, ...] | None = None) -> str:
        if not isinstance(self.value, str):
            raise self.error(f"must be a string, got {describe_value(self.value)}")
        if choices is not None and self.value not in choices:
            raise self.error(
                f"must be one of {', '.join(choices)}, got {describe_value(self.value)}"
            )
        return self.value

    def number(
        self,
        unit: str = "",
        *,
        positive: bool = False,
        nonnegative: bool = False,
        allow_inf: bool = False,
    ) -> float:
        value = exponent_number(self.value)  # 1e6: a string to YAML 1.1, a number to users
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(f"must be a number{_unit(unit)}, got {describe_value(value)}")
        value = float(value)
        if math.isnan(value) or (math.isinf(value) and not allow_inf):
            raise self.error(f"must be a finite number{_unit(unit)}, got {value}")
        if abs(value) > MAX_MAGNITUDE and not math.isinf(value):
            raise self.error(f"is implausibly large{_unit(unit)}: {value:g}")
        if positive and not value > 0:
            raise self.error(f"must be > 0{_unit(unit)}, got {value:g}")
        if nonnegative and not value >= 0:
            raise self.error(f"must be >= 0{_unit(unit)}, got {value:g}")
        return value

    def integer(self, *, minimum: int | None = None, maximum: int | None = None) -> int:
        value = self.value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(f"must be an integer, got {describe_value(value)}")
        if minimum is not None and value < minimum:
            raise self.error(f"must be >= {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise self.error(f"must be <= {maximum}, got {value}")
        return value

    def vector(self, length: int, unit: str = "") -> np.ndarray:
        if not isinstance(self.value, list) or len(self.value) != length:
            raise self.error(
                f"must be a list of {length} numbers{_unit(unit)}, got {describe_value(self.value)}"
            )
        return np.array(
            [Node(v, self.path, self.child_path(i)).number(unit) for i, v in enumerate(self.value)]
        )


def _unit(unit: str) -> str:
    return f" (in {unit})" if unit else ""


# -- the JSON Schema of each check ----------------------------------------------------------------
# A schema a check accepts: every value the check accepts is valid (an editor never flags a good
# file); values the check refuses for reasons JSON Schema cannot state (NaN, infinity, an integer
# written 1.0) may be valid. The schemas are draft 2020-12 written with the keywords draft 7 reads
# alike, for the editors' YAML language server implements draft 7: no ``unevaluated*``, and
# ``prefixItems`` (which draft 7 ignores) only beside ``minItems``/``maxItems``.

#: The schema of the strings ``1e-2`` that YAML 1.1 reads as text and
#: :func:`rpmap.inputfile.exponent_number` as numbers.
NUMBER_STRING = {
    "type": "string",
    "pattern": rf"^\s*{EXPONENT_FLOAT_PATTERN}\s*$",
    "description": "a number in exponent notation without a dot (YAML 1.1 reads it as text)",
}


def describe_key(unit: str = "", bound: str = "", note: str = "") -> str:
    """A key's description from its unit, bound and note (each may be empty): ``"m, > 0: crank"``,
    ``"m, base frame: the drive's base point"``."""
    head = ", ".join(part for part in (unit, bound) if part)
    if not (head and note):
        return head or note
    return f"{head}: {note}" if bound else f"{head}, {note}"


def _number_name(positive: bool, nonnegative: bool, allow_inf: bool) -> str:
    sign = "positive_" if positive else "nonnegative_" if nonnegative else ""
    return f"{sign}number{'_or_inf' if allow_inf else ''}"


def number_definitions() -> dict[str, dict[str, Any]]:
    """The ``$defs`` :func:`number_schema` refers to, for a check bounding magnitudes by
    :data:`MAX_MAGNITUDE` (infinity aside): every combination of its bounds, and
    ``exponent_number``."""
    maximum = MAX_MAGNITUDE
    defs: dict[str, dict[str, Any]] = {"exponent_number": NUMBER_STRING}
    for allow_inf in (False, True):
        for positive, nonnegative in ((False, False), (True, False), (False, True)):
            number: dict[str, Any] = {"type": "number"}
            if positive:
                number["exclusiveMinimum"] = 0
            elif nonnegative:
                number["minimum"] = 0
            elif not allow_inf:
                number["minimum"] = -maximum
            if not allow_inf:
                number["maximum"] = maximum
            defs[_number_name(positive, nonnegative, allow_inf)] = {
                "anyOf": [number, {"$ref": "#/$defs/exponent_number"}]
            }
    return defs


def number_schema(
    unit: str = "",
    note: str = "",
    *,
    positive: bool = False,
    nonnegative: bool = False,
    allow_inf: bool = False,
) -> dict[str, Any]:
    """What :meth:`Node.number` with these arguments accepts, described by ``unit`` and ``note``
    (a reference into :func:`number_definitions`)."""
    ref = {"$ref": f"#/$defs/{_number_name(positive, nonnegative, allow_inf)}"}
    description = describe_key(unit, "> 0" if positive else "≥ 0" if nonnegative else "", note)
    return {**ref, "description": description} if description else ref


def integer_schema(
    note: str = "", *, minimum: int | None = None, maximum: int | None = None
) -> dict[str, Any]:
    """What :meth:`Node.integer` accepts (JSON Schema also takes 1.0 for an integer)."""
    schema: dict[str, Any] = {"type": "integer"}
    if minimum is not None:
        schema["minimum"] = minimum
    if maximum is not None:
        schema["maximum"] = maximum
    if note:
        schema["description"] = note
    return schema


def vector_schema(length: int | None, unit: str = "", note: str = "") -> dict[str, Any]:
    """What :meth:`Node.vector` accepts: ``length`` numbers (None: any length, for a schema that
    states it where the platform is known)."""
    schema: dict[str, Any] = {"type": "array", "items": number_schema()}
    if length is not None:
        schema["minItems"] = schema["maxItems"] = length
    description = describe_key(unit, "", note)
    if description:
        schema["description"] = description
    return schema


def string_schema(note: str = "", choices: tuple[str, ...] | None = None) -> dict[str, Any]:
    """What :meth:`Node.string` accepts."""
    schema: dict[str, Any] = {"type": "string"}
    if choices is not None:
        schema["enum"] = list(choices)
    if note:
        schema["description"] = note
    return schema


def mapping_schema(
    properties: Mapping[str, dict[str, Any]],
    required: Set[str] = frozenset(),
    note: str = "",
) -> dict[str, Any]:
    """What :meth:`Node.mapping` accepts: the keys of ``properties``, those of ``required`` given."""
    schema: dict[str, Any] = {"type": "object", "properties": dict(properties)}
    if required:
        schema["required"] = sorted(required)
    schema["additionalProperties"] = False
    if note:
        schema["description"] = note
    return schema
