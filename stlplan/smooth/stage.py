"""The smoothing stage: :func:`smooth` (warm starts, groups, bounds, acceptance, the fallback)."""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace

import numpy as np

from ..dynamics import rk4_step
from ..errors import ParameterError, StlplanError
from ..model import CircleObstacle, Scenario, Unicycle
from ..result import Result, Status, Trajectory, check_result_matches
from .groups import interaction_groups
from .options import SmoothOptions
from .problem import DELTA, GroupProblem, solve_group
from .rows import RowBuilder

__all__ = ["smooth", "unicycle_limits"]

SUFFIX = "+smooth"


def unicycle_limits(robot) -> Unicycle:
    """The five bounds the stage uses: the robot's own, or for a single integrator a unicycle with its
    ``v_max``, ``v_min = 0`` and the default acceleration and turn limits."""
    d = robot.dynamics
    return d if isinstance(d, Unicycle) else Unicycle(v_min=0.0, v_max=float(d.v_max))


def _wrap(a):
    return (np.asarray(a, float) + math.pi) % (2.0 * math.pi) - math.pi


# --------------------------------------------------------------------------- warm starts
def _warm_unicycle(tr: Trajectory, dt: float) -> np.ndarray:
    """A unicycle trajectory on the grid k dt: states (n, 5)."""
    n = max(1, int(math.ceil(tr.t[-1] / dt - 1e-9)))
    tg = np.arange(n + 1) * dt
    th = np.unwrap(tr.theta)
    cols = [np.interp(tg, tr.t, a) for a in (tr.x, tr.y, th, tr.v, tr.omega)]
    return np.stack(cols, axis=1)


def _warm_points(tr: Trajectory, dt: float, robot, lim: Unicycle, stretch: float, horizon: float) -> np.ndarray:
    """A single-integrator (or position-only) trajectory retimed for a unicycle: slowed by ``stretch``, with
    the time to reach ``v_max`` and to brake added, headings and speeds fitted from the positions."""
    pad = 2.0 * lim.v_max / max(lim.a_max, 1e-9)
    T = float(tr.t[-1]) * stretch + pad
    n = max(1, int(math.ceil(min(T, horizon) / dt - 1e-9)))
    tg = np.arange(n + 1) * dt
    tau = np.clip((tg - 0.5 * pad) / stretch, 0.0, tr.t[-1])
    tau = np.where(tg <= robot.start_time, 0.0, np.maximum(tau, 0.0))
    P = tr.position_at(tau)
    return _fit_headings(P, dt, robot.start[2], lim)


def _retime(P: np.ndarray, dt: float, robot, lim: Unicycle, speed: float) -> np.ndarray | None:
    """The same path (positions ``P`` on the grid) retimed with a trapezoidal speed profile at ``speed``
    times ``v_max`` and ``a_max``, after the start hold: positions on a grid of the same length, or None
    when that would not be faster by 10 %."""
    D = np.diff(P, axis=0)
    d = np.hypot(D[:, 0], D[:, 1])
    s = np.r_[0.0, np.cumsum(d)]
    L = float(s[-1])
    if L < 1e-6:
        return None
    vc, a = speed * lim.v_max, 0.5 * lim.a_max
    t_acc = vc / a
    if L >= vc * t_acc:
        T = 2 * t_acc + (L - vc * t_acc) / vc
    else:
        t_acc = math.sqrt(L / a)
        T = 2 * t_acc
        vc = a * t_acc
    t0 = max(float(robot.start_time), 0.0)
    moving = np.flatnonzero(d > 1e-9)
    t_in = (moving[-1] + 1) * dt if len(moving) else 0.0
    if t0 + T > 0.9 * t_in:
        return None
    tg = np.arange(len(P)) * dt - t0
    tt = np.clip(tg, 0.0, T)
    sg = np.where(tt < t_acc, 0.5 * a * tt ** 2,
                  np.where(tt > T - t_acc, L - 0.5 * a * (T - tt) ** 2, 0.5 * a * t_acc ** 2 + vc * (tt - t_acc)))
    sg = np.clip(sg, 0.0, L)
    keep = np.r_[True, d > 1e-9]
    su, iu = s[keep], np.flatnonzero(keep)
    return np.stack([np.interp(sg, su, P[iu, 0]), np.interp(sg, su, P[iu, 1])], axis=1)


