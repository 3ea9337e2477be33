"""The space-time lead's layer sweep and walks on bit-packed grids (:mod:`stlplan.guide`).

A layer is a boolean (nx, ny) grid packed along y into ``W = ceil(ny / 64)``
words per row (bit ``b`` of word ``w`` is cell ``j = 64 w + b``;
:func:`stlplan.kernels.pack`). A move to the 8 neighbours is then a row
offset and a one-bit shift with carry, so a layer of a 150 x 150 grid is
about 450 word operations per move direction. Bits beyond ``ny`` may be set
by a shift; every result is masked by the free cells or a layer, which have
none there.

Steps are numbered ``s = 3 (di + 1) + (dj + 1)`` (4: stay), the order of
``guide._STEPS``; an ``allow`` array holds, per step, the cells it may be
taken from (row 4: all). The numpy version of the same sweeps and walks,
:mod:`stlplan.kernels.lead_reference`, is what the tests compare them with.
"""

import numpy as np

from stlplan.kernels._define import helper, kernel

ONE = np.uint64(1)
ZERO = np.uint64(0)
S63 = np.uint64(63)
BIG = np.int64(1 << 30)  # moves to go outside the tube


@helper
def _bit3(P, k, i, j):  # pragma: no cover - compiled
    return (P[k, i, j >> 6] >> np.uint64(j & 63)) & ONE


@helper
def _grow(R, A, use_allow, out, r0, r1):  # pragma: no cover - compiled
    """``out`` (rows r0 - 1 .. r1 + 1, clipped) = ``R`` plus every cell one move from R's rows r0..r1, a move
    of step s taken only from the cells of ``A[s]`` when ``use_allow``. Rows of R outside r0..r1 must be
    empty; rows of out outside the range are left as they are."""
    nx, W = R.shape
    a0, a1 = max(0, r0 - 1), min(nx - 1, r1 + 1)
    for i in range(a0, a1 + 1):
        for w in range(W):
            out[i, w] = R[i, w]
    for s in range(9):
        if s == 4:
            continue
        di, dj = s // 3 - 1, s % 3 - 1
        for i in range(r0, r1 + 1):
            a = i + di
            if a < 0 or a >= nx:
                continue
            if dj == 0:
                for w in range(W):
                    v = R[i, w] & A[s, i, w] if use_allow else R[i, w]
                    out[a, w] |= v
            elif dj == 1:
                carry = ZERO
                for w in range(W):
                    v = R[i, w] & A[s, i, w] if use_allow else R[i, w]
                    out[a, w] |= (v << ONE) | carry
                    carry = v >> S63
            else:
                carry = ZERO
                for w in range(W - 1, -1, -1):
                    v = R[i, w] & A[s, i, w] if use_allow else R[i, w]
                    out[a, w] |= (v >> ONE) | carry
                    carry = v << S63


@helper
def _paint(B, ilo, ihi, jlo, jhi, act, mm):  # pragma: no cover - compiled
    """OR the boxes of the constraints active at layer ``mm`` into B (inclusive cell ranges)."""
    for c in range(ilo.shape[0]):
        if not act[c, mm]:
            continue
        j0, j1 = jlo[c, mm], jhi[c, mm]
        for w in range(j0 >> 6, (j1 >> 6) + 1):
            lo = max(j0 - 64 * w, 0)
            hi = min(j1 - 64 * w, 63)
            nb = hi - lo + 1
            if nb == 64:
                m = ~ZERO
            else:
                m = ((ONE << np.uint64(nb)) - ONE) << np.uint64(lo)
            for i in range(ilo[c, mm], ihi[c, mm] + 1):
                B[i, w] |= m


@kernel("i8(u8[:, ::1], u8[:, :, ::1], b1, u8[:, :, ::1], b1[::1], i8[:, ::1], i8[:, ::1], i8[:, ::1], i8[:, ::1], "
        "b1[:, ::1], b1, i8, i8, i8, i8, i8, i8, i8, f8, f8, i8, u8[:, :, ::1])")
