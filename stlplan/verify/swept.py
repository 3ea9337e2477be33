"""Elementwise swept-volume geometry of the verifier: a segment against a square (Liang-Barsky), its
distance to the origin in the inf- and 2-norm, swept squares, and obstacle shapes packed for the exact
tests (:class:`_Shape`)."""

from __future__ import annotations

import math

import numpy as np
import shapely

from ..geometry import box_signed_dist, circle_signed_dist, segments_signed_dist
from ..model import BoxObstacle, CircleObstacle


def _slab(d0: np.ndarray, u: np.ndarray, W: np.ndarray):
    """Does the segment ``d0 + s u`` (s in [0, 1]) meet the closed square ``[-W, W]^2``?

    Liang-Barsky clipping, elementwise over rows.  Returns ``(hit, s_in)``
    with ``s_in`` the first parameter inside (meaningful where ``hit``).
    """
    lo = np.zeros(len(d0))
    hi = np.ones(len(d0))
    for ax in (0, 1):
        p, q = d0[:, ax], u[:, ax]
        moving = q != 0
        qs = np.where(moving, q, 1.0)
        a = (-W - p) / qs
        b = (W - p) / qs
        inside = np.abs(p) <= W
        t0 = np.where(moving, np.minimum(a, b), np.where(inside, -np.inf, np.inf))
        t1 = np.where(moving, np.maximum(a, b), np.where(inside, np.inf, -np.inf))
        lo = np.maximum(lo, t0)
        hi = np.minimum(hi, t1)
    return lo <= hi, lo


