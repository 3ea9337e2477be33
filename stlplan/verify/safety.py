"""The ``safe`` check at all times: static obstacles and the bounds, moving obstacles, robot pairs
(exact swept-volume tests, see :mod:`stlplan.verify`)."""

from __future__ import annotations

import math

import numpy as np
import shapely

from ..geometry import pair_clearance
from .checker import Checker, _count
from .swept import _lines, _min_signed, _seg_origin_2, _seg_origin_inf, _Shape, _slab

_BLOCK = 16  # pieces per block in the robot-robot pruning
_CHUNK = 200_000  # rows per vectorized batch


def _norm(shape: str) -> str:
    return "inf" if shape == "box" else "2"


def check_static(chk: Checker) -> None:
    """Static obstacles (swept footprints against an STRtree of the obstacles) and the bounds (the samples decide)."""
    sc, eps = chk.sc, chk.eps
    b = np.asarray(sc.bounds, float)
    shapes = [_Shape(o) for o in sc.obstacles]
    tree = shapely.STRtree([shapely.box(*s.bbox) for s in shapes]) if shapes else None
    best = upper = math.inf
    segA, segB, segS, owner, seg_k = [], [], [], [], []
    names = list(chk.usable)
    for ri, name in enumerate(names):
        tr, rb = chk.usable[name], chk.robots[name]
        P = tr.xy
        # bounds: convex footprint, convex bounds, linear motion -> the samples decide
        cb = np.minimum(np.minimum(P[:, 0] - b[0], b[2] - P[:, 0]),
                        np.minimum(P[:, 1] - b[1], b[3] - P[:, 1])) - rb.size
        best = min(best, float(cb.min()))
        bad = np.flatnonzero(cb < eps - chk.tol.bounds)
        if len(bad):
            k = int(bad[0])
            chk.fail("safe", f"{name} leaves the bounds at t={tr.t[k]:.2f} s (footprint clearance "
                             f"{cb[k]:.4g} m < epsilon = {eps:g}; {_count(len(bad), 'sample')})")
        if not shapes:
            continue
        # an actual clearance value (an upper bound of the minimum): every 16th sample, all obstacles
        sub = P[np.unique(np.r_[np.arange(0, len(P), 16), len(P) - 1])]
        upper = min(upper, float(_min_signed(shapes, sub, _norm(rb.shape)).min()) - rb.size)
        A, B = (P[:-1], P[1:]) if len(P) > 1 else (P, P)
        segA.append(A)
        segB.append(B)
        segS.append(np.full(len(A), rb.size))
        owner.append(np.full(len(A), ri))
        seg_k.append(np.arange(len(A)))
    if shapes and segA:
        A, B = np.concatenate(segA), np.concatenate(segB)
        S = np.concatenate(segS)
        # look at every segment that could come within epsilon (the safety decision) or below
        # an actual clearance value (the exact minimum)
        best = min(best, upper)
        Ex = np.maximum(S + eps, best + S)
        own, ks = np.concatenate(owner), np.concatenate(seg_k)
        isbox = np.array([chk.robots[n].shape == "box" for n in names])[own]
        lo, hi = np.minimum(A, B), np.maximum(A, B)
        q = shapely.box(lo[:, 0] - Ex, lo[:, 1] - Ex, hi[:, 0] + Ex, hi[:, 1] + Ex)
        si, oi = tree.query(q)
        order = np.argsort(oi, kind="stable")
        si, oi = si[order], oi[order]
        bounds_at = np.searchsorted(oi, np.arange(len(shapes) + 1))
        for o in range(len(shapes)):
            rows = si[bounds_at[o]:bounds_at[o + 1]]
            if not len(rows):
                continue
            sh = shapes[o]
            gap = np.max(np.maximum(sh.bbox[None, :2] - hi[rows], lo[rows] - sh.bbox[None, 2:]), axis=1)
            for shape, mask in (("box", isbox[rows]), ("disc", ~isbox[rows])):
                rr = rows[mask]
                if not len(rr):
                    continue
                norm = _norm(shape)
                c = sh.seg_distance(A[rr], B[rr], norm) - S[rr]
                ends = np.minimum(sh.point_signed(A[rr], norm), sh.point_signed(B[rr], norm)) - S[rr]
                best = min(best, float(c.min()), float(ends.min()))
                near = gap[mask] <= S[rr] + eps
                dec = rr[near]
                if not len(dec):
                    continue
                hit = sh.hits(A[dec], B[dec], shape, S[dec] + eps)
                _report_obstacle_hits(chk, dec[hit], c[near][hit], own, ks, names,
                                      f"obstacle {o} ({sh.describe()})")
    if names:
        chk.clear["obstacles"] = best


