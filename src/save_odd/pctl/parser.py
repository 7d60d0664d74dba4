"""A hand-written tokenizer and recursive-descent parser for PRISM/Storm PCTL properties."""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import cast

from save_odd.errors import PropertyParseError
from save_odd.pctl.ast import (
    And,
    BoolConst,
    BoundOp,
    Eventually,
    Globally,
    Label,
    Next,
    Not,
    Or,
    PathFormula,
    Property,
    StateFormula,
    Until,
)

__all__ = [
    "MAX_NESTING",
    "MAX_STEP_BOUND",
    "apply_bounds",
    "parse_bound",
    "parse_bounds",
    "parse_properties",
    "parse_property",
    "parse_state_formula",
]

_TOKEN = re.compile(
    r"""
    (?P<ws>\s+)
  | (?P<string>"[^"\n]*")
  | (?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
  | (?P<ident>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op><=|>=|=\?|!=|[<>=!&|\[\]():])
    """,
    re.VERBOSE,
)
MAX_NESTING = 100
"""The deepest nesting of parentheses and ``!`` a formula may have (beyond it: an error).

Chains of ``&`` and ``|`` are read in a loop and may be as long as wanted; nesting is read
recursively and kept well inside Python's recursion limit.
"""
MAX_STEP_BOUND = 10**18
"""The largest step bound ``k`` a property may give (``F<=10**12`` is fine: see the engine)."""
_SHOWN = 120
"""Characters of an input quoted in an error message (longer inputs are cut)."""
_KEYWORDS = frozenset({"true", "false", "U", "P"})
_STATE_VARIABLE = "s"
"""``s=NAME`` in the authors' properties (``P=?[F<50 s=f1]``) means the label NAME."""


def _shown(text: str) -> str:
    """The input as an error message quotes it: stripped, cut after :data:`_SHOWN` characters."""
    text = text.strip()
    if len(text) <= _SHOWN:
        return repr(text)
    return f"{text[:_SHOWN]!r}... ({len(text)} characters)"


@dataclass(frozen=True, slots=True)
class _Token:
    kind: str
    text: str
    pos: int


def _tokenize(text: str) -> list[_Token]:
    tokens: list[_Token] = []
    pos = 0
    while pos < len(text):
        match = _TOKEN.match(text, pos)
        if match is None:
            raise PropertyParseError(
                f"cannot parse {_shown(text)}: unexpected character {text[pos]!r} "
                f"at column {pos + 1}"
            )
        kind = cast(str, match.lastgroup)
        if kind != "ws":
            tokens.append(_Token(kind, match.group(), pos))
        pos = match.end()
    tokens.append(_Token("end", "", len(text)))
    return tokens


