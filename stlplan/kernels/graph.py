"""Dijkstra on a sparse graph in CSR form: the visibility graph of the shortest-path lower bound
(:func:`stlplan.geometry.shortest_path_length`).

scipy's ``scipy.sparse.csgraph.dijkstra`` is the reference the tests compare with.
"""

import numpy as np

from stlplan.kernels._define import kernel
from stlplan.kernels.dijkstra import _pop, _push


@kernel("f8(i8[::1], i8[::1], f8[::1], i8, i8)")
def graph_dijkstra(indptr, indices, weights, source, target):  # pragma: no cover - compiled
    """Length of the shortest path from node ``source`` to node ``target`` over the edges ``indices[indptr[u]:
    indptr[u + 1]]`` of each node u with ``weights`` (>= 0); inf when there is none."""
    n = indptr.shape[0] - 1
    dist = np.full(n, np.inf)
    done = np.zeros(n, np.bool_)
    cap = indices.shape[0] + 1
    hd = np.empty(cap)
    hc = np.empty(cap, np.int64)
    dist[source] = 0.0
    hd[0] = 0.0
    hc[0] = source
    h = 1
    while h > 0:
        d = hd[0]
        u = hc[0]
        h = _pop(hd, hc, h)
        if done[u]:
            continue
        done[u] = True
        if u == target:
            return d
        for e in range(indptr[u], indptr[u + 1]):
            v = indices[e]
            nd = d + weights[e]
            if nd < dist[v]:
                dist[v] = nd
                if h < cap:
                    h = _push(hd, hc, h, nd, v)
    return dist[target]