def _seg_origin_inf(d0: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``min_s ||d0 + s u||_inf`` over s in [0, 1], elementwise (exact)."""
    dx, dy, ux, uy = d0[:, 0], d0[:, 1], u[:, 0], u[:, 1]
    best = np.maximum(np.abs(dx), np.abs(dy))
    end = np.maximum(np.abs(dx + ux), np.abs(dy + uy))
    best = np.minimum(best, end)
    for num, den in ((-dx, ux), (-dy, uy), (dy - dx, ux - uy), (-(dx + dy), ux + uy)):
        ok = den != 0
        s = np.clip(np.where(ok, num / np.where(ok, den, 1.0), 0.0), 0.0, 1.0)
        best = np.minimum(best, np.maximum(np.abs(dx + s * ux), np.abs(dy + s * uy)))
    return best


def _seg_origin_2(d0: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``min_s ||d0 + s u||_2`` over s in [0, 1], elementwise (exact)."""
    uu = np.sum(u * u, axis=1)
    ok = uu > 0
    s = np.clip(np.where(ok, -np.sum(d0 * u, axis=1) / np.where(ok, uu, 1.0), 0.0), 0.0, 1.0)
    r = d0 + s[:, None] * u
    return np.hypot(r[:, 0], r[:, 1])


def _lines(A: np.ndarray, B: np.ndarray):
    return shapely.linestrings(np.stack([A, B], axis=1))


_CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def _swept_squares(A: np.ndarray, B: np.ndarray, w: np.ndarray):
    """Convex hulls of the squares of half-width ``w`` at ``A`` and ``B``."""
    c = _CORNERS[None, :, :] * np.asarray(w, float).reshape(-1, 1, 1)
    pts = np.concatenate([A[:, None, :] + c, B[:, None, :] + c], axis=1)
    return shapely.convex_hull(shapely.multipoints(pts))


class _Shape:
    """An obstacle shape packed for the exact tests (static, or a moving one at the origin)."""

    def __init__(self, ob):
        self.ob = ob
        if isinstance(ob, CircleObstacle):
            self.kind = "circle"
            self.c = np.asarray(ob.center, float)
            self.R = float(ob.radius)
            self.geom = shapely.Point(self.c)
            self.bbox = np.r_[self.c - self.R, self.c + self.R]
        else:
            self.kind = "box" if isinstance(ob, BoxObstacle) else "polygon"
            if isinstance(ob, BoxObstacle):
                (x0, y0), (x1, y1) = ob.lo, ob.hi
                self.geom = shapely.box(x0, y0, x1, y1)
            else:
                self.geom = shapely.Polygon(ob.vertices())
            self.V = np.asarray(ob.vertices(), float)
            self.Vn = np.roll(self.V, -1, axis=0)
            self.bbox = np.r_[self.V.min(axis=0), self.V.max(axis=0)]
            shapely.prepare(self.geom)

    def describe(self) -> str:
        if self.kind == "circle":
            return f"circle at ({self.c[0]:g}, {self.c[1]:g})"
        c = 0.5 * (self.bbox[:2] + self.bbox[2:])
        return f"{self.kind} at ({c[0]:g}, {c[1]:g})"

    def hits(self, A, B, shape: str, w: np.ndarray) -> np.ndarray:
        """Does the footprint of half-size ``w`` swept along A->B meet the shape (closed)?"""
        w = np.broadcast_to(np.asarray(w, float), (len(A),))
        if shape == "box":
            H = _swept_squares(A, B, w)
            if self.kind == "circle":
                return shapely.distance(H, self.geom) <= self.R
            return shapely.intersects(H, self.geom)
        L = _lines(A, B)
        if self.kind == "circle":
            return shapely.distance(L, self.geom) <= self.R + w
        return shapely.distance(L, self.geom) <= w

    def seg_distance(self, A, B, norm: str) -> np.ndarray:
        """Exact minimum distance in ``norm`` from the segments A->B to the shape (0 inside)."""
        if self.kind == "circle":
            if norm == "2":
                return np.maximum(_seg_origin_2(A - self.c, B - A) - self.R, 0.0)
            return self._circle_inf(A, B)
        inter = shapely.intersects(_lines(A, B), self.geom)
        dA = segments_signed_dist(A, self.V, self.Vn, norm).min(axis=1)
        dB = segments_signed_dist(B, self.V, self.Vn, norm).min(axis=1)
        dV = segments_signed_dist(self.V, A, B, norm).min(axis=0)
        # two segments that do not cross are closest at an endpoint of one of them
        return np.where(inter, 0.0, np.minimum(np.minimum(dA, dB), dV))

    def _circle_inf(self, A, B) -> np.ndarray:
        """inf-norm distance from segments to the disc: a convex function along the segment."""
        C, R = self.c[None, :], np.array([self.R])

        def f(s):
            P = A + s[:, None] * (B - A)
            return np.maximum(circle_signed_dist(P, C, R, "inf")[:, 0], 0.0)

        lo = np.zeros(len(A))
        hi = np.ones(len(A))
        g = 0.5 * (math.sqrt(5.0) - 1.0)
        x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1, f2 = f(x1), f(x2)
        for _ in range(64):
            left = f1 <= f2
            hi = np.where(left, x2, hi)
            lo = np.where(left, lo, x1)
            nx1 = hi - g * (hi - lo)
            nx2 = lo + g * (hi - lo)
            x1n = np.where(left, nx1, x2)
            x2n = np.where(left, x1, nx2)
            f1n = np.where(left, f(nx1), f2)
            f2n = np.where(left, f1, f(nx2))
            x1, x2, f1, f2 = x1n, x2n, f1n, f2n
        return np.minimum.reduce([f(np.zeros(len(A))), f(np.ones(len(A))), f1, f2])

    def point_signed(self, P, norm: str) -> np.ndarray:
        """Signed distance of points to the shape in ``norm``."""
        if self.kind == "circle":
            return circle_signed_dist(P, self.c[None], np.array([self.R]), norm)[:, 0]
        if self.kind == "box":
            return box_signed_dist(P, self.bbox[None, :2], self.bbox[None, 2:], norm)[:, 0]
        d = segments_signed_dist(P, self.V, self.Vn, norm).min(axis=1)
        return np.where(shapely.contains_xy(self.geom, P[:, 0], P[:, 1]), -d, d)


def _min_signed(shapes: list, P: np.ndarray, norm: str) -> np.ndarray:
    """Signed distance of points (N, 2) to the nearest of the shapes: (N,)."""
    out = np.full(len(P), np.inf)
    boxes = [s for s in shapes if s.kind == "box"]
    circles = [s for s in shapes if s.kind == "circle"]
    if boxes:
        lo = np.array([s.bbox[:2] for s in boxes])
        hi = np.array([s.bbox[2:] for s in boxes])
        out = np.minimum(out, box_signed_dist(P, lo, hi, norm).min(axis=1))
    if circles:
        C = np.array([s.c for s in circles])
        R = np.array([s.R for s in circles])
        out = np.minimum(out, circle_signed_dist(P, C, R, norm).min(axis=1))
    for s in shapes:
        if s.kind == "polygon":
            out = np.minimum(out, s.point_signed(P, norm))
    return out
