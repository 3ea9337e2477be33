"""Plain numpy versions of the lead's sweep and walks on boolean layers: the reference of the lead kernels.

These are the library's first implementation (slicing on (nx, ny) boolean
grids), kept so that :mod:`stlplan.kernels.lead` is checked against a
version written the obvious way (tests/test_guide.py; bench/bench_leads.py
times both). Nothing in the planners uses this module. ``allow``: a dict step -> boolean grid of the cells the step
may be taken from. :func:`build` is ``SpaceTimeLead.build`` on them.
"""

import math

import numpy as np

from stlplan.guide import _setup

STEPS = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)]


def allow_of(F, retreat):
    """Per step, the cells from which it raises the cost-to-go ``F`` by at most ``retreat``."""
    F = np.where(np.isfinite(F), F, 1e9)
    nx, ny = F.shape
    allow = {}
    for di, dj in STEPS:
        if di or dj:
            M = np.zeros((nx, ny), bool)
            src, dst = shift(di, dj, nx, ny)
            M[src] = F[dst] <= F[src] + retreat
            allow[di, dj] = M
    return allow


def dilate(mask):
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    col = out.copy()
    out[:, 1:] |= col[:, :-1]
    out[:, :-1] |= col[:, 1:]
    return out


def shift(di, dj, nx, ny):
    src = (slice(max(0, -di), nx - max(0, di)), slice(max(0, -dj), ny - max(0, dj)))
    dst = (slice(max(0, di), nx + min(0, di)), slice(max(0, dj), ny + min(0, dj)))
    return src, dst


def grow(mask, allow):
    out = mask.copy()
    for (di, dj), A in allow.items():
        src, dst = shift(di, dj, *mask.shape)
        out[dst] |= (mask & A)[src]
    return out


def min3(A):
    B = A.copy()
    np.minimum(B[1:], A[:-1], out=B[1:])
    np.minimum(B[:-1], A[1:], out=B[:-1])
    C = B.copy()
    np.minimum(C[:, 1:], B[:, :-1], out=C[:, 1:])
    np.minimum(C[:, :-1], B[:, 1:], out=C[:, :-1])
    return C


def blocked_of(shape, ilo, ihi, jlo, jhi, act, m):
    B = np.zeros(shape, bool)
    for mm in (m - 1, m):
        for c in np.flatnonzero(act[:, mm]):
            B[ilo[c, mm]:ihi[c, mm] + 1, jlo[c, mm]:jhi[c, mm] + 1] = True
    return B


def sweep(free, blocked, start, goal, m0, M, m_hold, tau, t_park, allow=None, extra=0):
    """``blocked(m)``: the blocked cells of layer m (or None)."""
    layers = []
    R = np.zeros(free.shape, bool)
    R[start] = True
    layers.append(R)
    arrive = -1
    last = M if extra <= 0 else None
    for m in range(m0 + 1, M + 1):
        B = blocked(m)
        if m <= m_hold:
            Rh = R if B is None else R & ~B
            if Rh.any():
                layers.append(Rh)
                R = Rh
                continue
        R = (dilate(R) if allow is None else grow(R, allow)) & free
        if B is not None:
            R &= ~B
        if not R.any():
            break
        layers.append(R)
        if arrive < 0:
            if R[goal] and m * tau >= t_park - 1e-9:
                arrive = m
                if extra <= 0:
                    break
                last = min(M, m + extra)
        elif R[goal]:
            arrive = m
        if last is not None and m >= last:
            break
    if arrive < 0:
        return None
    del layers[arrive - m0 + 1:]
    return layers


