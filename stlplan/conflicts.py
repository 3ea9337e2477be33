"""Inter-robot conflict detection for the conflict-based planners (paper section V).

Every robot's trajectory is resampled onto one common time grid (step
``scenario.dt``; see :func:`common_grid`), a robot holding its last sample
after its end: it has arrived and stays at its goal, an obstacle there.

Two detectors share the grid, the interval grouping and the between-samples
check; they differ in what counts as a conflict:

``mode="stl"`` (STL-KCBS, Algorithm 2)
    For each pair (i, j) the safety monitor

        phi_ij = G[0,T]( ||p_i(t) - p_j(t)||_inf > s_i + s_j + 2 epsilon )

    (two box footprints; written as the disjunction of the four linear
    predicates ``x_i - x_j > d``, ``x_j - x_i > d``, ``y_i - y_j > d``,
    ``y_j - y_i > d`` over the monitored state ``[t, p_i(t), p_j(t)]``) or
    ``G[0,T]( clear(i, j) > 2 epsilon )`` with ``clear`` the footprint
    clearance of :func:`stlplan.geometry.pair_clearance` (discs, mixed pairs).
    The pointwise robustness ``mu(t)`` is the predicate level of phi_ij; a
    conflict is a maximal interval where ``mu < 0``. ``mu = 0`` (touching
    exactly, margin zero) satisfies the STL predicate and is *not* a conflict
    (the paper's rule; :mod:`stlplan.verify` counts exact touching as unsafe,
    but the low-level planners keep a positive margin to every constraint, so
    a plan never sits exactly on the boundary).

``mode="intersect"`` (K-CBS, KcBOT / KRRT)
    Plain footprint intersection: the closed footprints, each grown by
    ``epsilon``, overlap (``mu <= 0``; touching exactly *is* a conflict).
    Same grouping, and conflicts are taken in time order, not by robustness.

Between samples
    Positions are linear between samples, so the relative position
    ``d(tau) = p_i - p_j`` of a pair is linear over a step too. With
    ``between=True`` the exact minimum of the clearance over each step's
    relative segment is computed (segment-vs-square for boxes: the minimum of
    ``||d(tau)||_inf`` lies at an end or where ``d_x = 0``, ``d_y = 0`` or
    ``|d_x| = |d_y|``; segment-vs-disc and segment-vs-rounded-square likewise
    from a finite set of candidate ``tau``), and a step whose two end samples
    are clear but whose segment crosses is flagged ``[t_k, t_{k+1}]``. An empty
    result then means the continuous trajectories are safe, which is what
    :mod:`stlplan.verify` checks.

Three implementations give identical conflicts (the tests check it):

* :func:`stl_pair_conflicts` feeds one pair's samples one at a time to a
  :class:`stlplan.stl.Monitor` (the paper's Algorithm 2);
* ``detect_conflicts(..., method="naive")``: a Python loop over all pairs;
* ``detect_conflicts(..., method="hash")`` (the default): broad phase over
  space-time bounding boxes (per time chunk of ``chunk_s`` seconds each
  robot's swept box, grown by its footprint and ``epsilon``, is put in the
  cells of a uniform grid; only pairs sharing a cell whose boxes overlap are
  candidates), then the robustness of all candidate (pair, chunk) blocks in
  one numpy pass, computed with the same arithmetic as the monitor's.

Examples
--------
>>> import numpy as np
>>> from stlplan.scenario import Robot, Scenario
>>> from stlplan.conflicts import detect_conflicts
>>> sc = Scenario("swap", (-5, -5, 5, 5), (Robot("a", (-2, 0, 0), (2, 0)), Robot("b", (2, 0, 0), (-2, 0))))
>>> t = np.arange(41) * 0.1
>>> xa = np.stack([-2 + t, 0 * t], 1); xb = np.stack([2 - t, 0 * t], 1)
>>> [(c.i, c.j) for c in detect_conflicts(sc, [(t, xa), (t, xb)])]
[(0, 1)]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from .geometry import pair_clearance, path_speed
from .model import Robot, Scenario
from .stl.formula import Always, Or, Predicate, Signal

__all__ = [
    "PairRule",
    "rule_conflicts",
    "Conflict",
    "common_grid",
    "pair_safety_formula",
    "pair_robustness",
    "segment_min_clearance",
    "stl_pair_conflicts",
    "detect_conflicts",
    "select_conflict",
    "MODES",
]

MODES = ("stl", "intersect")

_TIME_TOL = 1e-9
_SEG_TOL = 1e-12


@dataclass(frozen=True)
class Conflict:
    """Robots ``i < j`` conflict during ``[t_s, t_e]`` (seconds).

    ``robustness`` is the minimum of ``mu`` over the interval (samples and,
    with the between-samples check, the exact minimum inside its steps):
    negative for an STL conflict, ``<= 0`` for an intersection conflict.
    """

    i: int
    j: int
    t_s: float
    t_e: float
    robustness: float
    rule: "PairRule | None" = None  # set for a spec's pairwise rule (None: the safety requirement)

    @property
    def pair(self) -> tuple[int, int]:
        return (self.i, self.j)


@dataclass(frozen=True)
class PairRule:
    """A spec's pairwise requirement: ``pair_clearance(p_i, p_j) > margin`` during ``[t_s, t_e]``.

    Built from ``G[a,b](dist_inf(i, j) > d)``, ``G[a,b](dist2(i, j) > d)`` or
    ``G[a,b](clear(i, j) > d)`` (:func:`stlplan.planners.spec.spec_constraints`),
    with a margin that makes the footprint clearance imply the distance.
    """

    i: int
    j: int
    t_s: float
    t_e: float
    margin: float


def rule_conflicts(scenario: Scenario, trajectories: Sequence, rules: Sequence[PairRule], *,
                   involving=None) -> list[Conflict]:
    """Violations of pairwise rules by the robots' trajectories (held after their last sample).

    Checked on the ``dt`` grid of each rule's interval (plus its ends) with a
    between-samples margin of half a step of both robots' fastest speeds, so
    a trajectory pair without a conflict meets the rule at all times.
    Consecutive violating samples make one conflict; ``robustness`` is the
    least clearance beyond the rule's margin (minus the step margin).
    """
    out = []
    dt = scenario.dt
    for ru in rules:
        if involving is not None and ru.i not in involving and ru.j not in involving:
            continue
        (ti, xi), (tj, xj) = _txy(trajectories[ru.i]), _txy(trajectories[ru.j])
        t_hi = min(ru.t_e, max(ti[-1], tj[-1], ru.t_s))
        t = np.unique(np.r_[np.arange(ru.t_s, t_hi, dt), t_hi])
        P = np.stack([np.interp(t, ti, xi[:, 0]), np.interp(t, ti, xi[:, 1])], axis=1)
        Q = np.stack([np.interp(t, tj, xj[:, 0]), np.interp(t, tj, xj[:, 1])], axis=1)
        ri, rj = scenario.robots[ru.i], scenario.robots[ru.j]
        step = 0.5 * dt * (path_speed(ti, xi) + path_speed(tj, xj))
        c = pair_clearance(P, Q, ri.shape, ri.size, rj.shape, rj.size) - ru.margin - step
        bad = c <= 0.0
        if not bad.any():
            continue
        k = np.flatnonzero(np.diff(np.r_[0, bad.astype(np.int8), 0]))
        for a, b in zip(k[::2], k[1::2]):
            lo, hi = max(a - 1, 0), min(b, len(t) - 1)
            out.append(Conflict(min(ru.i, ru.j), max(ru.i, ru.j), float(t[lo]), float(t[hi]),
                                float(c[a:b].min()), ru))
    return out


# --------------------------------------------------------------------------- the common grid
def _txy(tr) -> tuple[np.ndarray, np.ndarray]:
    """(t, xy) of a Trajectory, a LowLevelPlan or a (t, xy) pair."""
    if isinstance(tr, (tuple, list)) and len(tr) == 2:
        t, xy = tr
    else:
        t, xy = tr.t, tr.xy
    t = np.asarray(t, dtype=float).reshape(-1)
    xy = np.asarray(xy, dtype=float)
    xy = xy[:, :2] if xy.ndim == 2 else xy.reshape(-1, 2)
    if len(t) == 0 or len(t) != len(xy):
        raise ValueError(f"trajectory: t has {len(t)} samples and xy {len(xy)}")
    return t, xy


def common_grid(trajectories: Sequence, dt: float, *, t_end: float | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Resample every trajectory onto one time grid.

    Parameters
    ----------
    trajectories : sequence of Trajectory, LowLevelPlan or (t, xy) pairs.
    dt : grid step in seconds (``scenario.dt``).
    t_end : last grid time (default: the latest end of any trajectory).

    Returns
    -------
    t : (n,) the grid ``k dt`` up to ``t_end``, plus any sample time of a
        trajectory that is not on it (so linear interpolation on the grid is
        exactly the trajectories' own; planners sampling on ``k dt`` add none).
    P : (N, n, 2) positions; a robot holds its last sample after its end
        (and its first before its start).
    """
    txy = [_txy(tr) for tr in trajectories]
    end = max((float(t[-1]) for t, _ in txy), default=0.0) if t_end is None else float(t_end)
    K = max(0, int(math.ceil(end / dt - 1e-9)))
    grid = dt * np.arange(K + 1)
    if grid[-1] < end - _TIME_TOL:  # pragma: no cover - ceil covers it
        grid = np.append(grid, end)
    extra = []
    for t, _ in txy:
        k = np.rint(t / dt)
        off = np.abs(t - k * dt) > _TIME_TOL * max(1.0, dt)
        if off.any():
            extra.append(t[off & (t <= grid[-1] + _TIME_TOL)])
    if extra:
        grid = np.unique(np.concatenate([grid] + extra))
        keep = np.r_[True, np.diff(grid) > _TIME_TOL]
        grid = grid[keep]
    P = np.empty((len(txy), len(grid), 2))
    for r, (t, xy) in enumerate(txy):
        m = len(t)
        if m <= len(grid) and np.allclose(t, grid[:m], rtol=0.0, atol=_TIME_TOL * max(1.0, dt)):
            P[r, :m] = xy  # already on the grid: copy, then hold the last sample
            P[r, m:] = xy[-1]
        else:
            P[r, :, 0] = np.interp(grid, t, xy[:, 0])
            P[r, :, 1] = np.interp(grid, t, xy[:, 1])
    return grid, P


