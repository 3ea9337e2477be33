"""Every conflict between the robots' trajectories (:func:`detect_conflicts`): the pairs, the
``"naive"`` loop, and the ``"hash"`` broad phase with its vectorized robustness."""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

from ..errors import ParameterError
from ..geometry import pair_clearance
from ..model import Scenario
from .conflict import MODES, Conflict
from .grid import common_grid
from .grouping import _bad, _elements, _pair_elements_1, _runs, _suspect
from .monitor import stl_pair_conflicts
from .pairs import _box_mu, _pair_params, _step_minima, pair_robustness

__all__ = ["detect_conflicts"]


def _pairs_of(N: int, robots_subset: Iterable[int] | None, involving: Iterable[int] | None):
    sub = np.arange(N) if robots_subset is None else np.unique(np.asarray(list(robots_subset), dtype=int))
    I, J = np.triu_indices(len(sub), k=1)
    I, J = sub[I], sub[J]
    if involving is not None:
        inv = np.zeros(N, dtype=bool)
        inv[list(involving)] = True
        m = inv[I] | inv[J]
        I, J = I[m], J[m]
    return I, J


def _naive(scenario, t, P, I, J, mode, between) -> list[Conflict]:
    robots, eps, N = scenario.robots, scenario.epsilon, len(scenario.robots)
    pair, G, V = [], [], []
    for i, j in zip(I.tolist(), J.tolist()):
        mu = pair_robustness(P[i], P[j], robots[i], robots[j], eps)
        g, v = _pair_elements_1(mu, P[i], P[j], robots, i, j, eps, mode, between)
        pair.append(np.full(len(g), i * N + j))
        G.append(g)
        V.append(v)
    if not G:
        return []
    return _runs(np.concatenate(pair), np.concatenate(G), np.concatenate(V), t, N)


def _focused(lo: np.ndarray, hi: np.ndarray, focus: np.ndarray, allowed: np.ndarray | None, tol: float):
    """The broad phase when every pair has a robot in ``focus`` (a few robots replanned at a conflict-tree
    node): each focus robot's chunk boxes against every robot's boxes of the same chunk, one broadcast of
    (len(focus), N, C) tests instead of hashing all N C boxes. The same pairs as the hashed grid (which
    keeps exactly the pairs whose boxes overlap), in the same (c, I, J) form."""
    N = lo.shape[0]
    ov = np.all((lo[focus][:, None] <= hi[None] + tol) & (lo[None] <= hi[focus][:, None] + tol), axis=-1)
    f, j, c = np.nonzero(ov)  # (len(focus), N, C)
    a = focus[f]
    I, J = np.minimum(a, j), np.maximum(a, j)
    m = I != J
    if allowed is not None:
        m &= allowed[I, J]
    code = np.unique((c[m] * N + I[m]) * N + J[m])
    c, rest = np.divmod(code, N * N)
    I, J = np.divmod(rest, N)
    return c, I, J