def _fit_headings(P: np.ndarray, dt: float, theta0: float, lim: Unicycle) -> np.ndarray:
    n = len(P) - 1
    th = np.empty(n + 1)
    th[0] = theta0
    D = np.diff(P, axis=0)
    d = np.hypot(D[:, 0], D[:, 1])
    for k in range(n):
        phi = math.atan2(D[k, 1], D[k, 0]) if d[k] > 1e-6 else th[k]
        th[k + 1] = th[k] + float(_wrap(phi - th[k]))
    # the heading of step k is th[k+1]; shift so that the robot points along the step it takes
    head = np.r_[th[1:], th[-1]]
    head[0] = theta0 if d[0] <= 1e-6 else head[0]
    v = np.r_[0.0, np.minimum(d[1:] / dt, lim.v_max), 0.0] if n >= 1 else np.zeros(1)
    v = v[:n + 1]
    om = np.clip(np.r_[np.diff(head) / dt, 0.0], -lim.omega_max, lim.omega_max)
    om[0] = om[-1] = 0.0
    return np.stack([P[:, 0], P[:, 1], head, v, om], axis=1)


def _pad(S: np.ndarray, n: int) -> np.ndarray:
    if len(S) >= n + 1:
        return S[:n + 1]
    last = S[-1].copy()
    last[3:] = 0.0
    return np.concatenate([S, np.repeat(last[None], n + 1 - len(S), axis=0)])


def _controls(S: np.ndarray, dt: float, lim: Unicycle) -> np.ndarray:
    a = np.clip(np.diff(S[:, 3]) / dt, -lim.a_max, lim.a_max)
    al = np.clip(np.diff(S[:, 4]) / dt, -lim.alpha_max, lim.alpha_max)
    return np.stack([a, al], axis=1)