# --------------------------------------------------------------------------- the pair specification
def _pair_kind(ri: Robot, rj: Robot) -> str:
    return "box" if ri.shape == "box" and rj.shape == "box" else "clear"


def _d_min(ri: Robot, rj: Robot, eps: float) -> float:
    """Separation the box-pair predicate demands: s_i + s_j + 2 eps."""
    return ri.size + rj.size + 2.0 * eps


def pair_safety_formula(ri: Robot, rj: Robot, epsilon: float, T: float = math.inf):
    """The pairwise safety monitor phi_ij and the signals it is fed.

    Returns
    -------
    formula : ``G[0,T](...)`` as in the module docstring.
    signals : list of Signal, the monitored state ``[t, x_i, y_i, x_j, y_j]``
        (plus ``clear(i, j)`` when the pair is not two boxes), in the order
        :meth:`Monitor.add_sample` takes them.
    """
    t = Signal("t", ())
    xi, yi = Signal("x", (ri.name,)), Signal("y", (ri.name,))
    xj, yj = Signal("x", (rj.name,)), Signal("y", (rj.name,))
    sigs = [t, xi, yi, xj, yj]
    T = float(T)
    if _pair_kind(ri, rj) == "box":
        d = _d_min(ri, rj, epsilon)
        preds = tuple(Predicate(((a, 1.0), (b, -1.0)), -d) for a, b in ((xi, xj), (xj, xi), (yi, yj), (yj, yi)))
        return Always(0.0, T, Or(preds)), sigs
    c = Signal("clear", (ri.name, rj.name))
    sigs.append(c)
    return Always(0.0, T, Predicate(((c, 1.0),), -2.0 * epsilon)), sigs


