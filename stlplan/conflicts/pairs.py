"""One pair of robots: the safety formula and its robustness ``mu``, and the exact minimum of the
clearance between samples."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..geometry import pair_clearance
from ..model import Robot
from ..stl.formula import Always, Or, Predicate, Signal

__all__ = ["pair_safety_formula", "pair_robustness", "segment_min_clearance"]


# --------------------------------------------------------------------------- the pair specification
def _pair_kind(ri: Robot, rj: Robot) -> str:
    return "box" if ri.shape == "box" and rj.shape == "box" else "clear"


def _d_min(ri: Robot, rj: Robot, eps: float) -> float:
    """Separation the box-pair predicate demands: s_i + s_j + 2 eps."""
    return ri.size + rj.size + 2.0 * eps


def pair_safety_formula(ri: Robot, rj: Robot, epsilon: float, T: float = math.inf):
    """The pairwise safety monitor phi_ij and the signals it is fed.

    Returns
    -------
    formula : ``G[0,T](...)`` as in the module docstring.
    signals : list of Signal, the monitored state ``[t, x_i, y_i, x_j, y_j]``
        (plus ``clear(i, j)`` when the pair is not two boxes), in the order
        :meth:`Monitor.add_sample` takes them.
    """
    t = Signal("t", ())
    xi, yi = Signal("x", (ri.name,)), Signal("y", (ri.name,))
    xj, yj = Signal("x", (rj.name,)), Signal("y", (rj.name,))
    sigs = [t, xi, yi, xj, yj]
    T = float(T)
    if _pair_kind(ri, rj) == "box":
        d = _d_min(ri, rj, epsilon)
        preds = tuple(Predicate(((a, 1.0), (b, -1.0)), -d) for a, b in ((xi, xj), (xj, xi), (yi, yj), (yj, yi)))
        return Always(0.0, T, Or(preds)), sigs
    c = Signal("clear", (ri.name, rj.name))
    sigs.append(c)
    return Always(0.0, T, Predicate(((c, 1.0),), -2.0 * epsilon)), sigs


def _box_mu(Pi: np.ndarray, Pj: np.ndarray, d) -> np.ndarray:
    """Predicate-level robustness of the box pair, same arithmetic as the STL evaluator.

    ``max`` over the four predicates ``(-d + a) - b``; ``d`` scalar or (M, 1).
    """
    nd = -np.asarray(d, dtype=float)
    xi, yi, xj, yj = Pi[..., 0], Pi[..., 1], Pj[..., 0], Pj[..., 1]
    out = (nd + xi) - xj
    np.maximum(out, (nd + xj) - xi, out=out)
    np.maximum(out, (nd + yi) - yj, out=out)
    np.maximum(out, (nd + yj) - yi, out=out)
    return out


def pair_robustness(Pi: np.ndarray, Pj: np.ndarray, ri: Robot, rj: Robot, epsilon: float) -> np.ndarray:
    """``mu`` of robots ``ri``, ``rj`` at positions Pi, Pj (..., 2) -> (...)."""
    Pi = np.asarray(Pi, dtype=float)
    Pj = np.asarray(Pj, dtype=float)
    if _pair_kind(ri, rj) == "box":
        return _box_mu(Pi, Pj, _d_min(ri, rj, epsilon))
    return (-2.0 * epsilon) + pair_clearance(Pi, Pj, ri.shape, ri.size, rj.shape, rj.size)


# --------------------------------------------------------------------------- between samples
def _rel_clear(D: np.ndarray, kind: np.ndarray, sb: np.ndarray, r: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Clearance-minus-margin of relative positions D (K, 2), per-entry parameters (K,).

    kind 0: two boxes (``||D||_inf - off``); 1: two discs (``||D||_2 - off``);
    2: box of half-width ``sb`` and disc of radius ``r`` (``pair_clearance - off``).
    ``off`` is the total the clearance is compared with.
    """
    dx, dy = np.abs(D[..., 0]), np.abs(D[..., 1])
    out = np.maximum(dx, dy)
    m1 = kind == 1
    if m1.any():
        out = np.where(m1, np.hypot(dx, dy), out)
    m2 = kind == 2
    if m2.any():
        gx, gy = dx - sb, dy - sb
        gm = np.maximum(gx, gy)
        gap = np.where(gm > 0, np.hypot(np.maximum(gx, 0.0), np.maximum(gy, 0.0)), gm) - r
        out = np.where(m2, gap, out)
    return out - off


