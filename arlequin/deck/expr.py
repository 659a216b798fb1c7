"""Restricted arithmetic expressions for initial fields and load histories.

An expression such as ``"exp(-0.025*(x*1000 - 18)**2)"`` is parsed with :mod:`ast` and checked
node by node against a whitelist: numbers, ``+ - * / **``, unary ``-``/``+``, comparisons
(``< <= > >= == !=``, which give 1.0 or 0.0), the variables ``x y z t`` (SI: metres, seconds),
the constants ``pi e``, and calls to ``exp sin cos tan sqrt abs tanh log min max where`` with
positional arguments. Anything else (attribute access, indexing, strings, lambdas, other names or
functions, keyword arguments) raises :class:`ExpressionError` when the deck is read.

The checked tree is turned into nested numpy closures; no Python ``eval``/``exec`` is involved.
All arithmetic is float64 numpy arithmetic, so ``9**9**9`` gives ``inf`` instead of a huge integer.
"""

from __future__ import annotations

import ast
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import reduce
from types import MappingProxyType

import numpy as np

from arlequin.deck.errors import ExpressionError

__all__ = [
    "CONSTANTS",
    "FUNCTIONS",
    "VARIABLES",
    "Expression",
    "ExpressionError",
    "compile_expression",
]

#: Variables an expression may use (SI): position x, y, z (m) and time t (s).
VARIABLES = ("x", "y", "z", "t")
#: Named constants.
CONSTANTS = MappingProxyType({"pi": float(np.pi), "e": float(np.e)})


def _where(condition, a, b):
    return np.where(np.asarray(condition) != 0.0, a, b)


def _nary(ufunc):
    def apply(*args):
        return reduce(ufunc, args)

    return apply


#: name -> (implementation, minimum number of arguments, maximum number or None)
FUNCTIONS = MappingProxyType(
    {
        "exp": (np.exp, 1, 1),
        "sin": (np.sin, 1, 1),
        "cos": (np.cos, 1, 1),
        "tan": (np.tan, 1, 1),
        "sqrt": (np.sqrt, 1, 1),
        "abs": (np.abs, 1, 1),
        "tanh": (np.tanh, 1, 1),
        "log": (np.log, 1, 1),
        "min": (_nary(np.minimum), 2, None),
        "max": (_nary(np.maximum), 2, None),
        "where": (_where, 3, 3),
    }
)

_BINARY = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.true_divide,
    ast.Pow: np.power,
}
_COMPARE = {
    ast.Lt: np.less,
    ast.LtE: np.less_equal,
    ast.Gt: np.greater,
    ast.GtE: np.greater_equal,
    ast.Eq: np.equal,
    ast.NotEq: np.not_equal,
}
_REFUSED = {
    ast.Attribute: "attribute access",
    ast.Subscript: "indexing",
    ast.Lambda: "lambda",
    ast.List: "a list",
    ast.Tuple: "a tuple",
    ast.Dict: "a dict",
    ast.Set: "a set",
    ast.ListComp: "a comprehension",
    ast.SetComp: "a comprehension",
    ast.DictComp: "a comprehension",
    ast.GeneratorExp: "a comprehension",
    ast.BoolOp: "and/or (use where(...) and comparisons)",
    ast.IfExp: "if/else (use where(cond, a, b))",
    ast.NamedExpr: "assignment",
    ast.Starred: "star arguments",
    ast.JoinedStr: "a string",
    ast.Await: "await",
    ast.Yield: "yield",
}

_MAX_LENGTH = 2000
_MAX_DEPTH = 100


def _depth(tree: ast.AST) -> int:
    """Depth of the syntax tree (without recursion)."""
    deepest, todo = 0, [(tree, 1)]
    while todo:
        node, depth = todo.pop()
        deepest = max(deepest, depth)
        todo.extend((child, depth + 1) for child in ast.iter_child_nodes(node))
    return deepest

_Env = dict
_Node = Callable[[_Env], np.ndarray]


@dataclass(frozen=True)
class Expression:
    """A compiled, checked expression in ``x y z t``.

    Attributes
    ----------
    source : str
        The text as written in the deck.
    variables : frozenset of str
        The variables it uses (a subset of ``x y z t``).
    """

    source: str
    variables: frozenset[str]
    _fn: _Node = field(repr=False, compare=False)

    @property
    def is_constant(self) -> bool:
        """True when the expression uses none of ``x y z t``."""
        return not self.variables

    def evaluate(self, x, y, z, t) -> np.ndarray:
        """Value at points ``(x, y, z)`` (m) and time ``t`` (s), broadcast together.

        Returns a new float64 array of the broadcast shape of the four arguments, also for an
        expression that uses none of them.
        """
        env = {
            "x": np.asarray(x, dtype=np.float64),
            "y": np.asarray(y, dtype=np.float64),
            "z": np.asarray(z, dtype=np.float64),
            "t": np.asarray(t, dtype=np.float64),
        }
        shape = np.broadcast_shapes(*(a.shape for a in env.values()))
        result = self._fn(env)
        return np.array(
            np.broadcast_to(np.asarray(result, dtype=np.float64), shape), dtype=np.float64
        )

    def __reduce__(self):
        # Closures do not pickle; the source does (sweeps send decks to worker processes).
        return (compile_expression, (self.source,))


