"""Tests of discrete-time STL robustness, including a cross-check with rtamt."""

import logging
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlplan.errors import SpecError
from stlplan.stl import (
    Always,
    And,
    Eventually,
    FalseF,
    Implies,
    Not,
    Or,
    Predicate,
    Signal,
    TrueF,
    Until,
    horizon_steps,
    interval_steps,
    parse,
    robustness,
    robustness_at_zero,
)

INF = math.inf
X = Signal("x", ("r0",))
Y = Signal("y", ("r0",))
Z = Signal("z", ("r0",))

# Signals of the hand-computed table
#   k :  0   1   2   3   4
#   x :  1   3  -2   5   4
#   y :  2   0  -2   4   6
HAND_X = [1.0, 3.0, -2.0, 5.0, 4.0]
HAND_Y = [2.0, 0.0, -2.0, 4.0, 6.0]


def resolver(**arrays):
    table = {Signal(name, ("r0",)): np.asarray(v, dtype=float) for name, v in arrays.items()}
    return table.__getitem__


HAND_CASES = [
    # predicate: x itself
    ("x(r0) >= 0", 1.0, [1, 3, -2, 5, 4]),
    # 2 - x
    ("x(r0) < 2", 1.0, [1, -1, 4, -3, -2]),
    # x - 0.5 y + 3:  1-1+3, 3-0+3, -2+1+3, 5-2+3, 4-3+3
    ("x(r0) - 0.5*y(r0) + 3 >= 0", 1.0, [3, 6, 2, 6, 4]),
    # constants
    ("true", 1.0, [INF] * 5),
    ("false", 1.0, [-INF] * 5),
    # not: -x
    ("!(x(r0) >= 0)", 1.0, [-1, -3, 2, -5, -4]),
    # and / or of x and 2 - x = [1,-1,4,-3,-2]
    ("x(r0) >= 0 & x(r0) < 2", 1.0, [1, -1, -2, -3, -2]),
    ("x(r0) >= 0 | x(r0) < 2", 1.0, [1, 3, 4, 5, 4]),
    # implies: max(-x, x - 4) = max([-1,-3,2,-5,-4], [-3,-1,-6,1,0])
    ("x(r0) >= 0 -> x(r0) >= 4", 1.0, [-1, -1, 2, 1, 0]),
    # G[0,2]: min(1,3,-2), min(3,-2,5), min(-2,5,4), min(5,4), min(4)
    ("G[0,2] x(r0) >= 0", 1.0, [-2, -2, -2, 4, 4]),
    # F[1,2]: max(3,-2), max(-2,5), max(5,4), max(4), empty window
    ("F[1,2] x(r0) >= 0", 1.0, [3, 5, 5, 4, -INF]),
    # G[3,4]: min(5,4), min(4), then empty windows
    ("G[3,4] x(r0) >= 0", 1.0, [4, 4, INF, INF, INF]),
    # unbounded G / F: suffix min / max
    ("G x(r0) >= 0", 1.0, [-2, -2, -2, 4, 4]),
    ("F x(r0) >= 0", 1.0, [5, 5, 5, 5, 4]),
    # F[0,1] of G[0,1] x = F[0,1] [1,-2,-2,4,4]
    ("F[0,1] G[0,1] x(r0) >= 0", 1.0, [1, -2, 4, 4, 4]),
    # dt = 0.1: [0, 0.3] is 4 samples; 0.3/0.1 must count as 3 steps
    ("G[0,0.3] x(r0) >= 0", 0.1, [-2, -2, -2, 4, 4]),
    ("F[0.3,0.3] x(r0) >= 0", 0.1, [5, 4, -INF, -INF, -INF]),
    # [0.05, 0.08] holds no sample of the 0.1 grid: empty window
    ("G[0.05,0.08] x(r0) >= 0", 0.1, [INF] * 5),
    ("F[0.05,0.08] x(r0) >= 0", 0.1, [-INF] * 5),
    # until with phi = x = [1,3,-2,5,4], psi = x - 4 = [-3,-1,-6,1,0]
    # k=0: max(min(-3,1), min(-1,1,3), min(-6,..)) = -1
    # k=1: max(min(-1,3), min(-6,..), min(1,3,-2,5)) = -1
    # k=2: max(-6, min(1,-2,5), min(0,-2,5,4)) = -2
    # k=3: max(min(1,5), min(0,5,4)) = 1;   k=4: min(0,4) = 0
    ("x(r0) >= 0 U[0,2] x(r0) >= 4", 1.0, [-1, -1, -2, 1, 0]),
    # k=0: max(min(-1,1,3), -6) = -1;  k=1: max(-6, min(1,3,-2,5)) = -2
    # k=2: max(min(1,-2,5), min(0,-2,5,4)) = -2;  k=3: min(0,5,4) = 0;  k=4: empty
    ("x(r0) >= 0 U[1,2] x(r0) >= 4", 1.0, [-1, -2, -2, 0, -INF]),
    ("x(r0) >= 0 U x(r0) >= 4", 1.0, [-1, -1, -2, 1, 0]),
    # the left operand counts at k' too: phi = y = [2,0,-2,4,6], psi = x
    # k=0: max(min(1,2), min(3,2,0)) = 1; k=1: max(min(3,0), min(-2,0,-2)) = 0
    # k=2: max(min(-2,-2), min(5,-2,4)) = -2; k=3: max(min(5,4), min(4,4,6)) = 4; k=4: 4
    ("y(r0) >= 0 U[0,1] x(r0) >= 0", 1.0, [1, 0, -2, 4, 4]),
]


