"""Vectorized geometry: signed clearance of footprints, shortest-path lower bounds.

Conventions
-----------
A ``box`` footprint of half-width ``s`` at ``p`` is ``{q : ||q - p||_inf <= s}``
(the paper's B_s(p)); its clearance to a set O is ``dist_inf(p, O) - s``. A
``disc`` footprint of radius ``r`` has clearance ``dist_2(p, O) - r``. Signed:
negative inside (penetration depth in that norm, exact for boxes). Two robots'
clearance is ``||p - q||_inf - s_i - s_j`` for two boxes, ``||p - q||_2 - r_i -
r_j`` for two discs, and the Euclidean gap between disc and box for a mix.

All functions take many positions at once, ``P`` shaped (N, 2), and return (N,).
"""

from __future__ import annotations

import math

import numpy as np

from . import kernels
from .model import BoxObstacle, CircleObstacle, PolygonObstacle, Scenario

__all__ = [
    "World",
    "free_cells",
    "pair_clearance",
    "path_speed",
    "segment_speeds",
    "box_signed_dist",
    "circle_signed_dist",
    "segments_signed_dist",
    "shortest_path_length",
    "footprint_polygon",
    "obstacle_polygon",
]

_NO_BOUNDS = np.zeros(0)  # the clearance kernel's "no bounds"


# --------------------------------------------------------------------------- primitives
def box_signed_dist(P: np.ndarray, lo: np.ndarray, hi: np.ndarray, norm: str) -> np.ndarray:
    """Signed distance from points P (N,2) to boxes [lo, hi] (M,2) -> (N, M)."""
    d = np.maximum(lo[None, :, :] - P[:, None, :], P[:, None, :] - hi[None, :, :])  # (N,M,2) per-axis
    inside = np.max(d, axis=2)
    if norm == "inf":
        return inside
    out = np.hypot(np.maximum(d[..., 0], 0.0), np.maximum(d[..., 1], 0.0))
    return np.where(inside > 0, out, inside)


def circle_signed_dist(P: np.ndarray, C: np.ndarray, R: np.ndarray, norm: str) -> np.ndarray:
    """Signed distance from points (N,2) to discs (centers C (M,2), radii R (M,)) -> (N, M).

    For ``norm='inf'`` outside a disc: the half-width d of the smallest square
    around p that touches the disc (closed form), inside: Euclidean depth.
    """
    D = P[:, None, :] - C[None, :, :]
    e = np.hypot(D[..., 0], D[..., 1]) - R[None, :]
    if norm == "2":
        return e
    a = np.abs(D[..., 0])
    b = np.abs(D[..., 1])
    hi_ = np.maximum(a, b)
    lo_ = np.minimum(a, b)
    Rb = np.broadcast_to(R[None, :], a.shape)
    d1 = hi_ - Rb  # square touches the disc with one face (valid when d1 >= lo_)
    s = hi_ + lo_
    disc = s * s - 2.0 * (hi_ * hi_ + lo_ * lo_ - Rb * Rb)
    d2 = 0.5 * (s - np.sqrt(np.maximum(disc, 0.0)))  # touches with a corner
    d = np.where(d1 >= lo_, d1, d2)
    return np.where(e > 0, d, e)


