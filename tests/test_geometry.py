"""Tests of stlplan.geometry against shapely and brute-force references.

Clearances: Euclidean ones (disc footprints) against shapely's exact
distances; inf-norm ones (box footprints) against a brute-force check that a
box of half-width ``d - 1e-6`` misses the obstacle and one of ``d + 1e-6``
touches it. Lower bounds: never above the length of a collision-free
polyline (validated with shapely: the box swept along each segment is the
convex hull of its two end boxes), equal to the straight line in free space.
"""

import math

import numpy as np
import pytest
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from stlplan.geometry import (
    World,
    box_signed_dist,
    circle_signed_dist,
    footprint_polygon,
    free_cells,
    obstacle_polygon,
    pair_clearance,
    segments_signed_dist,
    shortest_path_length,
)
from stlplan.scenario import BoxObstacle, CircleObstacle, PolygonObstacle, Robot, Scenario

TOL = 1e-6


def _scenario(obstacles, bounds=(0.0, 0.0, 10.0, 10.0)):
    return Scenario("t", bounds, (Robot("r0", (0.5, 0.5, 0.0), (1.0, 1.0)),), tuple(obstacles))


def _random_polygon(rng, c, rmin=0.4, rmax=1.5):
    n = int(rng.integers(3, 8))
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    if np.max(np.diff(np.r_[ang, ang[0] + 2 * np.pi])) > np.pi * 0.95:  # keep it star-shaped and fat
        ang = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(0, 1)
    rr = rng.uniform(rmin, rmax, n)
    return PolygonObstacle(tuple((float(c[0] + r * np.cos(a)), float(c[1] + r * np.sin(a))) for a, r in zip(ang, rr)))


def _random_obstacle(rng, kind, lo=1.0, hi=9.0):
    c = rng.uniform(lo, hi, 2)
    if kind == "box":
        return BoxObstacle((float(c[0]), float(c[1])), tuple(map(float, rng.uniform(0.2, 3.0, 2))))
    if kind == "circle":
        return CircleObstacle((float(c[0]), float(c[1])), float(rng.uniform(0.2, 1.5)))
    return _random_polygon(rng, c)


def _exact_shape(o):
    """An exact shapely geometry for boxes and polygons (circles are handled analytically)."""
    return obstacle_polygon(o)


def _circle_box_touch(center, radius, p, w):
    """Exact: does the square of half-width ``w`` around p meet the disc?"""
    g = np.maximum(np.abs(np.asarray(center) - p) - w, 0.0)
    return math.hypot(*g) <= radius


# --------------------------------------------------------------------------- clearance, Euclidean
@pytest.mark.parametrize("kind", ["box", "circle", "polygon"])
def test_disc_clearance_matches_shapely_distance(kind):
    rng = np.random.default_rng({"box": 1, "circle": 2, "polygon": 3}[kind])
    for _ in range(20):
        o = _random_obstacle(rng, kind)
        w = World(_scenario([o]))
        P = rng.uniform(-1, 11, (50, 2))
        d = w.obstacle_distances(P, "disc")[:, 0]
        for p, dp in zip(P, d):
            pt = shapely.Point(p)
            if kind == "circle":
                ref = math.hypot(*(p - np.asarray(o.center))) - o.radius
            else:
                g = _exact_shape(o)
                ref = -g.exterior.distance(pt) if g.contains(pt) else g.distance(pt)
            assert dp == pytest.approx(ref, abs=1e-9)
        # clearance of a footprint is that distance minus its radius
        c = w.static_clearance(P, "disc", 0.3)
        np.testing.assert_allclose(c, d - 0.3, atol=1e-12)


