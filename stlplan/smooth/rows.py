"""The clearance rows of a group's program, chosen from the warm start (see :mod:`stlplan.smooth.problem`).

For every step of the warm start and every obstacle (or other robot) that the
trust region lets come close, a separating direction ``n`` (unit) is picked
among candidates (the axes, the obstacle's edge normals, the direction of the
nearest points) as the one with the largest slack on the warm start; the row
keeps the robot on that side. Footprints as in the verifier: a box robot of
half-width ``w`` has support ``w (|n_x| + |n_y|)`` (so ``n . p >= h(n) + w |n|_1``
keeps its square of half-width ``w`` off the obstacle), a disc robot ``w``.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from ..model import BoxObstacle, CircleObstacle

__all__ = ["RowBuilder"]

_AXES = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


def _supp(shape: str, w, C: np.ndarray) -> np.ndarray:
    """Support of a footprint of half-size ``w`` in the directions ``C`` (..., 2)."""
    if shape == "box":
        return np.asarray(w) * (np.abs(C[..., 0]) + np.abs(C[..., 1]))
    return np.asarray(w) * np.ones(C.shape[:-1])


def _unit(D: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(D, axis=-1, keepdims=True)
    return np.where(n > 1e-12, D / np.maximum(n, 1e-12), np.array([1.0, 0.0]))


def _edge_normals(V: np.ndarray) -> np.ndarray:
    E = np.roll(V, -1, axis=0) - V
    n = np.stack([E[:, 1], -E[:, 0]], axis=1)
    return _unit(n[np.linalg.norm(n, axis=1) > 1e-12])


class _Conv:
    """An obstacle shape's support function h(n) = max over the shape of n . x."""

    def __init__(self, ob):
        if isinstance(ob, CircleObstacle):
            self.c, self.R, self.V = np.asarray(ob.center, float), float(ob.radius), None
            self.normals = np.zeros((0, 2))
            self.geom = shapely.Point(self.c).buffer(self.R, 32)
        else:
            self.V = np.asarray(ob.vertices(), float)
            self.normals = _edge_normals(self.V)
            self.geom = shapely.box(*ob.lo, *ob.hi) if isinstance(ob, BoxObstacle) else shapely.Polygon(self.V)
        self.candidates = np.concatenate([_AXES, self.normals, -self.normals])

    def h(self, C: np.ndarray) -> np.ndarray:
        if self.V is None:
            return C @ self.c + self.R
        return (C.reshape(-1, 2) @ self.V.T).max(axis=1).reshape(C.shape[:-1])