@pytest.mark.parametrize("text, dt, expected", HAND_CASES)
def test_hand_computed(text, dt, expected):
    rho = robustness(parse(text), resolver(x=HAND_X, y=HAND_Y), 5, dt)
    assert rho.shape == (5,)
    np.testing.assert_array_equal(rho, np.array(expected, dtype=float))
    assert robustness_at_zero(parse(text), resolver(x=HAND_X, y=HAND_Y), 5, dt) == expected[0]


@pytest.mark.parametrize(
    "a, b, dt, lo, hi",
    [
        (0.0, 0.3, 0.1, 0, 3),
        (0.3, 0.7, 0.1, 3, 7),
        (0.7, 1.3, 0.1, 7, 13),
        (0.05, 0.08, 0.1, 1, 0),
        (0.0, INF, 0.1, 0, INF),
        (2.0, 5.0, 1.0, 2, 5),
        (2.5, 5.5, 1.0, 3, 5),
        (1.0, 1.0, 0.2, 5, 5),
    ],
)
def test_interval_steps(a, b, dt, lo, hi):
    assert interval_steps(a, b, dt) == (lo, hi)


def test_horizon_steps():
    assert horizon_steps(parse("x(r0) > 0"), 1.0) == 0
    assert horizon_steps(parse("G[0,3] F[1,2] x(r0) > 0"), 1.0) == 5
    assert horizon_steps(parse("x(r0) > 0 U[0,0.5] G[0,0.2] y(r0) > 0"), 0.1) == 7
    assert horizon_steps(parse("F x(r0) > 0"), 1.0) == INF


def test_resolver_called_once_per_signal():
    calls = []

    def resolve(sig):
        calls.append(sig)
        return np.arange(6.0)

    f = parse("G[0,2](x(r0) > 1) & F[0,3](x(r0) + y(r0) < 4) | x(r0) U[0,1] Signal_2(r0, 3) > 0")
    robustness(f, resolve, 6, 1.0)
    assert sorted(map(str, calls)) == ["Signal_2(r0, 3)", "x(r0)", "y(r0)"]


def test_resolver_may_be_a_mapping():
    data = {X: np.array(HAND_X)}
    np.testing.assert_array_equal(robustness(parse("x(r0) > 1"), data, 5, 1.0), np.array(HAND_X) - 1)
    with pytest.raises(SpecError, match=r"signal y\(r0\): unknown to the resolver"):
        robustness(parse("y(r0) > 1"), data, 5, 1.0)


def test_output_is_a_fresh_writable_array():
    f = parse("x(r0) > 0")
    rho = robustness(f, resolver(x=HAND_X), 5, 1.0)
    rho[0] = 99.0
    assert robustness(f, resolver(x=HAND_X), 5, 1.0)[0] == 1.0


def _raising_resolver(sig):
    raise KeyError(sig)


