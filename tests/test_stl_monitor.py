"""Tests of the incremental STL monitor."""

import math

import numpy as np
import pytest

from stlplan.errors import SpecError
from stlplan.stl import Monitor, Signal, parse, robustness, violation_intervals

D = Signal("dist_inf", ("r0", "r1"))
X = Signal("x", ("r0",))
Y = Signal("y", ("r0",))

FORMULAS = [
    "G[0,10](dist_inf(r0, r1) - 0.5 > 0)",
    "F[1,3] x(r0) > 1 & G[0,2] y(r0) < 2",
    "x(r0) > 0 U[1,4] y(r0) > 1",
    "G (x(r0) > -2 -> F[0,2] y(r0) > 0)",
    "!(x(r0) + y(r0) < 1) | dist_inf(r0, r1) >= 0.2",
]


def _batch(formula, data, dt):
    cols = {s: data[:, i] for i, s in enumerate((D, X, Y))}
    return robustness(formula, cols.__getitem__, data.shape[0], dt)


@pytest.mark.parametrize("text", FORMULAS)
@pytest.mark.parametrize("dt", [0.5, 1.0])
def test_one_by_one_equals_batch(text, dt):
    f = parse(text)
    rng = np.random.default_rng(3)
    data = np.round(rng.uniform(-3, 3, size=(150, 3)), 2)
    mon = Monitor(f, [D, X, Y], dt)
    for k in range(data.shape[0]):
        if k % 2:
            mon.add_sample(data[k])
        else:
            mon.add_sample({D: data[k, 0], X: data[k, 1], Y: data[k, 2]})
        if k % 7 == 0 or k < 5:
            np.testing.assert_array_equal(mon.robustness(), _batch(f, data[: k + 1], dt))
    np.testing.assert_array_equal(mon.robustness(), _batch(f, data, dt))
    assert len(mon) == mon.n_samples == 150
    assert mon.robustness_at(0) == _batch(f, data, dt)[0]
    assert mon.robustness_at(-1) == _batch(f, data, dt)[-1]

    blocks = Monitor(f, [D, X, Y], dt)
    for lo, hi in [(0, 1), (1, 40), (40, 40), (40, 150)]:
        blocks.add_samples(data[lo:hi])
        if hi:
            np.testing.assert_array_equal(blocks.robustness(), _batch(f, data[:hi], dt))


def test_default_signal_order_and_extra_signals():
    f = parse("x(r0) - y(r0) > 0")
    mon = Monitor(f, None, 1.0)
    assert mon.signals == (X, Y)
    mon.add_sample([3.0, 1.0])
    assert mon.robustness().tolist() == [2.0]
    extra = Monitor(f, [Y, D, X], 1.0)
    extra.add_sample({X: 3.0, Y: 1.0, D: 7.0})
    assert extra.robustness().tolist() == [2.0]
    assert extra.pointwise(parse("dist_inf(r0, r1) > 1")).tolist() == [6.0]


def test_empty_monitor():
    mon = Monitor(parse("x(r0) > 0"), [X], 1.0)
    assert mon.robustness().shape == (0,)
    assert mon.violations() == []
    with pytest.raises(SpecError, match="outside the 0 samples"):
        mon.robustness_at(0)


def test_lazy_recompute_and_copies():
    mon = Monitor(parse("G[0,2] x(r0) > 0"), [X], 1.0)
    mon.add_samples([[1.0], [2.0], [3.0]])
    first = mon.robustness()
    assert mon._evaluator is not None
    cached = mon._evaluator
    first[0] = -99.0  # the caller's copy
    assert mon.robustness().tolist() == [1.0, 2.0, 3.0]
    assert mon._evaluator is cached  # nothing new arrived: no recompute
    mon.add_sample([-1.0])
    assert mon._evaluator is None
    assert mon.robustness().tolist() == [1.0, -1.0, -1.0, -1.0]


def test_pointwise_conflicts():
    # G[0,10](dist_inf(r0,r1) - 0.5 > 0) fed separations; margin = d - 0.5
    f = parse("G[0,10](dist_inf(r0, r1) - 0.5 > 0)")
    mon = Monitor(f, [D], 1.0)
    d = [1.0, 0.2, 0.3, 2.0, 0.5, 0.1, 0.9, 0.4]
    mon.add_samples(np.array(d)[:, None])
    np.testing.assert_allclose(mon.pointwise(), np.array(d) - 0.5)
    assert mon.violations(pointwise=True) == [(1, 2), (5, 5), (7, 7)]
    # the whole formula is a running minimum: violated from step 0 on
    assert mon.violations() == [(0, 7)]
    assert mon.violations(subformula=parse("dist_inf(r0, r1) > 0.35")) == [(1, 2), (5, 5)]
    assert mon.violations(0.45, pointwise=True) == [(1, 2), (4, 7)]


def test_pointwise_strips_nested_leading_temporal_operators():
    mon = Monitor(parse("G[0,5] F[0,1] x(r0) > 1"), [X], 1.0)
    mon.add_samples([[0.0], [3.0]])
    assert mon.pointwise().tolist() == [-1.0, 2.0]
    mon2 = Monitor(parse("G[0,5] x(r0) > 1 & F y(r0) > 0"), [X, Y], 1.0)
    mon2.add_samples([[0.0, 1.0]])
    assert mon2.pointwise().tolist() == mon2.robustness().tolist()  # root is And: unchanged