def _candidates(P: np.ndarray, rho: np.ndarray, L: int, C: int, allowed: np.ndarray | None,
                focus: np.ndarray | None = None):
    """Broad phase: (chunk, i, j) whose grown swept boxes overlap, via a uniform grid.

    P (N, C*L+1, 2) padded positions; rho (N,) growth (footprint + epsilon);
    allowed (N, N) bool or None; focus: robot indices such that every allowed pair has one of them
    (then the boxes of those robots are tested against all others directly, :func:`_focused`).
    Returns arrays c, I, J (I < J).
    """
    N = P.shape[0]
    Pt = np.ascontiguousarray(P.transpose(0, 2, 1))  # (N, 2, n): reduce along contiguous memory
    body = Pt[:, :, :C * L].reshape(N, 2, C, L)
    nxt = Pt[:, :, L::L][:, :, :C]  # first sample of the next chunk closes each chunk
    lo = (np.minimum(body.min(axis=3), nxt) - rho[:, None, None]).transpose(0, 2, 1)  # (N, C, 2)
    hi = (np.maximum(body.max(axis=3), nxt) + rho[:, None, None]).transpose(0, 2, 1)
    if focus is not None and 0 < len(focus) * 8 <= N:
        return _focused(lo, hi, focus, allowed, 1e-9)
    w = hi - lo
    ext = np.maximum(w[..., 0], w[..., 1])
    h = max(float(ext.mean()), 2.0 * float(rho.max()), 1e-9)
    origin = lo.reshape(-1, 2).min(axis=0)
    c0 = np.floor((lo - origin) / h).astype(np.int64)
    c1 = np.floor((hi - origin) / h).astype(np.int64)
    nx = c1[..., 0] - c0[..., 0] + 1
    ny = c1[..., 1] - c0[..., 1] + 1
    GX = int(c1[..., 0].max()) + 1
    GY = int(c1[..., 1].max()) + 1
    cnt = (nx * ny).reshape(-1)
    rid = np.repeat(np.repeat(np.arange(N), C), cnt)
    cid = np.repeat(np.tile(np.arange(C), N), cnt)
    first = np.cumsum(cnt) - cnt
    local = np.arange(int(cnt.sum())) - np.repeat(first, cnt)
    nyr = np.repeat(ny.reshape(-1), cnt)
    cx = np.repeat(c0[..., 0].reshape(-1), cnt) + local // nyr
    cy = np.repeat(c0[..., 1].reshape(-1), cnt) + local % nyr
    key = (cid * GX + cx) * GY + cy
    o = np.argsort(key, kind="stable")
    key, rid, cid = key[o], rid[o], cid[o]
    cs, Is, Js = [], [], []
    d = 1
    while d < len(key):
        same = key[d:] == key[:-d]
        if not same.any():
            break
        a = rid[:-d][same]
        b = rid[d:][same]
        cs.append(cid[:-d][same])
        Is.append(np.minimum(a, b))
        Js.append(np.maximum(a, b))
        d += 1
    if not cs:
        return (np.empty(0, np.int64),) * 3
    c = np.concatenate(cs)
    I = np.concatenate(Is)
    J = np.concatenate(Js)
    code = np.unique((c * N + I) * N + J)
    c, rest = np.divmod(code, N * N)
    I, J = np.divmod(rest, N)
    m = I != J
    if allowed is not None:
        m &= allowed[I, J]
    c, I, J = c[m], I[m], J[m]
    # exact overlap of the grown boxes (closed, with a hair of tolerance)
    tol = 1e-9
    ov = np.all((lo[I, c] <= hi[J, c] + tol) & (lo[J, c] <= hi[I, c] + tol), axis=-1)
    return c[ov], I[ov], J[ov]