# --------------------------------------------------------------------------- one group
def _group_problem(sc: Scenario, idx: list[int], warm: list[np.ndarray], opts: SmoothOptions, floor: float,
                   spec, l_in: float, sfloor: float, partners: list[int] = (), N: int | None = None):
    """One program: the robots ``idx`` jointly (one clock), each also kept on its side of the separating
    lines against the ``partners`` (robots of the same interaction group smoothed in other programs, with
    the same lines). ``N``: the steps (default: the longest warm start)."""
    dt = float(sc.dt)
    rbs = [sc.robots[i] for i in idx]
    lims = [unicycle_limits(r) for r in rbs]
    if N is None:
        N = max(len(warm[i]) - 1 for i in idx)
    N = max(N, 1)
    Ws = [_pad(warm[i], N) for i in idx]
    R = len(idx)
    robust = opts.mode == "robustness"
    # a free clock needs every robot that shares this program's pair lines in it (partners keep dt)
    scale = opts.tau_min < 1.0 and not sc.dynamic_obstacles and all(r.start_time <= 0 for r in rbs) and \
        not any(spec.avoid[i] or spec.reach[i] for i in idx) and \
        not any(p.i in idx or p.j in idx for p in spec.pairs) and not partners
    dummy = GroupProblem(R, N, dt, robust, scale, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((R, 3)),
                         np.zeros(7), 0.0)
    nw = dummy.nw
    w0, lbx, ubx = np.zeros(nw), np.full(nw, -np.inf), np.full(nw, np.inf)
    b = np.asarray(sc.bounds, float)
    eps, m = float(sc.epsilon), float(opts.margin)
    tg = np.arange(N + 1) * dt
    for r, (rb, lim, S) in enumerate(zip(rbs, lims, Ws)):
        S = S.copy()
        S[:, 3] = np.clip(S[:, 3], lim.v_min, lim.v_max)
        S[:, 4] = np.clip(S[:, 4], -lim.omega_max, lim.omega_max)
        U = _controls(S, dt, lim)
        o = r * dummy.block
        w0[o:o + 5 * (N + 1)] = S.ravel()
        ou = o + 5 * (N + 1)
        w0[ou:ou + 2 * N] = U.ravel()
        lo = np.full((N + 1, 5), -np.inf)
        hi = np.full((N + 1, 5), np.inf)
        inset = rb.size + eps + floor + m
        lo[:, 0] = np.maximum(b[0] + inset, S[:, 0] - opts.trust)
        hi[:, 0] = np.minimum(b[2] - inset, S[:, 0] + opts.trust)
        lo[:, 1] = np.maximum(b[1] + inset, S[:, 1] - opts.trust)
        hi[:, 1] = np.minimum(b[3] - inset, S[:, 1] + opts.trust)
        lo[:, 3], hi[:, 3] = lim.v_min, lim.v_max
        lo[:, 4], hi[:, 4] = -lim.omega_max, lim.omega_max
        ulo = np.tile([-lim.a_max, -lim.alpha_max], (N, 1))
        uhi = -ulo
        s0 = np.array([rb.start[0], rb.start[1], rb.start[2], 0.0, 0.0])
        kh = min(N - 1, int(math.ceil(rb.start_time / dt - 1e-9))) if rb.start_time > 0 else 0
        lo[:kh + 1] = hi[:kh + 1] = s0
        ulo[:kh] = uhi[:kh] = 0.0
        gr = max(float(sc.goal_radius) - floor - m, 0.0)
        g = rb.goal_xy
        lo[N, 0], hi[N, 0] = max(lo[N, 0], g[0] - gr), min(hi[N, 0], g[0] + gr)
        lo[N, 1], hi[N, 1] = max(lo[N, 1], g[1] - gr), min(hi[N, 1], g[1] + gr)
        lo[N, 3:] = hi[N, 3:] = 0.0
        for rc in spec.reach[idx[r]]:
            # the spec's visit: at the warm start's deepest sample inside the window
            win = np.flatnonzero((tg >= rc.t_s - 1e-9) & (tg <= rc.t_e + 1e-9))
            if not len(win):
                continue
            dd = np.max(np.abs(S[win, :2] - np.asarray(rc.center)[None]), axis=1)
            k = int(win[np.argmin(dd)])
            # the square inscribed in the disc of radius - margin: both the inf-norm and the Euclidean
            # readings of the visit keep the spec's robustness
            rad = max(rc.radius - sfloor - m, 0.0) / math.sqrt(2.0)
            for q in (0, 1):
                lo[k, q] = max(lo[k, q], rc.center[q] - rad)
                hi[k, q] = min(hi[k, q], rc.center[q] + rad)
        lbx[o:o + 5 * (N + 1)], ubx[o:o + 5 * (N + 1)] = lo.ravel(), hi.ravel()
        lbx[ou:ou + 2 * N], ubx[ou:ou + 2 * N] = ulo.ravel(), uhi.ravel()
        if robust:
            sl = slice(dummy.imarg(r), dummy.imarg(r) + N + 1)
            lbx[sl], ubx[sl], w0[sl] = 0.0, 1.0, 0.0
        if scale:
            sl = slice(dummy.itau(r), dummy.itau(r) + N)
            lbx[sl], ubx[sl], w0[sl] = opts.tau_min, 1.0, 1.0
    run = 0.0
    for r, S in enumerate(Ws):
        seg = np.sqrt(np.sum(np.diff(S[:, :2], axis=0) ** 2, axis=1) + DELTA ** 2)
        c0 = dummy.icum(r)
        w0[c0:c0 + N + 1] = run + np.r_[0.0, np.cumsum(seg)]
        run = float(w0[c0 + N])
    lbx[dummy.icum(0)] = ubx[dummy.icum(0)] = 0.0
    core = 0.5 * max(float(sc.goal_radius) - floor - m, 0.0)
    goals = np.array([[rb.goal_xy[0], rb.goal_xy[1], core] for rb in rbs])
    weights = np.array([opts.w_length, opts.w_acc, opts.w_alpha, opts.w_jerk, opts.w_time, opts.w_robust,
                        opts.w_arrival])
    jl = sum(float(np.sqrt(np.sum(np.diff(S[:, :2], axis=0) ** 2, axis=1) + DELTA ** 2).sum()) for S in Ws)
    lw = sum(float(np.hypot(*np.diff(S[:, :2], axis=0).T).sum()) for S in Ws)
    inc = opts.length_increase if robust else 0.8 * opts.max_length_increase
    L_max = (1.0 + inc) * l_in + (jl - lw)
    ubx[dummy.icum(R - 1) + N] = L_max  # the group's length budget
    pb = GroupProblem(R, N, dt, robust, scale, w0, lbx, ubx, goals, weights, L_max)
    rows = RowBuilder(pb, opts.trust)
    counts = {"static": 0, "moving": 0, "pairs": 0, "spec_avoid": 0}
    for r, (rb, lim, S) in enumerate(zip(rbs, lims, Ws)):
        P = S[:, :2]
        w = rb.size + eps + floor + m
        if robust:
            rows.goal(r, rb.goal_xy, max(float(sc.goal_radius) - floor - m, 0.0))
        step = lim.v_max * dt
        for ob in sc.obstacles:
            if isinstance(ob, CircleObstacle):
                counts["static"] += rows.static_circle(r, ob, P, rb.shape, w, step)
            else:
                counts["static"] += rows.static_polygon(r, ob, P, rb.shape, w)
        T_end = max(float(sc.horizon), tg[-1])
        for dob in sc.dynamic_obstacles:
            counts["moving"] += rows.moving(r, dob, P, tg, T_end, rb.shape, w)
        for mf in spec.avoid[idx[r]]:
            # a square active over [t_s, t_e]; the position (not the footprint) keeps off it
            from ..model import BoxObstacle

            half = float(mf.size)
            c = mf.xy[0]
            ks = np.flatnonzero((tg[1:] >= mf.t_s - 1e-9) & (tg[:-1] <= mf.t_e + 1e-9))
            sq = BoxObstacle((float(c[0]), float(c[1])), (2 * half, 2 * half))
            # in_box's robustness outside the box is the inf-norm distance: a box-shaped support
            counts["spec_avoid"] += rows.static_polygon(r, sq, P, "box", max(mf.margin + rb.size, 0.0)
                                                        + sfloor + m, ks=ks, sig=1.0)
    for a in range(R - 1):
        for c in range(a + 1, R):
            ri, rj = rbs[a], rbs[c]
            marg = np.full(N, 2.0 * eps + floor + m)
            for rule in spec.pairs:
                if {rule.i, rule.j} == {idx[a], idx[c]}:
                    on = (tg[1:] >= rule.t_s - 1e-9) & (tg[:-1] <= rule.t_e + 1e-9)
                    marg[on] = np.maximum(marg[on], rule.margin + sfloor + m)
            counts["pairs"] += rows.pair(a, c, Ws[a][:, :2], Ws[c][:, :2], ri.shape, ri.size, rj.shape, rj.size,
                                         marg)
    for a in range(R):
        for o in partners:
            # the same line as the partner's program draws: pair (lower index, higher index)
            i, j = idx[a], o
            lo, hi = (i, j) if i < j else (j, i)
            Plo, Phi = _pad(warm[lo], N)[:, :2], _pad(warm[hi], N)[:, :2]
            marg = np.full(N, 2.0 * eps + floor + m)
            for rule in spec.pairs:
                if {rule.i, rule.j} == {i, j}:
                    on = (tg[1:] >= rule.t_s - 1e-9) & (tg[:-1] <= rule.t_e + 1e-9)
                    marg[on] = np.maximum(marg[on], rule.margin + sfloor + m)
            rl, rh = sc.robots[lo], sc.robots[hi]
            # row indices: this robot is a; the other side's rows are not added
            counts["pairs"] += rows.pair(a if i == lo else -1, a if i == hi else -1, Plo, Phi, rl.shape, rl.size,
                                         rh.shape, rh.size, marg, side="i" if i == lo else "j")
    rows.into(pb)
    return pb, lims, counts


