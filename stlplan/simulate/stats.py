"""Statistics over Monte-Carlo runs: Wilson score intervals and quantile summaries."""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np

from ..errors import ParameterError

__all__ = ["wilson_interval", "proportion", "quantiles", "QUANTILES"]

#: the quantiles reported for every distribution (fractions)
QUANTILES = (0.5, 0.9, 0.95, 0.99)


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (Wilson 1927).

    ``p = k / n``, ``z`` the standard normal quantile of ``(1 + confidence) / 2``:
    ``(p + z^2 / 2n -+ z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)``. Unlike the normal
    (Wald) interval it stays inside [0, 1] and does not collapse to a point at ``k = 0`` or
    ``k = n`` (200 runs without a failure: [0.981, 1] at 95 %).

    Returns
    -------
    (low, high) : floats in [0, 1]; (0, 1) for ``n = 0``.
    """
    if n < 0 or successes < 0 or successes > n:
        raise ParameterError(f"successes: must be in [0, n], got {successes} of {n}")
    if not 0 < confidence < 1:
        raise ParameterError(f"confidence: must be between 0 and 1, got {confidence!r}")
    if n == 0:
        return 0.0, 1.0
    z = NormalDist().inv_cdf(0.5 + 0.5 * confidence)
    p = successes / n
    den = 1.0 + z * z / n
    mid = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo = 0.0 if successes == 0 else max(0.0, (mid - half) / den)
    hi = 1.0 if successes == n else min(1.0, (mid + half) / den)
    return lo, hi


def proportion(flags, confidence: float) -> dict:
    """``{"p", "k", "n", "ci": [low, high]}`` of boolean ``flags`` (n,)."""
    flags = np.asarray(flags, bool)
    k, n = int(flags.sum()), int(flags.size)
    lo, hi = wilson_interval(k, n, confidence)
    return {"p": k / n if n else float("nan"), "k": k, "n": n, "ci": [lo, hi]}


def quantiles(values) -> dict:
    """``{"min", "p50", "p90", "p95", "p99", "max", "mean"}`` of finite ``values`` (empty: {})."""
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    if not v.size:
        return {}
    q = np.quantile(v, QUANTILES)
    out = {"min": float(v.min())}
    out.update({f"p{round(100 * f)}": float(x) for f, x in zip(QUANTILES, q)})
    out.update(max=float(v.max()), mean=float(v.mean()))
    return out