def lead_sweep(free, A, use_allow, blocked, have, ilo, ihi, jlo, jhi, act, items,
          si, sj, gi, gj, m0, M, m_hold, tau, t_park, extra, layers):  # pragma: no cover - compiled
    """Forward reachability (``guide._LayerGrid.sweep``) into ``layers`` (>= M - m0 + 1 of them); returns the
    number of layers up to the arrival, 0 when no layer up to M holds the goal at or after ``t_park``.

    ``blocked[m]`` (cells blocked at layer m or m - 1) is painted from the boxes the first time layer m is
    needed (``have[m]``) and kept for later sweeps of the same constraint set."""
    nx, W = free.shape
    for i in range(nx):
        for w in range(W):
            layers[0, i, w] = ZERO
    layers[0, si, sj >> 6] = ONE << np.uint64(sj & 63)
    n = 1
    arrive = -1
    last = M if extra <= 0 else -1
    for m in range(m0 + 1, M + 1):
        if items and not have[m]:
            for i in range(nx):
                for w in range(W):
                    blocked[m, i, w] = ZERO
            _paint(blocked[m], ilo, ihi, jlo, jhi, act, m - 1)
            _paint(blocked[m], ilo, ihi, jlo, jhi, act, m)
            have[m] = True
        R = layers[n - 1]
        out = layers[n]
        if m <= m_hold:  # holding at the start, unless the start is taken
            anyv = ZERO
            for i in range(nx):
                for w in range(W):
                    v = R[i, w] & ~blocked[m, i, w] if items else R[i, w]
                    out[i, w] = v
                    anyv |= v
            if anyv != ZERO:
                n += 1
                continue
        _grow(R, A, use_allow, out, 0, nx - 1)
        anyv = ZERO
        for i in range(nx):
            for w in range(W):
                v = out[i, w] & free[i, w]
                if items:
                    v &= ~blocked[m, i, w]
                out[i, w] = v
                anyv |= v
        if anyv == ZERO:
            break
        n += 1
        if arrive < 0:
            if _bit3(layers, n - 1, gi, gj) and m * tau >= t_park - 1e-9:
                arrive = m
                if extra <= 0:
                    break
                last = min(M, m + extra)
        elif _bit3(layers, n - 1, gi, gj):
            arrive = m
        if last >= 0 and m >= last:
            break
    if arrive < 0:
        return 0
    return arrive - m0 + 1