def test_inside_points_are_negative():
    rng = np.random.default_rng(4)
    for kind in ("box", "circle", "polygon"):
        for _ in range(10):
            o = _random_obstacle(rng, kind)
            w = World(_scenario([o]))
            g = obstacle_polygon(o, resolution=256)
            P = rng.uniform(-1, 11, (400, 2))
            if kind == "circle":
                inside = np.hypot(*(P - np.asarray(o.center)).T) < o.radius - 1e-9
            else:
                inside = shapely.contains_xy(g, P[:, 0], P[:, 1])
            for shape in ("box", "disc"):
                d = w.obstacle_distances(P, shape)[:, 0]
                assert np.all(d[inside] < 0)
                assert np.all(d[~inside] >= -1e-9)
                assert np.all(w.static_clearance(P[inside], shape, 0.1) < 0)


# --------------------------------------------------------------------------- clearance, inf-norm
@pytest.mark.parametrize("kind", ["box", "circle", "polygon"])
def test_box_clearance_brute_force(kind):
    """Outside: the box of half-width d -/+ 1e-6 misses / touches the obstacle."""
    rng = np.random.default_rng({"box": 11, "circle": 12, "polygon": 13}[kind])
    checked = 0
    for _ in range(15):
        o = _random_obstacle(rng, kind)
        w = World(_scenario([o]))
        P = rng.uniform(-1, 11, (40, 2))
        d = w.obstacle_distances(P, "box")[:, 0]
        size = 0.2
        c = w.static_clearance(P, "box", size)
        for p, dp, cp in zip(P, d, c):
            if dp <= 1e-5:
                continue
            half_out, half_in = cp + size - TOL, cp + size + TOL
            if kind == "circle":
                assert not _circle_box_touch(o.center, o.radius, p, half_out)
                assert _circle_box_touch(o.center, o.radius, p, half_in)
            else:
                g = _exact_shape(o)
                assert not footprint_polygon(p, "box", half_out).intersects(g)
                assert footprint_polygon(p, "box", half_in).intersects(g)
            checked += 1
    assert checked > 300


@pytest.mark.parametrize("kind", ["box", "polygon"])
def test_box_penetration_depth_is_inf_norm_distance_to_boundary(kind):
    """Inside a box or polygon: the square of half-width -d fits inside, a larger one does not."""
    rng = np.random.default_rng(21 if kind == "box" else 22)
    checked = 0
    for _ in range(20):
        o = _random_obstacle(rng, kind)
        g = _exact_shape(o)
        w = World(_scenario([o]))
        P = rng.uniform(0, 10, (300, 2))
        P = P[shapely.contains_xy(g, P[:, 0], P[:, 1])]
        d = w.obstacle_distances(P, "box")[:, 0]
        for p, dp in zip(P, d):
            depth = -dp
            if depth <= 2 * TOL:
                continue
            assert g.contains(footprint_polygon(p, "box", depth - TOL))
            assert not g.contains(footprint_polygon(p, "box", depth + TOL))
            checked += 1
    assert checked > 50


def test_circle_inf_norm_closed_form_against_bisection():
    rng = np.random.default_rng(5)
    C = rng.uniform(-2, 2, (7, 2))
    R = rng.uniform(0.1, 1.0, 7)
    P = rng.uniform(-4, 4, (200, 2))
    D = circle_signed_dist(P, C, R, "inf")
    for i, p in enumerate(P):
        for j in range(len(R)):
            if D[i, j] <= 0:
                assert math.hypot(*(p - C[j])) <= R[j] + 1e-12
                continue
            lo, hi = 0.0, 10.0
            for _ in range(80):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if _circle_box_touch(C[j], R[j], p, mid) else (mid, hi)
            assert D[i, j] == pytest.approx(hi, abs=1e-9)


