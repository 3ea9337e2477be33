"""One group's nonlinear program: multiple shooting of the unicycle with RK4, built in CasADi from one
per-step function mapped over every robot-step of the group.

Decision variables, per robot ``r`` of the group, in one block: the states
``X_r`` (5, N+1) = (x, y, theta, v, omega) at ``t_k = k dt``, the controls
``U_r`` (2, N) = (a, alpha), constant over each step (so ``|dv/dt| <= a_max``
and ``|domega/dt| <= alpha_max`` hold exactly as the verifier checks them),
the running lengths ``c_r`` (N+1); with time scaling (a group without moving
obstacles, start times or spec time windows) the time scale ``tau_r`` (N
copies) in [tau_min, 1]: every step lasts ``tau dt`` (at most ``dt``, as the
verifier asks), so the group's arrival is free to shrink, at the cost
``w_arrival N tau dt``; in robustness mode the common clearance margin
``m_r`` (N+1 copies). The copies are chained equal along each robot's steps
and joined across robots at one step only, so the robots of a group share one
clock (and one margin) without coupling their steps: the KKT matrix stays
block-banded per robot and its factorization grows linearly with the robots
(decision 026). Positions keep their step index, so the separating rows and
the trust region stay valid at any ``tau``.

Constraints (``g``):

* per robot-step (one call of the step function): the shooting defect
  ``X_{k+1} - RK4(X_k, U_k, tau dt)`` (the RK4 of
  :func:`stlplan.dynamics.rk4_step`, written in CasADi symbols) and the
  running length ``c_{k+1} - c_k - ||dp_k||``; the group's total (the last
  robot's last ``c``) is bounded by ``L_max`` through its upper bound;
* *half-plane rows* ``n . ((1 - lam) p_k + lam p_{k+1}) >= b + sig m``: a
  static box or polygon, a moving obstacle (at its breakpoints inside the
  step), a spec avoid-square, the other robots (each robot on its side of the
  input's separating line, see :mod:`stlplan.smooth.rows`), the goal square in
  robustness mode. Both ends of a step get the same ``n``, so the convex
  half-plane holds on the whole segment, as the verifier checks between
  samples;
* *circle rows* ``||(1 - lam) p_k + lam p_{k+1} - c|| >= R' + sig m`` (static
  circles where the warm start clears the circumscribed disc; ``R'`` grown by the chord of a step at
  ``v_max``; elsewhere the grown circle's support half-planes, see :mod:`stlplan.smooth.rows`);
* linear rows: the clock and margin copies chained, the running lengths joined.

Bounds (``lbx``/``ubx``) carry the rest: the start state and the hold until
``start_time``, the five unicycle limits, rest at the last sample inside the
(shrunk) goal region, the workspace, the trust region around the warm start,
the spec's reach windows at the input's visiting sample, the length budget.

Objective: ``w_length * length + w_acc int a^2 + w_alpha int alpha^2 +
w_jerk sum(da^2 + dalpha^2)/dt + w_time int (||p - goal|| - c)_+ dt - w_robust m + w_arrival T``.

Derivatives: CasADi differentiates one step (and one circle row), never the
whole program; the pieces are mapped over the robot-steps and scattered into
the sparse Jacobian and Hessian by constant matrices (decision 026). The
solver is cached by shape (robots, steps, mode, the rows' robot-step indices);
all numbers are parameters or bounds. The time limit is an iteration
callback's deadline, set per solve.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
import hashlib
from dataclasses import dataclass, field

import numpy as np

__all__ = ["GroupProblem", "solve_group", "chord"]

_SOLVERS: "OrderedDict[tuple, object]" = OrderedDict()
_CACHE_SIZE = 16
DELTA = 1e-3  # smoothing of ||dp|| in the length, metres


@dataclass
class GroupProblem:
    """The numbers of one group's program (see the module docstring).

    ``R`` robots, ``N`` steps of ``dt``; ``w0``, ``lbx``, ``ubx`` (nw,);
    ``goals`` (R, 3) = (x, y, core radius of the arrival term); ``weights``
    (7,); ``a_rows`` (m, 7) = (robot, step, nx, ny, lam, b, sig) half-plane
    rows; ``c_rows`` (m, 7) = (robot, step, cx, cy, R', sig, lam) circle rows.
    """

    R: int
    N: int
    dt: float
    robust: bool
    scale: bool
    w0: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    goals: np.ndarray
    weights: np.ndarray
    L_max: float
    a_rows: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    c_rows: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))

    # ------------------------------------------------------------------ layout
    @property
    def block(self) -> int:
        N = self.N
        return 5 * (N + 1) + 2 * N + (N + 1) + (N if self.scale else 0) + (N + 1 if self.robust else 0)

    @property
    def nw(self) -> int:
        return self.R * self.block

    def ix(self, r: int, k) -> np.ndarray:
        """Index of x of robot ``r`` at step(s) ``k`` (y is the next one)."""
        return r * self.block + 5 * np.asarray(k)

    def iu(self, r: int, k) -> np.ndarray:
        return r * self.block + 5 * (self.N + 1) + 2 * np.asarray(k)

    def icum(self, r: int) -> int:
        """First of robot ``r``'s ``N + 1`` running lengths."""
        return r * self.block + 7 * self.N + 5

    def itau(self, r: int) -> int:
        """First of robot ``r``'s ``N`` copies of the time scale (``scale`` only)."""
        return self.icum(r) + self.N + 1

    def imarg(self, r: int) -> int:
        """First of robot ``r``'s ``N + 1`` copies of the margin (``robust`` only)."""
        return self.itau(r) + (self.N if self.scale else 0)

    def key(self, max_iter: int, tol: float) -> tuple:
        h = hashlib.sha1()
        for a in (self.a_rows[:, :2], self.c_rows[:, :2]):
            h.update(np.ascontiguousarray(a, np.int64).tobytes())
            h.update(b"|")
        return (self.R, self.N, round(self.dt, 12), self.robust, self.scale, h.hexdigest(), int(max_iter), tol)

    def params(self) -> np.ndarray:
        return np.concatenate([self.goals.ravel(), self.weights, self.a_rows[:, 2:].ravel(),
                               self.c_rows[:, 2:].ravel()])

    def set_rows(self, A_rows: list, C_rows: list) -> None:
        """``A_rows``: (r, k, nx, ny, lam, b, sig) on step ``k`` at ``(1 - lam) p_k + lam p_{k+1}``;
        ``C_rows``: (r, k, cx, cy, R', sig, lam)."""
        self.a_rows = np.asarray(A_rows, float).reshape(-1, 7)
        self.c_rows = np.asarray(C_rows, float).reshape(-1, 7)


class _Deadline:
    """IPOPT's iteration callback: stop at a wall-clock deadline set before each solve."""

    def __new__(cls, nx: int, ng: int, np_: int):
        import casadi as ca

        class CB(ca.Callback):
            def __init__(self):
                ca.Callback.__init__(self)
                self.deadline = math.inf
                self.construct("deadline", {})

            def get_n_in(self):
                return ca.nlpsol_n_out()

            def get_n_out(self):
                return 1

            def get_name_in(self, i):
                return ca.nlpsol_out(i)

            def get_name_out(self, i):
                return "ret"

            def get_sparsity_in(self, i):
                n = ca.nlpsol_out(i)
                if n in ("f",):
                    return ca.Sparsity.scalar()
                if n in ("x", "lam_x"):
                    return ca.Sparsity.dense(nx)
                if n in ("g", "lam_g"):
                    return ca.Sparsity.dense(ng)
                if n == "lam_p":
                    return ca.Sparsity.dense(np_)
                return ca.Sparsity(0, 0)

            def eval(self, arg):
                return [1 if time.perf_counter() > self.deadline else 0]

        return CB()


def _local_layout(scale: bool, robust: bool) -> list[str]:
    """The per-step function's local variables ``z``: their names, in order."""
    names = [f"xk{q}" for q in range(5)] + ["a", "al"] + [f"xk1{q}" for q in range(5)] + ["ap", "alp", "c0", "c1"]
    return names + (["tau"] if scale else []) + (["m"] if robust else [])


_STEP_CACHE: dict = {}


def _step_functions(robust: bool, scale: bool, dt: float):
    """The per-step functions (SX, a few hundred operations, built once per ``(robust, scale, dt)``):

    * ``fg(z, q) -> (gl, cost)``: the local constraints ``gl`` = (shooting defect (5), length recursion (1))
      and the step's cost;
    * ``jac(z, q) -> (nonzeros of d gl/dz, d cost/dz)``;
    * ``hess(z, q, lam_f, lam_g) -> nonzeros of the Hessian of lam_f cost + lam_g . gl``.

    ``q`` = (goal (3), weights (7)). Returns ``(fg, jac, hess, Jsp, Hsp, nz, ng, nq)``
    with the local Jacobian's and Hessian's sparsity patterns.
    """
    key = (robust, scale, round(dt, 12))
    if key in _STEP_CACHE:
        return _STEP_CACHE[key]
    import casadi as ca

    names = _local_layout(scale, robust)
    nz = len(names)
    z = ca.SX.sym("z", nz)
    Z = {n: z[i] for i, n in enumerate(names)}
    nq = 10
    q = ca.SX.sym("q", nq)
    goal, wts = q[0:3], q[3:10]
    x, y, th, v, om = (Z[f"xk{i}"] for i in range(5))
    x1 = [Z[f"xk1{i}"] for i in range(5)]
    a, al = Z["a"], Z["al"]
    h = dt * Z["tau"] if scale else dt
    h2 = 0.5 * h
    v2, w2, v4, w4 = v + h2 * a, om + h2 * al, v + h * a, om + h * al
    th2a, th2b, th4 = th + h2 * om, th + h2 * w2, th + h * w2
    xn = x + h / 6.0 * (v * ca.cos(th) + 2 * v2 * ca.cos(th2a) + 2 * v2 * ca.cos(th2b) + v4 * ca.cos(th4))
    yn = y + h / 6.0 * (v * ca.sin(th) + 2 * v2 * ca.sin(th2a) + 2 * v2 * ca.sin(th2b) + v4 * ca.sin(th4))
    thn = th + h / 6.0 * (om + 4 * w2 + w4)
    gl = [xn - x1[0], yn - x1[1], thn - x1[2], v4 - x1[3], w4 - x1[4]]
    dx, dy = x1[0] - x, x1[1] - y
    seg = ca.sqrt(dx ** 2 + dy ** 2 + DELTA ** 2)
    gl.append(Z["c1"] - Z["c0"] - seg)
    wl, wa, wal, wj, wt = (wts[i] for i in range(5))
    e = ca.sqrt((x1[0] - goal[0]) ** 2 + (x1[1] - goal[1]) ** 2 + DELTA ** 2) - goal[2]
    cost = (wl * seg + wa * h * a ** 2 + wal * h * al ** 2 + wj * ((a - Z["ap"]) ** 2 + (al - Z["alp"]) ** 2) / h
            + wt * h * 0.5 * (e + ca.sqrt(e ** 2 + DELTA ** 2)))
    g = ca.vertcat(*gl)
    ng = g.numel()
    Jg = ca.jacobian(g, z)
    gc = ca.gradient(cost, z)
    lf, lg = ca.SX.sym("lf"), ca.SX.sym("lg", ng)
    H = ca.hessian(lf * cost + ca.dot(lg, g), z)[0]
    fg = ca.Function("step_fg", [z, q], [g, cost])
    jac = ca.Function("step_jac", [z, q], [ca.vertcat(*Jg.nonzeros()), gc])
    hess = ca.Function("step_hess", [z, q, lf, lg], [ca.vertcat(*H.nonzeros())])
    out = (fg, jac, hess, Jg.sparsity(), H.sparsity(), nz, ng, nq)
    _STEP_CACHE[key] = out
    return out


def _circle_functions(robust: bool):
    """A circle row ``||(1 - lam) p_k + lam p_{k+1} - c|| - R' - sig m`` of ``z`` = (x_k, y_k, x_{k+1},
    y_{k+1}[, m]) and ``q`` = (cx, cy, R', sig, lam): ``(val, jac nonzeros, hess nonzeros of lam * val, Jsp,
    Hsp)``."""
    key = ("circle", robust)
    if key in _STEP_CACHE:
        return _STEP_CACHE[key]
    import casadi as ca

    z = ca.SX.sym("z", 5 if robust else 4)
    q = ca.SX.sym("q", 5)
    lam = q[4]
    px, py = (1 - lam) * z[0] + lam * z[2], (1 - lam) * z[1] + lam * z[3]
    val = ca.sqrt((px - q[0]) ** 2 + (py - q[1]) ** 2 + 1e-12) - q[2] - (q[3] * z[4] if robust else 0.0)
    J = ca.jacobian(val, z)
    lg = ca.SX.sym("lg")
    H = ca.hessian(lg * val, z)[0]
    out = (ca.Function("circ_val", [z, q], [val]), ca.Function("circ_jac", [z, q], [ca.vertcat(*J.nonzeros())]),
           ca.Function("circ_hess", [z, q, lg], [ca.vertcat(*H.nonzeros())]), J.sparsity(), H.sparsity())
    _STEP_CACHE[key] = out
    return out


def _csc(rows, cols, shape):
    """Column-major order of the entries ``(rows, cols)``: ``(inverse, unique rows, unique cols, indptr)`` with
    ``inverse[e]`` the position of entry ``e`` among the distinct entries (numpy only: no scipy on the solve
    path, decision 021)."""
    key = np.asarray(cols, np.int64) * shape[0] + np.asarray(rows, np.int64)
    uniq, inv = np.unique(key, return_inverse=True)
    ur, uc = (uniq % shape[0]).astype(np.int64), (uniq // shape[0]).astype(np.int64)
    indptr = np.r_[0, np.cumsum(np.bincount(uc, minlength=shape[1]))]
    return inv.ravel(), ur, uc, indptr


def _dm(rows, cols, vals, shape):
    """A sparse CasADi DM from triplets, duplicates summed (``Sparsity.triplet`` would sort the entries
    but not the values)."""
    import casadi as ca

    inv, ur, _, indptr = _csc(rows, cols, shape)
    v = np.zeros(len(ur))
    np.add.at(v, inv, np.asarray(vals, float))
    return ca.DM(ca.Sparsity(shape[0], shape[1], indptr.tolist(), ur.tolist()), v.tolist())


def _sum_matrix(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]):
    """``(Sparsity, T)``: the pattern of the entries ``(rows, cols)`` (duplicates merged) and the 0/1 matrix
    ``T`` (nnz x len(rows)) that sums raw values into the pattern's nonzeros (CasADi's column-major order)."""
    import casadi as ca

    n = len(rows)
    inv, ur, _, indptr = _csc(rows, cols, shape)
    spat = ca.Sparsity(shape[0], shape[1], indptr.tolist(), ur.tolist())
    # T's column e has its one entry at row inv[e]: already column-major, one per column
    T = ca.DM(ca.Sparsity(len(ur), n, np.arange(n + 1).tolist(), inv.tolist()), np.ones(n).tolist())
    return spat, T


def _build(pb: GroupProblem, max_iter: int, tol: float):
    """The group's IPOPT solver with its derivatives assembled from the per-step functions' (mapped over
    the ``R N`` robot-steps, scattered with constant sparse matrices): CasADi differentiates one step of
    ~18 variables, never the whole program."""
    import casadi as ca

    R, N, dt = pb.R, pb.N, pb.dt
    M = R * N
    nw = pb.nw
    fg, jac, hess, Jsp, Hsp, nzl, ngl, nql = _step_functions(pb.robust, pb.scale, dt)
    ar, cr = pb.a_rows, pb.c_rows
    mA, mC = len(ar), len(cr)
    ks = np.tile(np.arange(N), R)
    rs = np.repeat(np.arange(R), N)
    base = rs * pb.block
    iu0 = base + 5 * (N + 1)
    icum = np.array([pb.icum(r) for r in range(R)])[rs] + ks
    cols = [base + 5 * ks + q for q in range(5)] + [iu0 + 2 * ks, iu0 + 2 * ks + 1]
    cols += [base + 5 * (ks + 1) + q for q in range(5)]
    kp = np.maximum(ks - 1, 0)
    cols += [iu0 + 2 * kp, iu0 + 2 * kp + 1, icum, icum + 1]
    if pb.scale:
        cols.append(np.array([pb.itau(r) for r in range(R)])[rs] + ks)
    if pb.robust:
        cols.append(np.array([pb.imarg(r) for r in range(R)])[rs] + ks)
    Zi = np.stack(cols)  # (nzl, M) global index of each local variable
    n_par = 3 * R + 7 + 5 * mA + 5 * mC
    Qi = np.stack([3 * rs + j for j in range(3)] + [np.full(M, 3 * R + j) for j in range(7)])  # (nql, M)
    oA, oC = 3 * R + 7, 3 * R + 7 + 5 * mA

    def rowvars(rows):
        """Global indices (x_k, y_k, x_{k+1}, y_{k+1}[, m_k]) of each row (n, 4 or 5)."""
        r, k = rows[:, 0].astype(int), rows[:, 1].astype(int)
        i0 = r * pb.block + 5 * k
        cols = [i0, i0 + 1, i0 + 5, i0 + 6]
        if pb.robust:
            cols.append(np.array([pb.imarg(q) for q in range(R)], int)[r] + k if len(r) else np.zeros(0, int))
        return np.stack(cols, axis=1) if len(r) else np.zeros((0, len(cols)), int)

    Ai, Ci = rowvars(ar), rowvars(cr)
    nv = Ai.shape[1]

    # the linear rows: time-scale and margin copies chained equal, the running lengths joined across robots
    lin = []  # (list of (index, coefficient))
    for on, first, n in ((pb.scale, pb.itau, N), (pb.robust, pb.imarg, N + 1)):
        if on:
            for r in range(R):
                lin += [((first(r) + k + 1, 1.0), (first(r) + k, -1.0)) for k in range(n - 1)]
            lin += [((first(r), 1.0), (first(r - 1), -1.0)) for r in range(1, R)]
    lin += [((pb.icum(r), 1.0), (pb.icum(r - 1) + N, -1.0)) for r in range(1, R)]
    nlin = len(lin)
    oa, oc, ol = M * ngl, M * ngl + mA, M * ngl + mA + mC  # first rows of the half-planes, circles, linear rows
    ng = ol + nlin
    lr = ol + np.repeat(np.arange(nlin), 2)
    lc = np.array([t[0] for row in lin for t in row], int)
    lv = np.array([t[1] for row in lin for t in row], float)

    w = ca.MX.sym("w", nw)
    p = ca.MX.sym("p", n_par)
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", ng)

    def gather(vec, idx):
        return ca.reshape(vec[idx.T.ravel().tolist()], idx.shape[0], idx.shape[1])

    Zm, Qm = gather(w, Zi), gather(p, Qi)
    Lin = _dm(lr - ol, lc, lv, (nlin, nw)) if nlin else None
    # half-plane rows: linear in the variables, coefficients from the parameters (nx, ny, lam, b, sig)
    if mA:
        Pa = ca.reshape(p[oA:oA + 5 * mA], 5, mA).T
        nx, ny, lam_, b_, sg_ = (Pa[:, j] for j in range(5))
        coef = [nx * (1 - lam_), ny * (1 - lam_), nx * lam_, ny * lam_] + ([-sg_] if pb.robust else [])
        WA = [w[Ai[:, j].tolist()] for j in range(nv)]
        gA = sum(c * x for c, x in zip(coef, WA)) - b_
        coefA = ca.vec(ca.horzcat(*coef).T)  # row-major: row 0's nv coefficients, row 1's, ...
    if mC:
        cval, cjac, chess, cJsp, cHsp = _circle_functions(pb.robust)
        Zc = gather(w, Ci.T)
        Qc = ca.reshape(p[oC:oC + 5 * mC], 5, mC)
    # linear objective terms: - w_robust m and + w_arrival N tau dt (the weights are parameters)
    f_lin = 0
    plin_r, plin_c, plin_v = [], [], []
    if pb.robust:
        f_lin = f_lin - p[3 * R + 5] * w[pb.imarg(0)]
        plin_r.append(pb.imarg(0)), plin_c.append(3 * R + 5), plin_v.append(-1.0)
    if pb.scale:
        f_lin = f_lin + p[3 * R + 6] * N * dt * w[pb.itau(0)]
        plin_r.append(pb.itau(0)), plin_c.append(3 * R + 6), plin_v.append(N * dt)

    def g_and_f(Gl, cost):
        g = ca.vec(Gl)
        if mA:
            g = ca.vertcat(g, gA)
        if mC:
            g = ca.vertcat(g, ca.vec(cval.map(mC)(Zc, Qc)))
        if nlin:
            g = ca.vertcat(g, ca.mtimes(Lin, w))
        return g, ca.sum2(cost) + f_lin

    Fm = fg.map(M)
    Gl, cost = Fm(Zm, Qm)
    g, f = g_and_f(Gl, cost)

    # jac_g: local nonzeros (block-major) then the linear rows' constants
    jr, jc = Jsp.get_triplet()
    jr, jc = np.asarray(jr), np.asarray(jc)
    nj = len(jr)
    blk = np.repeat(np.arange(M), nj)
    rows_j = [blk * ngl + np.tile(jr, M)]
    cols_j = [Zi[np.tile(jc, M), blk]]
    Jm = jac.map(M)
    Jraw, Graw = Jm(Zm, Qm)
    vals = ca.vec(Jraw)
    if mA:
        rows_j.append(oa + np.repeat(np.arange(mA), nv))
        cols_j.append(Ai.ravel())
        vals = ca.vertcat(vals, coefA)
    if mC:
        cjr, cjc = (np.asarray(a) for a in cJsp.get_triplet())
        rows_j.append(oc + np.repeat(np.arange(mC), len(cjr)) + 0 * np.tile(cjr, mC))
        cols_j.append(Ci[np.repeat(np.arange(mC), len(cjc)), np.tile(cjc, mC)])
        vals = ca.vertcat(vals, ca.vec(cjac.map(mC)(Zc, Qc)))
    rows_j.append(lr)
    cols_j.append(lc)
    Jpat, TJ = _sum_matrix(np.concatenate(rows_j), np.concatenate(cols_j), (ng, nw))
    if nlin:
        vals = ca.vertcat(vals, ca.DM(lv))
    jac_g = ca.Function("nlp_jac_g", [w, p], [g, ca.MX(Jpat, ca.mtimes(TJ, vals))], ["x", "p"], ["g", "jac_g_x"])

    # grad_f: local gradients summed into the variables, plus the parameter-weighted linear terms
    Sg_pat, TG = _sum_matrix(Zi.T.ravel(), np.zeros(M * nzl, int), (nw, 1))
    grad = ca.MX(Sg_pat, ca.mtimes(TG, ca.vec(Graw)))
    if plin_r:
        Pl = _dm(plin_r, plin_c, plin_v, (nw, n_par))
        grad = grad + ca.mtimes(Pl, p)
    grad_f = ca.Function("nlp_grad_f", [w, p], [f, ca.densify(grad)], ["x", "p"], ["f", "grad_f_x"])

    # hess_lag: local Hessians, each entry to the upper triangle of its global pair (see decision 026)
    hr, hc = Hsp.get_triplet()
    hr, hc = np.asarray(hr), np.asarray(hc)
    nh = len(hr)
    blk = np.repeat(np.arange(M), nh)
    gr_, gc_ = Zi[np.tile(hr, M), blk], Zi[np.tile(hc, M), blk]
    Lg = ca.reshape(lam_g[:M * ngl], ngl, M)
    Hraw = ca.vec(hess.map(M)(Zm, Qm, ca.repmat(lam_f, 1, M), Lg))
    if mC:
        chr_, chc = (np.asarray(a) for a in cHsp.get_triplet())
        bc = np.repeat(np.arange(mC), len(chr_))
        gr_ = np.r_[gr_, Ci[bc, np.tile(chr_, mC)]]
        gc_ = np.r_[gc_, Ci[bc, np.tile(chc, mC)]]
        Hraw = ca.vertcat(Hraw, ca.vec(chess.map(mC)(Zc, Qc, lam_g[oc:oc + mC].T)))
    sel = np.flatnonzero(gr_ <= gc_)
    Hpat, TH = _sum_matrix(gr_[sel], gc_[sel], (nw, nw))
    Hsel = Hraw[sel.tolist()] if len(sel) < len(gr_) else Hraw
    hess_lag = ca.Function("nlp_hess_l", [w, p, lam_f, lam_g], [ca.MX(Hpat, ca.mtimes(TH, Hsel))],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])

    lbg = [np.zeros(M * ngl), np.zeros(mA + mC), np.zeros(nlin)]
    ubg = [np.zeros(M * ngl), np.full(mA + mC, np.inf), np.zeros(nlin)]
    nlp = {"x": w, "p": p, "f": f, "g": g}
    cb = _Deadline(nw, ng, n_par)
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.max_iter": int(max_iter),
            "ipopt.tol": tol, "ipopt.constr_viol_tol": tol,
            "ipopt.acceptable_tol": 1e-4, "ipopt.acceptable_constr_viol_tol": 1e-6,
            "ipopt.mu_strategy": "adaptive", "ipopt.linear_solver": "mumps",
            "grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess_lag, "calc_lam_p": False,
            "iteration_callback": cb, "iteration_callback_ignore_errors": False}
    solver = ca.nlpsol("smooth", "ipopt", nlp, opts)
    return solver, np.concatenate(lbg), np.concatenate(ubg), cb