def segment_min_clearance(D0: np.ndarray, D1: np.ndarray, kind: np.ndarray, sb: np.ndarray, r: np.ndarray,
                          off: np.ndarray) -> np.ndarray:
    """Exact minimum over tau in [0, 1] of the clearance of ``D0 + tau (D1 - D0)``.

    Parameters
    ----------
    D0, D1 : (K, 2) relative positions at the two ends of K steps.
    kind, sb, r, off : (K,) per step, as in :func:`_rel_clear`.

    Returns
    -------
    (K,)

    Notes
    -----
    The clearance is a convex function of the relative position (a norm, or
    the signed distance to a square) and piecewise smooth along the segment,
    so its minimum is at an end, at a kink (``d_x = 0``, ``d_y = 0``,
    ``d_x = +-d_y``, ``d_x = +-s``, ``d_y = +-s``) or where the segment is
    closest to the origin or to a corner ``(+-s, +-s)``. All those tau are
    evaluated and the least value kept.
    """
    E = D1 - D0
    ex, ey = E[..., 0], E[..., 1]
    ax, ay = D0[..., 0], D0[..., 1]
    cands = [np.zeros_like(ax), np.ones_like(ax)]
    with np.errstate(divide="ignore", invalid="ignore"):
        cands += [-ax / ex, -ay / ey, (ay - ax) / (ex - ey), -(ax + ay) / (ex + ey)]
        ee = ex * ex + ey * ey
        mix = kind == 2
        if (kind == 1).any() or mix.any():
            cands.append(-(ax * ex + ay * ey) / ee)
        if mix.any():
            for cx, cy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                cands.append(((cx * sb - ax) * ex + (cy * sb - ay) * ey) / ee)
            cands += [(sb - ax) / ex, (-sb - ax) / ex, (sb - ay) / ey, (-sb - ay) / ey]
    best = np.full(ax.shape, np.inf)
    for tau in cands:
        tau = np.clip(np.nan_to_num(tau, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
        np.minimum(best, _rel_clear(D0 + tau[..., None] * E, kind, sb, r, off), out=best)
    return best


def _step_minima(D: np.ndarray, sus: np.ndarray, kind, sb, r, off) -> np.ndarray:
    """Exact step minima (M, S) where ``sus`` (M, S) holds, +inf elsewhere; D (M, S+1, 2)."""
    seg = np.full(sus.shape, np.inf)
    rows, cols = np.nonzero(sus)
    if len(rows):
        seg[rows, cols] = segment_min_clearance(D[rows, cols], D[rows, cols + 1], kind[rows], sb[rows], r[rows],
                                                off[rows])
    return seg


def _pair_params(robots: Sequence[Robot], I: np.ndarray, J: np.ndarray, eps: float):
    """Per-pair (kind, sb, r, off, d) arrays for rows (I, J)."""
    shape = np.array([r.shape == "box" for r in robots])
    size = np.array([r.size for r in robots], dtype=float)
    bi, bj = shape[I], shape[J]
    kind = np.where(bi & bj, 0, np.where(~bi & ~bj, 1, 2))
    d = size[I] + size[J] + 2.0 * eps  # same order as _d_min
    sb = np.where(bi, size[I], size[J])
    r = np.where(bi, size[J], size[I])
    # box-box: ||D||_inf - d; disc-disc: ||D||_2 - (r_i + r_j + 2 eps); mixed: (gap - r) - 2 eps
    off = np.where(kind == 2, 2.0 * eps, d)
    return kind, sb, r, off, d
