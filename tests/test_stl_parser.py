"""Tests of the STL formula tree and the text parser."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlplan.errors import SpecError
from stlplan.stl import (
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
    parse,
)

from stlplan.stl.formula import RESERVED_WORDS, arg_text, quote_string, robots, signals
from stlplan.stl.parser import parse_with_positions

INF = math.inf
X0 = Signal("x", ("r0",))
Y0 = Signal("y", ("r0",))
Y1 = Signal("y", ("r1",))
D01 = Signal("dist_inf", ("r0", "r1"))
REACH2 = Signal("reach", ("r2", 0.3))
SPEED1 = Signal("speed", ("r1",))
GOAL1 = Signal("dist_goal", ("r1",))


def ge(sig, v):
    return Predicate.of(sig, ">=", v)


def le(sig, v):
    return Predicate.of(sig, "<=", v)


# ----------------------------------------------------------------------------
# The examples of the brief
# ----------------------------------------------------------------------------

EXAMPLES = [
    (
        "G[0,30](dist_inf(r0, r1) > 0.5) & F[0,60](reach(r2, 0.3))",
        And((Always(0, 30, ge(D01, 0.5)), Eventually(0, 60, Predicate(((REACH2, 1.0),), 0.0)))),
    ),
    (
        "F[0,10] (x(r0) >= 2 & y(r0) <= 1)",
        Eventually(0, 10, And((ge(X0, 2), le(Y0, 1)))),
    ),
    (
        "!(speed(r1) > 0.8) U[0,5] dist_goal(r1) < 0.3",
        Until(0, 5, Not(ge(SPEED1, 0.8)), le(GOAL1, 0.3)),
    ),
    (
        "x(r0) - 0.5*y(r1) + 3 >= 0",
        Predicate(((X0, 1.0), (Y1, -0.5)), 3.0),
    ),
    (
        "always[1.5, inf] not x(r0) > 1 and eventually[0,2] true",
        And((Always(1.5, INF, Not(ge(X0, 1))), Eventually(0, 2, TrueF()))),
    ),
    (
        "x(r0) until[0, 3] false or G x(r0) < 0",
        Or((Until(0, 3, ge(X0, 0), FalseF()), Always(0, INF, le(X0, 0)))),
    ),
]


@pytest.mark.parametrize("text, expected", EXAMPLES)
def test_examples_parse(text, expected):
    f = parse(text)
    assert f == expected
    assert parse(str(f)) == f


# ----------------------------------------------------------------------------
# Linear predicates
# ----------------------------------------------------------------------------

PREDICATES = [
    # text, coeffs, const   (normalized to  coeffs . s + const >= 0)
    ("x(r0) > 2", ((X0, 1.0),), -2.0),
    ("x(r0) >= 2", ((X0, 1.0),), -2.0),
    ("x(r0) < 2", ((X0, -1.0),), 2.0),
    ("x(r0) <= 2", ((X0, -1.0),), 2.0),
    ("2 < x(r0)", ((X0, 1.0),), -2.0),
    ("2*x(r0) >= 1", ((X0, 2.0),), -1.0),
    ("x(r0)*2 >= 1", ((X0, 2.0),), -1.0),
    ("x(r0)/4 >= 1", ((X0, 0.25),), -1.0),
    ("-x(r0) >= 1", ((X0, -1.0),), -1.0),
    ("-(x(r0) - 1) >= 0", ((X0, -1.0),), 1.0),
    ("2*(x(r0) + 3*y(r1)) - y(r1) > 1", ((X0, 2.0), (Y1, 5.0)), -1.0),
    ("x(r0) - 0.5*y(r1) + 3 > 2*(x(r0) - 1)", ((X0, -1.0), (Y1, -0.5)), 5.0),
    ("x(r0) > y(r1)", ((X0, 1.0), (Y1, -1.0)), 0.0),
    ("x(r0) - x(r0) + 1 > 0", (), 1.0),
    ("(x(r0) + 1) > 2", ((X0, 1.0),), -1.0),
    ("((x(r0)) + (1)) > 2", ((X0, 1.0),), -1.0),
    ("x(r0)", ((X0, 1.0),), 0.0),
    ("reach(r2, 0.3)", ((REACH2, 1.0),), 0.0),
    ("1e-3 * x(r0) >= 2.5E2", ((X0, 0.001),), -250.0),
    ("+x(r0) >= .5", ((X0, 1.0),), -0.5),
    ("3 > 1", (), 2.0),
]


@pytest.mark.parametrize("text, coeffs, const", PREDICATES)
def test_linear_predicates(text, coeffs, const):
    f = parse(text)
    assert f == Predicate(coeffs, const)
    assert parse(str(f)) == f


@pytest.mark.parametrize(
    "text, sig",
    [
        ("dist_inf(r0, r1) > 0", D01),
        ("reach(r2, 0.3) > 0", REACH2),
        ("t() > 0", Signal("t", ())),
        ("p(r0, -2, 1e3) > 0", Signal("p", ("r0", -2.0, 1000.0))),
        ("q(G, inf) > 0", Signal("q", ("G", "inf"))),
        ('q("G", "inf") > 0', Signal("q", ("G", "inf"))),
        ('dist_inf("amr-01", r1) > 0.5', Signal("dist_inf", ("amr-01", "r1"))),
        ('x("uav.2") > 0', Signal("x", ("uav.2",))),
        ('x("Turtle Bot 3") > 0', Signal("x", ("Turtle Bot 3",))),
        ('x("ロボット1") > 0', Signal("x", ("ロボット1",))),
        ('x("r0") > 0', X0),
        ('x("") > 0', Signal("x", ("",))),
        (r'x("a\"b\\c") > 0', Signal("x", ('a"b\\c',))),
        (r'x("tab\tnl\ncr\r") > 0', Signal("x", ("tab\tnl\ncr\r",))),
        (r'x("\u00e9\u00E9\U0001F916") > 0', Signal("x", ("\u00e9\u00e9\U0001f916",))),
        ('x("a,b)(c") > 0', Signal("x", ("a,b)(c",))),
        ('x("line\nbreak") > 0', Signal("x", ("line\nbreak",))),   # a raw newline inside the quotes
    ],
)
def test_signal_arguments(text, sig):
    assert signals(parse(text)) == {sig}
    assert parse(str(parse(text))) == parse(text)


@pytest.mark.parametrize(
    "sig, text",
    [
        (Signal("x", ("r0",)), "x(r0)"),
        (Signal("x", ("amr-01",)), 'x("amr-01")'),
        (Signal("x", ("uav.2",)), 'x("uav.2")'),
        (Signal("x", ("Turtle Bot 3",)), 'x("Turtle Bot 3")'),
        (Signal("x", ("ロボット1",)), 'x("ロボット1")'),
        (Signal("x", ("G",)), 'x("G")'),            # reserved words are quoted
        (Signal("x", ("inf",)), 'x("inf")'),
        (Signal("x", ("true",)), 'x("true")'),
        (Signal("x", ("",)), 'x("")'),
        (Signal("x", ('say "hi"\\',)), r'x("say \"hi\"\\")'),
        (Signal("x", ("a\nb\tc\rd",)), r'x("a\nb\tc\rd")'),
        (Signal("x", ("nb\u00a0sp\x00\u200b",)), r'x("nb\u00a0sp\u0000\u200b")'),
        (Signal("x", ("\ud800",)), r'x("\ud800")'),       # a lone surrogate, as JSON can give
        (Signal("x", ("robot\U000e0001",)), r'x("robot\U000e0001")'),
        (Signal("reach", ("amr-01", 0.5)), 'reach("amr-01", 0.5)'),
    ],
)
def test_signal_printing(sig, text):
    assert str(sig) == text
    assert "\n" not in str(sig)
    assert signals(parse(f"{text} > 0")) == {sig}


def test_quote_string_and_arg_text():
    assert quote_string("amr-01") == '"amr-01"'
    assert quote_string('a"b') == r'"a\"b"'
    assert arg_text("r0") == "r0" and arg_text("U") == '"U"' and arg_text(0.5) == "0.5" and arg_text(2.0) == "2"


def test_parse_with_positions():
    text = 'G[0,60](!inbox(r1, 4, 2.5, 6, 5.5)) & F(reach("ロボット1", 0.5) > 0 | x(r1) > reach("ロボット1", 0.5))'
    f, sites = parse_with_positions(text)
    assert f == parse(text)
    second = text.index("reach", text.index("reach") + 1)
    expected = [("inbox(r1, 4, 2.5, 6, 5.5)", 9), ('reach("ロボット1", 0.5)', text.index("reach")),
                ("x(r1)", text.index("x(r1)")), ('reach("ロボット1", 0.5)', second)]
    assert [(str(s.signal), s.offset, s.where) for s in sites] == [
        (t, k, f"column {k + 1}") for t, k in expected]
    for s in sites:
        assert text[s.offset:].startswith(s.signal.name)
    # a '(' read first as an expression, then as a formula: the positions of the failed reading are dropped
    f, sites = parse_with_positions("(x(r0) > 1 & y(r1) < 2)")
    assert [(s.signal, s.offset) for s in sites] == [(X0, 1), (Y1, 13)]
    _, sites = parse_with_positions("x(r0) >\n  y(r1)")
    assert [s.where for s in sites] == ["line 1, column 1", "line 2, column 3"]


# ----------------------------------------------------------------------------
# Precedence and associativity
# ----------------------------------------------------------------------------

a, b, c = (Predicate.of(Signal(n, ("r0",)), ">", 0) for n in ("a", "b", "c"))

PRECEDENCE = [
    ("a(r0) > 0 & b(r0) > 0 | c(r0) > 0", Or((And((a, b)), c))),
    ("a(r0) > 0 | b(r0) > 0 & c(r0) > 0", Or((a, And((b, c))))),
    ("a(r0) > 0 & b(r0) > 0 & c(r0) > 0", And((a, b, c))),
    ("(a(r0) > 0 & b(r0) > 0) & c(r0) > 0", And((And((a, b)), c))),
    ("a(r0) > 0 -> b(r0) > 0 -> c(r0) > 0", Implies(a, Implies(b, c))),
    ("a(r0) > 0 | b(r0) > 0 -> c(r0) > 0", Implies(Or((a, b)), c)),
    ("!a(r0) > 0 & b(r0) > 0", And((Not(a), b))),
    ("not a(r0) > 0 or b(r0) > 0", Or((Not(a), b))),
    ("G[0,1] a(r0) > 0 & b(r0) > 0", And((Always(0, 1, a), b))),
    ("G[0,1] (a(r0) > 0 & b(r0) > 0)", Always(0, 1, And((a, b)))),
    ("a(r0) > 0 & b(r0) > 0 U[0,2] c(r0) > 0", And((a, Until(0, 2, b, c)))),
    ("a(r0) > 0 U[0,2] b(r0) > 0 | c(r0) > 0", Or((Until(0, 2, a, b), c))),
    ("!a(r0) > 0 U b(r0) > 0", Until(0, INF, Not(a), b)),
    ("F G a(r0) > 0", Eventually(0, INF, Always(0, INF, a))),
    ("a(r0) > 0 U b(r0) > 0 U c(r0) > 0", Until(0, INF, a, Until(0, INF, b, c))),
    ("F[0,1] a(r0) > 0 U[1,2] b(r0) > 0", Until(1, 2, Eventually(0, 1, a), b)),
    ("!!a(r0) > 0", Not(Not(a))),
    ("G(a(r0) > 0)", Always(0, INF, a)),
    ("eventually(a(r0) > 0)", Eventually(0, INF, a)),
    ("((a(r0) > 0))", a),
]


@pytest.mark.parametrize("text, expected", PRECEDENCE)
def test_precedence(text, expected):
    assert parse(text) == expected


# ----------------------------------------------------------------------------
# Errors
# ----------------------------------------------------------------------------

ERRORS = [
    ("G[0,30,40] x(r0) > 1", r"^spec: column 7: expected '\]' but found ','$"),
    ("F[0,10) x(r0) > 1", r"^spec: column 7: expected '\]' but found '\)'$"),
    ("G[0 30] x(r0) > 1", r"^spec: column 5: expected ',' but found '30'$"),
    ("G[a,3] x(r0) > 1", r"^spec: column 3: expected a number or 'inf' but found 'a'$"),
    ("G[3,1] x(r0) > 1", r"^spec: column 3: interval .* 0 <= a <= b"),
    ("G[-1,1] x(r0) > 1", r"^spec: column 3: interval .* 0 <= a <= b"),
    ("G[inf,inf] x(r0) > 1", r"^spec: column 3: interval .*a finite"),
    ("x(r0) * y(r0) > 1", r"^spec: column 7: non-linear expression"),
    ("2*(x(r0) + 1)*x(r1) > 1", r"^spec: column 14: non-linear expression"),
    ("1 / x(r0) > 1", r"^spec: column 3: non-linear expression: division"),
    ("x(r0) / 0 > 1", r"^spec: column 7: division by zero"),
    ("x > 1", r"^spec: column 3: expected '\(' after signal name 'x' but found '>'$"),
    ("x(r0 > 1", r"^spec: column 6: expected '\)' but found '>'$"),
    ("x(r0) > 1 &", r"^spec: column 12: expected a number, a signal or '\(' but found end of input$"),
    ("(x(r0) > 1 & )", r"^spec: column 14: expected a number, a signal or '\(' but found '\)'$"),
    ("(x(r0) > 1", r"^spec: column 11: expected '\)' but found end of input$"),
    ("x(r0) > 1)", r"^spec: column 10: expected end of input but found '\)'$"),
    ("x(r0) > 1 > 2", r"^spec: column 11: expected end of input but found '>'$"),
    ("x(r0) == 1", r"^spec: column 7: unexpected character '='$"),
    ("x(r0) > 1 # comment", r"^spec: column 11: unexpected character '#'$"),
    ("", r"^spec: column 1: expected a number, a signal or '\(' but found end of input$"),
    ("G[0,1]", r"^spec: column 7: expected .* but found end of input$"),
    ("true U", r"^spec: column 7: expected .* but found end of input$"),
    ("x(r0, 1e999) > 0", r"^spec: column 1: signal x: argument 1: must be finite"),
    ("1e999 * x(r0) > 0", r"^spec: column 1: predicate: coefficient .* must be finite"),
    ("x(r0) >\n  1 &", r"^spec: line 2, column 6: expected"),
    # quoted names
    ('x("amr-01) > 0', r"^spec: column 3: unterminated string \(no closing '\"'\)$"),
    (r'x("a\q") > 0', r"^spec: column 5: bad escape '\\q' in a quoted name: unknown escape"),
    (r'x("a\u12") > 0', r"^spec: column 5: bad escape '\\u12' in a quoted name: '\\u' takes 4 hex digits"),
    (r'x("\U00110000") > 0', r"^spec: column 4: bad escape .*'\\U' takes 8 hex digits \(at most 0010ffff\)"),
    ('"amr-01" > 0', r"^spec: column 1: expected a number, a signal or '\(' but found '\"amr-01\"'$"),
    ('"x"(r0) > 0', r"^spec: column 1: expected a number, a signal or '\(' but found"),
    ('G["0",1] x(r0) > 0', r"^spec: column 3: expected a number or 'inf'"),
    # an unquoted name that is not an identifier: the error says how to write it
    ("reach(amr-01, 0.5)", r'^spec: column 10: expected \'\)\' but found \'-\' \(a name that is not an identifier '
     r'goes in double quotes, e\.g\. "amr-01"\)$'),
    ("reach(uav.2, 0.5)", r'^spec: column 10: .*e\.g\. "uav\.2"\)$'),
    ("clear(Turtle Bot 3, r1) > 0", r'^spec: column 14: expected \'\)\' but found \'Bot\' .*e\.g\. "Turtle Bot 3"\)$'),
    ("reach(ロボット1, 0.5)", r'^spec: column 7: unexpected character \'ロ\' \(.*e\.g\. "ロボット1"\)$'),
    ("x(r0 > 1)", r"^spec: column 6: expected '\)' but found '>'$"),   # no hint: not a name
]


@pytest.mark.parametrize("text, pattern", ERRORS)
def test_parse_errors(text, pattern):
    with pytest.raises(SpecError, match=pattern) as info:
        parse(text)
    assert "\n" not in str(info.value)


def test_parse_rejects_non_string():
    with pytest.raises(SpecError, match="expected a string"):
        parse(3)


def test_deep_nesting_is_a_spec_error():
    with pytest.raises(SpecError, match="nested too deeply"):
        parse("(" * 5000 + "x(r0) > 0" + ")" * 5000)


# ----------------------------------------------------------------------------
# Formula construction
# ----------------------------------------------------------------------------

CONSTRUCTION_ERRORS = [
    (lambda: Always(3, 1, a), r"0 <= a <= b"),
    (lambda: Eventually(-1, 1, a), r"0 <= a <= b"),
    (lambda: Until(INF, INF, a, b), r"lower bound must be finite"),
    (lambda: Always(0, math.nan, a), r"must be finite"),
    (lambda: Always("0", 1, a), r"expected a number"),
    (lambda: Always(0, 1, "x"), r"expected a Formula"),
    (lambda: And((a,)), r"at least 2 children"),
    (lambda: Or(()), r"at least 2 children"),
    (lambda: And((a, 3)), r"child 1: expected a Formula"),
    (lambda: Not(None), r"expected a Formula"),
    (lambda: Implies(a, 1), r"expected a Formula"),
    (lambda: Signal("G", ("r0",)), r"reserved word"),
    (lambda: Signal("1x", ()), r"must be an identifier"),
    (lambda: Signal("x", (b"r0",)), r"signal x: argument 0: expected a number, got bytes"),
    (lambda: Signal("x y", ("r0",)), r"must be an identifier"),
    (lambda: Signal("ロボット", ("r0",)), r"must be an identifier"),
    (lambda: Signal("x", (math.inf,)), r"must be finite"),
    (lambda: Signal("x", "r0"), r"args must be a tuple"),
    (lambda: Predicate(((X0, math.nan),), 0.0), r"must be finite"),
    (lambda: Predicate((("x", 1.0),), 0.0), r"expected a Signal"),
    (lambda: Predicate(((X0,),), 0.0), r"not a \(Signal, coefficient\) pair"),
    (lambda: Predicate((), math.inf), r"constant: must be finite"),
    (lambda: Predicate.of(X0, "==", 1.0), r"unknown comparison"),
    (lambda: Predicate.of("x", ">", 1.0), r"expected a Signal"),
]


@pytest.mark.parametrize("make, pattern", CONSTRUCTION_ERRORS)
def test_construction_errors(make, pattern):
    with pytest.raises(SpecError, match=pattern):
        make()


def test_normalization_and_hashing():
    assert Signal("x", ["r0", 1]) == Signal("x", ("r0", 1.0))
    assert Predicate(((X0, 1.0), (Y0, 0.0), (X0, 2.0)), -0.0) == Predicate(((X0, 3.0),), 0.0)
    assert Always(0, 1, a) == Always(0.0, 1.0, a)
    assert hash(Always(0, 1, a)) == hash(Always(0.0, 1.0, a))
    assert len({parse("G[0,1] x(r0) > 0"), Always(0, 1, ge(X0, 0)), Eventually(0, 1, ge(X0, 0))}) == 2
    with pytest.raises(Exception):
        Always(0, 1, a).a = 2.0  # frozen


def test_operators_build_the_tree():
    assert a & b == And((a, b))
    assert (a & b) & c == And((a, b, c))
    assert a & (b & c) == And((a, b, c))
    assert a | b | c == Or((a, b, c))
    assert ~a == Not(a)
    assert a.always(0, 5) == Always(0, 5, a)
    assert a.eventually() == Eventually(0, INF, a)
    assert a.until(b, 1, 2) == Until(1, 2, a, b)
    assert a.implies(b) == Implies(a, b)
    with pytest.raises(TypeError):
        a & 1


@pytest.mark.parametrize(
    "formula, text",
    [
        (Always(0, 30, ge(D01, 0.5)), "G[0, 30] (dist_inf(r0, r1) >= 0.5)"),
        (le(Y0, 1), "y(r0) <= 1"),
        (Predicate(((X0, 2.0), (Y1, -0.5)), 3.0), "2*x(r0) - 0.5*y(r1) >= -3"),
        (Predicate(((X0, -2.0), (Y1, 0.5)), 3.0), "2*x(r0) - 0.5*y(r1) <= 3"),
        (Predicate((), 1.5), "0 >= -1.5"),
        (Until(0, INF, TrueF(), FalseF()), "true U[0, inf] false"),
        (Not(And((a, b))), "!((a(r0) >= 0) & (b(r0) >= 0))"),
        (Implies(Implies(a, b), c), "((a(r0) >= 0) -> (b(r0) >= 0)) -> (c(r0) >= 0)"),
        (Eventually(0.25, 1e20, a), "F[0.25, 1e+20] (a(r0) >= 0)"),
    ],
)
def test_str(formula, text):
    assert str(formula) == text
    assert parse(text) == formula


def test_signals_and_robots():
    f = parse(
        "G[0,30](dist_inf(r0, r1) > 0.5) & F[0,60](reach(r2, 0.3)) "
        "& G(dist2(r3, r4, 1) > 1 | x(r5) + y(r5) > 0 | t() > 0 | k(7, r9) > 0)"
    )
    assert signals(f) == {
        D01,
        REACH2,
        Signal("dist2", ("r3", "r4", 1.0)),
        Signal("x", ("r5",)),
        Signal("y", ("r5",)),
        Signal("t", ()),
        Signal("k", (7.0, "r9")),
    }
    assert robots(f) == {"r0", "r1", "r2", "r3", "r4", "r5"}
    assert robots(TrueF()) == set()


# ----------------------------------------------------------------------------
# Round trip on random formulas
# ----------------------------------------------------------------------------

idents = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,6}", fullmatch=True)
names = idents.filter(lambda s: s not in RESERVED_WORDS)
finite = st.one_of(
    st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False),
    st.integers(-100, 100).map(float),
    st.sampled_from([0.1, 0.3, -0.5, 1e-300, 5e-324, 1.0, -1.0]),
)
# any string can be a signal argument (a robot name): identifiers, reserved words, and
# text with quotes, backslashes, spaces, control characters, non-ASCII letters, surrogates
str_args = st.one_of(
    idents,
    st.sampled_from(sorted(RESERVED_WORDS) + ["amr-01", "uav.2", "Turtle Bot 3", "ロボット1", "", '"', "\\",
                                              '\\"', '"\\', "a,b", "x)", "(", " ", "\n", "\t", "é", "\x00",
                                              "\ud800", "\U0001f916", "\u00a0", "r0 ", " r0"]),
    st.text(min_size=1, max_size=8),
    st.text(alphabet=st.characters(codec=None), min_size=1, max_size=8),
    st.text(alphabet=st.sampled_from(list('"\\ ,()[]-.:ab0\n')), min_size=1, max_size=8),
)
sigs = st.builds(Signal, names, st.lists(st.one_of(idents, str_args, finite), max_size=3).map(tuple))
preds = st.builds(Predicate, st.lists(st.tuples(sigs, finite), max_size=3).map(tuple), finite)
times = st.one_of(
    st.floats(0, 1e6, allow_nan=False),
    st.integers(0, 100).map(float),
    st.sampled_from([0.1, 0.3, 1e-9]),
)


@st.composite
def intervals(draw):
    lo = draw(times)
    if draw(st.booleans()):
        return lo, INF
    return lo, lo + draw(times)


@st.composite
def temporal(draw, kind, children):
    lo, hi = draw(intervals())
    if kind is Until:
        return Until(lo, hi, draw(children), draw(children))
    return kind(lo, hi, draw(children))


def extend(children):
    return st.one_of(
        st.builds(Not, children),
        st.builds(And, st.lists(children, min_size=2, max_size=3).map(tuple)),
        st.builds(Or, st.lists(children, min_size=2, max_size=3).map(tuple)),
        st.builds(Implies, children, children),
        temporal(Always, children),
        temporal(Eventually, children),
        temporal(Until, children),
    )


formulas = st.recursive(st.one_of(preds, st.just(TrueF()), st.just(FalseF())), extend, max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(formulas)
def test_round_trip(f):
    text = str(f)
    assert "\n" not in text
    g = parse(text)
    assert g == f
    assert hash(g) == hash(f)
    assert str(g) == text


@settings(max_examples=500, deadline=None)
@given(names, st.lists(st.one_of(str_args, finite), min_size=1, max_size=4))
def test_round_trip_of_any_robot_name(name, args):
    """Robot names are any strings: a signal prints so that it parses back to itself."""
    sig = Signal(name, tuple(args))
    text = str(sig)
    assert "\n" not in text and text.isprintable()
    for f in (Predicate.of(sig, ">", 0.5), Always(0, 60, Predicate.of(sig, ">", 0.5)) & Eventually(
            0, 60, Predicate(((Signal("reach", (args[0], 0.5)), 1.0),), 0.0))):
        assert parse(str(f)) == f
        assert str(parse(str(f))) == str(f)


@settings(max_examples=100, deadline=None)
@given(formulas)
def test_signals_are_those_of_the_text(f):
    assert isinstance(f, Formula)
    assert signals(parse(str(f))) == signals(f)
