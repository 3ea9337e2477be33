"""Signal Temporal Logic formulas as immutable, hashable trees.

A formula is built from :class:`Predicate` leaves (linear inequalities over
named :class:`Signal` references) with Boolean connectives and time-bounded
temporal operators.  Every node is a frozen dataclass: two formulas that look
the same compare equal, hash equal and can be used as dictionary keys.

The STL engine does not know what a signal *means*; a :class:`Signal` is a
name plus arguments (robot names, numbers) that a caller-supplied resolver
turns into a sampled array (see :mod:`stlplan.stl.robustness`).

Multi-agent STL (MA-STL) formulas are ordinary formulas whose signals name
several robots in their arguments; :func:`robots` lists them.

``str(formula)`` writes the formula back in the text grammar of
:mod:`stlplan.stl.parser`, and ``parse(str(f)) == f`` holds for every formula.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from numbers import Real
from typing import Iterator, Union

from stlplan.errors import SpecError

__all__ = [
    "Formula",
    "Signal",
    "Predicate",
    "TrueF",
    "FalseF",
    "Not",
    "And",
    "Or",
    "Implies",
    "Always",
    "Eventually",
    "Until",
    "signals",
    "robots",
    "subformulas",
    "RESERVED_WORDS",
    "arg_text",
    "quote_string",
]

#: Words of the text grammar that cannot be used as signal names.
RESERVED_WORDS = frozenset(
    {"true", "false", "not", "and", "or", "always", "eventually", "until", "G", "F", "U", "inf"}
)

#: Signal names whose first *two* arguments are robot names.
PAIRWISE_SIGNALS = frozenset({"dist_inf", "dist2", "clear"})

_IDENT_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

# Printing precedence levels (higher binds tighter); they mirror the parser.
_P_IMPLIES, _P_OR, _P_AND, _P_UNTIL, _P_UNARY, _P_ATOM = 1, 2, 3, 4, 5, 6

Arg = Union[str, float]


def _fmt_num(x: float) -> str:
    """Shortest text for ``x`` that the parser reads back to the same float."""
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x.is_integer() and abs(x) < 1e16:
        return str(int(x))
    return repr(x)


_ESCAPES = {'"': '\\"', "\\": "\\\\", "\n": "\\n", "\t": "\\t", "\r": "\\r"}


def quote_string(text: str) -> str:
    """``text`` as a double-quoted string literal of the grammar (docs/STL.md, "Quoted names").

    ``"`` and ``\\`` are escaped with a backslash, newline, tab and carriage
    return are written ``\\n``, ``\\t``, ``\\r``, any other character that is
    not printable (``str.isprintable``: control and format characters,
    separators other than the space, lone surrogates) is written ``\\uXXXX``
    or ``\\UXXXXXXXX``; every other character, non-ASCII letters included,
    stands for itself.  The result is one line and the parser reads it back
    to ``text``.
    """
    out = ['"']
    for ch in text:
        esc = _ESCAPES.get(ch)
        if esc is not None:
            out.append(esc)
        elif ch.isprintable():
            out.append(ch)
        else:
            o = ord(ch)
            out.append(f"\\u{o:04x}" if o <= 0xFFFF else f"\\U{o:08x}")
    out.append('"')
    return "".join(out)


def arg_text(arg: "str | float") -> str:
    """Text of one signal argument: a number, a bare identifier, or a quoted string.

    A string that is an ASCII identifier and not a reserved word prints bare
    (``r0``); any other string prints quoted (``"amr-01"``, ``"G"``,
    ``"ロボット1"``, see :func:`quote_string`).
    """
    if isinstance(arg, str):
        if _IDENT_RE.match(arg) and arg not in RESERVED_WORDS:
            return arg
        return quote_string(arg)
    return _fmt_num(arg)


def _as_float(value: object, what: str, *, allow_inf: bool = False) -> float:
    """Convert a real number to ``float`` or raise :class:`SpecError`."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise SpecError(f"{what}: expected a number, got {type(value).__name__}")
    out = float(value)
    if math.isnan(out) or (math.isinf(out) and not allow_inf):
        raise SpecError(f"{what}: must be finite, got {out!r}")
    return out + 0.0  # folds -0.0 into 0.0


def _check_formula(value: object, what: str) -> "Formula":
    if not isinstance(value, Formula):
        raise SpecError(f"{what}: expected a Formula, got {type(value).__name__}")
    return value


def _check_interval(a: object, b: object, op: str) -> tuple[float, float]:
    fa = _as_float(a, f"{op} lower bound", allow_inf=True)
    fb = _as_float(b, f"{op} upper bound", allow_inf=True)
    if math.isinf(fa):
        raise SpecError(f"{op}[{_fmt_num(fa)}, {_fmt_num(fb)}]: lower bound must be finite")
    if not 0.0 <= fa <= fb:
        raise SpecError(
            f"{op}[{_fmt_num(fa)}, {_fmt_num(fb)}]: interval bounds must satisfy 0 <= a <= b"
        )
    return fa, fb


