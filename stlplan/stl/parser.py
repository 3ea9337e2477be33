"""Hand-written recursive-descent parser for the STL text grammar.

See ``docs/STL.md`` for the full grammar.  In short, loosest to tightest::

    formula   := implies
    implies   := or ( '->' implies )?                      (right associative)
    or        := and ( ('|' | 'or') and )*
    and       := until ( ('&' | 'and') until )*
    until     := unary ( ('U' | 'until') interval? until )?   (right associative)
    unary     := ('!' | 'not') unary
               | ('G' | 'always' | 'F' | 'eventually') interval? unary
               | primary
    primary   := 'true' | 'false' | predicate | '(' formula ')'
    interval  := '[' number ',' (number | 'inf') ']'        (seconds)
    predicate := expr ( ('>' | '>=' | '<' | '<=') expr )?
    expr      := term ( ('+' | '-') term )*
    term      := factor ( ('*' | '/') factor )*
    factor    := ('-' | '+') factor | number | signal | '(' expr ')'
    signal    := ident '(' ( arg ( ',' arg )* )? ')'
    arg       := ident | string | '-'? number
    string    := '"' ( any character but '"' and '\\' | escape )* '"'
    escape    := '\\"' | '\\\\' | '\\n' | '\\t' | '\\r' | '\\u' hex{4} | '\\U' hex{8}

A missing interval means ``[0, inf]``.  A bare expression used as a formula
means ``expr >= 0``.  Expressions must be linear in the signals.  A string
argument names anything that is not an ASCII identifier, e.g. a robot
``dist_inf("amr-01", r1) > 0.5``.

:func:`parse_with_positions` also returns where each signal occurs in the
text (for error messages that name the column of a signal).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Callable, NamedTuple, NoReturn, TypeVar

from stlplan.errors import SpecError
from stlplan.stl.formula import (
    RESERVED_WORDS,
    quote_string,
    Always,
    And,
    Eventually,
    FalseF,
    Formula,
    Implies,
    Not,
    Or,
    Predicate,
    Signal,
    TrueF,
    Until,
)

__all__ = ["parse", "parse_with_positions", "SignalSite"]

_T = TypeVar("_T")

_TOKEN_RE = re.compile(
    r"""
    (?P<ws>\s+)
  | (?P<num>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)
  | (?P<ident>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<str>"(?:[^"\\]|\\.)*")
  | (?P<op>->|>=|<=|[()\[\],+\-*/<>!&|])
    """,
    re.VERBOSE | re.DOTALL,
)

_SIMPLE_ESCAPES = {'"': '"', "\\": "\\", "n": "\n", "t": "\t", "r": "\r"}
_HEX_DIGITS = frozenset("0123456789abcdefABCDEF")
_QUOTE_HINT = 'a name that is not an identifier goes in double quotes, e.g. '
# an argument that reads like a name with '-', '.' or spaces in it (amr-01, uav.2, Turtle Bot 3)
_UNQUOTED_RE = re.compile(r"[^\s,()\[\]\"<>=!&|*/+]+(?: +[^\s,()\[\]\"<>=!&|*/+]+)* *")


class SignalSite(NamedTuple):
    """One occurrence of a signal in the text of a formula."""

    signal: Signal
    offset: int  #: 0-based offset of the signal's name in the text
    where: str  #: ``"column 11"``, or ``"line 2, column 6"`` for multi-line text

_COMPARISONS = (">=", ">", "<=", "<")


@dataclass(frozen=True)
class _Tok:
    kind: str  # 'num', 'ident', 'str', 'op', 'end'
    text: str
    pos: int  # 0-based offset into the text
    value: str | None = None  # the decoded string of a 'str' token


class _ParseError(SpecError):
    """Syntax error at a known offset (used to pick the furthest error)."""

    def __init__(self, message: str, pos: int) -> None:
        super().__init__(message)
        self.pos = pos


class _Linear:
    """Linear expression ``sum coef * signal + const`` while parsing."""

    __slots__ = ("terms", "const")

    def __init__(self, terms: dict[Signal, float] | None = None, const: float = 0.0) -> None:
        self.terms = terms if terms is not None else {}
        self.const = const

    def scaled(self, k: float) -> "_Linear":
        return _Linear({s: c * k for s, c in self.terms.items()}, self.const * k)

    def plus(self, other: "_Linear", sign: float) -> "_Linear":
        terms = dict(self.terms)
        for s, c in other.terms.items():
            terms[s] = terms.get(s, 0.0) + sign * c
        return _Linear(terms, self.const + sign * other.const)


def _describe(tok: _Tok) -> str:
    if tok.kind == "end":
        return "end of input"
    text = tok.text if len(tok.text) <= 20 else tok.text[:17] + "..."
    return f"'{text}'"


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.toks = self._lex(text)
        self.i = 0
        self.sites: list[SignalSite] = []

    # -- lexing --------------------------------------------------------------

    def _where(self, pos: int) -> str:
        line = self.text.count("\n", 0, pos) + 1
        col = pos - (self.text.rfind("\n", 0, pos) + 1) + 1
        if "\n" in self.text:
            return f"line {line}, column {col}"
        return f"column {col}"

    def _lex(self, text: str) -> list[_Tok]:
        toks: list[_Tok] = []
        pos = 0
        while pos < len(text):
            m = _TOKEN_RE.match(text, pos)
            if m is None:
                ch = text[pos]
                if ch == '"':
                    raise SpecError(f"spec: {self._where(pos)}: unterminated string (no closing '\"')")
                shown = repr(ch)[1:-1] if ch.isprintable() else ascii(ch)[1:-1]
                hint = ""
                if ch.isalnum() or ch == "_" or ("a" + ch).isidentifier():
                    word = re.match(r"[^\s,()\[\]]*", text[pos:]).group()
                    start = pos
                    while start > 0 and (text[start - 1].isalnum() or text[start - 1] in "_-."):
                        start -= 1
                    word = text[start:pos] + word
                    hint = f" ({_QUOTE_HINT}{quote_string(word)})"
                raise SpecError(f"spec: {self._where(pos)}: unexpected character '{shown}'{hint}")
            kind = m.lastgroup
            if kind == "str":
                toks.append(_Tok(kind, m.group(), pos, self._unquote(m.group(), pos)))
            elif kind != "ws":
                toks.append(_Tok(kind, m.group(), pos))
            pos = m.end()
        toks.append(_Tok("end", "", len(text)))
        return toks

    def _unquote(self, lit: str, pos: int) -> str:
        """The string a quoted literal stands for (escapes of docs/STL.md)."""
        out: list[str] = []
        i, end = 1, len(lit) - 1
        while i < end:
            ch = lit[i]
            if ch != "\\":
                out.append(ch)
                i += 1
                continue
            nxt = lit[i + 1]  # the lexer's pattern guarantees a character after '\'
            if nxt in _SIMPLE_ESCAPES:
                out.append(_SIMPLE_ESCAPES[nxt])
                i += 2
                continue
            width = {"u": 4, "U": 8}.get(nxt)
            digits = lit[i + 2:i + 2 + width] if width else ""
            if width and len(digits) == width and set(digits) <= _HEX_DIGITS and int(digits, 16) <= 0x10FFFF:
                out.append(chr(int(digits, 16)))
                i += 2 + width
                continue
            bad = lit[i:min(i + 2 + (width or 0), end)]
            shown = bad if bad.isprintable() else ascii(bad)[1:-1]
            why = f"'\\{nxt}' takes {width} hex digits" + (" (at most 0010ffff)" if width == 8 else "") \
                if width else "unknown escape"
            raise SpecError(f"spec: {self._where(pos + i)}: bad escape '{shown}' in a quoted name: {why} "
                            '(escapes: \\" \\\\ \\n \\t \\r \\uXXXX \\UXXXXXXXX)')
        return "".join(out)

    # -- helpers -------------------------------------------------------------

    @property
    def tok(self) -> _Tok:
        return self.toks[self.i]

    def fail(self, expected: str, tok: _Tok | None = None) -> NoReturn:
        tok = tok or self.tok
        self.fail_at(tok, f"expected {expected} but found {_describe(tok)}")

    def fail_at(self, tok: _Tok, message: str) -> NoReturn:
        raise _ParseError(f"spec: {self._where(tok.pos)}: {message}", tok.pos)

    def build(self, tok: _Tok, make: Callable[[], _T]) -> _T:
        """Call a formula constructor; report its SpecError at ``tok``."""
        try:
            return make()
        except _ParseError:
            raise
        except SpecError as exc:
            self.fail_at(tok, str(exc))

    def at(self, *texts: str) -> bool:
        t = self.tok
        return t.kind in ("op", "ident") and t.text in texts

    def expect(self, text: str) -> _Tok:
        if not self.at(text):
            self.fail(f"'{text}'")
        t = self.tok
        self.i += 1
        return t

    # -- formula levels ------------------------------------------------------

    def parse(self) -> Formula:
        f = self.implies()
        if self.tok.kind != "end":
            self.fail("end of input")
        return f

    def implies(self) -> Formula:
        left = self.or_()
        if self.at("->"):
            self.i += 1
            return Implies(left, self.implies())
        return left

    def or_(self) -> Formula:
        kids = [self.and_()]
        while self.at("|", "or"):
            self.i += 1
            kids.append(self.and_())
        return kids[0] if len(kids) == 1 else Or(tuple(kids))

    def and_(self) -> Formula:
        kids = [self.until()]
        while self.at("&", "and"):
            self.i += 1
            kids.append(self.until())
        return kids[0] if len(kids) == 1 else And(tuple(kids))

    def until(self) -> Formula:
        left = self.unary()
        if self.at("U", "until"):
            op = self.tok
            self.i += 1
            a, b = self.interval(op)
            right = self.until()
            return Until(a, b, left, right)
        return left

    def unary(self) -> Formula:
        if self.at("!", "not"):
            self.i += 1
            return Not(self.unary())
        if self.at("G", "always", "F", "eventually"):
            op = self.tok
            self.i += 1
            a, b = self.interval(op)
            child = self.unary()
            if op.text in ("G", "always"):
                return Always(a, b, child)
            return Eventually(a, b, child)
        return self.primary()

    def interval(self, op: _Tok) -> tuple[float, float]:
        if not self.at("["):
            return 0.0, math.inf
        self.i += 1
        a_tok = self.tok
        a = self.bound()
        self.expect(",")
        b = self.bound()
        self.expect("]")
        if math.isinf(a) or not 0.0 <= a <= b:
            self.fail_at(a_tok, f"interval [{a:g}, {b:g}] must satisfy 0 <= a <= b with a finite")
        return a, b

    def bound(self) -> float:
        sign = 1.0
        if self.at("-"):
            self.i += 1
            sign = -1.0
        t = self.tok
        if t.kind == "num":
            self.i += 1
            return sign * float(t.text)
        if t.kind == "ident" and t.text == "inf":
            self.i += 1
            return sign * math.inf
        self.fail("a number or 'inf'")

    def primary(self) -> Formula:
        t = self.tok
        if t.kind == "ident" and t.text == "true":
            self.i += 1
            return TrueF()
        if t.kind == "ident" and t.text == "false":
            self.i += 1
            return FalseF()
        if self.at("("):
            # '(' opens either an arithmetic sub-expression of a predicate,
            # e.g. '(x(r0) + 1) > 2', or a parenthesized formula.  Try the
            # predicate first: whenever both readings succeed they mean the
            # same thing.  If both fail, report the one that got further.
            start, mark = self.i, len(self.sites)
            try:
                return self.predicate()
            except _ParseError as exc:
                first = exc
            self.i = start
            del self.sites[mark:]
            try:
                return self.paren_formula()
            except _ParseError as exc:
                raise (first if first.pos > exc.pos else exc) from None
        return self.predicate()

    def paren_formula(self) -> Formula:
        self.expect("(")
        f = self.implies()
        self.expect(")")
        return f

    # -- predicates ----------------------------------------------------------

    def predicate(self) -> Predicate:
        start = self.tok
        lhs = self.expr()
        if self.tok.kind == "op" and self.tok.text in _COMPARISONS:
            op = self.tok.text
            self.i += 1
            rhs = self.expr()
            diff = lhs.plus(rhs, -1.0) if op in (">=", ">") else rhs.plus(lhs, -1.0)
        else:
            diff = lhs
        return self.build(start, lambda: Predicate(tuple(diff.terms.items()), diff.const))

    def expr(self) -> _Linear:
        acc = self.term()
        while self.at("+", "-"):
            sign = 1.0 if self.tok.text == "+" else -1.0
            self.i += 1
            acc = acc.plus(self.term(), sign)
        return acc

    def term(self) -> _Linear:
        acc = self.factor()
        while self.at("*", "/"):
            op = self.tok
            self.i += 1
            rhs = self.factor()
            if op.text == "*":
                if acc.terms and rhs.terms:
                    self.fail_at(op, "non-linear expression: product of two signal expressions")
                acc = rhs.scaled(acc.const) if not acc.terms else acc.scaled(rhs.const)
            else:
                if rhs.terms:
                    self.fail_at(op, "non-linear expression: division by a signal expression")
                if rhs.const == 0.0:
                    self.fail_at(op, "division by zero")
                acc = acc.scaled(1.0 / rhs.const)
        return acc

    def factor(self) -> _Linear:
        t = self.tok
        if self.at("-", "+"):
            self.i += 1
            inner = self.factor()
            return inner.scaled(-1.0) if t.text == "-" else inner
        if t.kind == "num":
            self.i += 1
            return _Linear(const=float(t.text))
        if self.at("("):
            self.i += 1
            inner = self.expr()
            self.expect(")")
            return inner
        if t.kind == "ident" and t.text not in RESERVED_WORDS:
            return _Linear({self.signal(): 1.0})
        self.fail("a number, a signal or '('")

    def signal(self) -> Signal:
        name = self.tok
        self.i += 1
        if not self.at("("):
            self.fail(f"'(' after signal name '{name.text}'")
        self.i += 1
        args: list[object] = []
        if not self.at(")"):
            while True:
                first = self.tok
                args.append(self.arg())
                if self.at(","):
                    self.i += 1
                    continue
                if not self.at(")"):
                    self.fail_unquoted(first)
                break
        self.expect(")")
        sig = self.build(name, lambda: Signal(name.text, tuple(args)))
        self.sites.append(SignalSite(sig, name.pos, self._where(name.pos)))
        return sig

    def fail_unquoted(self, first: _Tok) -> NoReturn:
        """``expected ')'``, with a hint when the argument looks like an unquoted name (``amr-01``)."""
        tok = self.tok
        msg = f"expected ')' but found {_describe(tok)}"
        m = _UNQUOTED_RE.match(self.text, first.pos)
        if first.kind in ("ident", "num") and m is not None and m.end() < len(self.text) \
                and self.text[m.end()] in ",)":
            msg += f" ({_QUOTE_HINT}{quote_string(m.group().strip())})"
        self.fail_at(tok, msg)

    def arg(self) -> object:
        t = self.tok
        if t.kind == "ident":
            self.i += 1
            return t.text
        if t.kind == "str":
            self.i += 1
            return t.value
        sign = 1.0
        if self.at("-"):
            self.i += 1
            sign = -1.0
            t = self.tok
        if t.kind == "num":
            self.i += 1
            return sign * float(t.text)
        self.fail("a signal argument (identifier, quoted name or number)")


def _run(text: object) -> _Parser:
    if not isinstance(text, str):
        raise SpecError(f"spec: expected a string, got {type(text).__name__}")
    try:
        p = _Parser(text)
        p.formula = p.parse()
        return p
    except RecursionError:
        raise SpecError("spec: formula is nested too deeply") from None
    except SpecError as exc:
        raise SpecError(str(exc)) from None


def parse(text: str) -> Formula:
    """Parse an STL formula from text.

    Parameters
    ----------
    text : str
        Formula in the grammar of ``docs/STL.md``, e.g.
        ``"G[0,30](dist_inf(r0, r1) > 0.5) & F[0,60](reach(r2, 0.3))"``.

    Returns
    -------
    Formula
        The formula tree; ``parse(str(f)) == f`` for every formula ``f``.

    Raises
    ------
    SpecError
        On a syntax error (the one-line message names the column, e.g.
        ``spec: column 14: expected ']' but found ','``), a non-linear
        predicate or a bad interval.
    """
    return _run(text).formula


def parse_with_positions(text: str) -> tuple[Formula, list[SignalSite]]:
    """:func:`parse`, and every occurrence of a signal in the text.

    Returns
    -------
    formula : Formula
        ``parse(text)``.
    sites : list of SignalSite
        ``(signal, offset, where)`` for every signal occurrence, in text
        order (repeats kept); ``where`` is the ``"column N"`` (or
        ``"line L, column N"``) of the signal's name, as in parse errors.
    """
    p = _run(text)
    return p.formula, list(p.sites)