@kernel("void(u8[:, :, ::1], i8, i8, i8, i8, i8, i8, u8[:, :, ::1], b1, i8[:, ::1])")
def lead_shortest_walk(layers, n, ny, si, sj, gi, gj, A, use_allow, path):  # pragma: no cover - compiled
    """The walk with the fewest moves (``guide._shortest_walk``) into ``path`` (n, 2)."""
    _, nx, W = layers.shape
    # the tube: cells of each layer from which the goal is reached in time, and each layer's rows
    T = np.zeros((n, nx, W), np.uint64)
    T[n - 1, gi, gj >> 6] = ONE << np.uint64(gj & 63)
    box = np.empty((n, 4), np.int64)  # i0, i1, j0, j1 (exclusive ends)
    box[n - 1, 0], box[n - 1, 1], box[n - 1, 2], box[n - 1, 3] = gi, gi + 1, gj, gj + 1
    for k in range(n - 2, -1, -1):
        _grow(T[k + 1], T, False, T[k], box[k + 1, 0], box[k + 1, 1] - 1)  # T: unread (no allow)
        i0, i1, wlo, whi = nx, -1, W, -1
        for i in range(max(0, box[k + 1, 0] - 1), min(nx, box[k + 1, 1] + 1)):
            rowany = ZERO
            for w in range(W):
                v = T[k, i, w] & layers[k, i, w]
                T[k, i, w] = v
                rowany |= v
            if rowany != ZERO:
                i0 = min(i0, i)
                i1 = max(i1, i)
        if i1 < 0:  # cannot happen: every layer was grown from the one before
            for q in range(n):
                path[q, 0], path[q, 1] = si, sj
            return
        j0, j1 = ny, -1
        for i in range(i0, i1 + 1):
            for w in range(W):
                v = T[k, i, w]
                if v != ZERO:
                    for b in range(64):
                        if (v >> np.uint64(b)) & ONE:
                            j0 = min(j0, 64 * w + b)
                            break
                    for b in range(63, -1, -1):
                        if (v >> np.uint64(b)) & ONE:
                            j1 = max(j1, 64 * w + b)
                            break
        box[k, 0], box[k, 1], box[k, 2], box[k, 3] = i0, i1 + 1, j0, j1 + 1
    off = np.empty(n + 1, np.int64)
    off[0] = 0
    for k in range(n):
        off[k + 1] = off[k] + (box[k, 1] - box[k, 0]) * (box[k, 3] - box[k, 2])
    V = np.empty(off[n], np.int64)
    V[off[n - 1]] = 0
    for k in range(n - 2, -1, -1):
        i0, i1, j0, j1 = box[k, 0], box[k, 1], box[k, 2], box[k, 3]
        p0, p1, q0, q1 = box[k + 1, 0], box[k + 1, 1], box[k + 1, 2], box[k + 1, 3]
        for i in range(i0, i1):
            for j in range(j0, j1):
                cost = BIG
                if _bit3(T, k, i, j):
                    for s in range(9):
                        a, b = i + s // 3 - 1, j + s % 3 - 1
                        if p0 <= a < p1 and q0 <= b < q1 and _bit3(T, k + 1, a, b):
                            c = V[off[k + 1] + (a - p0) * (q1 - q0) + (b - q0)] + (0 if s == 4 else 1)
                            if c < cost:
                                cost = c
                V[off[k] + (i - i0) * (j1 - j0) + (j - j0)] = cost
    i, j = si, sj
    path[0, 0], path[0, 1] = i, j
    last = 4
    for k in range(1, n):
        here = _val(V, off, box, T, k - 1, i, j)
        best, score = -1, 0
        for s in range(9):
            a, b = i + s // 3 - 1, j + s % 3 - 1
            cost = _val(V, off, box, T, k, a, b) + (0 if s == 4 else 1)
            if cost > here:
                continue
            sc = (0 if (not use_allow or s == 4 or _bit3(A, s, i, j)) else 2) + (0 if s == last else 1)
            if best < 0 or sc < score:
                best, score = s, sc
        if best < 0:  # cannot happen: the walk stays in the tube
            best = 4
        i, j = i + best // 3 - 1, j + best % 3 - 1
        if best != 4:
            last = best
        path[k, 0], path[k, 1] = i, j


@helper
def _val(V, off, box, T, k, i, j):  # pragma: no cover - compiled
    i0, i1, j0, j1 = box[k, 0], box[k, 1], box[k, 2], box[k, 3]
    if i0 <= i < i1 and j0 <= j < j1 and _bit3(T, k, i, j):
        return V[off[k] + (i - i0) * (j1 - j0) + (j - j0)]
    return BIG


@kernel("void(u8[:, :, ::1], i8, i8, i8, f8[:, ::1], f8, u8[:, :, ::1], b1, i8[:, ::1])")
def lead_walk_back(layers, n, gi, gj, F, h, A, use_allow, path):  # pragma: no cover - compiled
    """From the goal in layer n - 1 back to layer 0 (``guide._LayerGrid.walk_back``) into ``path`` (n, 2)."""
    _, nx, W = layers.shape
    ny = F.shape[1]
    i, j = gi, gj
    path[n - 1, 0], path[n - 1, 1] = i, j
    for k in range(n - 2, -1, -1):
        i0, i1, j0, j1 = max(0, i - 1), min(nx, i + 2), max(0, j - 1), min(ny, j + 2)
        best, bi, bj = np.inf, i0, j0
        for a in range(i0, i1):
            for b in range(j0, j1):
                inl = _bit3(layers, k, a, b) != ZERO
                c = F[a, b] if inl else np.inf
                if use_allow and (a != i or b != j) and not _bit3(A, 3 * (i - a + 1) + (j - b + 1), a, b):
                    c = np.inf
                if a == i and b == j and inl:
                    c -= 1e-3 * h  # ties: stay
                if c < best:
                    best, bi, bj = c, a, b
        i, j = bi, bj
        path[k, 0], path[k, 1] = i, j