@pytest.mark.parametrize(
    "values, threshold, expected",
    [
        ([], 0.0, []),
        ([1, 2, 3], 0.0, []),
        ([-1, -2, -3], 0.0, [(0, 2)]),
        ([-1, 1, -1], 0.0, [(0, 0), (2, 2)]),
        ([1, -1, -1, 1, 1, -1, -1, -1], 0.0, [(1, 2), (5, 7)]),
        ([0, 0, -1e-12], 0.0, [(2, 2)]),
        ([1, 2, 3, 2, 1], 2.5, [(0, 1), (3, 4)]),
        ([-math.inf, math.inf, -math.inf], 0.0, [(0, 0), (2, 2)]),
    ],
)
def test_violation_intervals(values, threshold, expected):
    assert violation_intervals(values, threshold) == expected


def test_violation_intervals_errors():
    with pytest.raises(SpecError, match="1-D"):
        violation_intervals([[1.0]])
    with pytest.raises(SpecError, match="NaN"):
        violation_intervals([1.0], math.nan)


def test_settled():
    mon = Monitor(parse("F[0,3] x(r0) > 0"), [X], 1.0)
    mon.add_samples(np.zeros((2, 1)))
    assert mon.settled() == 0
    mon.add_samples(np.zeros((8, 1)))
    assert mon.settled() == 7  # steps 0..6 have complete windows [k, k+3]
    unbounded = Monitor(parse("F x(r0) > 0"), [X], 1.0)
    unbounded.add_samples(np.zeros((8, 1)))
    assert unbounded.settled() == 0


def test_settled_values_do_not_change():
    f = parse("x(r0) > 0 U[0,3] F[1,2] y(r0) > 0")
    rng = np.random.default_rng(5)
    data = rng.normal(size=(60, 2))
    mon = Monitor(f, [X, Y], 1.0)
    mon.add_samples(data[:30])
    k = mon.settled()
    assert k == 30 - 5
    early = mon.robustness()[:k]
    mon.add_samples(data[30:])
    np.testing.assert_array_equal(mon.robustness()[:k], early)


@pytest.mark.parametrize(
    "make, pattern",
    [
        (lambda: Monitor("x(r0) > 0", [X], 1.0), r"expected a Formula"),
        (lambda: Monitor(parse("x(r0) > y(r0)"), [X], 1.0), r"not in the list: y\(r0\)"),
        (lambda: Monitor(parse("x(r0) > 0"), [X, X], 1.0), r"listed twice"),
        (lambda: Monitor(parse("x(r0) > 0"), ["x"], 1.0), r"signals\[0\] is a str"),
        (lambda: Monitor(parse("x(r0) > 0"), X, 1.0), r"must be a list"),
        (lambda: Monitor(parse("x(r0) > 0"), [X], 0.0), r"dt: must be a positive"),
    ],
)
def test_constructor_errors(make, pattern):
    with pytest.raises(SpecError, match=pattern):
        make()


@pytest.mark.parametrize(
    "feed, pattern",
    [
        (lambda m: m.add_sample([1.0]), r"expected 2 values, got shape \(1,\)"),
        (lambda m: m.add_sample({X: 1.0}), r"missing values for y\(r0\)"),
        (lambda m: m.add_sample({X: 1.0, Y: 2.0, D: 3.0}), r"dist_inf\(r0, r1\) is not monitored"),
        (lambda m: m.add_sample({X: "a", Y: 2.0}), r"value of x\(r0\) must be a number"),
        (lambda m: m.add_sample([1.0, math.nan]), r"value nan of signal y\(r0\) at step 0"),
        (lambda m: m.add_sample(["a", 1.0]), r"must be numbers"),
        (lambda m: m.add_samples([1.0, 2.0]), r"expected shape \(m, 2\), got \(2,\)"),
        (lambda m: m.add_samples(np.zeros((3, 3))), r"expected shape \(m, 2\)"),
        (lambda m: m.add_samples([[0.0, 0.0], [math.inf, 0.0]]), r"value inf of signal x\(r0\) at step 1"),
        (lambda m: m.robustness_at(5), r"step 5 is outside"),
        (lambda m: m.robustness_at(1.0), r"must be an integer"),
        (lambda m: m.pointwise(parse("z(r0) > 0")), r"not monitored: z\(r0\)"),
    ],
)
def test_feed_errors(feed, pattern):
    mon = Monitor(parse("x(r0) > y(r0)"), [X, Y], 1.0)
    with pytest.raises(SpecError, match=pattern):
        feed(mon)
    assert len(mon) == 0  # a rejected sample is not stored


def test_large_block_growth():
    mon = Monitor(parse("G[0,50] x(r0) > 0"), [X], 0.1)
    rng = np.random.default_rng(1)
    data = rng.normal(size=(20_000, 1))
    for chunk in np.array_split(data, 13):
        mon.add_samples(chunk)
    np.testing.assert_array_equal(
        mon.robustness(), robustness(parse("G[0,50] x(r0) > 0"), lambda s: data[:, 0], 20_000, 0.1)
    )
