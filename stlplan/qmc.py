"""Scrambled Sobol points: cBOT's space-filling samples of a planning window.

cBOT draws its window samples and CEI candidates from a scrambled Sobol set
in ``d`` dimensions (2 for one robot, ``2 k`` for a meta-robot of ``k``
members). The sequence is the standard one (Bratley and Fox, with Joe and
Kuo's direction numbers, the first coordinate the van der Corput sequence),
in Gray-code order, with 30 bits; the scramble is Matousek's linear matrix
scramble (a random lower-triangular binary matrix with unit diagonal per
coordinate, acting on the bits from the most significant down) followed by
a random digital shift. Both preserve the net property: the first ``2**m``
points of two coordinates put exactly one point into every elementary box
of area ``2**-m``.

The random bits are drawn from ``numpy.random.default_rng(seed)`` in the
order scipy's ``scipy.stats.qmc.Sobol(d, scramble=True, seed=seed)`` draws
them (the shift's bits, then the matrices), so the points are the ones that
scipy, which cBOT used before, gives for the same seed: the tests compare
both, scrambled and not. Importing ``scipy.stats`` takes about 0.6 s, more
than a small plan; this module needs numpy only.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .errors import ParameterError

__all__ = ["sobol", "scrambled_sobol", "MAX_DIMENSION"]

_BITS = 30

# Joe & Kuo's direction numbers for dimensions 2.. (s, a, m_1..m_s), the table scipy uses too
_JOE_KUO = (
    (1, 0, (1,)),
    (2, 1, (1, 3)),
    (3, 1, (1, 3, 1)),
    (3, 2, (1, 1, 1)),
    (4, 1, (1, 1, 3, 3)),
    (4, 4, (1, 3, 5, 13)),
    (5, 2, (1, 1, 5, 5, 17)),
    (5, 4, (1, 1, 5, 5, 5)),
    (5, 7, (1, 1, 7, 11, 19)),
    (5, 11, (1, 1, 5, 1, 1)),
    (5, 13, (1, 1, 1, 3, 11)),
    (5, 14, (1, 3, 5, 5, 31)),
    (6, 1, (1, 3, 3, 9, 7, 49)),
    (6, 13, (1, 1, 1, 15, 21, 21)),
    (6, 16, (1, 3, 1, 13, 27, 49)),
)

#: the most coordinates :func:`sobol` provides
MAX_DIMENSION = 1 + len(_JOE_KUO)


@functools.lru_cache(maxsize=None)
def _directions(d: int) -> np.ndarray:
    """Direction numbers (d, 30) as uint64 (bit 29 the most significant of a 30-bit coordinate)."""
    V = np.zeros((d, _BITS), np.uint64)
    V[0] = [1 << (_BITS - 1 - k) for k in range(_BITS)]
    for j in range(1, d):
        s, a, m = _JOE_KUO[j - 1]
        v = [0] * _BITS
        for k in range(min(s, _BITS)):
            v[k] = m[k] << (_BITS - 1 - k)
        for k in range(s, _BITS):
            x = v[k - s] ^ (v[k - s] >> s)
            for i in range(1, s):
                if (a >> (s - 1 - i)) & 1:
                    x ^= v[k - i]
            v[k] = x
        V[j] = v
    return V


@functools.lru_cache(maxsize=64)
def _gray_points(n: int, d: int) -> np.ndarray:
    """The first n points of the unscrambled sequence as 30-bit integers (n, d), Gray-code order
    (read-only, cached)."""
    if not 1 <= d <= MAX_DIMENSION:
        raise ParameterError(f"d: the Sobol points' dimension must be in 1..{MAX_DIMENSION}, got {d}")
    V = _directions(d)
    i = np.arange(n, dtype=np.uint64)
    g = i ^ (i >> np.uint64(1))
    X = np.zeros((n, d), np.uint64)
    for b in range(_BITS):
        on = ((g >> np.uint64(b)) & np.uint64(1)).astype(bool)
        X[on] ^= V[:, b]
    X.setflags(write=False)
    return X


def sobol(n: int, d: int) -> np.ndarray:
    """The first ``n`` points of the unscrambled Sobol sequence in [0, 1)^d, (n, d) floats."""
    return _gray_points(int(n), int(d)) * 2.0 ** -_BITS


@functools.lru_cache(maxsize=512)
def _scrambled_cached(n: int, d: int, seed: int) -> np.ndarray:
    m = max(1, int(math.ceil(math.log2(max(n, 2)))))
    X = _gray_points(1 << m, d)
    rng = np.random.default_rng(seed)
    shift_bits = rng.integers(0, 2, size=(d, _BITS), dtype=np.uint32)  # bit b (from the bottom) of each shift
    L = np.tril(rng.integers(0, 2, size=(d, _BITS, _BITS), dtype=np.uint32))  # [dim, k, j]: bits from the top
    L[:, np.arange(_BITS), np.arange(_BITS)] = 1
    top = np.uint64(1) << np.arange(_BITS - 1, -1, -1, dtype=np.uint64)  # value of bit k from the top
    # the scramble is linear: output = xor, over the input bits j that are set, of column j of L
    cols = (L.astype(np.uint64) * top[None, :, None]).sum(axis=1).astype(np.uint64)  # (d, j)
    Y = np.zeros_like(X)
    for j in range(_BITS):
        Y ^= np.where((X & top[j]) != 0, cols[None, :, j], np.uint64(0))
    shift = (shift_bits.astype(np.uint64) << np.arange(_BITS, dtype=np.uint64)[None, :]).sum(axis=1)
    Y ^= shift.astype(np.uint64)[None, :]
    U = Y[:n] * 2.0 ** -_BITS
    U.setflags(write=False)
    return U


def scrambled_sobol(n: int, d: int, seed: int) -> np.ndarray:
    """``n`` scrambled Sobol points in [0, 1)^d (read-only, cached per ``(n, d, seed)``): the first n of
    the ``2**ceil(log2 n)`` points of one scramble drawn from ``seed`` (module docstring), i.e.
    ``scipy.stats.qmc.Sobol(d, seed=seed).random_base2(m)[:n]``."""
    return _scrambled_cached(int(n), int(d), int(seed))