def _report_obstacle_hits(chk: Checker, rows, clear, own, ks, names, what: str) -> None:
    if not len(rows):
        return
    for ri in np.unique(own[rows]):
        name = names[ri]
        tr = chk.usable[name]
        mine = own[rows] == ri
        kk = np.sort(ks[rows[mine]])
        k = int(kk[0])
        t0 = float(tr.t[k])
        t1 = float(tr.t[min(k + 1, len(tr.t) - 1)])
        chk.fail("safe", f"{name} hits {what} between t={t0:.2f} s and t={t1:.2f} s "
                         f"(clearance {float(clear[mine].min()):.4g} m <= epsilon = {chk.eps:g}; "
                         f"{_count(len(kk), 'segment')})")


def check_moving(chk: Checker) -> None:
    """Moving obstacles: the relative motion, linear between merged breakpoints, swept against the shape."""
    sc, eps = chk.sc, chk.eps
    if not sc.dynamic_obstacles or not chk.usable:
        return
    T_all = max(float(tr.t[-1]) for tr in chk.usable.values())
    T_chk = max(T_all, float(sc.horizon))
    best = math.inf
    for oi, dob in enumerate(sc.dynamic_obstacles):
        sh = _Shape(dob.shape)
        wt = np.asarray(dob.times, float)
        for name, tr in chk.usable.items():
            rb = chk.robots[name]
            tg = np.unique(np.concatenate([tr.t, wt[(wt > 0) & (wt < T_chk)], [0.0, T_chk]]))
            P = np.stack([np.interp(tg, tr.t, tr.x), np.interp(tg, tr.t, tr.y)], axis=1)
            Q = P - dob.position(tg)
            A, B = (Q[:-1], Q[1:]) if len(Q) > 1 else (Q, Q)
            norm = _norm(rb.shape)
            cpt = sh.point_signed(Q, norm) - rb.size
            d = sh.seg_distance(A, B, norm) - rb.size
            best = min(best, float(cpt.min()), float(d.min()))
            near = np.flatnonzero(d <= eps + 1e-9)  # shapely decides; d only narrows the search
            if not len(near):
                continue
            hit = near[sh.hits(A[near], B[near], rb.shape, np.full(len(near), rb.size + eps))]
            if len(hit):
                k = int(hit[0])
                chk.fail("safe", f"{name} is hit by moving obstacle {oi} ({sh.kind}) between "
                                 f"t={tg[k]:.2f} s and t={tg[min(k + 1, len(tg) - 1)]:.2f} s "
                                 f"(clearance {float(d[hit].min()):.4g} m <= epsilon = {eps:g}; "
                                 f"{_count(len(hit), 'piece')})")
    chk.clear["moving"] = best