class _Parser:
    """Recursive descent over the token list; one instance per input string."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = _tokenize(text)
        self.index = 0
        self.depth = 0

    # -- helpers -------------------------------------------------------------------------
    def peek(self, offset: int = 0) -> _Token:
        return self.tokens[min(self.index + offset, len(self.tokens) - 1)]

    def advance(self) -> _Token:
        token = self.tokens[self.index]
        self.index = min(self.index + 1, len(self.tokens) - 1)
        return token

    def error(self, expected: str) -> PropertyParseError:
        token = self.peek()
        found = "end of input" if token.kind == "end" else repr(token.text)
        return PropertyParseError(
            f"cannot parse {_shown(self.text)}: expected {expected} at column "
            f"{token.pos + 1}, found {found}"
        )

    def accept(self, text: str) -> bool:
        token = self.peek()
        if token.kind in ("op", "ident") and token.text == text:
            self.advance()
            return True
        return False

    def expect(self, text: str) -> None:
        if not self.accept(text):
            raise self.error(repr(text))

    def finish(self) -> None:
        if self.peek().kind != "end":
            raise self.error("end of input")

    # -- grammar -------------------------------------------------------------------------
    def property(self) -> Property:
        if self.peek().kind == "string" and self.peek(1).text == ":":
            self.index += 2  # a property name, as in '"p1": P<0.99 [ ... ]'
        token = self.peek()
        if not (token.kind == "ident" and token.text == "P"):
            raise self.error("'P'")
        self.advance()
        op: BoundOp | None = None
        bound: float | None = None
        if not self.accept("=?"):
            op_token = self.peek()
            if op_token.kind != "op" or op_token.text not in ("<", "<=", ">", ">="):
                raise self.error("'=?' or a bound such as '<0.99'")
            self.advance()
            op = cast(BoundOp, op_token.text)
            bound = self.probability()
        self.expect("[")
        path = self.path()
        self.expect("]")
        return Property(path=path, op=op, bound=bound, text=self.text.strip())

    def probability(self) -> float:
        token = self.peek()
        if token.kind != "number":
            raise self.error("a probability")
        value = float(token.text)
        if not 0.0 <= value <= 1.0:
            raise self.error("a probability in [0, 1]")
        self.advance()
        return value

    def step_bound(self) -> int | None:
        token = self.peek()
        if token.kind != "op" or token.text not in ("<", "<="):
            return None
        self.advance()
        number = self.peek()
        if number.kind != "number" or not number.text.isdigit():
            raise self.error("a whole number of steps")
        if len(number.text.lstrip("0")) > len(str(MAX_STEP_BOUND)) or (
            int(number.text) > MAX_STEP_BOUND
        ):
            raise PropertyParseError(
                f"cannot parse {_shown(self.text)}: step bound at column {number.pos + 1} is "
                f"above the limit of {MAX_STEP_BOUND} (MAX_STEP_BOUND)"
            )
        self.advance()
        steps = int(number.text)
        if token.text == "<":
            if steps == 0:
                raise PropertyParseError(
                    f"cannot parse {_shown(self.text)}: '<0' at column {token.pos + 1} "
                    "leaves no step (use '<1' or '<=0')"
                )
            steps -= 1
        return steps

    def path(self) -> PathFormula:
        token = self.peek()
        if token.kind == "ident" and token.text in ("X", "F", "G"):
            follower = self.peek(1)
            if not (follower.kind == "op" and follower.text in ("=", "!=")):
                self.advance()
                if token.text == "X":
                    return Next(self.state())
                bound = self.step_bound()
                arg = self.state()
                return Eventually(arg, bound) if token.text == "F" else Globally(arg, bound)
        left = self.state()
        if not self.accept("U"):
            raise self.error("'U' (or a path formula starting with X, F or G)")
        bound = self.step_bound()
        return Until(left, self.state(), bound)

    def state(self) -> StateFormula:
        formula = self.conjunction()
        while self.accept("|"):
            formula = Or(formula, self.conjunction())
        return formula

    def conjunction(self) -> StateFormula:
        formula = self.unary()
        while self.accept("&"):
            formula = And(formula, self.unary())
        return formula

    def nest(self, levels: int, token: _Token) -> None:
        """Enter ``levels`` more levels of nesting (``(`` or ``!``), refusing past the limit."""
        self.depth += levels
        if self.depth > MAX_NESTING:
            raise PropertyParseError(
                f"cannot parse {_shown(self.text)}: nesting deeper than {MAX_NESTING} levels "
                f"of parentheses and '!' at column {token.pos + 1} (the limit is MAX_NESTING)"
            )

    def unary(self) -> StateFormula:
        token = self.peek()
        negations = 0
        while self.accept("!"):  # a loop, not recursion: '!!!...' costs no stack
            negations += 1
        self.nest(negations, token)
        formula = self.atom()
        self.depth -= negations
        for _ in range(negations):
            formula = Not(formula)
        return formula

    def atom(self) -> StateFormula:
        token = self.peek()
        if self.accept("("):
            self.nest(1, token)
            formula = self.state()
            self.expect(")")
            self.depth -= 1
            return formula
        if token.kind == "string":
            self.advance()
            name = token.text[1:-1]
            if not name:
                raise PropertyParseError(
                    f"cannot parse {_shown(self.text)}: empty label at column {token.pos + 1}"
                )
            return Label(name)
        if token.kind == "ident" and token.text not in _KEYWORDS:
            self.advance()
            op = self.peek()
            if op.kind == "op" and op.text in ("=", "!="):
                self.advance()
                value = self.peek()
                if value.kind not in ("ident", "number"):
                    raise self.error("a value after '" + op.text + "'")
                self.advance()
                name = value.text if token.text == _STATE_VARIABLE else f"{token.text}={value.text}"
                label = Label(name)
                return label if op.text == "=" else Not(label)
            return Label(token.text)
        if token.kind == "ident" and token.text in ("true", "false"):
            self.advance()
            return BoolConst(token.text == "true")
        raise self.error('a state formula (a "label", true, false, ! or parentheses)')


def parse_property(text: str) -> Property:
    """Parse one property such as ``P<0.99 [ F<=50 "f1" ]``.

    Args:
        text: The property in PRISM/Storm syntax, optionally named (``"p1": P<0.99 [...]``); the
            authors' ``P=?[F<50 s=f1]`` is accepted.

    Returns:
        The parsed property (``F<k`` is normalised to ``F<=k-1``).

    Raises:
        PropertyParseError: The text is not a property; the message shows the column.

    Example:
        >>> str(parse_property('P=?[F<50 s=f1]'))
        'P=? [ F<=49 "f1" ]'
    """
    parser = _Parser(text)
    result = parser.property()
    parser.finish()
    return result


def parse_state_formula(text: str) -> StateFormula:
    """Parse a state formula such as ``!"f1" & "ttc=short"``.

    Args:
        text: The formula.

    Returns:
        The parsed formula.

    Raises:
        PropertyParseError: The text is not a state formula.
    """
    parser = _Parser(text)
    result = parser.state()
    parser.finish()
    return result


def _content_lines(text: str) -> Iterable[str]:
    for raw in text.splitlines():
        line = raw.split("//", 1)[0].strip()
        if line:
            yield line


def parse_properties(text: str) -> list[Property]:
    """Parse a properties file: one property per line (or separated by ``;``), ``//`` comments.

    Args:
        text: The file's content.

    Returns:
        The properties in order.

    Raises:
        PropertyParseError: A property does not parse (the message names its line).
    """
    result: list[Property] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("//", 1)[0]
        for part in line.split(";"):
            if part.strip():
                try:
                    result.append(parse_property(part))
                except PropertyParseError as exc:
                    raise PropertyParseError(f"line {number}: {exc}") from None
    return result


_BOUND = re.compile(r"^\s*(<=|>=|<|>)\s*((?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*$")


def parse_bound(text: str) -> tuple[BoundOp, float]:
    """Parse one bound such as ``<0.99`` or ``>= 0.96``.

    Args:
        text: The bound.

    Returns:
        The comparison and the probability.

    Raises:
        PropertyParseError: The text is not a bound.
    """
    match = _BOUND.match(text)
    if match is None:
        raise PropertyParseError(f"cannot parse bound {_shown(text)}: expected e.g. '<0.99'")
    value = float(match.group(2))
    if not 0.0 <= value <= 1.0:
        raise PropertyParseError(f"bound {_shown(text)} is not a probability in [0, 1]")
    return cast(BoundOp, match.group(1)), value


def parse_bounds(text: str) -> list[tuple[BoundOp, float]]:
    """Parse a bounds file (the authors' ``prop_bounds.txt``): one bound per line.

    Args:
        text: The file's content; blank lines and ``//`` comments are skipped.

    Returns:
        The bounds in order.

    Raises:
        PropertyParseError: A line is not a bound.
    """
    return [parse_bound(line) for line in _content_lines(text)]


def apply_bounds(
    properties: Sequence[Property], bounds: Sequence[tuple[BoundOp, float]]
) -> list[Property]:
    """Give each property the bound at the same position (it replaces any bound it had).

    Args:
        properties: The properties, typically ``P=?`` queries.
        bounds: One bound per property.

    Returns:
        The bounded properties.

    Raises:
        PropertyParseError: The counts differ.
    """
    if len(properties) != len(bounds):
        raise PropertyParseError(
            f"{len(bounds)} bounds given for {len(properties)} properties; need one per property"
        )
    return [
        prop.with_bound(op, bound) for prop, (op, bound) in zip(properties, bounds, strict=True)
    ]
