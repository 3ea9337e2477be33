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


@helper
def _pop(hd, hc, n):  # pragma: no cover - compiled
    """Remove the smallest entry (hd[0], hc[0]: read it first) of the heap of n entries; returns n - 1."""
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
    return n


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
        n = _pop(hd, hc, n)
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


@kernel("void(b1[:, ::1], i8[:, ::1], i8[:, ::1], f8[:, ::1])")
def nearest_feature(feature, ni, nj, d2):  # pragma: no cover - compiled
    """For every cell of the grid, the nearest ``feature`` cell (Euclidean, in cells): its indices into
    ``ni``, ``nj`` and the squared distance into ``d2`` (nx, ny); -1 and inf where there is no feature.

    Felzenszwalb and Huttenlocher's two passes: the nearest feature down each column (i), then the lower
    envelope of the parabolas ``(j - j')^2 + g(i, j')^2`` along each row (j); among equally near features
    the one ``scipy.ndimage.distance_transform_edt(~feature, return_indices=True)`` returns, which is the
    reference (the tests compare indices and distances)."""
    nx, ny = feature.shape
    BIG = np.inf
    g = np.empty((nx, ny))  # squared distance to the nearest feature in the column
    gi = np.empty((nx, ny), np.int64)
    for j in range(ny):
        last = -1
        for i in range(nx):
            if feature[i, j]:
                last = i
            if last >= 0:
                g[i, j] = float(i - last) ** 2
                gi[i, j] = last
            else:
                g[i, j] = BIG
                gi[i, j] = -1
        last = -1
        for i in range(nx - 1, -1, -1):
            if feature[i, j]:
                last = i
            if last >= 0:
                dd = float(last - i) ** 2
                if dd < g[i, j]:
                    g[i, j] = dd
                    gi[i, j] = last
    v = np.empty(ny, np.int64)  # the envelope's parabolas (columns)
    z = np.empty(ny + 1)  # their boundaries
    for i in range(nx):
        k = -1
        for q in range(ny):
            if g[i, q] == BIG:
                continue
            fq = g[i, q] + q * q
            while k >= 0:
                p = v[k]
                s = (fq - (g[i, p] + p * p)) / (2.0 * (q - p))
                if s <= z[k]:
                    k -= 1
                else:
                    break
            k += 1
            v[k] = q
            if k == 0:
                z[k] = -BIG
            else:
                p = v[k - 1]
                z[k] = (fq - (g[i, p] + p * p)) / (2.0 * (q - p))
            z[k + 1] = BIG
        if k < 0:
            for j in range(ny):
                d2[i, j] = BIG
                ni[i, j] = -1
                nj[i, j] = -1
            continue
        m = 0
        for j in range(ny):
            while z[m + 1] < j:
                m += 1
            p = v[m]
            d2[i, j] = float(j - p) ** 2 + g[i, p]
            ni[i, j] = gi[i, p]
            nj[i, j] = p