def _extract(pb: GroupProblem, w: np.ndarray, lims: list[Unicycle], rbs, dt: float, gr: float,
             settle: float | None = None) -> list[Trajectory]:
    """Re-simulate each robot from its start with the optimized controls (exact RK4), cut at its arrival
    (``gr``: the shrunk goal radius). ``settle`` (metres): cut only where the rest of the trajectory stays
    within this inf-norm distance of the cut sample (the verifier holds a robot at its last sample, and a
    robot of a split group is kept off the others' paths only by rows on its own later samples)."""
    out = []
    N = pb.N
    dt = dt * float(w[pb.itau(0)]) if pb.scale else dt
    for r, (rb, lim) in enumerate(zip(rbs, lims)):
        o = r * pb.block
        U = w[o + 5 * (N + 1):o + 7 * N + 5].reshape(N, 2)
        a = np.clip(U[:, 0], -lim.a_max, lim.a_max)
        al = np.clip(U[:, 1], -lim.alpha_max, lim.alpha_max)
        S = np.empty((N + 1, 5))
        S[0] = (rb.start[0], rb.start[1], rb.start[2], 0.0, 0.0)
        for k in range(N):
            S[k + 1] = rk4_step(S[k:k + 1], a[k:k + 1], al[k:k + 1], dt)[0]
        S[:, 3] = np.clip(S[:, 3], lim.v_min, lim.v_max)
        S[:, 4] = np.clip(S[:, 4], -lim.omega_max, lim.omega_max)
        # arrival: the first sample inside the (shrunk) goal region and at rest in the verifier's sense
        # (half its bounds); the crawl toward the goal's centre after it is cut off
        inside = np.max(np.abs(S[:, :2] - rb.goal_xy[None]), axis=1) <= gr + 1e-9
        rest = (np.abs(S[:, 3]) <= 0.5 * lim.a_max * dt) & (np.abs(S[:, 4]) <= 0.5 * lim.alpha_max * dt)
        kh = int(math.ceil(rb.start_time / dt - 1e-9)) if rb.start_time > 0 else 0
        ok = np.flatnonzero(inside & rest & (np.arange(N + 1) >= max(kh, 1)))
        if settle is not None and len(ok):
            # the largest later excursion from each candidate sample (suffix max / min of the positions)
            smax = np.maximum.accumulate(S[::-1, :2], axis=0)[::-1]
            smin = np.minimum.accumulate(S[::-1, :2], axis=0)[::-1]
            dev = np.maximum(np.abs(smax - S[:, :2]), np.abs(S[:, :2] - smin)).max(axis=1)
            ok = ok[dev[ok] <= settle]
        last = int(ok[0]) if len(ok) else N
        S = S[:last + 1]
        out.append(Trajectory.from_states(rb.name, np.arange(len(S)) * dt, S, "unicycle"))
    return out