class RowBuilder:
    """Collects the rows of one group (variable indices from a :class:`GroupProblem`)."""

    def __init__(self, pb, trust: float):
        self.pb = pb
        self.reach = math.sqrt(2.0) * trust  # how far n . p can move inside the trust box
        self.A_rows = []  # (r, k, nx, ny, lam, b, sig): on step k, at (1 - lam) p_k + lam p_{k+1}
        self.C_rows = []  # (r, k, cx, cy, R', sig, lam)

    # ------------------------------------------------------------------ rows
    def _choose(self, Pts: np.ndarray, conv: _Conv, shape: str, w: float, offs: np.ndarray | None = None,
                extra: np.ndarray | None = None):
        """Best direction per piece: Pts (S, m, 2) positions relative to the shape's frame (or absolute
        with ``offs`` (S, m, 2) obstacle displacements). Returns (n (S,2), slack (S,))."""
        C = conv.candidates  # (M, 2)
        Q = Pts if offs is None else Pts - offs
        proj = np.einsum("smd,kd->smk", Q, C).min(axis=1)  # (S, M)
        slack = proj - conv.h(C)[None, :] - _supp(shape, w, C)[None, :]
        best = slack.argmax(axis=1)
        n = C[best]
        sl = slack[np.arange(len(best)), best]
        if extra is not None:
            pe = np.einsum("smd,sd->sm", Q, extra).min(axis=1) - conv.h(extra) - _supp(shape, w, extra)
            use = pe > sl
            n = np.where(use[:, None], extra, n)
            sl = np.where(use, pe, sl)
        return n, sl

    def static_polygon(self, r: int, ob, P: np.ndarray, shape: str, w: float, ks: np.ndarray | None = None,
                       sig: float = 1.0) -> int:
        """A static box/polygon against robot ``r``'s warm positions ``P`` (N+1, 2), on the steps ``ks``."""
        conv = _Conv(ob)
        N = len(P) - 1
        ks = np.arange(N) if ks is None else np.asarray(ks, int)
        if not len(ks):
            return 0
        lines = shapely.linestrings(np.stack([P[ks], P[ks + 1]], axis=1))
        d = shapely.distance(lines, conv.geom)
        near = d < self.reach + w * math.sqrt(2.0) + 1e-9
        ks = ks[near]
        if not len(ks):
            return 0
        sl = shapely.shortest_line(lines[near], conv.geom)
        co = shapely.get_coordinates(sl).reshape(-1, 2, 2)
        extra = _unit(co[:, 0] - co[:, 1])
        Pts = np.stack([P[ks], P[ks + 1]], axis=1)
        n, slack = self._choose(Pts, conv, shape, w, extra=extra)
        keep = slack < self.reach
        for k, nn in zip(ks[keep], n[keep]):
            b = float(conv.h(nn[None])[0] + _supp(shape, w, nn[None])[0])
            sf = float(_supp(shape, 1.0, nn[None])[0]) * sig
            for lam in (0.0, 1.0):
                self.A_rows.append((r, int(k), nn[0], nn[1], lam, b, sf))
        return int(keep.sum())

    def static_circle(self, r: int, ob: CircleObstacle, P: np.ndarray, shape: str, w: float, step: float,
                      sig: float = 1.0) -> int:
        """A static circle against the warm samples near it.

        Where the warm sample clears it, a circle row: the footprint's circumscribed disc of radius
        ``kf w`` (``kf`` = sqrt 2 for a box) clears ``R' = chord(R + kf w, step)``, so the chord to the
        next sample clears too. Where the warm sample is closer than that (a box passing a tree with
        its flat side, inside the circumscribed disc but clear in the verifier's inf-norm), the two
        steps that meet at the sample get half-planes instead: the support line of the circle grown
        by the footprint, ``n . p >= n . c + R + w |n|_1`` (box; ``w |n|_2`` for a disc), in the
        direction that the warm step clears best. The warm start then satisfies every row it can, and
        the rows never demand more clearance than the verifier does along their direction."""
        from .problem import chord

        kf = math.sqrt(2.0) if shape == "box" else 1.0
        Rn = chord(float(ob.radius) + kf * w, step)
        c = np.asarray(ob.center, float)
        d = np.hypot(P[:, 0] - c[0], P[:, 1] - c[1]) - Rn
        ks = np.flatnonzero(d < self.reach)
        N = len(P) - 1
        close = ks[d[ks] < 0.0]
        tight = np.unique(np.concatenate([close - 1, close]))
        tight = tight[(tight >= 0) & (tight < N)]
        n_rows = 0
        for k in ks:
            # sample k is the start of step k, the last sample the end of the last step
            if d[k] < 0.0:
                continue
            self.C_rows.append((r, int(min(k, N - 1)), c[0], c[1], Rn, kf * sig, 0.0 if k < N else 1.0))
            n_rows += 1
        if len(tight):
            conv = _Conv(ob)
            Pts = np.stack([P[tight], P[tight + 1]], axis=1)  # (S, 2, 2)
            # the grown circle's outward normal at the warm step's closer end
            D = Pts - c[None, None, :]
            if shape == "box":
                D = D - np.clip(D, -w, w)  # from the nearest point of the square of half-width w around c
            j = np.argmin(np.linalg.norm(D, axis=2), axis=1)
            extra = _unit(D[np.arange(len(tight)), j])
            n, _ = self._choose(Pts, conv, shape, w, extra=extra)
            for k, nn in zip(tight, n):
                b = float(conv.h(nn[None])[0] + _supp(shape, w, nn[None])[0])
                sf = float(_supp(shape, 1.0, nn[None])[0]) * sig
                for lam in (0.0, 1.0):
                    self.A_rows.append((r, int(k), nn[0], nn[1], lam, b, sf))
            n_rows += len(tight)
        return n_rows

    def moving(self, r: int, dob, P: np.ndarray, t: np.ndarray, t_end: float, shape: str, w: float) -> int:
        """A moving obstacle: the relative motion is linear between the merged breakpoints of each step;
        after the last sample the robot rests at ``P[-1]`` until ``t_end``."""
        conv = _Conv(dob.shape)
        wt = np.asarray(dob.times, float)
        N = len(P) - 1
        pieces = []  # (k0, k1, lam_a, lam_b, ta, tb)
        for k in range(N):
            inner = wt[(wt > t[k]) & (wt < t[k + 1])]
            ts = np.r_[t[k], inner, t[k + 1]]
            for a, b in zip(ts[:-1], ts[1:]):
                pieces.append((k, k + 1, (a - t[k]) / (t[k + 1] - t[k]), (b - t[k]) / (t[k + 1] - t[k]), a, b))
        if t_end > t[-1]:
            ts = np.r_[t[-1], wt[(wt > t[-1]) & (wt < t_end)], t_end]
            for a, b in zip(ts[:-1], ts[1:]):
                pieces.append((N, N, 0.0, 0.0, a, b))
        if not pieces:
            return 0
        pc = np.array(pieces)
        k0, k1 = pc[:, 0].astype(int), pc[:, 1].astype(int)
        la, lb = pc[:, 2:3], pc[:, 3:4]
        pa = (1 - la) * P[k0] + la * P[k1]
        pb = (1 - lb) * P[k0] + lb * P[k1]
        oa, ob_ = dob.position(pc[:, 4]), dob.position(pc[:, 5])
        Pts = np.stack([pa, pb], axis=1)
        offs = np.stack([oa, ob_], axis=1)
        rel = Pts - offs
        # cheap prefilter: the shape's bounding radius
        rad = conv.R if conv.V is None else float(np.linalg.norm(conv.V, axis=1).max())
        dist = np.linalg.norm(rel, axis=2).min(axis=1) - rad - w * math.sqrt(2.0)
        near = np.flatnonzero(dist < self.reach)
        if not len(near):
            return 0
        mid = rel[near].mean(axis=1)
        n, slack = self._choose(Pts[near], conv, shape, w, offs=offs[near], extra=_unit(mid))
        keep = slack < self.reach
        cnt = 0
        for q, nn in zip(near[keep], n[keep]):
            hb = float(conv.h(nn[None])[0] + _supp(shape, w, nn[None])[0])
            sf = float(_supp(shape, 1.0, nn[None])[0])
            for lam, o in ((pc[q, 2], oa[q]), (pc[q, 3], ob_[q])):
                # the rest after the last sample: the end of the last step
                k, lam = (int(k0[q]), float(lam)) if k0[q] < N else (N - 1, 1.0)
                self.A_rows.append((r, k, nn[0], nn[1], lam, float(nn @ o) + hb, sf))
            cnt += 1
        return cnt

    def pair(self, i: int, j: int, Pi: np.ndarray, Pj: np.ndarray, shape_i: str, s_i: float, shape_j: str,
             s_j: float, margin: np.ndarray, side: str = "both") -> int:
        """Robots ``i``, ``j`` (same grid): per step, a direction ``n`` from the warm relative positions, and
        the separating line ``n . x = c`` through the input's midpoint at both ends of the step; each robot
        keeps to its side with half the demand ``b`` (``n . p_i >= c + b/2``, ``-n . p_j >= -c + b/2``, so
        ``n . (p_i - p_j) >= b`` on the whole step). Each robot's rows touch only its own variables: the
        group's program stays one banded block per robot (decision 026). ``margin`` (N,) the clearance
        demanded on each step; ``side``: whose rows to add (``"both"``, ``"i"``, ``"j"``: a robot smoothed in
        its own program, the other in another, with the same line)."""
        D = Pi - Pj
        Pts = np.stack([D[:-1], D[1:]], axis=1)  # (N, 2, 2)
        ext = _unit(Pts.mean(axis=1))
        C = np.concatenate([np.broadcast_to(_AXES, (len(Pts), 4, 2)), ext[:, None, :]], axis=1)  # (N, 5, 2)
        proj = np.einsum("smd,skd->sk", Pts[:, :1], C)[:, :]
        proj = np.minimum(proj, np.einsum("smd,skd->sk", Pts[:, 1:], C))
        need = self._pair_need(C, shape_i, s_i, shape_j, s_j, margin[:, None])
        slack = proj - need
        best = slack.argmax(axis=1)
        rows = np.arange(len(best))
        sl = slack[rows, best]
        n = C[rows, best]
        ks = np.flatnonzero(sl < 2.0 * self.reach)
        for k in ks:
            nn = n[k]
            b = float(self._pair_need(nn[None], shape_i, s_i, shape_j, s_j, margin[k])[0])
            sf = float(self._pair_need(nn[None], shape_i, 0.0, shape_j, 0.0, 1.0)[0])
            for lam, kk in ((0.0, k), (1.0, k + 1)):
                c = 0.5 * float(nn @ (Pi[kk] + Pj[kk]))
                if side != "j":
                    self.A_rows.append((i, int(k), nn[0], nn[1], lam, c + 0.5 * b, 0.5 * sf))
                if side != "i":
                    self.A_rows.append((j, int(k), -nn[0], -nn[1], lam, -c + 0.5 * b, 0.5 * sf))
        return len(ks)

    @staticmethod
    def _pair_need(C, shape_i, s_i, shape_j, s_j, margin):
        """Support of both footprints plus the margin (the margin as the inf-norm or 2-norm clearance)."""
        l1 = np.abs(C[..., 0]) + np.abs(C[..., 1])
        if shape_i == "box" and shape_j == "box":
            return (s_i + s_j + margin) * l1
        if shape_i == "box":
            return s_i * l1 + s_j + margin
        if shape_j == "box":
            return s_j * l1 + s_i + margin
        return (s_i + s_j + margin) * np.ones(C.shape[:-1])

    def goal(self, r: int, goal: np.ndarray, radius: float) -> None:
        """Robustness mode: the last sample inside the goal square shrunk by the margin ``r`` too."""
        N = self.pb.N
        for nn in _AXES:
            self.A_rows.append((r, N - 1, nn[0], nn[1], 1.0, float(nn @ goal) - radius, 1.0))

    def into(self, pb) -> None:
        """Store the rows in the problem."""
        pb.set_rows(self.A_rows, self.C_rows)