def _box_mu(Pi: np.ndarray, Pj: np.ndarray, d) -> np.ndarray:
    """Predicate-level robustness of the box pair, same arithmetic as the STL evaluator.

    ``max`` over the four predicates ``(-d + a) - b``; ``d`` scalar or (M, 1).
    """
    nd = -np.asarray(d, dtype=float)
    xi, yi, xj, yj = Pi[..., 0], Pi[..., 1], Pj[..., 0], Pj[..., 1]
    out = (nd + xi) - xj
    np.maximum(out, (nd + xj) - xi, out=out)
    np.maximum(out, (nd + yi) - yj, out=out)
    np.maximum(out, (nd + yj) - yi, out=out)
    return out


def pair_robustness(Pi: np.ndarray, Pj: np.ndarray, ri: Robot, rj: Robot, epsilon: float) -> np.ndarray:
    """``mu`` of robots ``ri``, ``rj`` at positions Pi, Pj (..., 2) -> (...)."""
    Pi = np.asarray(Pi, dtype=float)
    Pj = np.asarray(Pj, dtype=float)
    if _pair_kind(ri, rj) == "box":
        return _box_mu(Pi, Pj, _d_min(ri, rj, epsilon))
    return (-2.0 * epsilon) + pair_clearance(Pi, Pj, ri.shape, ri.size, rj.shape, rj.size)