def shortest_walk(layers, start, goal, allow=None):
    nx, ny = layers[0].shape
    n = len(layers)
    big = np.float32(1e9)
    D = [None] * n
    D[-1] = (goal[0], goal[0] + 1, goal[1], goal[1] + 1, np.zeros((1, 1), np.float32))
    Tn = np.ones((1, 1), bool)
    for k in range(n - 2, -1, -1):
        p0, p1, q0, q1, V = D[k + 1]
        a0, a1, b0, b1 = max(0, p0 - 1), min(nx, p1 + 1), max(0, q0 - 1), min(ny, q1 + 1)
        G = np.zeros((a1 - a0, b1 - b0), bool)
        G[p0 - a0:p1 - a0, q0 - b0:q1 - b0] = Tn
        T = dilate(G) & layers[k][a0:a1, b0:b1]
        ii = np.flatnonzero(T.any(axis=1))
        jj = np.flatnonzero(T.any(axis=0))
        i0, i1, j0, j1 = a0 + int(ii[0]), a0 + int(ii[-1]) + 1, b0 + int(jj[0]), b0 + int(jj[-1]) + 1
        W = np.full((a1 - a0, b1 - b0), big, np.float32)
        W[p0 - a0:p1 - a0, q0 - b0:q1 - b0] = V
        Mv = min3(W) + 1.0
        np.minimum(Mv, W, out=Mv)
        Tn = T[i0 - a0:i1 - a0, j0 - b0:j1 - b0]
        Mv = Mv[i0 - a0:i1 - a0, j0 - b0:j1 - b0]
        Mv[~Tn] = big
        D[k] = (i0, i1, j0, j1, Mv)

    def val(k, i, j):
        i0, i1, j0, j1, V = D[k]
        return V[i - i0, j - j0] if (i0 <= i < i1 and j0 <= j < j1) else big

    i, j = start
    path = [(i, j)]
    last = (0, 0)
    for k in range(1, n):
        here = val(k - 1, i, j)
        best, score = None, None
        for s in STEPS:
            a, b = i + s[0], j + s[1]
            v = val(k, a, b) + (0.0 if s == (0, 0) else 1.0)
            if v > here + 1e-3:
                continue
            sc = (0 if (allow is None or s == (0, 0) or allow[s][i, j]) else 2) + (0 if s == last else 1)
            if best is None or sc < score:
                best, score = s, sc
        i, j = i + best[0], j + best[1]
        if best != (0, 0):
            last = best
        path.append((i, j))
    return np.array(path)


def walk_back(layers, goal, F, h, allow=None):
    nx, ny = F.shape
    path = [goal]
    i, j = goal
    for k in range(len(layers) - 2, -1, -1):
        i0, i1, j0, j1 = max(0, i - 1), min(nx, i + 2), max(0, j - 1), min(ny, j + 2)
        sub = layers[k][i0:i1, j0:j1]
        cost = np.where(sub, F[i0:i1, j0:j1], np.inf)
        if allow is not None:
            for a in range(i0, i1):
                for b in range(j0, j1):
                    if (a, b) != (i, j) and not allow[i - a, j - b][a, b]:
                        cost[a - i0, b - j0] = np.inf
        if sub[i - i0, j - j0]:
            cost[i - i0, j - j0] -= 1e-3 * h
        a, b = np.unravel_index(int(np.argmin(cost)), cost.shape)
        i, j = i0 + int(a), j0 + int(b)
        path.append((i, j))
    return np.array(path[::-1])


def build(sc, robot, cons, p0, t0, *, field, need, v_max, margin=0.0, h=0.2, tau=0.25, hold=0.0, horizon=None,
           shape="early", slack=0.0, retreat=math.inf, retreat_wait=10.0):
    """``SpaceTimeLead.build`` with these sweeps and walks (its grid, set-up and points, the same steps):
    (t, xy) or None."""
    setup = _setup(sc, robot, cons, p0, t0, field, need, v_max, margin, h, tau, horizon, shape, slack)
    if setup is None:
        return None
    grid, start, goal, m0, t_park, extra = setup
    cache = grid.__dict__.setdefault("_ref_blocked", {})  # the numpy version cached blocked layers too

    def blocked(m):
        if not grid.items:
            return None
        if m not in cache:
            cache[m] = blocked_of(grid.free.shape, grid.ilo, grid.ihi, grid.jlo, grid.jhi, grid.act, m)
        return cache[m]

    def sweep_to(M, allow):
        for hh in ((hold, 0.0) if hold > 0.0 else (0.0,)):
            m_hold = m0 + int(math.floor(hh / tau + 1e-9))
            layers = sweep(grid.free, blocked, start, goal, m0, M, m_hold, tau, t_park, allow, extra)
            if layers is not None:
                return layers
        return None

    layers = sweep_to(grid.M, None)
    if layers is None:
        return None
    allow = None
    if math.isfinite(retreat):
        known = grid.__dict__.setdefault("_ref_allow", {})
        if retreat not in known:
            known[retreat] = allow_of(grid.F, retreat)
        allow = known[retreat]
        kept = sweep_to(min(grid.M, m0 + len(layers) - 1 + int(math.ceil(retreat_wait / tau))), allow)
        if kept is not None:
            layers = kept
        else:
            allow = None
    path = shortest_walk(layers, start, goal, allow) if shape == "short" else \
        walk_back(layers, goal, grid.F, h, allow)
    return grid.points(path, p0, t0, m0)