def test_box_signed_dist_shapes_and_norms():
    P = np.array([[0.0, 0.0], [3.0, 4.0], [0.5, 0.5]])
    lo = np.array([[1.0, 1.0], [-1.0, -1.0]])
    hi = np.array([[2.0, 2.0], [1.0, 1.0]])
    d2 = box_signed_dist(P, lo, hi, "2")
    di = box_signed_dist(P, lo, hi, "inf")
    assert d2.shape == di.shape == (3, 2)
    assert d2[0, 0] == pytest.approx(math.sqrt(2))
    assert di[0, 0] == pytest.approx(1.0)
    assert d2[1, 0] == pytest.approx(math.hypot(1, 2)) and di[1, 0] == pytest.approx(2.0)
    assert d2[0, 1] == pytest.approx(-1.0) and di[0, 1] == pytest.approx(-1.0)
    assert di[2, 1] == pytest.approx(-0.5)


def test_segments_inf_distance_brute_force():
    rng = np.random.default_rng(6)
    A = rng.uniform(-3, 3, (30, 2))
    B = A + rng.uniform(-2, 2, (30, 2))
    B[0] = A[0]  # degenerate segment (a point)
    B[1] = A[1] + [1.0, 0.0]  # axis-aligned
    B[2] = A[2] + [1.0, 1.0]  # diagonal
    P = rng.uniform(-4, 4, (60, 2))
    D = segments_signed_dist(P, A, B, "inf")
    t = np.linspace(0, 1, 2001)
    for j in range(len(A)):
        pts = A[j] + t[:, None] * (B[j] - A[j])
        ref = np.max(np.abs(P[:, None, :] - pts[None]), axis=2).min(axis=1)
        step = np.max(np.abs(B[j] - A[j])) / 2000  # sampling error of the reference, at most
        np.testing.assert_allclose(D[:, j], ref, atol=step + 1e-12, rtol=0)
        assert np.all(D[:, j] <= ref + 1e-12)  # the closed form is the exact minimum


def test_bounds_clearance():
    w = World(_scenario([]))
    P = np.array([[5.0, 5.0], [0.1, 5.0], [5.0, 9.95], [-1.0, 5.0]])
    np.testing.assert_allclose(w.bounds_clearance(P, "box", 0.2), [4.8, -0.1, -0.15, -1.2])
    assert np.all(np.isinf(w.static_clearance(P, "box", 0.2)))
    np.testing.assert_allclose(w.clearance(P, "disc", 0.2), [4.8, -0.1, -0.15, -1.2])


# --------------------------------------------------------------------------- pair clearance
def test_pair_clearance_box_box_brute_force():
    rng = np.random.default_rng(7)
    P = rng.uniform(-2, 2, (300, 2))
    Q = rng.uniform(-2, 2, (300, 2))
    si, sj = 0.3, 0.15
    c = pair_clearance(P, Q, "box", si, "box", sj)
    np.testing.assert_allclose(c, np.max(np.abs(P - Q), axis=1) - si - sj)
    for p, q, cp in zip(P, Q, c):
        bj = footprint_polygon(q, "box", sj)
        if cp > 2 * TOL:
            # grow one box by c: they just touch
            assert not footprint_polygon(p, "box", si + cp - TOL).intersects(bj)
            assert footprint_polygon(p, "box", si + cp + TOL).intersects(bj)
        elif cp < -TOL:
            assert footprint_polygon(p, "box", si).intersects(bj)


def test_pair_clearance_disc_disc_and_mixed_against_shapely():
    rng = np.random.default_rng(8)
    P = rng.uniform(-2, 2, (300, 2))
    Q = rng.uniform(-2, 2, (300, 2))
    c = pair_clearance(P, Q, "disc", 0.25, "disc", 0.1)
    ref = np.array([shapely.Point(p).distance(shapely.Point(q)) for p, q in zip(P, Q)]) - 0.35
    np.testing.assert_allclose(c, ref, atol=1e-12)
    # disc at P (r = 0.25) against a box at Q (s = 0.3), in either order
    for order in ((P, Q, "disc", 0.25, "box", 0.3), (Q, P, "box", 0.3, "disc", 0.25)):
        c = pair_clearance(*order)
        for p, q, cp in zip(P, Q, c):
            box = footprint_polygon(q, "box", 0.3)
            pt = shapely.Point(p)
            if box.contains(pt):
                assert cp < 0
            else:
                assert cp == pytest.approx(box.distance(pt) - 0.25, abs=1e-12)