# --------------------------------------------------------------------------- between samples
def _rel_clear(D: np.ndarray, kind: np.ndarray, sb: np.ndarray, r: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Clearance-minus-margin of relative positions D (K, 2), per-entry parameters (K,).

    kind 0: two boxes (``||D||_inf - off``); 1: two discs (``||D||_2 - off``);
    2: box of half-width ``sb`` and disc of radius ``r`` (``pair_clearance - off``).
    ``off`` is the total the clearance is compared with.
    """
    dx, dy = np.abs(D[..., 0]), np.abs(D[..., 1])
    out = np.maximum(dx, dy)
    m1 = kind == 1
    if m1.any():
        out = np.where(m1, np.hypot(dx, dy), out)
    m2 = kind == 2
    if m2.any():
        gx, gy = dx - sb, dy - sb
        gm = np.maximum(gx, gy)
        gap = np.where(gm > 0, np.hypot(np.maximum(gx, 0.0), np.maximum(gy, 0.0)), gm) - r
        out = np.where(m2, gap, out)
    return out - off


def segment_min_clearance(D0: np.ndarray, D1: np.ndarray, kind: np.ndarray, sb: np.ndarray, r: np.ndarray,
                          off: np.ndarray) -> np.ndarray:
    """Exact minimum over tau in [0, 1] of the clearance of ``D0 + tau (D1 - D0)``.

    Parameters
    ----------
    D0, D1 : (K, 2) relative positions at the two ends of K steps.
    kind, sb, r, off : (K,) per step, as in :func:`_rel_clear`.

    Returns
    -------
    (K,)

    Notes
    -----
    The clearance is a convex function of the relative position (a norm, or
    the signed distance to a square) and piecewise smooth along the segment,
    so its minimum is at an end, at a kink (``d_x = 0``, ``d_y = 0``,
    ``d_x = +-d_y``, ``d_x = +-s``, ``d_y = +-s``) or where the segment is
    closest to the origin or to a corner ``(+-s, +-s)``. All those tau are
    evaluated and the least value kept.
    """
    E = D1 - D0
    ex, ey = E[..., 0], E[..., 1]
    ax, ay = D0[..., 0], D0[..., 1]
    cands = [np.zeros_like(ax), np.ones_like(ax)]
    with np.errstate(divide="ignore", invalid="ignore"):
        cands += [-ax / ex, -ay / ey, (ay - ax) / (ex - ey), -(ax + ay) / (ex + ey)]
        ee = ex * ex + ey * ey
        mix = kind == 2
        if (kind == 1).any() or mix.any():
            cands.append(-(ax * ex + ay * ey) / ee)
        if mix.any():
            for cx, cy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                cands.append(((cx * sb - ax) * ex + (cy * sb - ay) * ey) / ee)
            cands += [(sb - ax) / ex, (-sb - ax) / ex, (sb - ay) / ey, (-sb - ay) / ey]
    best = np.full(ax.shape, np.inf)
    for tau in cands:
        tau = np.clip(np.nan_to_num(tau, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
        np.minimum(best, _rel_clear(D0 + tau[..., None] * E, kind, sb, r, off), out=best)
    return best


def _step_minima(D: np.ndarray, sus: np.ndarray, kind, sb, r, off) -> np.ndarray:
    """Exact step minima (M, S) where ``sus`` (M, S) holds, +inf elsewhere; D (M, S+1, 2)."""
    seg = np.full(sus.shape, np.inf)
    rows, cols = np.nonzero(sus)
    if len(rows):
        seg[rows, cols] = segment_min_clearance(D[rows, cols], D[rows, cols + 1], kind[rows], sb[rows], r[rows],
                                                off[rows])
    return seg


def _pair_params(robots: Sequence[Robot], I: np.ndarray, J: np.ndarray, eps: float):
    """Per-pair (kind, sb, r, off, d) arrays for rows (I, J)."""
    shape = np.array([r.shape == "box" for r in robots])
    size = np.array([r.size for r in robots], dtype=float)
    bi, bj = shape[I], shape[J]
    kind = np.where(bi & bj, 0, np.where(~bi & ~bj, 1, 2))
    d = size[I] + size[J] + 2.0 * eps  # same order as _d_min
    sb = np.where(bi, size[I], size[J])
    r = np.where(bi, size[J], size[I])
    # box-box: ||D||_inf - d; disc-disc: ||D||_2 - (r_i + r_j + 2 eps); mixed: (gap - r) - 2 eps
    off = np.where(kind == 2, 2.0 * eps, d)
    return kind, sb, r, off, d


# --------------------------------------------------------------------------- grouping
def _bad(v: np.ndarray, mode: str) -> np.ndarray:
    return v < 0.0 if mode == "stl" else v <= 0.0


def _elements(mu: np.ndarray, seg: np.ndarray | None, mode: str):
    """Interleaved flags/values (..., 2S) for samples 0..S-1 and steps 0..S-1.

    ``mu`` (..., S+1) samples (the last one only closes the last step);
    ``seg`` (..., S) exact step minima (None: samples only). Element ``2k`` is
    sample k, ``2k + 1`` the step from k to k+1. A step is on when both its
    ends are (it lies inside a run), or when it crosses while both ends are
    clear (a between-samples conflict).
    """
    s = _bad(mu, mode)
    S = mu.shape[-1] - 1
    F = np.zeros(mu.shape[:-1] + (2 * S,), dtype=bool)
    V = np.empty(mu.shape[:-1] + (2 * S,))
    F[..., 0::2] = s[..., :S]
    V[..., 0::2] = mu[..., :S]
    inside = s[..., :S] & s[..., 1:]
    if seg is None:
        F[..., 1::2] = inside
        V[..., 1::2] = np.minimum(mu[..., :S], mu[..., 1:])
    else:
        # a crossing shallower than _SEG_TOL between two clear samples is rounding, not a conflict
        F[..., 1::2] = inside | (_bad(seg + _SEG_TOL, mode) & ~s[..., :S] & ~s[..., 1:])
        V[..., 1::2] = seg
    return F, V


def _runs(pair: np.ndarray, g: np.ndarray, v: np.ndarray, t: np.ndarray, n_robots: int) -> list[Conflict]:
    """Maximal runs of consecutive flagged elements per pair -> conflicts.

    pair (E,) codes ``i * N + j``; g (E,) global element indices; v (E,) values.
    """
    if len(g) == 0:
        return []
    o = np.lexsort((g, pair))
    pair, g, v = pair[o], g[o], v[o]
    new = np.r_[True, (pair[1:] != pair[:-1]) | (g[1:] != g[:-1] + 1)]
    st = np.flatnonzero(new)
    en = np.r_[st[1:], len(g)] - 1
    rob = np.minimum.reduceat(v, st)
    gs, ge = g[st], g[en]
    ts = t[gs // 2]
    te = t[np.where(ge % 2 == 1, ge // 2 + 1, ge // 2)]
    out = []
    for p, a, b, r in zip(pair[st].tolist(), ts.tolist(), te.tolist(), rob.tolist()):
        out.append(Conflict(p // n_robots, p % n_robots, a, b, r))
    return out


def _pair_elements_1(mu: np.ndarray, Pi: np.ndarray, Pj: np.ndarray, robots, i: int, j: int, eps: float,
                     mode: str, between: bool):
    """Flagged (g, v) of one pair over the full grid (mu (n,))."""
    n = len(mu)
    if n == 1:
        s = _bad(mu, mode)
        return np.flatnonzero(s) * 2, mu[s]
    seg = None
    if between:
        kind, sb, r, off, _ = _pair_params(robots, np.array([i]), np.array([j]), eps)
        D = (Pi - Pj)[None]
        seg = _step_minima(D, _suspect(mu[None], D, kind, mode), kind, sb, r, off)[0]
    F, V = _elements(mu, seg, mode)
    # the last sample
    last = _bad(mu[-1:], mode)
    g = np.flatnonzero(F)
    v = V[g]
    if last[0]:
        g = np.r_[g, 2 * (n - 1)]
        v = np.r_[v, mu[-1]]
    return g, v


def _suspect(mu: np.ndarray, D: np.ndarray, kind: np.ndarray, mode: str) -> np.ndarray:
    """Steps whose exact minimum may be flagged: (mu_k + mu_{k+1} - |step|) / 2 below zero.

    The clearance is 1-Lipschitz in the inf-norm (boxes) or the 2-norm, which
    bounds it from below along the step. (M, S+1) and (M, S+1, 2) -> (M, S).
    """
    E = D[:, 1:] - D[:, :-1]
    ax, ay = np.abs(E[..., 0]), np.abs(E[..., 1])
    step = np.where((kind == 0)[:, None], np.maximum(ax, ay), np.hypot(ax, ay))
    lb = 0.5 * (mu[:, :-1] + mu[:, 1:] - step) - 1e-12 * (1.0 + step)
    return _bad(lb, mode)


# --------------------------------------------------------------------------- the monitor path
def stl_pair_conflicts(scenario: Scenario, trajectories: Sequence | None = None, i: int = 0, j: int = 1, *,
                       mode: str = "stl", between: bool = True,
                       grid: tuple[np.ndarray, np.ndarray] | None = None) -> list[Conflict]:
    """Conflicts of one pair by the STL monitor (Algorithm 2).

    The monitor of :func:`pair_safety_formula` is fed the state
    ``[t, p_i(t), p_j(t)]`` (and ``clear(i, j)`` for non-box pairs) one
    sample at a time; its pointwise robustness ``mu`` gives the conflicts
    (``Monitor.violations(pointwise=True)`` intervals, refined between
    samples as in the module docstring).

    Parameters
    ----------
    scenario : Scenario (robots, dt, epsilon).
    trajectories : all robots' trajectories (or pass ``grid``).
    i, j : robot indices.
    grid : ``common_grid(...)`` already computed.
    """
    from .stl.monitor import Monitor

    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    t, P = grid if grid is not None else common_grid(trajectories, scenario.dt)
    if i > j:
        i, j = j, i
    ri, rj = scenario.robots[i], scenario.robots[j]
    eps = scenario.epsilon
    formula, sigs = pair_safety_formula(ri, rj, eps, float(t[-1]))
    mon = Monitor(formula, sigs, dt=scenario.dt)
    clear = None
    if len(sigs) == 6:
        clear = pair_clearance(P[i], P[j], ri.shape, ri.size, rj.shape, rj.size)
    for k in range(len(t)):
        row = [t[k], P[i, k, 0], P[i, k, 1], P[j, k, 0], P[j, k, 1]]
        if clear is not None:
            row.append(clear[k])
        mon.add_sample(row)
    mu = mon.pointwise()
    if mode == "stl" and not between and not mon.violations(0.0, pointwise=True):
        return []
    g, v = _pair_elements_1(mu, P[i], P[j], scenario.robots, i, j, eps, mode, between)
    N = len(scenario.robots)
    return _runs(np.full(len(g), i * N + j), g, v, t, N)


# --------------------------------------------------------------------------- all pairs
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


def _candidates(P: np.ndarray, rho: np.ndarray, L: int, C: int, allowed: np.ndarray | None):
    """Broad phase: (chunk, i, j) whose grown swept boxes overlap, via a uniform grid.

    P (N, C*L+1, 2) padded positions; rho (N,) growth (footprint + epsilon);
    allowed (N, N) bool or None. Returns arrays c, I, J (I < J).
    """
    N = P.shape[0]
    Pt = np.ascontiguousarray(P.transpose(0, 2, 1))  # (N, 2, n): reduce along contiguous memory
    body = Pt[:, :, :C * L].reshape(N, 2, C, L)
    nxt = Pt[:, :, L::L][:, :, :C]  # first sample of the next chunk closes each chunk
    lo = (np.minimum(body.min(axis=3), nxt) - rho[:, None, None]).transpose(0, 2, 1)  # (N, C, 2)
    hi = (np.maximum(body.max(axis=3), nxt) + rho[:, None, None]).transpose(0, 2, 1)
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


def _hashed(scenario, t, P, I, J, mode, between, chunk_s) -> list[Conflict]:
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
    c, I, J = _candidates(Pp, rho, L, C, allowed)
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
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    t, P = grid if grid is not None else common_grid(trajectories, scenario.dt)
    N = P.shape[0]
    if N != len(scenario.robots):
        raise ValueError(f"{N} trajectories for {len(scenario.robots)} robots")
    I, J = _pairs_of(N, robots, involving)
    if method == "hash":
        out = _hashed(scenario, t, P, I, J, mode, between, chunk_s)
    elif method == "naive":
        out = _naive(scenario, t, P, I, J, mode, between)
    elif method == "monitor":
        out = []
        for i, j in zip(I.tolist(), J.tolist()):
            out += stl_pair_conflicts(scenario, None, i, j, mode=mode, between=between, grid=(t, P))
    else:
        raise ValueError(f"method must be 'hash', 'naive' or 'monitor', got {method!r}")
    out.sort(key=lambda c: (c.i, c.j, c.t_s))
    return out


def select_conflict(conflicts: Sequence[Conflict], mode: str = "stl", window: float = 2.0) -> Conflict | None:
    """The conflict a conflict-based planner resolves first.

    ``"stl"``: the most negative robustness (ties: earliest start, then the
    lowest pair); pairs whose robustness stays >= 0 were never reported, so
    they are pruned. ``"stl-window"``: among the conflicts that start within
    ``window`` seconds of the earliest one, the most negative robustness
    (early conflicts first, as in K-CBS, and robustness orders those that are
    about simultaneous). ``"intersect"``: the earliest start (ties: lowest pair).
    """
    if not conflicts:
        return None
    if mode == "stl-window":
        t0 = min(c.t_s for c in conflicts)
        return min((c for c in conflicts if c.t_s <= t0 + window + 1e-9),
                   key=lambda c: (c.robustness, c.t_s, c.i, c.j))
    if mode == "stl":
        return min(conflicts, key=lambda c: (c.robustness, c.t_s, c.i, c.j))
    return min(conflicts, key=lambda c: (c.t_s, c.i, c.j))