# ----------------------------------------------------------------------------
# Signals
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Signal:
    """Reference to a named signal, e.g. ``Signal("dist_inf", ("r0", "r1"))``.

    Parameters
    ----------
    name : str
        Identifier of the signal (letters, digits, ``_``; not a reserved word
        of the grammar such as ``G`` or ``until``).
    args : tuple of (str or float)
        Arguments: strings (robot names, any text) or finite numbers.
        Integers are stored as floats, lists are stored as tuples.

    Notes
    -----
    Prints as ``name(arg, ...)``, e.g. ``reach(r2, 0.3)``; a string argument
    that is not an ASCII identifier (or is a reserved word) prints quoted,
    ``reach("amr-01", 0.3)`` (:func:`arg_text`).
    """

    name: str
    args: tuple = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _IDENT_RE.match(self.name):
            raise SpecError(f"signal name {self.name!r}: must be an identifier")
        if self.name in RESERVED_WORDS:
            raise SpecError(f"signal name {self.name!r}: is a reserved word")
        if isinstance(self.args, (str, bytes)) or not hasattr(self.args, "__iter__"):
            raise SpecError(f"signal {self.name}: args must be a tuple, got {type(self.args).__name__}")
        norm: list[Arg] = []
        for i, arg in enumerate(self.args):
            if isinstance(arg, str):
                norm.append(arg)
            else:
                norm.append(_as_float(arg, f"signal {self.name}: argument {i}"))
        object.__setattr__(self, "args", tuple(norm))

    def __str__(self) -> str:
        inner = ", ".join(arg_text(a) for a in self.args)
        return f"{self.name}({inner})"


# ----------------------------------------------------------------------------
# Formula base class with building operators
# ----------------------------------------------------------------------------


class Formula:
    """Base class of every STL formula node.

    Formulas combine with ``f & g`` (:class:`And`), ``f | g`` (:class:`Or`),
    ``~f`` (:class:`Not`) and the methods :meth:`always`, :meth:`eventually`,
    :meth:`until` and :meth:`implies`.  Time bounds are in seconds.
    """

    __slots__ = ()

    def __and__(self, other: "Formula") -> "And":
        if not isinstance(other, Formula):
            return NotImplemented
        left = self.children if isinstance(self, And) else (self,)
        right = other.children if isinstance(other, And) else (other,)
        return And(left + right)

    def __or__(self, other: "Formula") -> "Or":
        if not isinstance(other, Formula):
            return NotImplemented
        left = self.children if isinstance(self, Or) else (self,)
        right = other.children if isinstance(other, Or) else (other,)
        return Or(left + right)

    def __invert__(self) -> "Not":
        return Not(self)

    def implies(self, other: "Formula") -> "Implies":
        """Return ``self -> other``."""
        return Implies(self, other)

    def always(self, a: float = 0.0, b: float = math.inf) -> "Always":
        """Return ``G[a,b] self`` (bounds in seconds, ``b`` may be ``inf``)."""
        return Always(a, b, self)

    def eventually(self, a: float = 0.0, b: float = math.inf) -> "Eventually":
        """Return ``F[a,b] self`` (bounds in seconds, ``b`` may be ``inf``)."""
        return Eventually(a, b, self)

    def until(self, other: "Formula", a: float = 0.0, b: float = math.inf) -> "Until":
        """Return ``self U[a,b] other`` (bounds in seconds, ``b`` may be ``inf``)."""
        return Until(a, b, self, other)

    # -- printing ------------------------------------------------------------

    _prec = _P_ATOM

    def __str__(self) -> str:
        return self._text()

    def _text(self) -> str:  # pragma: no cover - every subclass overrides
        raise NotImplementedError

    def _operand(self, child: "Formula", min_prec: int) -> str:
        """Text of ``child``, parenthesized when it binds looser than ``min_prec``.

        Predicates are always parenthesized when they are an operand, for
        readability (``G[0, 1] (x(r0) >= 2)``).
        """
        text = child._text()
        if child._prec < min_prec or isinstance(child, Predicate):
            return f"({text})"
        return text


