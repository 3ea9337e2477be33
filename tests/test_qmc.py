"""Sobol points (stlplan.qmc) against scipy.stats.qmc, unscrambled and scrambled; the net property; caching."""

import warnings

import numpy as np
import pytest
from scipy.stats import qmc

from stlplan.qmc import MAX_DIMENSION, scrambled_sobol, sobol


def _scipy(d, m, **kw):
    """scipy's first 2**m Sobol points in d dimensions, its warnings silenced (about balance properties, and
    any about the legacy ``seed`` keyword: stlplan's points are those of ``seed=s``; ``rng=s`` differs)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        return qmc.Sobol(d, **kw).random_base2(m)


@pytest.mark.parametrize("d", range(1, MAX_DIMENSION + 1))
def test_unscrambled_sequence_is_scipys(d):
    ref = _scipy(d, 10, scramble=False)
    assert np.array_equal(sobol(1024, d), ref)
    assert np.array_equal(sobol(37, d), ref[:37])  # any prefix of the same sequence


@pytest.mark.parametrize("n, d, seed", [(1, 1, 0), (2, 2, 0), (3, 2, 1), (16, 2, 7), (17, 2, 7), (100, 2, 12345),
                                        (64, 4, 3), (50, 6, 99), (255, 8, 2 ** 31 - 1), (256, 16, 5),
                                        (1000, 3, 42), (8, MAX_DIMENSION, 0)])
def test_scrambled_points_are_scipys(n, d, seed):
    m = max(1, int(np.ceil(np.log2(max(n, 2)))))
    ref = _scipy(d, m, scramble=True, seed=seed)[:n]
    U = scrambled_sobol(n, d, seed)
    assert U.shape == (n, d) and np.array_equal(U, ref)
    assert np.all((U >= 0) & (U < 1))


def test_scrambles_differ_between_seeds_and_from_the_sequence():
    a, b = scrambled_sobol(64, 2, 0), scrambled_sobol(64, 2, 1)
    assert not np.array_equal(a, b) and not np.array_equal(a, sobol(64, 2))


@pytest.mark.parametrize("points", [lambda m: sobol(2 ** m, 3), lambda m: scrambled_sobol(2 ** m, 3, 11),
                                    lambda m: scrambled_sobol(2 ** m, 5, 2024)],
                         ids=["unscrambled", "scrambled", "scrambled-5d"])
@pytest.mark.parametrize("m", [1, 4, 7, 10])
def test_net_property_in_two_coordinates(points, m):
    """The first 2**m points put exactly one point into every elementary box [a 2^-k, (a+1) 2^-k) x
    [b 2^-(m-k), (b+1) 2^-(m-k)) of area 2^-m, for every k = 0..m."""
    U = points(m)[:, :2]
    assert len(U) == 2 ** m
    for k in range(m + 1):
        i = np.floor(U[:, 0] * 2 ** k).astype(int)
        j = np.floor(U[:, 1] * 2 ** (m - k)).astype(int)
        counts = np.bincount(i * 2 ** (m - k) + j, minlength=2 ** m)
        assert np.all(counts == 1), (k, counts.max())


def test_scrambled_points_are_cached_read_only():
    a = scrambled_sobol(40, 3, 8)
    assert a is scrambled_sobol(40, 3, 8) and a is scrambled_sobol(40.0, 3, np.int64(8))
    assert not a.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        a[0, 0] = 0.5


def test_unscrambled_points_are_a_fresh_array_each_call():
    u = sobol(40, 3)
    assert u.flags.writeable and u is not sobol(40, 3)
    u[:] = 0.5
    assert np.array_equal(sobol(40, 3), _scipy(3, 6, scramble=False)[:40])  # the cache is not written through


@pytest.mark.parametrize("d", [0, -1, MAX_DIMENSION + 1, 100])
def test_dimensions_outside_the_table_are_refused(d):
    with pytest.raises(ValueError, match="dimension"):
        sobol(8, d)
    with pytest.raises(ValueError, match="dimension"):
        scrambled_sobol(8, d, 0)
