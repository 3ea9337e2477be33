"""Dijkstra on a 16-neighbour grid, the cost-to-go fields of :mod:`stlplan.costtogo`.

:func:`stlplan.costtogo.grid_distances_scipy` (scipy's sparse-graph
Dijkstra on the same moves) is the reference the tests compare it with.
"""
import numpy as np

from stlplan.kernels._define import helper, kernel


@helper
def _push(hd, hc, n, d, c):  # pragma: no cover - compiled
    """Add (d, c) to the binary min-heap hd/hc of n entries; returns n + 1."""
    hd[n] = d
    hc[n] = c
    q = n
    while q > 0:
        p = (q - 1) // 2
        if hd[p] <= hd[q]:
            break
        hd[p], hd[q] = hd[q], hd[p]
        hc[p], hc[q] = hc[q], hc[p]
        q = p
    return n + 1


@kernel("f8[:, ::1](b1[:, ::1], f8, i8[::1], i8[::1], f8[::1])")
def grid_dijkstra(free, h, si, sj, d0):  # pragma: no cover - compiled
    """Path lengths over the grid ``free`` (nx, ny) from the cells (si, sj) at distances d0: moves
    (1,0), (1,1), (1,2) and their symmetries (cell size h), no corner cutting, knight moves only
    where the two cells they pass are free; inf where unreachable."""
    nx, ny = free.shape
    dist = np.full((nx, ny), np.inf)
    moves = np.array([[1, 0], [0, 1], [1, 1], [1, -1], [1, 2], [2, 1], [1, -2], [2, -1],
                      [-1, 0], [0, -1], [-1, -1], [-1, 1], [-1, -2], [-2, -1], [-1, 2], [-2, 1]])
    wm = np.empty(16)
    for m in range(16):
        wm[m] = h * np.sqrt(float(moves[m, 0] ** 2 + moves[m, 1] ** 2))
    # binary min-heap of (distance, cell) with lazy deletion
    cap = 16 * nx * ny + len(si) + 1
    hd = np.empty(cap)
    hc = np.empty(cap, np.int64)
    n = 0
    for k in range(len(si)):
        c = si[k] * ny + sj[k]
        if d0[k] < dist[si[k], sj[k]]:
            dist[si[k], sj[k]] = d0[k]
        n = _push(hd, hc, n, d0[k], c)
    while n > 0:
        d = hd[0]
        c = hc[0]
        n -= 1
        hd[0] = hd[n]
        hc[0] = hc[n]
        q = 0
        while True:
            a = 2 * q + 1
            if a >= n:
                break
            if a + 1 < n and hd[a + 1] < hd[a]:
                a += 1
            if hd[q] <= hd[a]:
                break
            hd[a], hd[q] = hd[q], hd[a]
            hc[a], hc[q] = hc[q], hc[a]
            q = a
        i = c // ny
        j = c - i * ny
        if d > dist[i, j]:
            continue
        for m in range(16):
            dx = moves[m, 0]
            dy = moves[m, 1]
            a = i + dx
            b = j + dy
            if a < 0 or a >= nx or b < 0 or b >= ny or not free[a, b]:
                continue
            if abs(dx) == 2:
                sx = 1 if dx > 0 else -1
                if not (free[i + sx, j] and free[i + sx, b]):
                    continue
            elif abs(dy) == 2:
                sy = 1 if dy > 0 else -1
                if not (free[i, j + sy] and free[a, j + sy]):
                    continue
            elif dx != 0 and dy != 0:
                if not (free[a, j] and free[i, b]):
                    continue
            nd = d + wm[m]
            if nd < dist[a, b]:
                dist[a, b] = nd
                n = _push(hd, hc, n, nd, a * ny + b)
    return dist