# --------------------------------------------------------------------------- lower bound
def _grid_path(sc, shape, size, s, g, h=0.1, margin=0.05):
    """A polyline from s to g through grid cells clear by ``margin`` (8-connected), or None."""
    w = World(sc)
    x0, y0, x1, y1 = sc.bounds
    xs = np.arange(x0 + h / 2, x1, h)
    ys = np.arange(y0 + h / 2, y1, h)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    P = np.stack([X.ravel(), Y.ravel()], 1)
    free = (w.clearance(P, shape, size) > margin).reshape(X.shape)
    nx, ny = free.shape
    I, J = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    rows, cols, wts = [], [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        I2, J2 = I + di, J + dj
        ok = (I2 < nx) & (J2 >= 0) & (J2 < ny)
        i1, j1, i2, j2 = I[ok], J[ok], I2[ok], J2[ok]
        m = free[i1, j1] & free[i2, j2]
        rows.append(i1[m] * ny + j1[m])
        cols.append(i2[m] * ny + j2[m])
        wts.append(np.full(int(m.sum()), h * math.hypot(di, dj)))
    M = coo_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(nx * ny,) * 2).tocsr()
    si = int(np.floor((s[0] - x0) / h)) * ny + int(np.floor((s[1] - y0) / h))
    gi = int(np.floor((g[0] - x0) / h)) * ny + int(np.floor((g[1] - y0) / h))
    if not (free.ravel()[si] and free.ravel()[gi]):
        return None
    dist, pred = dijkstra(M, directed=False, indices=si, return_predecessors=True)
    if not np.isfinite(dist[gi]):
        return None
    chain = [gi]
    while chain[-1] != si:
        chain.append(pred[chain[-1]])
    pts = P[chain[::-1]]
    return np.vstack([s, pts, g])


def _polyline_is_free(sc, shape, size, path):
    """Shapely check: the footprint swept along every segment misses every (slightly grown) obstacle."""
    obst = shapely.unary_union([obstacle_polygon(o, resolution=128).buffer(1e-3) for o in sc.obstacles])
    bounds = shapely.box(*sc.bounds)
    for a, b in zip(path[:-1], path[1:]):
        swept = shapely.convex_hull(shapely.union(footprint_polygon(a, shape, size, 128),
                                                  footprint_polygon(b, shape, size, 128)))
        if swept.intersects(obst) or not bounds.contains(swept):
            return False
    return True


@pytest.mark.parametrize("shape", ["box", "disc"])
def test_lower_bound_below_feasible_polylines(shape):
    rng = np.random.default_rng(9 if shape == "box" else 10)
    checked = detours = 0
    for trial in range(12):
        kinds = rng.choice(["box", "circle", "polygon"], size=int(rng.integers(2, 7)))
        sc = _scenario([_random_obstacle(rng, k, 1.5, 8.5) for k in kinds])
        w = World(sc)
        for _ in range(4):
            S = rng.uniform(0.5, 9.5, (2, 2))
            if np.any(w.clearance(S, shape, 0.2) <= 0.1):
                continue
            s, g = S
            path = _grid_path(sc, shape, 0.2, s, g)
            if path is None or not _polyline_is_free(sc, shape, 0.2, path):
                continue
            length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
            lb = shortest_path_length(sc, s, g, shape, 0.2)
            assert math.hypot(*(g - s)) - 1e-9 <= lb <= length + 1e-9
            checked += 1
            detours += lb > math.hypot(*(g - s)) + 1e-6
    assert checked >= 20
    assert detours >= 5  # the maps block some straight lines


