"""Clearance kernels for the planners' rollout checks.

The low-level planners ask the same two questions thousands of times per
call, each on a small batch (a window of ~10 rollouts of ~30 samples): how
far is every sample from the static obstacles and the bounds
(:meth:`stlplan.geometry.World.clearance`), and how far from the moving
footprints of a constraint set (:meth:`stlplan.constraints.ConstraintSet.
clearance_grid`). In numpy each answer is a dozen array operations on
(B, K, S) temporaries, and numpy's per-call overhead dominates at these
sizes; here each is one loop without temporaries.

The formulas are those of :mod:`stlplan.geometry` (``box_signed_dist``,
``circle_signed_dist``, ``pair_clearance``), which stay the reference: the
tests compare both on random inputs. Polygons and moving obstacles are not
handled here (their callers keep the numpy path for them). Footprint pair
codes: :data:`stlplan.kernels.BOX_BOX`, ``DISC_DISC``, ``BOX_DISC``.
"""

import math

import numpy as np

from stlplan.kernels._define import inline_helper, kernel


@inline_helper
def _pair(dx, dy, code, s_i, s_j):  # pragma: no cover - compiled
    """Footprint clearance of two robots at offset (dx, dy) (``geometry.pair_clearance``)."""
    ax, ay = abs(dx), abs(dy)
    if code == 0:
        return max(ax, ay) - (s_i + s_j)
    if code == 1:
        return math.hypot(dx, dy) - s_i - s_j
    # box (half-width s_i) and disc (radius s_j), in either order: the caller passes the box first
    gx, gy = ax - s_i, ay - s_i
    g = max(gx, gy)
    if g > 0:
        return math.hypot(max(gx, 0.0), max(gy, 0.0)) - s_j
    return g - s_j


@kernel("void(f8[:, :, ::1], i8[::1], f8[:, :, ::1], b1[:, ::1], f8[::1], i8, f8, f8, f8[:, ::1])")
def grid_clearance(P, k, Q, act, margin, code, s_i, s_j, out):  # pragma: no cover - compiled
    """``out[b, s] = min(out[b, s], min_c clearance(P[b, s], Q[c, k[s]]) - margin[c])`` over the
    constraints c active at step ``k[s]`` (``act[c, k[s]]``).

    P (B, S, 2) positions; k (S,) time-step indices; Q (C, T, 2) the constraints' positions on the
    time grid; act (C, T) bool; margin (C,); out (B, S), updated in place. ``s_i``, ``s_j``: the
    footprint sizes in :func:`_pair`'s order (box first for ``BOX_DISC``).
    """
    B, S = P.shape[0], P.shape[1]
    C = Q.shape[0]
    for s in range(S):
        ks = k[s]
        for c in range(C):
            if not act[c, ks]:
                continue
            qx, qy, m = Q[c, ks, 0], Q[c, ks, 1], margin[c]
            for b in range(B):
                v = _pair(P[b, s, 0] - qx, P[b, s, 1] - qy, code, s_i, s_j) - m
                if v < out[b, s]:
                    out[b, s] = v
                elif v != v:  # a NaN position is never clear (numpy's form propagates the NaN)
                    out[b, s] = -math.inf


@kernel("f8[::1](f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], b1, f8, f8[::1], f8)")
def static_clearance(P, lo, hi, C, R, inf_norm, size, bounds, cap):  # pragma: no cover - compiled
    """Footprint clearance of points P (N, 2) to boxes [lo, hi] (M, 2), discs (C (L, 2), R (L,))
    and, when ``bounds`` has 4 entries, the inside of the bounds, clipped at ``cap``: (N,).

    ``inf_norm``: a box footprint (distances in the inf-norm), else a disc (2-norm). Without
    obstacles or bounds the value is ``cap`` (``inf`` for no cap)."""
    N = P.shape[0]
    out = np.empty(N)
    for n in range(N):
        x, y = P[n, 0], P[n, 1]
        if not (math.isfinite(x) and math.isfinite(y)):  # never clear (numpy's form gives NaN)
            out[n] = -math.inf
            continue
        best = math.inf
        for i in range(lo.shape[0]):
            dx = max(lo[i, 0] - x, x - hi[i, 0])
            dy = max(lo[i, 1] - y, y - hi[i, 1])
            inside = max(dx, dy)
            if inf_norm or inside <= 0:
                d = inside
            else:
                d = math.hypot(max(dx, 0.0), max(dy, 0.0))
            if d < best:
                best = d
        for i in range(R.shape[0]):
            ex, ey = x - C[i, 0], y - C[i, 1]
            r = R[i]
            e = math.hypot(ex, ey) - r
            if inf_norm and e > 0:
                a, b = abs(ex), abs(ey)
                h, l_ = max(a, b), min(a, b)
                d1 = h - r  # the square touches the disc with a face
                if d1 >= l_:
                    d = d1
                else:  # ... or with a corner
                    s = h + l_
                    disc = s * s - 2.0 * (h * h + l_ * l_ - r * r)
                    d = 0.5 * (s - math.sqrt(max(disc, 0.0)))
            else:
                d = e
            if d < best:
                best = d
        v = best - size
        if bounds.shape[0] == 4:
            bv = min(min(x - bounds[0], bounds[2] - x), min(y - bounds[1], bounds[3] - y)) - size
            if bv < v:
                v = bv
        out[n] = min(v, cap)
    return out