def check_pairs(chk: Checker) -> None:
    """Robot pairs on the merged time grid, pruned per block of pieces by the robots' bounding boxes."""
    names = list(chk.usable)
    R = len(names)
    if R < 2:
        return
    eps = chk.eps
    trs = [chk.usable[n] for n in names]
    rbs = [chk.robots[n] for n in names]
    tg = np.unique(np.concatenate([tr.t for tr in trs]))
    P = np.stack([np.stack([np.interp(tg, tr.t, tr.x), np.interp(tg, tr.t, tr.y)], axis=1) for tr in trs])
    if len(tg) == 1:
        tg = np.array([0.0, 0.0])
        P = np.concatenate([P, P], axis=1)
    N = len(tg)
    E = N - 1
    K = -(-E // _BLOCK)
    starts = np.arange(K) * _BLOCK
    lo = np.minimum.reduceat(P, starts, axis=1)
    hi = np.maximum.reduceat(P, starts, axis=1)
    nxt = P[:, np.minimum(starts + _BLOCK, N - 1)]
    lo, hi = np.minimum(lo, nxt), np.maximum(hi, nxt)
    size = np.array([r.size for r in rbs])
    isbox = np.array([r.shape == "box" for r in rbs])
    # an upper bound of the minimum clearance: the clearance at block starts
    best0 = math.inf
    Ps = P[:, starts]
    for i in range(R - 1):
        for j in range(i + 1, R):
            c = pair_clearance(Ps[i], Ps[j], rbs[i].shape, rbs[i].size, rbs[j].shape, rbs[j].size)
            best0 = min(best0, float(c.min()))
    thr = max(2.0 * eps, best0)
    # candidate (pair, block): lower bound of the clearance <= thr
    cand_i, cand_j, cand_k = [], [], []
    for i in range(R - 1):
        js = np.arange(i + 1, R)
        gap = np.max(np.maximum(lo[js] - hi[i][None], lo[i][None] - hi[js]), axis=2)  # (m, K)
        lb = np.maximum(gap, 0.0) - size[i] - size[js][:, None]
        jj, kk = np.nonzero(lb <= thr)
        cand_i.append(np.full(len(jj), i))
        cand_j.append(js[jj])
        cand_k.append(kk)
    ci, cj, ck = np.concatenate(cand_i), np.concatenate(cand_j), np.concatenate(cand_k)
    best = best0
    hits: dict[tuple[int, int], list] = {}
    per = max(1, _CHUNK // _BLOCK)
    offs = np.arange(_BLOCK)
    for c0 in range(0, len(ci), per):
        I, J, Kb = ci[c0:c0 + per], cj[c0:c0 + per], ck[c0:c0 + per]
        idx = np.minimum(starts[Kb][:, None] + offs[None, :], E - 1)  # (C, L)
        I2 = np.repeat(I, _BLOCK)
        J2 = np.repeat(J, _BLOCK)
        ix = idx.ravel()
        D0 = P[I2, ix] - P[J2, ix]
        D1 = P[I2, ix + 1] - P[J2, ix + 1]
        U = D1 - D0
        si, sj = size[I2], size[J2]
        clear = np.empty(len(ix))
        hit = np.zeros(len(ix), bool)
        bb = isbox[I2] & isbox[J2]
        dd = ~isbox[I2] & ~isbox[J2]
        mx = ~(bb | dd)
        if bb.any():
            Wb = si[bb] + sj[bb] + 2.0 * eps
            h, _ = _slab(D0[bb], U[bb], Wb)
            hit[bb] = h
            clear[bb] = _seg_origin_inf(D0[bb], U[bb]) - si[bb] - sj[bb]
        if dd.any():
            dist = _seg_origin_2(D0[dd], U[dd])
            hit[dd] = dist <= si[dd] + sj[dd] + 2.0 * eps
            clear[dd] = dist - si[dd] - sj[dd]
        if mx.any():
            sbox = np.where(isbox[I2[mx]], si[mx], sj[mx])
            rdisc = np.where(isbox[I2[mx]], sj[mx], si[mx])
            boxes = shapely.box(-sbox, -sbox, sbox, sbox)
            dist = shapely.distance(_lines(D0[mx], D1[mx]), boxes)
            hit[mx] = dist <= rdisc + 2.0 * eps
            clear[mx] = dist - rdisc
        best = min(best, float(clear.min()))
        for r in np.flatnonzero(hit):
            key = (int(I2[r]), int(J2[r]))
            hits.setdefault(key, []).append((int(ix[r]), float(clear[r])))
    for (i, j), lst in sorted(hits.items()):
        ks = sorted(set(k for k, _ in lst))
        k = ks[0]
        cmin = min(c for _, c in lst)
        chk.fail("safe", f"{names[i]} and {names[j]} collide between t={tg[k]:.2f} s and t={tg[k + 1]:.2f} s "
                         f"(clearance {cmin:.4g} m <= 2 epsilon = {2 * eps:g}; {_count(len(ks), 'piece')})")
    chk.clear["robots"] = best