def test_lower_bound_straight_line_in_free_space():
    rng = np.random.default_rng(12)
    sc = _scenario([])
    for _ in range(20):
        s, g = rng.uniform(0.5, 9.5, (2, 2))
        assert shortest_path_length(sc, s, g) == pytest.approx(math.hypot(*(g - s)), abs=1e-12)
    # obstacles off the line change nothing
    sc = _scenario([BoxObstacle((5.0, 8.0), (2.0, 1.0)), CircleObstacle((2.0, 2.0), 0.5)])
    assert shortest_path_length(sc, (1.0, 5.0), (9.0, 5.0)) == pytest.approx(8.0, abs=1e-12)


def test_lower_bound_around_a_wall_is_exact_for_boxes():
    """A wall across the line: the box footprint grows it exactly, so the bound is the true detour."""
    wall = BoxObstacle((5.0, 4.0), (0.4, 8.0))  # x in [4.8, 5.2], y in [0, 8]
    sc = _scenario([wall])
    s, g = np.array([2.0, 4.0]), np.array([8.0, 4.0])
    corner = np.array([5.2 + 0.2, 8.0 + 0.2])
    corner_in = np.array([4.8 - 0.2, 8.0 + 0.2])
    ref = np.linalg.norm(corner_in - s) + np.linalg.norm(corner - corner_in) + np.linalg.norm(g - corner)
    assert shortest_path_length(sc, s, g, "box", 0.2) == pytest.approx(ref, abs=1e-9)
    # a disc footprint goes round the rounded corner: shorter than the box detour, longer than straight
    lb_disc = shortest_path_length(sc, s, g, "disc", 0.2)
    assert 6.0 < lb_disc < ref


def _reference_shortest(sc, s, g, shape, size):
    """All-pairs visibility graph over every corner of the same inflated obstacles (no pruning)."""
    from stlplan.geometry import _inflated_union

    union = _inflated_union(sc, shape, size)
    shrunk = union.buffer(-1e-7)
    b = sc.bounds
    V = np.array([c for poly in getattr(union, "geoms", [union]) for c in poly.exterior.coords[:-1]])
    V = V[(V[:, 0] > b[0] + size) & (V[:, 0] < b[2] - size) & (V[:, 1] > b[1] + size) & (V[:, 1] < b[3] - size)]
    pts = np.vstack([s, g, V])
    n = len(pts)
    I, J = np.triu_indices(n, 1)
    lines = shapely.linestrings(np.stack([pts[I], pts[J]], axis=1))
    vis = ~shapely.intersects(lines, shrunk)
    w = np.hypot(*(pts[I] - pts[J]).T)
    M = coo_matrix((w[vis], (I[vis], J[vis])), shape=(n, n)).tocsr()
    return float(dijkstra(M, directed=False, indices=0)[1])


@pytest.mark.parametrize("shape", ["box", "disc"])
def test_lower_bound_equals_unpruned_visibility_graph(shape):
    """The bitangent pruning of the visibility graph changes no shortest path."""
    rng = np.random.default_rng(31 if shape == "box" else 32)
    compared = 0
    for trial in range(10):
        kinds = rng.choice(["box", "circle", "polygon"], size=int(rng.integers(2, 9)))
        sc = _scenario([_random_obstacle(rng, k, 1.0, 9.0) for k in kinds])
        w = World(sc)
        for _ in range(5):
            S = rng.uniform(0.3, 9.7, (2, 2))
            if np.any(w.clearance(S, shape, 0.2) <= 0):
                continue
            ref = _reference_shortest(sc, S[0], S[1], shape, 0.2)
            if not np.isfinite(ref):
                continue
            assert shortest_path_length(sc, S[0], S[1], shape, 0.2) == pytest.approx(ref, abs=1e-9)
            compared += 1
    assert compared >= 25


