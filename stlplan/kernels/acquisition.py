"""Constrained expected improvement of cBOT's candidates (:func:`stlplan.gp.constrained_ei`).

CEI on ~140 candidates with a few constraint models is a handful of numpy
calls per window, and the normal distribution function comes from
``scipy.special.ndtr``, whose import alone costs about 0.2 s of every new
process; here both are one loop, with the same formulas: ``EI = (best - mu)
Phi(z) + sigma phi(z)`` clipped at 0 (its ``sigma -> 0`` limit ``max(best -
mu, 0)`` where ``sigma <= tiny``), ``PoF = prod_k Phi(-mu_k / sigma_k)`` (the
indicator ``mu_k <= 0`` where ``sigma_k <= tiny``), CEI their product, or PoF
alone without an incumbent. ``Phi`` is written as cephes' ``ndtr`` writes it
(``erf`` near 0, ``erfc`` in the tails). The functions of
:mod:`stlplan.gp.acquisition` are the reference the tests compare with.
"""

import math

import numpy as np

from stlplan.kernels._define import inline_helper, kernel

_SQRT1_2 = 1.0 / math.sqrt(2.0)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


@inline_helper
def _ndtr(a):  # pragma: no cover - compiled
    x = a * _SQRT1_2
    z = abs(x)
    if z < _SQRT1_2:
        return 0.5 + 0.5 * math.erf(x)
    y = 0.5 * math.erfc(z)
    return 1.0 - y if x > 0 else y


@inline_helper
def _pof(mu, sd, p, first, tiny):  # pragma: no cover - compiled
    v = 1.0
    for k in range(first, mu.shape[1]):
        if sd[p, k] > tiny:
            v *= _ndtr(-mu[p, k] / sd[p, k])
        elif mu[p, k] > 0.0:
            v = 0.0
    return v


@kernel("f8[::1](f8[:, ::1], f8[:, ::1], i8, f8)")
def feasibility(mu, sd, first, tiny):  # pragma: no cover - compiled
    """PoF of m candidates over the constraint columns ``first..`` of mu, sd (m, q) -> (m,)."""
    m = mu.shape[0]
    out = np.empty(m)
    for p in range(m):
        out[p] = _pof(mu, sd, p, first, tiny)
    return out


@kernel("f8[::1](f8[:, ::1], f8[:, ::1], b1, f8, f8)")
def constrained_ei(mu, sd, has_best, best, tiny):  # pragma: no cover - compiled
    """CEI of m candidates: column 0 of mu, sd (m, 1 + K) the objective, the others the constraints; without
    an incumbent (``has_best`` False) the probability of feasibility alone -> (m,)."""
    m = mu.shape[0]
    out = np.empty(m)
    for p in range(m):
        pof = _pof(mu, sd, p, 1, tiny)
        if not has_best:
            out[p] = pof
            continue
        imp = best - mu[p, 0]
        s = sd[p, 0]
        if s > tiny:
            z = imp / s
            ei = imp * _ndtr(z) + s * math.exp(-0.5 * z * z) * _INV_SQRT_2PI
        else:
            ei = imp
        out[p] = max(ei, 0.0) * pof
    return out