@pytest.mark.parametrize(
    "resolve, n, dt, pattern",
    [
        (lambda s: np.zeros(4), 5, 1.0, r"shape \(4,\), expected \(5,\)"),
        (lambda s: np.zeros((5, 1)), 5, 1.0, r"shape \(5, 1\)"),
        (lambda s: [0, 1, math.nan, 0, 0], 5, 1.0, r"value nan at step 2 is not finite"),
        (lambda s: [0, 1, 0, math.inf, 0], 5, 1.0, r"value inf at step 3 is not finite"),
        (lambda s: None, 5, 1.0, r"returned None"),
        (lambda s: ["a"] * 5, 5, 1.0, r"non-numeric"),
        (_raising_resolver, 5, 1.0, r"signal x\(r0\): unknown to the resolver"),
        ("not callable", 5, 1.0, r"resolve: expected a callable"),
        (lambda s: np.zeros(5), 0, 1.0, r"at least 1 sample"),
        (lambda s: np.zeros(5), 5.0, 1.0, r"n: expected an integer"),
        (lambda s: np.zeros(5), 5, 0.0, r"dt: must be a positive"),
        (lambda s: np.zeros(5), 5, math.inf, r"dt: must be a positive"),
        (lambda s: np.zeros(5), 5, "0.1", r"dt: expected a number"),
    ],
)
def test_robustness_errors(resolve, n, dt, pattern):
    with pytest.raises(SpecError, match=pattern):
        robustness(parse("x(r0) > 0"), resolve, n, dt)


def test_robustness_rejects_non_formula():
    with pytest.raises(SpecError, match="expected a Formula"):
        robustness("x(r0) > 0", lambda s: np.zeros(3), 3, 1.0)


# ----------------------------------------------------------------------------
# Naive reference (straight from the definitions, Python loops)
# ----------------------------------------------------------------------------


def naive(f, data, dt):
    """Reference robustness: data maps Signal -> list, loops over every step."""
    n = len(next(iter(data.values())))

    def steps(a, b):
        return interval_steps(a, b, dt)

    memo = {}

    def rho(g, k):
        key = (id(g), k)
        if key not in memo:
            memo[key] = rho_def(g, k)
        return memo[key]

    def rho_def(g, k):
        if isinstance(g, Predicate):
            return g.const + sum(c * data[s][k] for s, c in g.coeffs)
        if isinstance(g, TrueF):
            return INF
        if isinstance(g, FalseF):
            return -INF
        if isinstance(g, Not):
            return -rho(g.child, k)
        if isinstance(g, And):
            return min(rho(c, k) for c in g.children)
        if isinstance(g, Or):
            return max(rho(c, k) for c in g.children)
        if isinstance(g, Implies):
            return max(-rho(g.left, k), rho(g.right, k))
        lo, hi = steps(g.a, g.b)
        window = [j for j in range(k + lo, n) if j <= k + hi]
        if isinstance(g, Always):
            return min((rho(g.child, j) for j in window), default=INF)
        if isinstance(g, Eventually):
            return max((rho(g.child, j) for j in window), default=-INF)
        best = -INF
        for j in window:
            left = min(rho(g.left, i) for i in range(k, j + 1))
            best = max(best, min(rho(g.right, j), left))
        return best

    return np.array([rho(f, k) for k in range(n)])


# ----------------------------------------------------------------------------
# Random formulas over x, y, z with integer-step bounds (also used for rtamt)
# ----------------------------------------------------------------------------

COEFS = [-2.0, -1.0, -0.5, 0.5, 1.0, 2.0]


@st.composite
def predicates(draw):
    chosen = draw(st.lists(st.sampled_from([X, Y, Z]), min_size=1, max_size=3, unique=True))
    terms = tuple((s, draw(st.sampled_from(COEFS))) for s in chosen)
    return Predicate(terms, draw(st.integers(-6, 6)) / 2.0)