def test_dynamic_clearance_step_margin_is_local_in_time():
    """With ``step`` the clearance drops by half a step of the obstacle's speed near t, and not at all
    while it rests (before its first and after its last waypoint)."""
    from stlplan.scenario import scenario_from_dict

    sc = scenario_from_dict({"format": "stlplan.scenario/1", "name": "d", "bounds": [0, 0, 20, 10],
                             "robots": [{"name": "a", "start": [1, 1], "goal": [2, 1]}], "horizon": 30,
                             "dynamic_obstacles": [{"type": "circle", "radius": 0.5,
                                                    "waypoints": [[5.0, [10, 5]], [7.0, [14, 5]]]}]},
                            semantic=False)
    w = World(sc)
    P = np.array([[10.0, 8.0], [12.0, 8.0], [14.0, 8.0]])
    t = np.array([1.0, 6.0, 20.0])  # resting, moving at 2 m/s, resting
    plain = w.dynamic_clearance(P, t, "box", 0.2)
    padded = w.dynamic_clearance(P, t, "box", 0.2, step=0.1)
    assert np.allclose(plain - padded, [0.0, 0.5 * 0.1 * 2.0, 0.0])
    # a sample within one step of the motion counts it
    assert w.dynamic_clearance(P[:1], [4.95], "box", 0.2, step=0.1)[0] < w.dynamic_clearance(P[:1], [4.95], "box", 0.2)[0]


@pytest.mark.parametrize("shape", ["box", "disc"])
@pytest.mark.parametrize("kinds", [("box",), ("circle",), ("box", "circle", "polygon"), ()])
@pytest.mark.parametrize("cap", [None, 0.7])
def test_world_clearance_compiled_equals_numpy_reference(shape, kinds, cap):
    """World.clearance (the planners' query: boxes, discs and bounds in a compiled loop) equals the
    numpy formulas of bounds_clearance and static_clearance, inside and outside obstacles and bounds."""
    rng = np.random.default_rng(len(kinds) * 7 + (shape == "box") + (cap is None) * 3)
    obs = [_random_obstacle(rng, kinds[i % len(kinds)]) for i in range(9)] if kinds else []
    w = World(_scenario(obs))
    P = rng.uniform(-1.0, 11.0, (400, 2))
    got = w.clearance(P, shape, 0.3, cap=cap)
    ref = np.minimum(w.bounds_clearance(P, shape, 0.3), w.static_clearance(P, shape, 0.3))
    if cap is not None:
        ref = np.minimum(ref, cap)
    assert np.allclose(got, ref, rtol=0, atol=1e-12)
    assert (got < 0).any() and (got > 0).any()


# --------------------------------------------------------------------------- the occupancy grid
@pytest.mark.parametrize("shape", ["box", "disc"])
@pytest.mark.parametrize("seed", range(4))
def test_free_cells_is_the_worlds_clearance_above_the_threshold(shape, seed):
    """Every cell of the windowed rasterization equals World.clearance > threshold at its point (boxes,
    discs, polygons, the bounds; cell centres and grid nodes, thresholds 0 and above)."""
    rng = np.random.default_rng(seed)
    obs = []
    for _ in range(6):
        c = rng.uniform(1, 9, 2)
        k = rng.integers(3)
        obs.append(BoxObstacle(tuple(c), tuple(rng.uniform(0.3, 2.0, 2))) if k == 0 else
                   CircleObstacle(tuple(c), float(rng.uniform(0.2, 1.2))) if k == 1 else _random_polygon(rng, c))
    sc = _scenario(obs)
    world = World(sc)
    for h, off, thr in ((0.1, 0.05, 0.0), (0.23, 0.0, 0.07)):
        gx = np.arange(off, 10.0, h)
        gy = np.arange(off, 10.0 + 1e-9, h * 0.9)
        free = free_cells(sc, gx, gy, shape, 0.25, thr)
        X, Y = np.meshgrid(gx, gy, indexing="ij")
        c = world.clearance(np.column_stack([X.ravel(), Y.ravel()]), shape, 0.25).reshape(X.shape)
        np.testing.assert_array_equal(free, c > thr)
        assert 0.1 < free.mean() < 0.95