# ----------------------------------------------------------------------------
# Leaves
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Predicate(Formula):
    """Linear predicate ``sum_k coef_k * signal_k + const >= 0``.

    Parameters
    ----------
    coeffs : tuple of (Signal, float)
        Terms of the linear combination.  Repeated signals are merged (first
        occurrence keeps its place) and zero coefficients are dropped.
    const : float
        Constant term.

    Notes
    -----
    Its robustness is the value of the left-hand side.  A strict ``>`` is
    treated like ``>=`` (the two have the same robustness), so the predicate
    does not record strictness.
    """

    coeffs: tuple = ()
    const: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.coeffs, (str, bytes)) or not hasattr(self.coeffs, "__iter__"):
            raise SpecError("predicate: coeffs must be a tuple of (Signal, float) pairs")
        merged: dict[Signal, float] = {}
        for term in self.coeffs:
            try:
                sig, coef = term
            except (TypeError, ValueError):
                raise SpecError(f"predicate: term {term!r} is not a (Signal, coefficient) pair") from None
            if not isinstance(sig, Signal):
                raise SpecError(f"predicate: expected a Signal in term {term!r}, got {type(sig).__name__}")
            c = _as_float(coef, f"predicate: coefficient of {sig}")
            merged[sig] = merged.get(sig, 0.0) + c
        terms = tuple((s, c + 0.0) for s, c in merged.items() if c != 0.0)
        for s, c in terms:
            if not math.isfinite(c):
                raise SpecError(f"predicate: coefficient of {s} overflows to {c!r}")
        object.__setattr__(self, "coeffs", terms)
        object.__setattr__(self, "const", _as_float(self.const, "predicate: constant"))

    @classmethod
    def of(cls, signal: Signal, op: str, value: float) -> "Predicate":
        """Build ``signal OP value`` with OP one of ``>=``, ``>``, ``<=``, ``<``.

        Parameters
        ----------
        signal : Signal
        op : str
        value : float

        Returns
        -------
        Predicate
            ``signal - value >= 0`` for ``>=``/``>``, ``value - signal >= 0``
            for ``<=``/``<``.
        """
        if not isinstance(signal, Signal):
            raise SpecError(f"Predicate.of: expected a Signal, got {type(signal).__name__}")
        v = _as_float(value, "Predicate.of: value")
        if op in (">=", ">"):
            return cls(((signal, 1.0),), -v)
        if op in ("<=", "<"):
            return cls(((signal, -1.0),), v)
        raise SpecError(f"Predicate.of: unknown comparison {op!r} (use >=, >, <=, <)")

    def _text(self) -> str:
        # Written as 'terms >= -const', or as '(-terms) <= const' when the
        # first coefficient is negative; both parse back to the same floats
        # because negation is exact.
        flip = bool(self.coeffs) and self.coeffs[0][1] < 0
        sign = -1.0 if flip else 1.0
        parts: list[str] = []
        for i, (sig, c) in enumerate(self.coeffs):
            c = sign * c
            mag = abs(c)
            body = str(sig) if mag == 1.0 else f"{_fmt_num(mag)}*{sig}"
            if i == 0:
                parts.append(body if c > 0 else f"-{body}")
            else:
                parts.append(f"+ {body}" if c > 0 else f"- {body}")
        lhs = " ".join(parts) if parts else "0"
        if flip:
            return f"{lhs} <= {_fmt_num(self.const)}"
        return f"{lhs} >= {_fmt_num(-self.const + 0.0)}"


@dataclass(frozen=True)
class TrueF(Formula):
    """The formula ``true`` (robustness ``+inf``)."""

    def _text(self) -> str:
        return "true"


@dataclass(frozen=True)
class FalseF(Formula):
    """The formula ``false`` (robustness ``-inf``)."""

    def _text(self) -> str:
        return "false"


# ----------------------------------------------------------------------------
# Boolean connectives
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Not(Formula):
    """Negation ``!child``."""

    child: Formula

    _prec = _P_UNARY

    def __post_init__(self) -> None:
        _check_formula(self.child, "Not")

    def _text(self) -> str:
        return "!" + self._operand(self.child, _P_UNARY)


def _check_children(children: object, op: str) -> tuple:
    if isinstance(children, Formula) or not hasattr(children, "__iter__"):
        raise SpecError(f"{op}: children must be a tuple of formulas")
    kids = tuple(children)
    if len(kids) < 2:
        raise SpecError(f"{op}: needs at least 2 children, got {len(kids)}")
    for i, kid in enumerate(kids):
        _check_formula(kid, f"{op}: child {i}")
    return kids


@dataclass(frozen=True)
class And(Formula):
    """Conjunction of two or more formulas (robustness: elementwise min).

    ``f & g`` flattens nested conjunctions; an ``And`` built explicitly as a
    child of another ``And`` is kept (and printed in parentheses).
    """

    children: tuple

    _prec = _P_AND

    def __post_init__(self) -> None:
        object.__setattr__(self, "children", _check_children(self.children, "And"))

    def _text(self) -> str:
        return " & ".join(self._operand(c, _P_AND + 1) for c in self.children)


@dataclass(frozen=True)
class Or(Formula):
    """Disjunction of two or more formulas (robustness: elementwise max)."""

    children: tuple

    _prec = _P_OR

    def __post_init__(self) -> None:
        object.__setattr__(self, "children", _check_children(self.children, "Or"))

    def _text(self) -> str:
        return " | ".join(self._operand(c, _P_OR + 1) for c in self.children)


