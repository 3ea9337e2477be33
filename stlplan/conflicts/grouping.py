"""Interval grouping: flagged samples and steps of the pairs into maximal runs, the conflicts."""

from __future__ import annotations

import numpy as np

from .conflict import Conflict
from .pairs import _pair_params, _step_minima

_SEG_TOL = 1e-12


def _bad(v: np.ndarray, mode: str) -> np.ndarray:
    return v < 0.0 if mode == "stl" else v <= 0.0


def _elements(mu: np.ndarray, seg: np.ndarray | None, mode: str):
    """Interleaved flags/values (..., 2S) for samples 0..S-1 and steps 0..S-1.

    ``mu`` (..., S+1) samples (the last one only closes the last step);
    ``seg`` (..., S) exact step minima (None: samples only). Element ``2k`` is
    sample k, ``2k + 1`` the step from k to k+1. A step is on when both its
    ends are (it lies inside a run), or when it crosses while both ends are
    clear (a between-samples conflict).
    """
    s = _bad(mu, mode)
    S = mu.shape[-1] - 1
    F = np.zeros(mu.shape[:-1] + (2 * S,), dtype=bool)
    V = np.empty(mu.shape[:-1] + (2 * S,))
    F[..., 0::2] = s[..., :S]
    V[..., 0::2] = mu[..., :S]
    inside = s[..., :S] & s[..., 1:]
    if seg is None:
        F[..., 1::2] = inside
        V[..., 1::2] = np.minimum(mu[..., :S], mu[..., 1:])
    else:
        # a crossing shallower than _SEG_TOL between two clear samples is rounding, not a conflict
        F[..., 1::2] = inside | (_bad(seg + _SEG_TOL, mode) & ~s[..., :S] & ~s[..., 1:])
        V[..., 1::2] = seg
    return F, V


def _runs(pair: np.ndarray, g: np.ndarray, v: np.ndarray, t: np.ndarray, n_robots: int) -> list[Conflict]:
    """Maximal runs of consecutive flagged elements per pair -> conflicts.

    pair (E,) codes ``i * N + j``; g (E,) global element indices; v (E,) values.
    """
    if len(g) == 0:
        return []
    o = np.lexsort((g, pair))
    pair, g, v = pair[o], g[o], v[o]
    new = np.r_[True, (pair[1:] != pair[:-1]) | (g[1:] != g[:-1] + 1)]
    st = np.flatnonzero(new)
    en = np.r_[st[1:], len(g)] - 1
    rob = np.minimum.reduceat(v, st)
    gs, ge = g[st], g[en]
    ts = t[gs // 2]
    te = t[np.where(ge % 2 == 1, ge // 2 + 1, ge // 2)]
    out = []
    for p, a, b, r in zip(pair[st].tolist(), ts.tolist(), te.tolist(), rob.tolist()):
        out.append(Conflict(p // n_robots, p % n_robots, a, b, r))
    return out


def _pair_elements_1(mu: np.ndarray, Pi: np.ndarray, Pj: np.ndarray, robots, i: int, j: int, eps: float,
                     mode: str, between: bool):
    """Flagged (g, v) of one pair over the full grid (mu (n,))."""
    n = len(mu)
    if n == 1:
        s = _bad(mu, mode)
        return np.flatnonzero(s) * 2, mu[s]
    seg = None
    if between:
        kind, sb, r, off, _ = _pair_params(robots, np.array([i]), np.array([j]), eps)
        D = (Pi - Pj)[None]
        seg = _step_minima(D, _suspect(mu[None], D, kind, mode), kind, sb, r, off)[0]
    F, V = _elements(mu, seg, mode)
    # the last sample
    last = _bad(mu[-1:], mode)
    g = np.flatnonzero(F)
    v = V[g]
    if last[0]:
        g = np.r_[g, 2 * (n - 1)]
        v = np.r_[v, mu[-1]]
    return g, v


def _suspect(mu: np.ndarray, D: np.ndarray, kind: np.ndarray, mode: str) -> np.ndarray:
    """Steps whose exact minimum may be flagged: (mu_k + mu_{k+1} - |step|) / 2 below zero.

    The clearance is 1-Lipschitz in the inf-norm (boxes) or the 2-norm, which
    bounds it from below along the step. (M, S+1) and (M, S+1, 2) -> (M, S).
    """
    E = D[:, 1:] - D[:, :-1]
    ax, ay = np.abs(E[..., 0]), np.abs(E[..., 1])
    step = np.where((kind == 0)[:, None], np.maximum(ax, ay), np.hypot(ax, ay))
    lb = 0.5 * (mu[:, :-1] + mu[:, 1:] - step) - 1e-12 * (1.0 + step)
    return _bad(lb, mode)
