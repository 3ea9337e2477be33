"""Cost-to-go fields: geodesic distance to a goal around the static obstacles.

cBOT's objective J(u) is the cost-to-go from where a candidate control leads;
straight-line distance has local minima behind obstacles (a bugtrap is the
classic case), so the field is the length of the shortest path to the goal for
the robot's footprint, computed once per (scenario, goal, footprint) on a grid
with a 16-neighbour Dijkstra (moves (1,0), (1,1), (1,2) and their symmetries,
so in free space it overestimates Euclidean distance by at most 2.8 %) and
queried with bilinear interpolation. The Dijkstra runs compiled on the grid
itself (:func:`grid_distances`, compiled); :func:`grid_distances_scipy`, the
same search as a sparse graph for scipy, is its reference (equal to the
last bit in the tests) and slower (docs/decisions/015-compiled-kernels.md).
Cells no path reaches (blocked for the footprint, or cut off) carry the value
of the nearest reachable cell plus the distance to it, plus two cells, so the
field is continuous there and still points out of obstacles. Without static obstacles the field is the exact Euclidean
distance (no grid).

Examples
--------
>>> from stlplan.scenario import indoor_lab
>>> sc = indoor_lab(); r = sc.robots[0]
>>> f = CostToGo.for_robot(sc, r)
>>> float(f(r.goal_xy[None])[0]) < 0.05
True
"""

from __future__ import annotations

import math

import numpy as np

from . import kernels
from .geometry import free_cells
from .model import Robot, Scenario

__all__ = ["CostToGo", "free_mask"]

_MOVES = [(1, 0), (0, 1), (1, 1), (1, -1), (1, 2), (2, 1), (1, -2), (2, -1)]  # half of the 16; graph undirected
_CACHE: dict = {}


_FREE_CACHE: dict = {}


def free_mask(scenario: Scenario, shape: str, size: float, margin: float, h: float, gx, gy) -> np.ndarray:
    """:func:`stlplan.geometry.free_cells` at clearance ``epsilon + margin``, cached per scenario, footprint
    and grid (the cost-to-go grid has its nodes on the bounds, the lead's grid its cell centres)."""
    key = (id(scenario), shape, size, margin, h, float(gx[0]), float(gy[0]), len(gx), len(gy))
    hit = _FREE_CACHE.get(key)
    if hit is not None and hit[0] is scenario:
        return hit[1]
    free = free_cells(scenario, gx, gy, shape, size, scenario.epsilon + margin)
    if len(_FREE_CACHE) > 64:
        _FREE_CACHE.clear()
    _FREE_CACHE[key] = (scenario, free)
    return free


def _move_ok(free, dx, dy):
    """Which source cells (the slice of ``free`` that has a target) may take move (dx, dy): both ends free,
    no corner cutting on diagonals, and the two cells a knight move passes free."""
    nx, ny = free.shape
    si = slice(max(0, -dx), nx - max(0, dx))
    sj = slice(max(0, -dy), ny - max(0, dy))

    def cell(ox, oy):  # free[i + ox, j + oy] for every source cell (i, j)
        return free[si.start + ox:si.stop + ox, sj.start + oy:sj.stop + oy]

    ok = cell(0, 0) & cell(dx, dy)
    if abs(dx) == 2:
        ok &= cell(int(np.sign(dx)), 0) & cell(int(np.sign(dx)), dy)
    elif abs(dy) == 2:
        ok &= cell(0, int(np.sign(dy))) & cell(dx, int(np.sign(dy)))
    elif dx and dy:
        ok &= cell(dx, 0) & cell(0, dy)
    return si, sj, ok