@st.composite
def stl_formulas(draw, depth, dt, root=False):
    if depth == 0 or (not root and draw(st.integers(0, 4)) == 0):
        return draw(predicates())
    kind = draw(st.sampled_from(["not", "and", "or", "implies", "G", "F", "U"]))
    sub = stl_formulas(depth - 1, dt)
    if kind == "not":
        return Not(draw(sub))
    if kind in ("and", "or"):
        kids = tuple(draw(st.lists(sub, min_size=2, max_size=3)))
        return And(kids) if kind == "and" else Or(kids)
    if kind == "implies":
        return Implies(draw(sub), draw(sub))
    lo = draw(st.integers(0, 5))
    hi = lo + draw(st.integers(0, 6))
    a = lo * dt if dt == 1.0 else lo / 10
    b = INF if draw(st.integers(0, 5)) == 0 else (hi * dt if dt == 1.0 else hi / 10)
    if kind == "G":
        return Always(a, b, draw(sub))
    if kind == "F":
        return Eventually(a, b, draw(sub))
    return Until(a, b, draw(sub), draw(sub))


@st.composite
def cases(draw):
    dt = draw(st.sampled_from([0.1, 1.0]))
    f = draw(stl_formulas(4, dt, root=True))
    n = draw(st.integers(20, 60))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    data = {s: np.round(rng.uniform(-5, 5, n), 1) for s in (X, Y, Z)}
    return f, dt, n, data


@settings(max_examples=150, deadline=None)
@given(cases())
def test_matches_naive_reference(case):
    f, dt, n, data = case
    ours = robustness(f, data.__getitem__, n, dt)
    np.testing.assert_allclose(ours, naive(f, data, dt), rtol=1e-12, atol=1e-12)


# ----------------------------------------------------------------------------
# rtamt cross-check
# ----------------------------------------------------------------------------

RT_NAMES = {X: "x", Y: "y", Z: "z"}


def _rt_num(v):
    return repr(v)


def _rt_bounds(lo, hi, dt):
    if dt == 1.0:
        return f"[{int(lo)},{int(hi)}]"
    return f"[{_rt_num(lo)},{_rt_num(hi)}]"


def to_rtamt(g, dt):
    """rtamt text of ``g``, fully parenthesized.

    Our Until holds the left operand on [k, k'] (both ends), rtamt's on
    [k, k'): ``phi U psi`` is sent as ``phi until (phi and psi)``.  rtamt has
    no ``[a, inf)`` interval, so ``G[a,inf] f`` is sent as
    ``always[a,a] (always f)`` (same for F), and ``phi U[a,inf] psi`` as
    ``always[0,a] phi and eventually[a,a] (phi until (phi and psi))``.
    """
    if isinstance(g, Predicate):
        terms = " + ".join(f"({_rt_num(c)} * {RT_NAMES[s]})" for s, c in g.coeffs)
        return f"(({terms} + ({_rt_num(g.const)})) >= 0)"
    if isinstance(g, Not):
        return f"(not {to_rtamt(g.child, dt)})"
    if isinstance(g, And):
        return "(" + " and ".join(to_rtamt(c, dt) for c in g.children) + ")"
    if isinstance(g, Or):
        return "(" + " or ".join(to_rtamt(c, dt) for c in g.children) + ")"
    if isinstance(g, Implies):
        return f"({to_rtamt(g.left, dt)} implies {to_rtamt(g.right, dt)})"
    if isinstance(g, (Always, Eventually)):
        op = "always" if isinstance(g, Always) else "eventually"
        child = to_rtamt(g.child, dt)
        if not math.isinf(g.b):
            return f"({op}{_rt_bounds(g.a, g.b, dt)} {child})"
        if g.a == 0:
            return f"({op} {child})"
        return f"({op}{_rt_bounds(g.a, g.a, dt)} ({op} {child}))"
    if isinstance(g, Until):
        left = to_rtamt(g.left, dt)
        right = to_rtamt(g.right, dt)
        if not math.isinf(g.b):
            return f"({left} until{_rt_bounds(g.a, g.b, dt)} ({left} and {right}))"
        unbounded = f"({left} until ({left} and {right}))"
        if g.a == 0:
            return unbounded
        a = _rt_bounds(0, g.a, dt)
        aa = _rt_bounds(g.a, g.a, dt)
        return f"((always{a} {left}) and (eventually{aa} {unbounded}))"
    raise AssertionError(f"no rtamt translation for {g!r}")


@pytest.fixture(scope="module")
def rtamt():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return pytest.importorskip("rtamt")


