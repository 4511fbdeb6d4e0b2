"""Safe arithmetic expressions in one variable, for user-given parametric paths.

A config string such as ``"300*sin(t/200)"`` is parsed with :mod:`ast` and accepted only if
every node is a number, the variable ``t``, the constants ``pi``/``e``, one of + - * / ** %
(unary or binary) or a call of a whitelisted :mod:`math` function with the right number of
arguments. Nothing is ever passed to ``eval``: the checked tree is turned into a closure.
Any other construct is an :class:`ExpressionError` that names it and its column.
"""

from __future__ import annotations

import ast
import math
import operator
import warnings
from collections.abc import Callable

__all__ = ["ExpressionError", "compile_expression"]

MAX_LENGTH = 400
MAX_DEPTH = 40

_FUNCTIONS: dict[str, tuple[Callable[..., float], int]] = {
    "sin": (math.sin, 1),
    "cos": (math.cos, 1),
    "tan": (math.tan, 1),
    "asin": (math.asin, 1),
    "acos": (math.acos, 1),
    "atan": (math.atan, 1),
    "atan2": (math.atan2, 2),
    "sinh": (math.sinh, 1),
    "cosh": (math.cosh, 1),
    "tanh": (math.tanh, 1),
    "exp": (math.exp, 1),
    "log": (math.log, 1),
    "sqrt": (math.sqrt, 1),
    "abs": (abs, 1),
    "hypot": (math.hypot, 2),
    "min": (min, 2),
    "max": (max, 2),
}
_CONSTANTS = {"pi": math.pi, "e": math.e, "tau": math.tau}
_BINARY = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
    ast.Mod: operator.mod,
}
_UNARY: dict[type, Callable[[float], float]] = {ast.UAdd: operator.pos, ast.USub: operator.neg}


class ExpressionError(ValueError):
    """The expression is not in the accepted language; the message says where and why."""


def compile_expression(text: str, variable: str = "t") -> Callable[[float], float]:
    """Return f(t) for ``text``; raises ExpressionError for anything but plain arithmetic."""
    if not isinstance(text, str):
        raise ExpressionError(f"expression must be a string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SyntaxWarning)
            tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as err:
        raise ExpressionError(f"syntax error in {text!r} at column {err.offset}: {err.msg}") from None
    fn = _build(tree.body, variable, text, 0)

    def evaluate(t: float) -> float:
        try:
            value = fn(t)
        except (ArithmeticError, ValueError) as err:
            raise ExpressionError(f"{text!r} cannot be evaluated at {variable}={t:g}: {err}") from None
        if isinstance(value, complex) or not math.isfinite(value):
            raise ExpressionError(f"{text!r} is not a finite real number at {variable}={t:g}")
        return float(value)

    return evaluate


def _build(node: ast.AST, var: str, text: str, depth: int) -> Callable[[float], float]:
    where = f"column {getattr(node, 'col_offset', 0) + 1} of {text!r}"
    if depth > MAX_DEPTH:
        raise ExpressionError(f"expression nested deeper than {MAX_DEPTH} levels")
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, int | float):
            raise ExpressionError(f"only numbers are allowed as constants ({where})")
        value = float(node.value)
        return lambda t: value
    if isinstance(node, ast.Name):
        if node.id == var:
            return lambda t: t
        if node.id in _CONSTANTS:
            value = _CONSTANTS[node.id]
            return lambda t: value
        raise ExpressionError(f"unknown name {node.id!r} ({where}); use {var}, pi, e or tau")
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        op = _BINARY[type(node.op)]
        left = _build(node.left, var, text, depth + 1)
        right = _build(node.right, var, text, depth + 1)
        if isinstance(node.op, ast.Pow):

            def power(t: float) -> float:
                exponent = right(t)
                if abs(exponent) > 64:
                    raise ValueError("exponent larger than 64")
                return op(left(t), exponent)

            return power
        return lambda t: op(left(t), right(t))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        unary = _UNARY[type(node.op)]
        operand = _build(node.operand, var, text, depth + 1)
        return lambda t: unary(operand(t))
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCTIONS:
            name = node.func.id if isinstance(node.func, ast.Name) else ast.dump(node.func)
            raise ExpressionError(f"function {name!r} is not allowed ({where}); allowed: {', '.join(_FUNCTIONS)}")
        if node.keywords:
            raise ExpressionError(f"keyword arguments are not allowed ({where})")
        fn, arity = _FUNCTIONS[node.func.id]
        if len(node.args) != arity:
            raise ExpressionError(f"{node.func.id} takes {arity} argument(s), got {len(node.args)} ({where})")
        args = [_build(a, var, text, depth + 1) for a in node.args]
        if arity == 1:
            (a,) = args
            return lambda t: fn(a(t))
        a, b = args
        return lambda t: fn(a(t), b(t))
    raise ExpressionError(f"{type(node).__name__} is not allowed ({where})")