def grid_distances_scipy(free: np.ndarray, h: float, seeds: np.ndarray, d0: np.ndarray) -> np.ndarray:
    """Shortest 16-neighbour path lengths (m) from a virtual source at distance ``d0`` of the cells
    ``seeds`` (k, 2) to every cell of the grid ``free`` (inf where unreachable), by scipy's Dijkstra on
    a sparse graph: the reference for :func:`grid_distances`."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    nx, ny = free.shape
    idx = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, w = [], [], []
    for dx, dy in _MOVES:
        si, sj, ok = _move_ok(free, dx, dy)
        rows.append(idx[si, sj][ok])
        cols.append(idx[si.start + dx:si.stop + dx, sj.start + dy:sj.stop + dy][ok])
        w.append(np.full(len(rows[-1]), h * np.hypot(dx, dy)))
    src = nx * ny
    if len(seeds):
        rows.append(np.full(len(seeds), src))
        cols.append(idx[seeds[:, 0], seeds[:, 1]])
        w.append(np.asarray(d0, float))
    G = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                   shape=(nx * ny + 1, nx * ny + 1)).tocsr()
    return dijkstra(G, directed=False, indices=src)[:-1].reshape(nx, ny)


def grid_distances(free: np.ndarray, h: float, seeds: np.ndarray, d0: np.ndarray) -> np.ndarray:
    """:func:`grid_distances_scipy`, computed by a compiled Dijkstra on the grid itself
    (:mod:`stlplan.kernels.dijkstra`; no sparse graph is built): the indoor lab's fields cost about a
    third of scipy's."""
    seeds = np.asarray(seeds, np.int64).reshape(-1, 2)
    return kernels.grid_dijkstra(np.ascontiguousarray(free, bool), float(h), seeds[:, 0].copy(), seeds[:, 1].copy(),
                                 np.array(d0, dtype=float).reshape(-1))


def nearest_fill(feature: np.ndarray, values: np.ndarray, h: float) -> np.ndarray:
    """Every cell: the value of the nearest ``feature`` cell (Euclidean) plus the distance to it (cell size
    ``h``). The nearest cells are :func:`stlplan.kernels.dijkstra.nearest_feature`'s, those of
    ``scipy.ndimage.distance_transform_edt(~feature, return_indices=True)`` (ties broken in exact cell
    units, not after scaling by ``h``)."""
    nx, ny = feature.shape
    ni = np.empty((nx, ny), np.int64)
    nj = np.empty((nx, ny), np.int64)
    d2 = np.empty((nx, ny))
    kernels.nearest_feature(np.ascontiguousarray(feature, dtype=bool), ni, nj, d2)
    I, J = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    return values[ni, nj] + np.sqrt(((ni - I) * h) ** 2 + ((nj - J) * h) ** 2)