def rtamt_robustness(rtamt, f, dt, n, data):
    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            spec = rtamt.StlDiscreteTimeSpecification()
            for name in ("x", "y", "z", "out"):
                spec.declare_var(name, "float")
            spec.spec = "out = " + to_rtamt(f, dt)
            spec.set_sampling_period(dt, "s", 0.1)
            spec.parse()
            trace = {"time": [k * dt for k in range(n)]}
            trace.update({RT_NAMES[s]: data[s].tolist() for s in (X, Y, Z)})
            out = spec.evaluate(trace)
    finally:
        root.setLevel(level)
    return np.array([v for _, v in out], dtype=float)


def test_rtamt_until_left_operand_convention(rtamt):
    """Documents the one semantic difference: rtamt's Until omits phi at k'."""
    phi = Predicate(((X, 1.0),), 0.0)
    psi = Predicate(((Y, 1.0),), 0.0)
    data = {X: np.array([5.0, -10.0, 3.0]), Y: np.array([0.0, 7.0, 1.0]), Z: np.zeros(3)}
    ours = robustness(Until(1, 1, phi, psi), data.__getitem__, 3, 1.0)
    np.testing.assert_array_equal(ours, [-10.0, -10.0, -INF])  # min(psi(1), phi(0), phi(1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = rtamt.StlDiscreteTimeSpecification()
        for name in ("x", "y", "out"):
            spec.declare_var(name, "float")
        spec.spec = "out = (x >= 0) until[1,1] (y >= 0)"
        spec.set_sampling_period(1.0, "s", 0.1)
        spec.parse()
        raw = spec.evaluate({"time": [0.0, 1.0, 2.0], "x": data[X].tolist(), "y": data[Y].tolist()})
    np.testing.assert_array_equal([v for _, v in raw], [5.0, -10.0, -INF])  # min(psi(k+1), phi(k))


@settings(max_examples=250, deadline=None)
@given(cases())
def test_matches_rtamt(rtamt, case):
    f, dt, n, data = case
    ours = robustness(f, data.__getitem__, n, dt)
    theirs = rtamt_robustness(rtamt, f, dt, n, data)
    # rtamt 0.4.10 cuts windows at the end of the trace like we do, so every
    # step is compared, trace ends included.
    assert theirs.shape == (n,)
    np.testing.assert_allclose(ours[0], theirs[0], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-9)


# ----------------------------------------------------------------------------
# Performance sanity (no timing assertions)
# ----------------------------------------------------------------------------


def _naive_window(x, lo, hi, fn, pad):
    n = len(x)
    out = np.empty(n)
    for k in range(n):
        win = x[k + lo : min(k + hi, n - 1) + 1]
        out[k] = fn(win) if win.size else pad
    return out


def test_large_bounded_always_is_correct():
    rng = np.random.default_rng(7)
    big = rng.normal(size=100_000)
    f = parse("G[0,50] x(r0) > 0")
    rho = robustness(f, lambda s: big, big.size, 1.0)
    # reference: vectorized windows on the full trace, a Python loop on a slice
    from numpy.lib.stride_tricks import sliding_window_view

    padded = np.concatenate([big, np.full(50, np.inf)])
    np.testing.assert_array_equal(rho, sliding_window_view(padded, 51).min(axis=1)[: big.size])
    np.testing.assert_array_equal(rho[-300:], _naive_window(big, 0, 50, np.min, INF)[-300:])
    small = big[:2000]
    np.testing.assert_array_equal(
        robustness(parse("F[3,50] x(r0) > 0"), lambda s: small, small.size, 1.0),
        _naive_window(small, 3, 50, np.max, -INF),
    )


def test_large_until_is_correct():
    rng = np.random.default_rng(8)
    n = 100_000
    xs, ys = rng.normal(size=n), rng.normal(size=n)
    data = {X: xs, Y: ys}
    f = parse("x(r0) > -1 U[2,40] y(r0) > 1")
    rho = robustness(f, data.__getitem__, n, 1.0)
    assert rho.shape == (n,)
    m = 400
    head = {X: xs[:m], Y: ys[:m]}
    # the first m-40 steps only see the first m samples
    np.testing.assert_array_equal(rho[: m - 40], naive(f, head, 1.0)[: m - 40])
    np.testing.assert_array_equal(robustness(f, head.__getitem__, m, 1.0), naive(f, head, 1.0))