@dataclass(frozen=True)
class Implies(Formula):
    """Implication ``left -> right``, sugar for ``!left | right``."""

    left: Formula
    right: Formula

    _prec = _P_IMPLIES

    def __post_init__(self) -> None:
        _check_formula(self.left, "Implies: left")
        _check_formula(self.right, "Implies: right")

    def _text(self) -> str:
        # right associative: a -> b -> c == a -> (b -> c)
        return f"{self._operand(self.left, _P_IMPLIES + 1)} -> {self._operand(self.right, _P_IMPLIES)}"


# ----------------------------------------------------------------------------
# Temporal operators
# ----------------------------------------------------------------------------


def _fmt_interval(a: float, b: float) -> str:
    return f"[{_fmt_num(a)}, {_fmt_num(b)}]"


@dataclass(frozen=True)
class Always(Formula):
    """``G[a,b] child``: child holds at every time in ``t + [a, b]`` seconds.

    Parameters
    ----------
    a, b : float
        Time bounds in seconds, ``0 <= a <= b``; ``b`` may be ``math.inf``.
    child : Formula
    """

    a: float
    b: float
    child: Formula

    _prec = _P_UNARY

    def __post_init__(self) -> None:
        a, b = _check_interval(self.a, self.b, "G")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        _check_formula(self.child, "Always")

    def _text(self) -> str:
        return f"G{_fmt_interval(self.a, self.b)} {self._operand(self.child, _P_UNARY)}"


@dataclass(frozen=True)
class Eventually(Formula):
    """``F[a,b] child``: child holds at some time in ``t + [a, b]`` seconds.

    Parameters
    ----------
    a, b : float
        Time bounds in seconds, ``0 <= a <= b``; ``b`` may be ``math.inf``.
    child : Formula
    """

    a: float
    b: float
    child: Formula

    _prec = _P_UNARY

    def __post_init__(self) -> None:
        a, b = _check_interval(self.a, self.b, "F")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        _check_formula(self.child, "Eventually")

    def _text(self) -> str:
        return f"F{_fmt_interval(self.a, self.b)} {self._operand(self.child, _P_UNARY)}"


@dataclass(frozen=True)
class Until(Formula):
    """``left U[a,b] right``: right holds at some ``t'`` in ``t + [a, b]`` and
    left holds at every time in ``[t, t']`` (both ends included).

    Parameters
    ----------
    a, b : float
        Time bounds in seconds, ``0 <= a <= b``; ``b`` may be ``math.inf``.
    left, right : Formula
    """

    a: float
    b: float
    left: Formula
    right: Formula

    _prec = _P_UNTIL

    def __post_init__(self) -> None:
        a, b = _check_interval(self.a, self.b, "U")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        _check_formula(self.left, "Until: left")
        _check_formula(self.right, "Until: right")

    def _text(self) -> str:
        # Operands are printed at unary level, so nested Until is parenthesized
        # on both sides and the text does not depend on U's associativity.
        return (
            f"{self._operand(self.left, _P_UNARY)} U{_fmt_interval(self.a, self.b)} "
            f"{self._operand(self.right, _P_UNARY)}"
        )


# ----------------------------------------------------------------------------
# Queries
# ----------------------------------------------------------------------------


def _children(f: Formula) -> tuple:
    if isinstance(f, (And, Or)):
        return f.children
    if isinstance(f, (Not, Always, Eventually)):
        return (f.child,)
    if isinstance(f, (Implies, Until)):
        return (f.left, f.right)
    return ()


def subformulas(formula: Formula) -> Iterator[Formula]:
    """Yield every node of ``formula`` (pre-order, root first, repeats kept)."""
    _check_formula(formula, "subformulas")
    stack = [formula]
    while stack:
        node = stack.pop()
        yield node
        stack.extend(reversed(_children(node)))


def signals(formula: Formula) -> set[Signal]:
    """Set of every :class:`Signal` used by ``formula``."""
    out: set[Signal] = set()
    for node in subformulas(formula):
        if isinstance(node, Predicate):
            out.update(sig for sig, _ in node.coeffs)
    return out


def robots(formula: Formula) -> set[str]:
    """Robot names mentioned by ``formula`` (MA-STL, paper Definition 2).

    The first argument of every signal is taken as a robot name, except for
    the pairwise signals ``dist_inf``, ``dist2`` and ``clear`` whose first two
    arguments are robots.  Only string arguments count.
    """
    out: set[str] = set()
    for sig in signals(formula):
        k = 2 if sig.name in PAIRWISE_SIGNALS else 1
        out.update(a for a in sig.args[:k] if isinstance(a, str))
    return out
