"""Design variables in robot files: ``${EXPR}`` strings evaluated safely.

An expression is Python-like arithmetic over the design's variables: numbers, ``+ - * / **``,
unary ``+ -``, parentheses, the constant ``pi`` and the functions ``sin cos tan sqrt abs``
(angles in rad). It is parsed with :mod:`ast` and evaluated by a walker over that whitelist
(never ``eval``): anything else — attribute access, subscripts, other names or calls, keywords —
is refused when the design file is read.
"""

from __future__ import annotations

import ast
import math
import operator
import re
from collections.abc import Callable, Mapping
from typing import Any

#: A whole YAML string ``${EXPR}`` is an expression.
EXPRESSION = re.compile(r"^\s*\$\{(.*)\}\s*$", re.DOTALL)

FUNCTIONS: dict[str, Callable[[float], float]] = {
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "sqrt": math.sqrt,
    "abs": abs,
}
CONSTANTS = {"pi": math.pi}
_BINARY: dict[type[ast.operator], Callable[[float, float], float]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
}
_UNARY: dict[type[ast.unaryop], Callable[[float], float]] = {
    ast.UAdd: operator.pos,
    ast.USub: operator.neg,
}
#: Longest expression, characters (a design file is written by hand).
MAX_EXPRESSION_CHARS = 500


class ExpressionError(ValueError):
    """An expression that is not allowed or cannot be evaluated (the message says why)."""


def parse_expression(text: str, names: set[str]) -> ast.Expression:
    """Parse ``text`` and check it uses only the whitelist and the variables ``names``."""
    if len(text) > MAX_EXPRESSION_CHARS:
        raise ExpressionError(f"longer than {MAX_EXPRESSION_CHARS} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise ExpressionError(f"not an expression ({e.msg})") from None
    for node in ast.walk(tree):
        if isinstance(node, ast.Expression | ast.Load | ast.operator | ast.unaryop):
            if isinstance(node, ast.operator) and type(node) not in _BINARY:
                raise ExpressionError(f"operator {type(node).__name__} is not allowed")
            continue
        if isinstance(node, ast.BinOp | ast.UnaryOp):
            continue
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, int | float):
                raise ExpressionError(f"only numbers are allowed, got {node.value!r}")
            continue
        if isinstance(node, ast.Name):
            if node.id not in names and node.id not in CONSTANTS and node.id not in FUNCTIONS:
                raise ExpressionError(f"unknown name {node.id!r} (variables: {_listed(names)})")
            continue
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
                raise ExpressionError(f"only the functions {', '.join(FUNCTIONS)} may be called")
            if len(node.args) != 1 or node.keywords:
                raise ExpressionError(f"{node.func.id}() takes one argument")
            continue
        raise ExpressionError(f"{type(node).__name__} is not allowed")
    return tree


def evaluate_expression(tree: ast.Expression, values: Mapping[str, float]) -> float:
    """The value of a parsed expression with the variables ``values``."""

    def walk(node: ast.AST) -> float:
        if isinstance(node, ast.Expression):
            return walk(node.body)
        if isinstance(node, ast.Constant):
            if not isinstance(node.value, int | float) or isinstance(node.value, bool):
                raise ExpressionError(f"{node.value!r} is not a number")
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id in values:
                return float(values[node.id])
            if node.id in CONSTANTS:
                return CONSTANTS[node.id]
            raise ExpressionError(f"{node.id!r} is a function, not a value")
        if isinstance(node, ast.BinOp):
            return _BINARY[type(node.op)](walk(node.left), walk(node.right))
        if isinstance(node, ast.UnaryOp):
            return _UNARY[type(node.op)](walk(node.operand))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            function: Callable[[float], float] = FUNCTIONS[node.func.id]
            return function(walk(node.args[0]))
        raise ExpressionError(f"{type(node).__name__} is not allowed")

    try:
        value = walk(tree)
    except (ArithmeticError, ValueError) as e:
        raise ExpressionError(f"cannot be evaluated: {e}") from None
    if isinstance(value, complex) or not math.isfinite(value):
        raise ExpressionError(f"evaluates to {value}")
    return float(value)


def compile_template(data: Any, names: set[str], on_error: Callable[[str, str], Exception]):
    """Check every ``${EXPR}`` string of a YAML tree; returns (template, used variable names).

    The template is the tree with each expression string replaced by its parsed
    :class:`ast.Expression`; ``on_error(key_path, message)`` builds the exception to raise.
    """
    used: set[str] = set()

    def visit(value: Any, key_path: str) -> Any:
        if isinstance(value, dict):
            return {k: visit(v, f"{key_path}.{k}" if key_path else str(k)) for k, v in value.items()}
        if isinstance(value, list):
            return [visit(v, f"{key_path}[{i}]") for i, v in enumerate(value)]
        if isinstance(value, str) and "${" in value:
            match = EXPRESSION.match(value)
            if match is None:
                raise on_error(key_path, f"an expression must be the whole value '${{...}}', got {value!r}")
            try:
                tree = parse_expression(match.group(1), names)
            except ExpressionError as e:
                raise on_error(key_path, f"{e}, got {value!r}") from None
            used.update(n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and n.id in names)
            return tree
        return value

    return visit(data, ""), used


def substitute(template: Any, values: Mapping[str, float]) -> Any:
    """The YAML tree of a template with every expression replaced by its value (float)."""
    if isinstance(template, dict):
        return {k: substitute(v, values) for k, v in template.items()}
    if isinstance(template, list):
        return [substitute(v, values) for v in template]
    if isinstance(template, ast.Expression):
        return evaluate_expression(template, values)
    return template


def _listed(names: set[str]) -> str:
    return ", ".join(sorted(names)) or "none"
