"""The formulas of LIGGGHTS ``variable NAME equal FORMULA`` (and of ``$(...)``), evaluated.

The grammar and the precedence are those the LAMMPS/LIGGGHTS ``variable`` documentation gives:
numbers, ``PI``, the thermo keywords ``step``, ``dt``, ``time``, ``elapsed`` and those of the box
(``xlo`` ... ``zhi``, ``lx``, ``ly``, ``lz``, ``vol``, once the box is made), references
``v_name`` to other variables, the math functions ``sqrt exp ln log abs sin cos tan asin acos
atan atan2 ceil floor round``, and the operators, from the highest precedence down: unary
``-`` and ``!``; ``^``; ``* / %``; ``+ -``; ``< <= > >=``; ``== !=``; ``&&``; ``|| |^``.
Binary operators are evaluated left to right. A comparison or a logical operator gives 1.0 or
0.0. Anything else (per-atom values, ``c_`` and ``f_`` references, other functions) is refused
with a message naming it.
"""
from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping

from ..errors import ValidationError

__all__ = ["evaluate", "ExpressionError", "references"]


class ExpressionError(ValidationError):
    """A formula that cannot be evaluated (its text and the reason)."""


_TOKEN = re.compile(r"""\s*(?:
    (?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?) |
    (?P<name>[A-Za-z_][A-Za-z_0-9]*) |
    (?P<operator>\|\^|&&|\|\||<=|>=|==|!=|[-+*/%^()<>!,])
)""", re.VERBOSE)

FUNCTIONS: dict[str, Callable[..., float]] = {
    "sqrt": math.sqrt, "exp": math.exp, "ln": math.log, "log": math.log10, "abs": abs,
    "sin": math.sin, "cos": math.cos, "tan": math.tan, "asin": math.asin, "acos": math.acos,
    "atan": math.atan, "atan2": math.atan2, "ceil": math.ceil, "floor": math.floor,
    # (LAMMPS round(): to the nearest integer, halves away from zero)
    "round": lambda x: math.copysign(math.floor(abs(x) + 0.5), x),
}
THERMO_KEYWORDS = ("step", "dt", "time", "elapsed", "xlo", "xhi", "ylo", "yhi", "zlo", "zhi",
                   "lx", "ly", "lz", "vol")

# binary operators by precedence level (lowest first)
_LEVELS = (("||", "|^"), ("&&",), ("==", "!="), ("<", "<=", ">", ">="), ("+", "-"),
           ("*", "/", "%"), ("^",))


def _tokens(text: str) -> list[str]:
    tokens, position = [], 0
    text = text.rstrip()
    while position < len(text):
        match = _TOKEN.match(text, position)
        if match is None or match.end() == position:
            raise ExpressionError(f"formula {text!r}: cannot read {text[position:].strip()!r}")
        tokens.append(match.group(match.lastgroup))
        position = match.end()
    return tokens


def _apply(operator: str, left: float, right: float, text: str) -> float:
    if operator == "+":
        return left + right
    if operator == "-":
        return left - right
    if operator == "*":
        return left * right
    if operator == "/":
        if right == 0.0:
            raise ExpressionError(f"formula {text!r}: division by zero")
        return left / right
    if operator == "%":
        if right == 0.0:
            raise ExpressionError(f"formula {text!r}: modulo by zero")
        return math.fmod(left, right)
    if operator == "^":
        return left ** right
    comparisons = {"<": left < right, "<=": left <= right, ">": left > right,
                   ">=": left >= right, "==": left == right, "!=": left != right,
                   "&&": left != 0.0 and right != 0.0, "||": left != 0.0 or right != 0.0,
                   "|^": (left != 0.0) != (right != 0.0)}
    return 1.0 if comparisons[operator] else 0.0


class _Parser:
    def __init__(self, text: str, lookup: Callable[[str], float]):
        self.text = text
        self.tokens = _tokens(text)
        self.position = 0
        self.lookup = lookup

    def peek(self):
        return self.tokens[self.position] if self.position < len(self.tokens) else None

    def take(self, expected: str | None = None) -> str:
        token = self.peek()
        if token is None or (expected is not None and token != expected):
            want = f"{expected!r}" if expected else "a value"
            raise ExpressionError(f"formula {self.text!r}: expected {want}, found "
                                  f"{'the end' if token is None else repr(token)}")
        self.position += 1
        return token

    def parse(self) -> float:
        value = self.binary(0)
        if self.peek() is not None:
            raise ExpressionError(f"formula {self.text!r}: unexpected {self.peek()!r}")
        return value

    def binary(self, level: int) -> float:
        if level == len(_LEVELS):
            return self.unary()
        value = self.binary(level + 1)
        while self.peek() in _LEVELS[level]:
            operator = self.take()
            value = _apply(operator, value, self.binary(level + 1), self.text)
        return value

    def unary(self) -> float:
        if self.peek() == "-":
            self.take()
            return -self.unary()
        if self.peek() == "+":
            self.take()
            return self.unary()
        if self.peek() == "!":
            self.take()
            return 1.0 if self.unary() == 0.0 else 0.0
        return self.primary()

    def primary(self) -> float:
        token = self.take()
        if token == "(":
            value = self.binary(0)
            self.take(")")
            return value
        if token[0].isdigit() or token[0] == ".":
            return float(token)
        if token[0].isalpha() or token[0] == "_":
            if self.peek() == "(":
                return self.call(token)
            if token == "PI":
                return math.pi
            if token.startswith("v_") or token in THERMO_KEYWORDS:
                return self.lookup(token)
            raise ExpressionError(f"formula {self.text!r}: {token!r} is not a number, a "
                                  "variable v_name or one of the thermo keywords "
                                  f"{list(THERMO_KEYWORDS)} (fragdem convert evaluates no "
                                  "per-atom or compute values)")
        raise ExpressionError(f"formula {self.text!r}: unexpected {token!r}")

    def call(self, name: str) -> float:
        if name not in FUNCTIONS:
            raise ExpressionError(f"formula {self.text!r}: function {name}() is not one of "
                                  f"{sorted(FUNCTIONS)}")
        self.take("(")
        arguments = [self.binary(0)]
        while self.peek() == ",":
            self.take()
            arguments.append(self.binary(0))
        self.take(")")
        try:
            return float(FUNCTIONS[name](*arguments))
        except (TypeError, ValueError, OverflowError) as error:
            raise ExpressionError(f"formula {self.text!r}: {name}{tuple(arguments)}: "
                                  f"{error}") from None


def evaluate(text: str, lookup: Callable[[str], float] | Mapping[str, float]) -> float:
    """The value of a formula; ``lookup`` gives the value of ``v_name`` (called with the
    token, ``"v_name"``) and of the thermo keywords (``"step"``, ``"dt"``, ...)."""
    if isinstance(lookup, Mapping):
        values = lookup

        def lookup(name, values=values):
            if name not in values:
                raise ExpressionError(f"formula {text!r}: {name} is not defined")
            return values[name]
    return _Parser(text, lookup).parse()


def references(text: str) -> list[str]:
    """The ``v_name`` and thermo keyword tokens a formula uses (to say whether it depends on
    the time)."""
    try:
        return [token for token in _tokens(text)
                if token.startswith("v_") or token in THERMO_KEYWORDS]
    except ExpressionError:
        return []