def solve_group(pb: GroupProblem, *, max_iter: int, cpu: float, tol: float) -> tuple[np.ndarray | None, dict]:
    """Solve one group's program within ``cpu`` seconds (wall clock, build included). Returns
    ``(w, stats)``; ``w`` is None unless IPOPT succeeded.

    ``stats``: ``ipopt_status``, ``iterations``, ``time_s`` (build and solve),
    ``build_s``, ``cached`` (whether the solver was reused), ``variables``,
    ``constraints``, ``nlp_rows`` (half-plane, circle rows).
    """
    t0 = time.perf_counter()
    key = pb.key(max_iter, tol)
    cached = key in _SOLVERS
    if cached:
        _SOLVERS.move_to_end(key)
        solver, lbg, ubg, cb = _SOLVERS[key]
    else:
        solver, lbg, ubg, cb = _build(pb, max_iter, tol)
        _SOLVERS[key] = (solver, lbg, ubg, cb)
        while len(_SOLVERS) > _CACHE_SIZE:
            _SOLVERS.popitem(last=False)
    t_build = time.perf_counter() - t0
    lbx = np.minimum(pb.lbx, pb.ubx)
    w0 = np.clip(pb.w0, lbx, pb.ubx)
    cb.deadline = t0 + max(cpu, 0.05)
    if time.perf_counter() > cb.deadline:
        status, w, iters = "Maximum_WallTime_Exceeded (build)", None, 0
    else:
        try:
            sol = solver(x0=w0, p=pb.params(), lbx=lbx, ubx=pb.ubx, lbg=lbg, ubg=ubg)
            st = solver.stats()
            status = str(st.get("return_status", "unknown"))
            if status == "User_Requested_Stop":
                status = "Maximum_WallTime_Exceeded"
            ok = bool(st.get("success", False)) or status == "Solved_To_Acceptable_Level"
            w = np.asarray(sol["x"], float).ravel() if ok else None
            iters = int(st.get("iter_count", -1))
        except RuntimeError as e:  # pragma: no cover - casadi raises on evaluation errors
            status, w, iters = f"error: {str(e).splitlines()[0]}", None, -1
    stats = {"ipopt_status": status, "iterations": iters, "time_s": round(time.perf_counter() - t0, 4),
             "build_s": round(t_build, 4), "cached": cached, "variables": int(pb.nw), "constraints": int(len(lbg)),
             "nlp_rows": [int(len(pb.a_rows)), int(len(pb.c_rows))]}
    if w is not None and not np.all(np.isfinite(w)):
        return None, stats
    return w, stats


def chord(R: float, step: float) -> float:
    """The radius a step's ends must clear so that the whole step (a chord of length ``step``) clears ``R``."""
    return math.sqrt(R * R + 0.25 * step * step)