def segments_signed_dist(P: np.ndarray, A: np.ndarray, B: np.ndarray, norm: str) -> np.ndarray:
    """Unsigned distance from points (N,2) to segments A->B (E,2) -> (N, E)."""
    D = P[:, None, :] - A[None, :, :]  # (N,E,2)
    Ev = (B - A)[None, :, :]
    if norm == "2":
        den = np.maximum(np.sum(Ev * Ev, axis=2), 1e-300)
        t = np.clip(np.sum(D * Ev, axis=2) / den, 0.0, 1.0)
        R = D - t[..., None] * Ev
        return np.hypot(R[..., 0], R[..., 1])
    dx, dy = D[..., 0], D[..., 1]
    ex, ey = np.broadcast_to(Ev[..., 0], dx.shape), np.broadcast_to(Ev[..., 1], dy.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        cands = [np.zeros_like(dx), np.ones_like(dx), (dx - dy) / (ex - ey), (dx + dy) / (ex + ey),
                 dx / ex, dy / ey]
    best = np.full(dx.shape, np.inf)
    for t in cands:
        t = np.clip(np.nan_to_num(t, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
        best = np.minimum(best, np.maximum(np.abs(dx - t * ex), np.abs(dy - t * ey)))
    return best


def pair_clearance(P, Q, shape_i: str, s_i: float, shape_j: str, s_j: float) -> np.ndarray:
    """Clearance between two robots' footprints at positions P, Q (N,2) -> (N,)."""
    D = np.asarray(P, float) - np.asarray(Q, float)
    if shape_i == "box" and shape_j == "box":
        # two-operand maximum: much faster than a reduction over a last axis of length 2
        return np.maximum(np.abs(D[..., 0]), np.abs(D[..., 1])) - (s_i + s_j)
    if shape_i == "disc" and shape_j == "disc":
        return np.hypot(D[..., 0], D[..., 1]) - s_i - s_j
    s_box, r = (s_i, s_j) if shape_i == "box" else (s_j, s_i)
    g = np.abs(D) - s_box
    out = np.hypot(np.maximum(g[..., 0], 0.0), np.maximum(g[..., 1], 0.0))
    return np.where(np.max(g, axis=-1) > 0, out, np.max(g, axis=-1)) - r


# --------------------------------------------------------------------------- world
def segment_speeds(t, xy) -> np.ndarray:
    """Speeds (2-norm) of the pieces of a piecewise-linear path through ``xy`` at times ``t``: (n-1,),
    0 for a piece of no duration."""
    t, xy = np.asarray(t, float), np.asarray(xy, float).reshape(-1, 2)
    h = np.diff(t)
    d = np.hypot(*np.diff(xy, axis=0).T)
    return np.where(h > 0, d / np.where(h > 0, h, 1.0), 0.0)


def path_speed(t, xy) -> float:
    """Fastest speed (2-norm) of a piecewise-linear path through positions ``xy`` at times ``t``."""
    v = segment_speeds(t, xy)
    return float(v.max()) if len(v) else 0.0


def _near_filter(P: np.ndarray, near: float | None):
    """``keep(lo, hi)``: the obstacles (bounding boxes lo, hi (M, 2)) within ``near`` of the points'
    bounding box, as a mask; all of them (a full slice) without ``near`` or points."""
    if near is None or not len(P):
        return lambda lo, hi: slice(None)
    plo = P.min(axis=0) - near
    phi = P.max(axis=0) + near
    return lambda lo, hi: np.all((hi >= plo) & (lo <= phi), axis=1)


class World:
    """Obstacle arrays of a scenario, packed for vectorized clearance queries.

    Parameters
    ----------
    scenario : Scenario
    """

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.bounds = np.asarray(scenario.bounds, dtype=float)
        boxes = [o for o in scenario.obstacles if isinstance(o, BoxObstacle)]
        circles = [o for o in scenario.obstacles if isinstance(o, CircleObstacle)]
        polys = [o for o in scenario.obstacles if isinstance(o, PolygonObstacle)]
        self.box_lo = np.ascontiguousarray(np.array([b.lo for b in boxes], dtype=float).reshape(-1, 2))
        self.box_hi = np.ascontiguousarray(np.array([b.hi for b in boxes], dtype=float).reshape(-1, 2))
        self.circ_c = np.array([c.center for c in circles], dtype=float).reshape(-1, 2)
        self.circ_r = np.array([c.radius for c in circles], dtype=float)
        self.polys = polys
        if polys:
            import shapely

            self._shp = [shapely.Polygon(p.vertices()) for p in polys]
            for g in self._shp:
                shapely.prepare(g)
            A, B, owner = [], [], []
            for k, p in enumerate(polys):
                v = p.vertices()
                A.append(v)
                B.append(np.roll(v, -1, axis=0))
                owner.append(np.full(len(v), k))
            self.poly_a = np.concatenate(A)
            self.poly_b = np.concatenate(B)
            self.poly_owner = np.concatenate(owner)
            self.poly_lo = np.array([p.vertices().min(axis=0) for p in polys])
            self.poly_hi = np.array([p.vertices().max(axis=0) for p in polys])
        self.dynamic = scenario.dynamic_obstacles
        # per moving obstacle: waypoint times and the speed of each piece between them
        self._dyn_speeds = [(np.asarray(ob.times, float), segment_speeds(ob.times, ob.points)) for ob in self.dynamic]

    @property
    def n_static(self) -> int:
        return len(self.box_lo) + len(self.circ_r) + len(self.polys)

    def bounds_clearance(self, P, shape: str, size: float) -> np.ndarray:
        """How far the footprint stays inside the bounds (negative when it leaves): (N,)."""
        P = np.asarray(P, float)
        b = self.bounds
        m = np.minimum(np.minimum(P[:, 0] - b[0], b[2] - P[:, 0]), np.minimum(P[:, 1] - b[1], b[3] - P[:, 1]))
        return m - size

    def obstacle_distances(self, P, shape: str, *, near: float | None = None) -> np.ndarray:
        """Signed distance of points to the static obstacles -> (N, n_static).

        With ``near``, only obstacles whose bounding box lies within ``near``
        of the points' bounding box are evaluated (the others' columns are
        left out), which is what makes local queries in big maps cheap.
        """
        P = np.asarray(P, float).reshape(-1, 2)
        norm = "inf" if shape == "box" else "2"
        keep = _near_filter(P, near)
        cols = []
        if len(self.box_lo):
            m = keep(self.box_lo, self.box_hi)
            cols.append(box_signed_dist(P, self.box_lo[m], self.box_hi[m], norm))
        if len(self.circ_r):
            m = keep(self.circ_c - self.circ_r[:, None], self.circ_c + self.circ_r[:, None])
            cols.append(circle_signed_dist(P, self.circ_c[m], self.circ_r[m], norm))
        if self.polys:
            per = self._polygon_distances(P, norm, keep(self.poly_lo, self.poly_hi))
            if per.shape[1]:
                cols.append(per)
        if not cols:
            return np.empty((len(P), 0))
        return np.concatenate(cols, axis=1)

    def _polygon_distances(self, P, norm: str, m) -> np.ndarray:
        """Signed distances of points P (N, 2) to the polygons selected by ``m`` -> (N, selected)."""
        import shapely

        ks = np.arange(len(self.polys))[m]
        per = np.full((len(P), len(ks)), np.inf)
        if len(ks):
            sel = np.isin(self.poly_owner, ks)
            d = segments_signed_dist(P, self.poly_a[sel], self.poly_b[sel], norm)
            owner = self.poly_owner[sel]
            for c, k in enumerate(ks):
                dk = d[:, owner == k].min(axis=1)
                inside = shapely.contains_xy(self._shp[k], P[:, 0], P[:, 1])
                per[:, c] = np.where(inside, -dk, dk)
        return per

    def static_clearance(self, P, shape: str, size: float, *, cap: float | None = None) -> np.ndarray:
        """Footprint clearance to the nearest static obstacle: (N,).

        ``inf`` when there is none; with ``cap``, obstacles farther than
        ``cap`` are skipped and the result is ``min(clearance, cap)``.
        """
        D = self.obstacle_distances(P, shape, near=None if cap is None else cap + size)
        if D.shape[1] == 0:
            out = np.full(len(D), np.inf)
        else:
            out = D.min(axis=1) - size
        return out if cap is None else np.minimum(out, cap)

    def dynamic_clearance(self, P, t, shape: str, size: float, step: float = 0.0) -> np.ndarray:
        """Footprint clearance to moving obstacles, positions P (N,2) at times t (N,).

        ``step`` > 0: samples ``step`` apart stand for the motion between them,
        so each obstacle's clearance is reduced by half a step of its own
        fastest speed within ``[t - step, t + step]`` (zero while it rests).
        """
        P = np.asarray(P, float).reshape(-1, 2)
        out = np.full(len(P), np.inf)
        if not self.dynamic:
            return out
        norm = "inf" if shape == "box" else "2"
        t = np.broadcast_to(np.asarray(t, float).reshape(-1), (len(P),))
        for ob, (T, seg) in zip(self.dynamic, self._dyn_speeds):
            Q = P - ob.position(t)
            s = ob.shape
            if isinstance(s, CircleObstacle):
                d = circle_signed_dist(Q, np.zeros((1, 2)), np.array([s.radius]), norm)[:, 0]
            elif isinstance(s, BoxObstacle):
                d = box_signed_dist(Q, s.lo[None], s.hi[None], norm)[:, 0]
            else:
                import shapely

                v = s.vertices()
                d = segments_signed_dist(Q, v, np.roll(v, -1, axis=0), norm).min(axis=1)
                d = np.where(shapely.contains_xy(shapely.Polygon(v), Q[:, 0], Q[:, 1]), -d, d)
            if step > 0 and len(seg):
                near = (T[None, :-1] < t[:, None] + step) & (T[None, 1:] > t[:, None] - step)
                d = d - 0.5 * step * np.max(np.where(near, seg[None, :], 0.0), axis=1)
            out = np.minimum(out, d - size)
        return out

    def capped_clearance(self, P, shape: str, size: float, cap: float, *, cell: float = 2.0) -> np.ndarray:
        """``clearance(P, shape, size, cap=cap)`` (bounds and static obstacles, clipped at ``cap``),
        for many points in maps with many obstacles: (N,).

        The obstacles are bucketed once per ``(cap + size, cell)`` on a grid of square cells
        (``cell`` m) over the bounds, each cell keeping the boxes and discs whose bounding box lies
        within ``cap + size`` of it (inf-norm gap, which no norm's distance undercuts); each point is
        checked against its cell's obstacles only, in one compiled call per cell. The values are
        those of :meth:`clearance`: an obstacle left out is farther than the cap. Polygons take
        :meth:`clearance`'s path (all of them).
        """
        P = np.ascontiguousarray(P, dtype=float).reshape(-1, 2)
        cap, size = float(cap), float(size)
        if not len(P):
            return np.empty(0)
        key = (round(cap + size, 12), float(cell))
        index = self.__dict__.setdefault("_cells", {}).get(key)
        b = self.bounds
        if index is None:
            reach = cap + size
            nx = max(1, int(math.ceil((b[2] - b[0]) / cell)))
            ny = max(1, int(math.ceil((b[3] - b[1]) / cell)))
            cx0 = b[0] + cell * np.arange(nx)
            cy0 = b[1] + cell * np.arange(ny)
            circ_lo, circ_hi = self.circ_c - self.circ_r[:, None], self.circ_c + self.circ_r[:, None]

            def near(lo, hi, x0, y0):
                gap = np.maximum(np.maximum(lo[:, 0] - (x0 + cell), x0 - hi[:, 0]),
                                 np.maximum(lo[:, 1] - (y0 + cell), y0 - hi[:, 1]))
                return np.flatnonzero(gap <= reach)

            cells = [[(near(self.box_lo, self.box_hi, x0, y0), near(circ_lo, circ_hi, x0, y0)) for y0 in cy0]
                     for x0 in cx0]
            index = self._cells[key] = (nx, ny, cells)
        nx, ny, cells = index
        ix = np.clip(((P[:, 0] - b[0]) // cell).astype(np.int64), 0, nx - 1)
        iy = np.clip(((P[:, 1] - b[1]) // cell).astype(np.int64), 0, ny - 1)
        flat = ix * ny + iy
        order = np.argsort(flat, kind="stable")
        fs = flat[order]
        cuts = np.flatnonzero(np.diff(fs)) + 1
        out = np.empty(len(P))
        isbox = shape == "box"
        for part in np.split(order, cuts):
            f = int(flat[part[0]])
            bi, ci = cells[f // ny][f % ny]
            out[part] = kernels.static_clearance(
                np.ascontiguousarray(P[part]), np.ascontiguousarray(self.box_lo[bi]),
                np.ascontiguousarray(self.box_hi[bi]), np.ascontiguousarray(self.circ_c[ci]),
                np.ascontiguousarray(self.circ_r[ci]), isbox, size, self.bounds, cap)
        if self.polys:
            m = _near_filter(P, cap + size)(self.poly_lo, self.poly_hi)
            D = self._polygon_distances(P, "inf" if isbox else "2", m)
            if D.shape[1]:
                out = np.minimum(out, D.min(axis=1) - size)
        return np.minimum(out, cap)

    def clearance(self, P, shape: str, size: float, t=None, *, cap: float | None = None,
                  step: float = 0.0, bounds: bool = True) -> np.ndarray:
        """Min of bounds, static and (when ``t`` is given) dynamic clearance: (N,).

        ``cap`` as in :meth:`static_clearance` (values above it are clipped);
        ``step`` as in :meth:`dynamic_clearance` (the obstacles' own motion
        between samples); ``bounds=False`` leaves the bounds out (then without
        ``t`` it is :meth:`static_clearance`, compiled).
        """
        # boxes, discs and the bounds in one compiled loop (the same formulas as bounds_clearance and
        # static_clearance, which stay the reference); polygons through shapely/numpy
        P = np.ascontiguousarray(P, dtype=float).reshape(-1, 2)
        c = kernels.static_clearance(P, self.box_lo, self.box_hi, self.circ_c, self.circ_r, shape == "box", float(size),
                                 self.bounds if bounds else _NO_BOUNDS, math.inf if cap is None else float(cap))
        if self.polys and len(P):
            # polygons farther than the cap cannot lower a capped value
            m = _near_filter(P, None if cap is None else cap + size)(self.poly_lo, self.poly_hi)
            D = self._polygon_distances(P, "inf" if shape == "box" else "2", m)
            if D.shape[1]:
                c = np.minimum(c, D.min(axis=1) - size)
        if t is not None and self.dynamic:
            c = np.minimum(c, self.dynamic_clearance(P, t, shape, size, step))
        return c if cap is None else np.minimum(c, cap)


# --------------------------------------------------------------------------- occupancy grids
def free_cells(scenario: Scenario, gx, gy, shape: str, size: float, threshold: float) -> np.ndarray:
    """The occupancy grid of a footprint: ``free[i, j]`` when the footprint at ``(gx[i], gy[j])`` clears
    the bounds and every static obstacle by more than ``threshold`` (the clearance of :class:`World`).

    ``gx``, ``gy`` are increasing coordinates (cell centres or grid nodes). Each obstacle is rasterized over
    its own window only (the cells within ``size + threshold`` of its bounding box), so the cost grows with
    the map's clutter, not with cells x obstacles. The one occupancy grid of the package: the environments'
    connectivity checks, the cost-to-go fields and the space-time leads use it.

    Returns
    -------
    (len(gx), len(gy)) bool array
    """
    gx = np.asarray(gx, float)
    gy = np.asarray(gy, float)
    thr = float(threshold)
    bx0, by0, bx1, by1 = map(float, scenario.bounds)
    bx = np.minimum(gx - bx0, bx1 - gx) - size
    by = np.minimum(gy - by0, by1 - gy) - size
    free = np.minimum(bx[:, None], by[None, :]) > thr
    norm = "inf" if shape == "box" else "2"
    reach = size + abs(thr) + 1e-9 * (1.0 + abs(size) + abs(thr))
    for ob in scenario.obstacles:
        if isinstance(ob, BoxObstacle):
            lo, hi = np.asarray(ob.lo, float), np.asarray(ob.hi, float)
        elif isinstance(ob, CircleObstacle):
            lo = np.asarray(ob.center, float) - ob.radius
            hi = np.asarray(ob.center, float) + ob.radius
        else:
            v = ob.vertices()
            lo, hi = v.min(axis=0), v.max(axis=0)
        i0, i1 = np.searchsorted(gx, lo[0] - reach, side="left"), np.searchsorted(gx, hi[0] + reach, side="right")
        j0, j1 = np.searchsorted(gy, lo[1] - reach, side="left"), np.searchsorted(gy, hi[1] + reach, side="right")
        if i0 >= i1 or j0 >= j1:
            continue
        X, Y = np.meshgrid(gx[i0:i1], gy[j0:j1], indexing="ij")
        P = np.stack([X.ravel(), Y.ravel()], axis=1)
        if isinstance(ob, BoxObstacle):
            d = box_signed_dist(P, lo[None], hi[None], norm)[:, 0]
        elif isinstance(ob, CircleObstacle):
            d = circle_signed_dist(P, np.asarray(ob.center, float)[None], np.array([ob.radius]), norm)[:, 0]
        else:
            import shapely

            v = ob.vertices()
            d = segments_signed_dist(P, v, np.roll(v, -1, axis=0), norm).min(axis=1)
            d = np.where(shapely.contains_xy(shapely.Polygon(v), P[:, 0], P[:, 1]), -d, d)
        free[i0:i1, j0:j1] &= ~(d - size <= thr).reshape(X.shape)
    return free


# --------------------------------------------------------------------------- shapely helpers
def obstacle_polygon(o, resolution: int = 32):
    """A shapely polygon for a static obstacle (circles as fine polygons)."""
    import shapely

    if isinstance(o, BoxObstacle):
        (x0, y0), (x1, y1) = o.lo, o.hi
        return shapely.box(x0, y0, x1, y1)
    if isinstance(o, CircleObstacle):
        return shapely.Point(o.center).buffer(o.radius, quad_segs=max(1, resolution // 4))
    return shapely.Polygon(o.vertices())


def footprint_polygon(p, shape: str, size: float, resolution: int = 32):
    import shapely

    if shape == "box":
        return shapely.box(p[0] - size, p[1] - size, p[0] + size, p[1] + size)
    return shapely.Point(p[0], p[1]).buffer(size, quad_segs=max(1, resolution // 4))


# --------------------------------------------------------------------------- lower bound
def _inflated_union(scenario: Scenario, shape: str, size: float):
    """Configuration-space obstacles that are *subsets* of the true ones.

    Boxes with a box footprint grow exactly by ``size``; everything else is
    grown by a disc of radius ``size`` (inside the square Minkowski sum) and
    drawn as an inscribed polygon, so paths around the union are never longer
    than true collision-free paths: the result is a valid lower bound.
    """
    import shapely

    geoms = []
    for o in scenario.obstacles:
        if isinstance(o, BoxObstacle) and shape == "box":
            (x0, y0), (x1, y1) = o.lo - size, o.hi + size
            geoms.append(shapely.box(x0, y0, x1, y1))
        elif isinstance(o, CircleObstacle):
            geoms.append(shapely.Point(o.center).buffer(o.radius + size, quad_segs=4))
        else:
            geoms.append(obstacle_polygon(o).buffer(size, quad_segs=2))
    if not geoms:
        return None
    return shapely.unary_union(geoms)


class _VisGraph:
    """Visibility graph of the convex corners of the inflated obstacles.

    Only *bitangent* edges are kept: a shortest path around polygons bends at
    convex corners only, and at each bend both of its segments are tangent to
    the obstacle (the corner's two ring neighbours lie on one side of the
    segment's line). Dropping the other edges changes no shortest path and
    spares most of the (expensive) segment-versus-obstacle tests.
    """

    _CHUNK = 2_000_000  # vertex pairs tested at once

    def __init__(self, scenario: Scenario, shape: str, size: float):
        import shapely

        self.union = _inflated_union(scenario, shape, size)
        verts, prevs, nexts = [], [], []
        if self.union is not None and not self.union.is_empty:
            polys = getattr(self.union, "geoms", [self.union])
            for poly in polys:
                for ring in [poly.exterior]:  # holes cannot be on a shortest path between outside points
                    c = np.asarray(ring.coords)[:-1]
                    if len(c) < 3:
                        continue
                    if not ring.is_ccw:
                        c = c[::-1]
                    prev, nxt = np.roll(c, 1, axis=0), np.roll(c, -1, axis=0)
                    cross = (c[:, 0] - prev[:, 0]) * (nxt[:, 1] - c[:, 1]) - (c[:, 1] - prev[:, 1]) * (nxt[:, 0] - c[:, 0])
                    keep = cross > 1e-12  # convex corners only
                    verts.append(c[keep])
                    prevs.append(prev[keep])
                    nexts.append(nxt[keep])
        self.V = np.concatenate(verts) if verts else np.empty((0, 2))
        self.Vprev = np.concatenate(prevs) if prevs else np.empty((0, 2))
        self.Vnext = np.concatenate(nexts) if nexts else np.empty((0, 2))
        b = np.asarray(scenario.bounds, float)
        inside = (self.V[:, 0] > b[0] + size) & (self.V[:, 0] < b[2] - size) & \
                 (self.V[:, 1] > b[1] + size) & (self.V[:, 1] < b[3] - size)
        self.V, self.Vprev, self.Vnext = self.V[inside], self.Vprev[inside], self.Vnext[inside]
        ua, ub = self.Vprev - self.V, self.Vnext - self.V  # unit vectors to the ring neighbours
        self._ua = ua / np.maximum(np.hypot(ua[:, 0], ua[:, 1]), 1e-300)[:, None]
        self._ub = ub / np.maximum(np.hypot(ub[:, 0], ub[:, 1]), 1e-300)[:, None]
        self.shrunk = None
        if self.union is not None and not self.union.is_empty:
            self.shrunk = self.union.buffer(-1e-7)
            self.tree = shapely.STRtree(list(getattr(self.shrunk, "geoms", [self.shrunk])))
        self._edges_vv()

    def _tangent(self, idx: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Whether the line through corner ``V[idx]`` along ``D`` (k,2) supports the obstacle there."""
        a = self._ua[idx]
        b = self._ub[idx]
        ca = D[:, 0] * a[:, 1] - D[:, 1] * a[:, 0]
        cb = D[:, 0] * b[:, 1] - D[:, 1] * b[:, 0]
        return ca * cb >= -1e-9 * (D[:, 0] * D[:, 0] + D[:, 1] * D[:, 1])

    def _visible(self, A, B):
        import shapely

        if self.shrunk is None or len(A) == 0:
            return np.ones(len(A), bool)
        lines = shapely.linestrings(np.stack([A, B], axis=1))
        hit = self.tree.query(lines, predicate="intersects")
        vis = np.ones(len(A), bool)
        vis[np.unique(hit[0])] = False
        return vis

    def _edges_vv(self) -> None:
        n = len(self.V)
        I_all, J_all, W_all = [], [], []
        if n > 1:
            rows_per_chunk = max(1, self._CHUNK // n)
            for r0 in range(0, n, rows_per_chunk):
                r1 = min(n, r0 + rows_per_chunk)
                I, J = np.meshgrid(np.arange(r0, r1), np.arange(n), indexing="ij")
                I, J = I.ravel(), J.ravel()
                m = J > I
                I, J = I[m], J[m]
                D = self.V[J] - self.V[I]
                ok = self._tangent(I, D)
                I, J, D = I[ok], J[ok], D[ok]
                ok = self._tangent(J, -D)
                I, J, D = I[ok], J[ok], D[ok]
                vis = self._visible(self.V[I], self.V[J])
                I_all.append(I[vis])
                J_all.append(J[vis])
                W_all.append(np.hypot(D[vis, 0], D[vis, 1]))
        self.EI = np.concatenate(I_all) if I_all else np.empty(0, int)
        self.EJ = np.concatenate(J_all) if J_all else np.empty(0, int)
        self.EW = np.concatenate(W_all) if W_all else np.empty(0)

    def _point_edges(self, p: np.ndarray):
        """Visible bitangent edges from the free point ``p`` to the corners: (indices, lengths)."""
        n = len(self.V)
        idx = np.arange(n)
        D = p[None, :] - self.V
        ok = self._tangent(idx, D)
        idx = idx[ok]
        vis = self._visible(np.broadcast_to(p, (len(idx), 2)), self.V[idx])
        idx = idx[vis]
        return idx, np.hypot(*(self.V[idx] - p[None, :]).T)

    def shortest(self, s, g) -> float:
        s, g = np.asarray(s, float), np.asarray(g, float)
        straight = float(np.hypot(*(g - s)))
        if self._visible(s[None], g[None])[0]:
            return straight
        n = len(self.V)
        if n == 0:
            return straight
        si, sw = self._point_edges(s)
        gi, gw = self._point_edges(g)
        if len(si) == 0 or len(gi) == 0:
            return straight
        rows = np.concatenate([self.EI, np.full(len(si), n), np.full(len(gi), n + 1)])
        cols = np.concatenate([self.EJ, si, gi])
        w = np.concatenate([self.EW, sw, gw])
        indptr, indices, weights = csr_graph(n + 2, rows, cols, w)
        d = kernels.graph_dijkstra(indptr, indices, weights, n, n + 1)
        return float(d) if np.isfinite(d) else straight


def csr_graph(n: int, rows: np.ndarray, cols: np.ndarray, weights: np.ndarray):
    """The undirected graph of ``n`` nodes with edges (rows[e], cols[e], weights[e]) in CSR form, both
    directions: ``(indptr (n + 1,), indices, weights)``, int64, int64, float64 (the form of
    :func:`stlplan.kernels.graph.graph_dijkstra`)."""
    r = np.concatenate([rows, cols]).astype(np.int64)
    c = np.concatenate([cols, rows]).astype(np.int64)
    w = np.concatenate([weights, weights]).astype(float)
    order = np.argsort(r, kind="stable")
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(r, minlength=n), out=indptr[1:])
    return indptr, np.ascontiguousarray(c[order]), np.ascontiguousarray(w[order])


_VG_CACHE: dict = {}


def shortest_path_length(scenario: Scenario, start, goal, shape: str = "box", size: float = 0.2) -> float:
    """Length of the shortest path from ``start`` to ``goal`` around the obstacles.

    Obstacles are inflated by the footprint (see :func:`_inflated_union`) and
    the path is found on the visibility graph of their convex corners, so the
    value is a lower bound on any collision-free path of that footprint. It
    ignores dynamics, other robots and the goal radius (subtract
    ``goal_radius`` yourself where reaching the region suffices).
    """
    # The graph depends on the bounds and the static obstacles only: scenarios that share
    # them (the same map with other robots) share one graph.
    key = (scenario.bounds, scenario.obstacles, shape, round(float(size), 9))
    try:
        hash(key)
    except TypeError:  # obstacles built by hand with lists: fall back to the object itself
        key = (id(scenario), shape, round(float(size), 9))
    vg = _VG_CACHE.get(key)
    if vg is None or (isinstance(key[0], int) and vg[0] is not scenario):
        if len(_VG_CACHE) > 64:
            _VG_CACHE.clear()
        vg = (scenario, _VisGraph(scenario, shape, size))
        _VG_CACHE[key] = vg
    return vg[1].shortest(start, goal)