# --------------------------------------------------------------------------- running the programs
def _workers(opts: SmoothOptions, problems: list[GroupProblem]) -> int:
    """How many processes run the programs: ``opts.workers``, or (0, automatic) one per core when there
    are at least two programs and ``parallel_min_vars`` variables in all (below that, starting the processes
    costs more than it saves), never more than the programs."""
    if len(problems) < 2:
        return 1
    if opts.workers:
        return max(1, min(int(opts.workers), len(problems)))
    if sum(pb.nw for pb in problems) < opts.parallel_min_vars:
        return 1
    return max(1, min(os.cpu_count() or 1, len(problems)))


def _solve_one(args):
    pb, deadline, max_iter, tol = args
    return solve_group(pb, max_iter=max_iter, cpu=deadline - time.perf_counter(), tol=tol)


def _solve_all(problems, deadlines, opts: SmoothOptions, workers: int):
    """``[(w, stats)]`` in the programs' order; with ``workers > 1`` in a process pool (fork: the workers
    start with numpy and CasADi loaded, and each keeps its own solver cache for its programs), the largest
    programs first."""
    jobs = [(pb, dl, opts.max_iter, opts.tol) for pb, dl in zip(problems, deadlines)]
    if workers <= 1:
        return [_solve_one(j) for j in jobs]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    order = sorted(range(len(jobs)), key=lambda q: -jobs[q][0].nw)
    res: list = [None] * len(jobs)
    try:
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as ex:
            futs = {q: ex.submit(_solve_one, jobs[q]) for q in order}
            for q, f in futs.items():
                res[q] = f.result()
    except Exception as e:  # noqa: BLE001 - a broken pool: the rest serially, never an exception
        for q in range(len(jobs)):
            if res[q] is None:
                w, st = _solve_one(jobs[q])
                st["pool_error"] = f"{type(e).__name__}: {e}"[:200]
                res[q] = (w, st)
    return res


# --------------------------------------------------------------------------- the stage
def _reasons_text(reasons: list[tuple[str, str]]) -> str:
    """``group NAME: why`` per program that kept its input, programs with the same reason together (the
    first three names and how many more): one readable line also for 50 programs out of time."""
    by: dict[str, list[str]] = {}
    for name, why in reasons:
        by.setdefault(why, []).append(name)
    parts = []
    for why, names in by.items():
        who = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        parts.append(f"group{'s' if len(names) > 1 else ''} {who}: {why}")
    return "; ".join(parts)


def _length(trs) -> float:
    return float(sum(tr.path_length() for tr in trs))