def _hashed(scenario, t, P, I, J, mode, between, chunk_s, focus=None) -> list[Conflict]:
    robots, eps = scenario.robots, scenario.epsilon
    N, n = P.shape[0], P.shape[1]
    if len(I) == 0 or n == 0:
        return []
    L = max(1, int(round(chunk_s / scenario.dt)))
    L = min(L, max(1, n - 1))
    C = max(1, -(-(n - 1) // L))
    pad = C * L + 1 - n
    Pp = np.concatenate([P, np.repeat(P[:, -1:], pad, axis=1)], axis=1) if pad > 0 else P
    allowed = np.zeros((N, N), dtype=bool)
    allowed[I, J] = True
    rho = np.array([r.size for r in robots], dtype=float) + eps
    c, I, J = _candidates(Pp, rho, L, C, allowed, focus)
    if len(c) == 0:
        return []
    ks = c[:, None] * L + np.arange(L + 1)[None, :]  # (M, L+1)
    Pi = Pp[I[:, None], ks]
    Pj = Pp[J[:, None], ks]
    kind, sb, r, off, d = _pair_params(robots, I, J, eps)
    mu = np.empty(ks.shape)
    mb = kind == 0
    if mb.any():
        mu[mb] = _box_mu(Pi[mb], Pj[mb], d[mb][:, None])
    if (~mb).any():
        for q in np.flatnonzero(~mb):  # few in practice; exact pair_clearance arithmetic
            ri, rj = robots[I[q]], robots[J[q]]
            mu[q] = (-2.0 * eps) + pair_clearance(Pi[q], Pj[q], ri.shape, ri.size, rj.shape, rj.size)
    # only blocks that can hold a flag are looked at further
    D = Pi - Pj
    sus = None
    if between:
        sus = _suspect(mu, D, kind, mode)
        hit = sus.any(axis=1) | _bad(mu, mode).any(axis=1)
    else:
        hit = _bad(mu, mode).any(axis=1)
    if not hit.any():
        return []
    c, I, J, mu, D, kind, sb, r, off = (a[hit] for a in (c, I, J, mu, D, kind, sb, r, off))
    seg = None
    if between:
        seg = _step_minima(D, sus[hit], kind, sb, r, off)
    F, V = _elements(mu, seg, mode)
    g = 2 * (c[:, None] * L) + np.arange(2 * L)[None, :]
    F &= g < 2 * (n - 1)  # padding past the grid end
    rr, cc = np.nonzero(F)
    gg = g[rr, cc]
    vv = V[rr, cc]
    pp = I[rr] * N + J[rr]
    # the very last grid sample belongs to no chunk's body
    lastk = n - 1
    lc = lastk // L if lastk < C * L else C - 1
    col = lastk - lc * L
    m = (c == lc) & _bad(mu[:, col], mode)
    if m.any():
        gg = np.r_[gg, np.full(int(m.sum()), 2 * lastk)]
        vv = np.r_[vv, mu[m, col]]
        pp = np.r_[pp, I[m] * N + J[m]]
    return _runs(pp, gg, vv, t, N)


def detect_conflicts(scenario: Scenario, trajectories: Sequence | None = None, *, mode: str = "stl",
                     between: bool = True, method: str = "hash", robots: Iterable[int] | None = None,
                     involving: Iterable[int] | None = None, chunk_s: float = 2.0,
                     grid: tuple[np.ndarray, np.ndarray] | None = None) -> list[Conflict]:
    """Every conflict between the robots' trajectories.

    Parameters
    ----------
    scenario : Scenario (robots in the order of ``trajectories``, dt, epsilon).
    trajectories : one per robot (Trajectory, LowLevelPlan or (t, xy)); or ``grid``.
    mode : ``"stl"`` (mu < 0, STL-KCBS) or ``"intersect"`` (footprints meet, K-CBS).
    between : also check between samples (exact, see the module docstring).
    method : ``"hash"`` (vectorized, broad phase on a grid), ``"naive"``
        (loop over pairs) or ``"monitor"`` (:func:`stl_pair_conflicts` per pair).
    robots : only pairs among these robot indices.
    involving : only pairs with at least one robot in this set.
    chunk_s : time chunk of the broad phase, seconds.
    grid : ``common_grid(...)`` already computed.

    Returns
    -------
    list of Conflict, sorted by (i, j, t_s).
    """
    if mode not in MODES:
        raise ParameterError(f"mode: must be one of {MODES}, got {mode!r}")
    t, P = grid if grid is not None else common_grid(trajectories, scenario.dt)
    N = P.shape[0]
    if N != len(scenario.robots):
        raise ParameterError(f"trajectories: {N} given for the {len(scenario.robots)} robots of the scenario")
    I, J = _pairs_of(N, robots, involving)
    if method == "hash":
        focus = None if involving is None else np.unique(np.asarray(list(involving), dtype=np.int64))
        out = _hashed(scenario, t, P, I, J, mode, between, chunk_s, focus)
    elif method == "naive":
        out = _naive(scenario, t, P, I, J, mode, between)
    elif method == "monitor":
        out = []
        for i, j in zip(I.tolist(), J.tolist()):
            out += stl_pair_conflicts(scenario, None, i, j, mode=mode, between=between, grid=(t, P))
    else:
        raise ParameterError(f"method: must be 'hash', 'naive' or 'monitor', got {method!r}")
    out.sort(key=lambda c: (c.i, c.j, c.t_s))
    return out