class CostToGo:
    """Geodesic distance-to-goal field on a grid.

    Parameters
    ----------
    scenario : Scenario
    goal : (2,) goal position.
    shape, size : the robot footprint.
    margin : extra clearance required of free cells (besides ``epsilon``).
    resolution : cell size in metres (default: extent / 160, clipped to [0.08, 0.25]).
    """

    def __init__(self, scenario: Scenario, goal, shape: str, size: float, *, margin: float = 0.0,
                 resolution: float | None = None):
        self.goal = np.asarray(goal, float)
        # without static obstacles the workspace is convex: the geodesic distance is Euclidean
        self.euclidean = not scenario.obstacles
        if self.euclidean:
            return
        xmin, ymin, xmax, ymax = scenario.bounds
        ext = max(xmax - xmin, ymax - ymin)
        h = float(np.clip(ext / 160.0, 0.08, 0.25)) if resolution is None else float(resolution)
        nx, ny = int(np.ceil((xmax - xmin) / h)) + 1, int(np.ceil((ymax - ymin) / h)) + 1
        self.h, self.x0, self.y0, self.nx, self.ny = h, xmin, ymin, nx, ny
        gx = xmin + h * np.arange(nx)
        gy = ymin + h * np.arange(ny)
        free = free_mask(scenario, shape, size, margin, h, gx, gy)
        goal = np.asarray(goal, float)
        # the grid's distances from a virtual source linked to the free cells around the goal (exact
        # distances to it)
        ci, cj = (goal[0] - xmin) / h, (goal[1] - ymin) / h
        near = [(int(np.floor(ci)) + di, int(np.floor(cj)) + dj) for di in range(-2, 3) for dj in range(-2, 3)]
        near = np.array([(i, j) for i, j in near if 0 <= i < nx and 0 <= j < ny and free[i, j]], np.intp)
        near = near.reshape(-1, 2)
        d0 = np.hypot(gx[near[:, 0]] - goal[0], gy[near[:, 1]] - goal[1]) + 1e-12
        dist = grid_distances(free, h, near, d0)
        reach = np.isfinite(dist)
        if reach.any():
            # every other cell (inside obstacles, or cut off): the value of the nearest reachable cell plus the
            # distance to it, plus two cells, so that the field rises out of the free space
            filled = np.where(reach, dist, nearest_fill(reach, dist, h) + 2.0 * h)
        else:
            X, Y = np.meshgrid(gx, gy, indexing="ij")
            filled = np.hypot(X - goal[0], Y - goal[1])
        self.field = filled
        self.goal = goal

    @classmethod
    def for_robot(cls, scenario: Scenario, robot: Robot, *, margin: float = 0.0,
                  resolution: float | None = None) -> "CostToGo":
        """Cached field for a robot's goal and footprint in this scenario."""
        key = (id(scenario), tuple(np.round(robot.goal_xy, 9)), robot.shape, robot.size, margin, resolution)
        hit = _CACHE.get(key)
        if hit is not None and hit[0] is scenario:
            return hit[1]
        if len(_CACHE) > 512:
            _CACHE.clear()
        f = cls(scenario, robot.goal_xy, robot.shape, robot.size, margin=margin, resolution=resolution)
        _CACHE[key] = (scenario, f)
        return f

    def _cell(self, P):
        P = np.asarray(P, float)
        u = np.minimum(np.maximum((P[..., 0] - self.x0) / self.h, 0.0), self.nx - 1.000001)
        v = np.minimum(np.maximum((P[..., 1] - self.y0) / self.h, 0.0), self.ny - 1.000001)
        i = u.astype(np.intp)
        j = v.astype(np.intp)
        return i, j, u - i, v - j

    def __call__(self, P: np.ndarray) -> np.ndarray:
        """Bilinear interpolation at points P (..., 2) -> (...)."""
        if self.euclidean:
            D = np.asarray(P, float) - self.goal
            return np.hypot(D[..., 0], D[..., 1])
        i, j, fu, fv = self._cell(P)
        F = self.field
        return ((1 - fu) * (1 - fv) * F[i, j] + fu * (1 - fv) * F[i + 1, j]
                + (1 - fu) * fv * F[i, j + 1] + fu * fv * F[i + 1, j + 1])

    def descent(self, x: float, y: float) -> tuple[float, float]:
        """:meth:`value_and_heading` at one point, in Python floats (for closed-loop steering)."""
        if self.euclidean:
            dx, dy = self.goal[0] - x, self.goal[1] - y
            return math.hypot(dx, dy), math.atan2(dy, dx)
        u = min(max((x - self.x0) / self.h, 0.0), self.nx - 1.000001)
        v = min(max((y - self.y0) / self.h, 0.0), self.ny - 1.000001)
        i, j = int(u), int(v)
        fu, fv = u - i, v - j
        F = self._rows if hasattr(self, "_rows") else self._make_rows()
        f00, f10, f01, f11 = F[i][j], F[i + 1][j], F[i][j + 1], F[i + 1][j + 1]
        val = (1 - fu) * (1 - fv) * f00 + fu * (1 - fv) * f10 + (1 - fu) * fv * f01 + fu * fv * f11
        gx = (1 - fv) * (f10 - f00) + fv * (f11 - f01)
        gy = (1 - fu) * (f01 - f00) + fu * (f11 - f10)
        return val, math.atan2(-gy, -gx)

    def _make_rows(self):
        self._rows = self.field.tolist()
        return self._rows

    def value_and_heading(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Field value and direction (radians) of its steepest descent at P (..., 2).

        The direction comes from the gradient of the bilinear interpolant in the cell.
        """
        if self.euclidean:
            D = self.goal - np.asarray(P, float)
            return np.hypot(D[..., 0], D[..., 1]), np.arctan2(D[..., 1], D[..., 0])
        i, j, fu, fv = self._cell(P)
        F = self.field
        f00, f10, f01, f11 = F[i, j], F[i + 1, j], F[i, j + 1], F[i + 1, j + 1]
        val = (1 - fu) * (1 - fv) * f00 + fu * (1 - fv) * f10 + (1 - fu) * fv * f01 + fu * fv * f11
        gx = (1 - fv) * (f10 - f00) + fv * (f11 - f01)
        gy = (1 - fu) * (f01 - f00) + fu * (f11 - f10)
        return val, np.arctan2(-gy, -gx)