def smooth(scenario: Scenario, result: Result, options: SmoothOptions | dict | None = None) -> Result:
    """Smooth a plan with one nonlinear program per group of interacting robots (CasADi, IPOPT).

    Parameters
    ----------
    scenario : Scenario
    result : Result
        A solved result of any planner, ``unicycle`` or ``single_integrator``
        trajectories (one per robot).
    options : SmoothOptions or dict, optional
        Weights, mode, limits (:class:`SmoothOptions`, documented defaults).

    Returns
    -------
    Result
        ``planner`` is the input's plus ``"+smooth"``; ``params["smooth"]`` the
        options; ``stats["smooth"]`` per group (IPOPT status, iterations, time,
        rows) and whether the input was kept. Unicycle trajectories, verified
        by :func:`stlplan.verify.verify`, no longer (beyond
        ``max_length_increase``) and no less robust (beyond ``robustness_tol``)
        than the input. Otherwise the input's trajectories unchanged, the
        reason in ``message`` (a group whose program fails keeps its input
        trajectories; the others are still smoothed).

    Raises
    ------
    ParameterError
        Arguments of the wrong type, unknown options.
    ResultError
        The result is for another scenario.
    """
    from ..mission import mission_robustness, spec_robustness
    from ..planners.base import finish_result
    from ..planners.spec import spec_constraints
    from ..verify import verify

    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario: must be a stlplan Scenario, got {type(scenario).__name__}")
    if not isinstance(result, Result):
        raise ParameterError(f"result: must be a stlplan Result, got {type(result).__name__}")
    if options is None:
        opts = SmoothOptions()
    elif isinstance(options, dict):
        opts = SmoothOptions.from_dict(options)
    elif isinstance(options, SmoothOptions):
        opts = options
    else:
        raise ParameterError(f"options: must be SmoothOptions or a dict, got {type(options).__name__}")
    check_result_matches(scenario, result)
    t0 = time.perf_counter()
    info: dict = {"mode": opts.mode, "groups": [], "kept_input": True}

    def finish(trajs, message: str, kept: bool) -> Result:
        info["kept_input"] = kept
        info["time_s"] = round(time.perf_counter() - t0, 4)
        stats = dict(result.stats)
        stats["smooth"] = info
        params = dict(result.params)
        params["smooth"] = opts.to_dict()
        msg = "; ".join(x for x in (result.message, message) if x)
        out = Result(result.scenario or scenario.name, (result.planner or "") + SUFFIX, result.status,
                     list(trajs), seed=result.seed, params=params, message=msg,
                     runtime_s=float(result.runtime_s) + info["time_s"], metrics=dict(result.metrics), stats=stats)
        if out.status == Status.SOLVED and out.trajectories and not kept:
            finish_result(scenario, out)
        return out

    if result.status != Status.SOLVED or not result.trajectories:
        return finish(result.trajectories, f"smooth: nothing to smooth (status {result.status.value})", True)
    by_name = {tr.robot: tr for tr in result.trajectories}
    missing = [r.name for r in scenario.robots if r.name not in by_name]
    if missing:
        return finish(result.trajectories, f"smooth: input kept: no trajectory for {', '.join(missing)}", True)
    trs_in = [by_name[r.name] for r in scenario.robots]
    try:
        rho_in = float(mission_robustness(scenario, trs_in))
    except StlplanError:
        rho_in = math.nan
    floor = max(rho_in, 0.0) if math.isfinite(rho_in) else 0.0
    info["robustness_before"] = rho_in
    try:
        srho_in = spec_robustness(scenario, trs_in)
    except StlplanError:
        srho_in = None
    # the spec's own robustness is kept too (its enforced parts get its margin)
    sfloor = max(floor, srho_in) if srho_in is not None and math.isfinite(srho_in) else floor
    info["spec_robustness_before"] = srho_in
    rep_in = verify(scenario, result)
    info["input_verified"] = bool(rep_in.success)
    dt = float(scenario.dt)
    warm = []
    for rb, tr in zip(scenario.robots, trs_in):
        lim = unicycle_limits(rb)
        if tr.model == "unicycle" and tr.theta is not None and isinstance(rb.dynamics, Unicycle):
            warm.append(_warm_unicycle(tr, dt))
        else:
            warm.append(_warm_points(tr, dt, rb, lim, opts.si_stretch, float(scenario.horizon)))
    spec = spec_constraints(scenario)
    M = max(len(S) for S in warm) - 1
    Pall = [_pad(S, M)[:, :2] for S in warm]
    groups = interaction_groups(scenario, Pall, opts.group_dist, [(p.i, p.j) for p in spec.pairs])
    if opts.retime > 0 and not scenario.dynamic_obstacles:
        # a robot alone whose plan dawdles: its path retimed, so that the trust region lets it arrive early
        for idx in groups:
            i = idx[0]
            if len(idx) == 1 and not spec.avoid[i] and not spec.reach[i]:
                lim = unicycle_limits(scenario.robots[i])
                P = _retime(warm[i][:, :2], dt, scenario.robots[i], lim, opts.retime)
                if P is not None:
                    warm[i] = _fit_headings(P, dt, scenario.robots[i].start[2], lim)
    out = list(trs_in)
    n_total = len(scenario.robots)
    reasons = []
    # the programs: a group of at most joint_max robots jointly (one clock); a larger one split into one
    # program per robot, each kept on its side of the input's separating lines against the others
    progs = []
    for gid, idx in enumerate(groups):
        if len(idx) <= opts.joint_max:
            progs.append((gid, idx, [], None))
        else:
            N = max(len(warm[i]) - 1 for i in idx)
            progs.extend((gid, [i], [j for j in idx if j != i], N) for i in idx)
    built, problems = [], []
    for gid, idx, partners, N in progs:
        gi = {"robots": [scenario.robots[i].name for i in idx], "group": gid}
        info["groups"].append(gi)
        l_in = _length([trs_in[i] for i in idx])
        pb, lims, counts = _group_problem(scenario, idx, warm, opts, floor, spec, l_in, sfloor, partners, N)
        gi["rows"] = counts
        built.append((gi, idx, pb, lims, l_in))
        problems.append(pb)
    workers = _workers(opts, problems)
    info["workers"] = workers
    # every program may run until the stage's deadline (an absolute time on the monotonic clock, which
    # forked workers share): a fair share that leaves each of them short (measured: 50 programs of 6 s
    # each, all out of time) improves nothing
    deadline = t0 + opts.time_limit
    solved = _solve_all(problems, [deadline] * len(problems), opts, workers)
    for (gi, idx, pb, lims, l_in), (w, st) in zip(built, solved):
        rbs = [scenario.robots[i] for i in idx]
        gi.update(st)
        if w is None:
            gi.update(accepted=False, reason=f"IPOPT: {st['ipopt_status']}")
            reasons.append((gi['robots'][0], f"IPOPT {st['ipopt_status']}"))
            continue
        split = len(groups[gi["group"]]) > len(idx)
        # a split robot: its half of each pair line holds at its own later samples only, so it is cut where
        # it stays within a quarter of the margin (its share of the margin is half)
        cand = _extract(pb, w, lims, rbs, dt, max(float(scenario.goal_radius) - floor - opts.margin, 0.0),
                        settle=0.25 * opts.margin if split else None)
        sub = replace(scenario.with_robots(rbs), spec=None)
        rep = verify(sub, Result(scenario.name, "smooth", Status.SOLVED, cand))
        l_out = _length(cand)
        gi["length_before"], gi["length_after"] = round(l_in, 6), round(l_out, 6)
        lim_len = opts.length_increase if opts.mode == "robustness" else opts.max_length_increase
        if not rep.success:
            gi.update(accepted=False, reason="not verified: " + (rep.problems[0] if rep.problems else "?"))
            reasons.append((gi['robots'][0], "the smoothed plan does not verify "
                                                f"({rep.problems[0] if rep.problems else '?'})"))
            continue
        if not split and l_out > (1.0 + lim_len) * l_in + 1e-9:
            gi.update(accepted=False, reason="longer")
            reasons.append((gi['robots'][0], f"smoothed length {l_out:.4g} m > input {l_in:.4g} m "
                                                f"+ {100 * lim_len:g} %"))
            continue
        gi["accepted"] = True
        gi["_cand"] = (idx, cand)
    # a split group: each robot's program keeps it on its side of the input's separating lines, which the
    # input satisfies too, so a robot whose program failed keeps its input and the others their smoothed
    # trajectories (the whole plan is verified below). Its length is judged as a whole, the kept robots'
    # inputs counted (the programs bound each robot's own length, which the re-simulation may exceed by a
    # little): a longer group keeps its input.
    lim_len = opts.length_increase if opts.mode == "robustness" else opts.max_length_increase
    longer = set()
    for gid, idx in enumerate(groups):
        if len(idx) <= opts.joint_max:
            continue
        gis = [g for g in info["groups"] if g["group"] == gid]
        l_in = _length([trs_in[i] for i in idx])
        l_out = sum(_length(g["_cand"][1]) if "_cand" in g else
                    _length([trs_in[scenario.robot_index(g["robots"][0])]]) for g in gis)
        if l_out > (1.0 + lim_len) * l_in + 1e-9:
            longer.add(gid)
            reasons.append((gis[0]['robots'][0], f"smoothed length {l_out:.4g} m > input {l_in:.4g} m "
                                                  f"+ {100 * lim_len:g} %"))
    for gi in info["groups"]:
        c = gi.pop("_cand", None)
        if c is None:
            continue
        if gi["group"] in longer:
            gi.update(accepted=False, reason="its split group keeps its input (longer as a whole)")
            continue
        for i, tr in zip(*c):
            out[i] = tr
    n_acc = sum(1 for g in info["groups"] if g.get("accepted"))
    if n_acc == 0:
        return finish(trs_in, "smooth: input kept: " + _reasons_text(reasons), True)
    cand_res = Result(scenario.name, "smooth", Status.SOLVED, out)
    rep = verify(scenario, cand_res)
    if not rep.success and rep_in.success:
        return finish(trs_in, "smooth: input kept: the smoothed plan does not verify: " +
                      (rep.problems[0] if rep.problems else "?"), True)
    try:
        rho_out = float(mission_robustness(scenario, out))
    except StlplanError:
        rho_out = math.nan
    info["robustness_after"] = rho_out
    if math.isfinite(rho_in) and not (rho_out >= rho_in - opts.robustness_tol):
        return finish(trs_in, f"smooth: input kept: mission robustness {rho_out:.4g} < input {rho_in:.4g}", True)
    if srho_in is not None and math.isfinite(srho_in):
        srho_out = spec_robustness(scenario, out)
        info["spec_robustness_after"] = srho_out
        if not (srho_out >= srho_in - opts.robustness_tol) or (srho_in > 0 and not srho_out > 0):
            return finish(trs_in, f"smooth: input kept: spec robustness {srho_out:.4g} < input {srho_in:.4g}",
                          True)
    if not rep.success:
        return finish(trs_in, "smooth: input kept: the smoothed plan does not verify: " +
                      (rep.problems[0] if rep.problems else "?"), True)
    info["length_before"], info["length_after"] = _length(trs_in), _length(out)
    msg = f"smoothed {sum(len(g['robots']) for g in info['groups'] if g.get('accepted'))} of {n_total} robots " \
          f"in {n_acc} of {len(info['groups'])} programs ({len(groups)} groups, {opts.mode} mode)"
    if reasons:
        msg += "; kept the input for " + _reasons_text(reasons)
    left = opts.time_limit - (time.perf_counter() - t0)
    if opts.passes > 1 and opts.mode == "length" and left > 0.5:
        # another pass from this output: its separating lines, trust region and clock chosen afresh
        # (a corner the first pass's half-planes kept the robot from cutting can be cut now)
        first = Result(result.scenario or scenario.name, result.planner, Status.SOLVED, out, seed=result.seed,
                       params=result.params)
        nxt = smooth(scenario, first, replace(opts, passes=opts.passes - 1, time_limit=left))
        ni = nxt.stats.get("smooth", {})
        info["passes"] = [{k: g.get(k) for k in ("robots", "ipopt_status", "iterations", "time_s", "accepted")}
                          for g in ni.get("groups", [])]
        if not ni.get("kept_input", True) and _length(nxt.trajectories) < _length(out) - 1e-6:
            out = list(nxt.trajectories)
            info["robustness_after"] = ni.get("robustness_after", info.get("robustness_after"))
            if "spec_robustness_after" in ni:
                info["spec_robustness_after"] = ni["spec_robustness_after"]
            info["length_after"] = _length(out)
            info["pass_accepted"] = opts.passes - 1
            msg += f"; a further pass shortened it to {info['length_after']:.4g} m"
    return finish(out, msg, False)