def _describe(node: ast.AST) -> str:
    for kind, text in _REFUSED.items():
        if isinstance(node, kind):
            return text
    return type(node).__name__


def _build(node: ast.AST, used: set[str]) -> _Node:
    if isinstance(node, ast.Constant):
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            kind = "a string" if isinstance(value, (str, bytes)) else f"the constant {value!r}"
            raise ExpressionError(f"{kind} is not allowed in an expression")
        try:
            constant = np.float64(value)
        except OverflowError:  # an integer literal beyond the float range
            raise ExpressionError("a number beyond the float range (1.8e308)") from None
        return lambda env: constant
    if isinstance(node, ast.Name):
        name = node.id
        if name in VARIABLES:
            used.add(name)
            return lambda env: env[name]
        if name in CONSTANTS:
            constant = np.float64(CONSTANTS[name])
            return lambda env: constant
        if name in FUNCTIONS:
            raise ExpressionError(f"function '{name}' must be called, e.g. {name}(x)")
        allowed = ", ".join((*VARIABLES, *CONSTANTS))
        raise ExpressionError(f"unknown name '{name}' (allowed: {allowed} and functions)")
    if isinstance(node, ast.BinOp):
        op = _BINARY.get(type(node.op))
        if op is None:
            raise ExpressionError(
                f"operator {type(node.op).__name__} is not allowed (use + - * / **)"
            )
        left, right = _build(node.left, used), _build(node.right, used)
        return lambda env: op(left(env), right(env))
    if isinstance(node, ast.UnaryOp):
        operand = _build(node.operand, used)
        if isinstance(node.op, ast.USub):
            return lambda env: np.negative(operand(env))
        if isinstance(node.op, ast.UAdd):
            return operand
        raise ExpressionError(f"operator {type(node.op).__name__} is not allowed (use unary -)")
    if isinstance(node, ast.Compare):
        ops = []
        for op_node in node.ops:
            op = _COMPARE.get(type(op_node))
            if op is None:
                raise ExpressionError(f"comparison {type(op_node).__name__} is not allowed")
            ops.append(op)
        terms = [_build(node.left, used)] + [_build(c, used) for c in node.comparators]

        def compare(env):
            values = [term(env) for term in terms]
            result = ops[0](values[0], values[1])
            for i in range(1, len(ops)):
                result = np.logical_and(result, ops[i](values[i], values[i + 1]))
            return np.asarray(result, dtype=np.float64)

        return compare
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name):
            raise ExpressionError(f"calling {_describe(node.func)} is not allowed")
        name = node.func.id
        if name not in FUNCTIONS:
            allowed = " ".join(FUNCTIONS)
            raise ExpressionError(f"unknown function '{name}' (allowed: {allowed})")
        if node.keywords:
            raise ExpressionError(f"keyword arguments are not allowed ({name})")
        fn, lo, hi = FUNCTIONS[name]
        n = len(node.args)
        if n < lo or (hi is not None and n > hi):
            count = str(lo) if hi == lo else f"at least {lo}"
            raise ExpressionError(f"{name} takes {count} argument(s), got {n}")
        args = [_build(a, used) for a in node.args]
        return lambda env: fn(*(a(env) for a in args))
    raise ExpressionError(f"{_describe(node)} is not allowed in an expression")


def compile_expression(text: str) -> Expression:
    """Parse and check ``text``; return an :class:`Expression`.

    Raises
    ------
    ExpressionError
        Syntax errors and every construct outside the whitelist (see the module docstring).
    """
    if not isinstance(text, str):
        raise ExpressionError(f"an expression must be a string, got {type(text).__name__}")
    source = text.strip()
    if not source:
        raise ExpressionError("empty expression")
    if len(source) > _MAX_LENGTH:
        raise ExpressionError(f"expression longer than {_MAX_LENGTH} characters")
    try:
        tree = ast.parse(source, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"invalid expression syntax ({exc.msg})") from None
    except (ValueError, RecursionError, MemoryError):
        raise ExpressionError("invalid expression (too deeply nested or not text)") from None
    if _depth(tree.body) > _MAX_DEPTH:
        # evaluated by nested closures, one Python frame per level: keep far from the limit
        raise ExpressionError(f"expression nested deeper than {_MAX_DEPTH} levels")
    used: set[str] = set()
    try:
        fn = _build(tree.body, used)
    except RecursionError:
        raise ExpressionError("expression too deeply nested") from None
    return Expression(source=source, variables=frozenset(used), _fn=fn)
