"""Closed-loop execution of a plan under bounded disturbances, vectorized over runs x robots.

Every robot of every run is one *agent*; the state arrays hold all agents (``N = runs x robots``)
and one Python loop goes over the fine time steps (``h = dt / substeps``), each step a fixed number
of numpy operations on ``(N,)`` arrays.

Per fine step ``k`` (time ``t_k = k h``), for the true state ``s_k``:

1. **evaluate**: the tracking error (distance from the plan at ``t_k``, in the footprint's norm:
   inf-norm for boxes, 2-norm for discs), the pairwise footprint clearance
   (:func:`stlplan.geometry.pair_clearance`), the clearance to moving obstacles
   (:meth:`stlplan.geometry.World.dynamic_clearance`); the static obstacles and bounds
   (:meth:`~stlplan.geometry.World.clearance`) per chunk of steps, exactly where it matters (see
   :func:`_static_min`);
2. **control**: the controller sees the position plus the estimate error and follows its plan
   delayed by the start-time jitter; unicycles run the tracking law of Kanayama, Kimura, Miyazaki
   and Noguchi (1990)::

       e_x =  cos(th) (x_r - x^) + sin(th) (y_r - y^)        (along-track error, robot frame)
       e_y = -sin(th) (x_r - x^) + cos(th) (y_r - y^)        (cross-track error)
       e_th = wrap(th_r - th)
       v_c = v_r cos(e_th) + kx e_x
       w_c = w_r + v_r (ky e_y + ktheta sin(e_th))

   (``v_r``, ``w_r``: the plan's speed and turn rate, the feed-forward); then the speed noise is
   added and the bounds applied in this order: ``v`` clipped to ``[v_min, v_max]``, the change of
   ``v`` to ``a_max h``, ``w`` (plus its noise) to ``omega_max``, its change to ``alpha_max h``; the
   state advances by :func:`stlplan.dynamics.rk4_step` with those constant accelerations. Single
   integrators: ``u = u_r + kp (p_r - p^) + noise``, clipped to the ``v_max`` ball of the robot's
   norm, ``p += u h`` (exact for a constant velocity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

from ..dynamics import rk4_step
from ..errors import ParameterError
from ..geometry import World, pair_clearance
from ..model import Scenario, SingleIntegrator, Unicycle
from ..result import Result, Status
from .options import Disturbance, SimOptions

__all__ = ["Execution", "execute"]

_CHUNK_DT = 10  # scenario steps per block of the static-obstacle evaluation (and of the noise values)
_CAP = 2.0  # m: static clearances are measured up to this (min(clearance, cap - size) above it)
_EXACT_ABOVE_EPS = 0.1  # m: static clearances below epsilon + this are evaluated at every fine step


@dataclass
class Execution:
    """The raw outcome of ``runs`` executions of one plan (B runs, R robots, n samples on the dt grid).

    Attributes
    ----------
    t : (n,) s, the dt grid ``k dt`` the positions are decimated to.
    positions : (B, R, n, 2) m, executed positions at ``t``.
    tracking_error : (B, R, n) m, distance from the plan at ``t`` (footprint norm).
    max_tracking_error : (B, R) m, its maximum over every fine step.
    pair_min : (B,) m, minimum pairwise footprint clearance over every fine step (inf: one robot).
    obstacle_min : (B,) m, minimum clearance to bounds, static and moving obstacles (inf: none).
    reached : (B, R) bool, inside the goal region at some grid time <= horizon and at the end.
    jitter : (B, R) s, each agent's start-time offset (positive: late).
    bound_use : dict of (B, R) arrays, the largest fraction of each bound used
        (``v / v_max``, ``v / v_min`` when ``v_min < 0``, ``|omega| / omega_max``,
        ``|dv/dt| / a_max``, ``|domega/dt| / alpha_max``; NaN for single integrators but ``speed``).
    states : (B, R, steps + 1, 5) or None, every fine-step state (``SimOptions.record_states``);
        single integrators ``(x, y, 0, |u|, 0)``.
    h : float, s, the fine step.
    """

    t: np.ndarray
    positions: np.ndarray
    tracking_error: np.ndarray
    max_tracking_error: np.ndarray
    pair_min: np.ndarray
    obstacle_min: np.ndarray
    reached: np.ndarray
    jitter: np.ndarray
    bound_use: dict = field(default_factory=dict)
    states: np.ndarray | None = None
    h: float = 0.0

    def runs(self, i0: int, i1: int) -> "Execution":
        """Runs ``i0 .. i1 - 1`` alone (one disturbance level of a batched :func:`execute`)."""
        sl = slice(i0, i1)
        return replace(self, positions=self.positions[sl], tracking_error=self.tracking_error[sl],
                       max_tracking_error=self.max_tracking_error[sl], pair_min=self.pair_min[sl],
                       obstacle_min=self.obstacle_min[sl], reached=self.reached[sl], jitter=self.jitter[sl],
                       bound_use={k: v[sl] for k, v in self.bound_use.items()},
                       states=None if self.states is None else self.states[sl])


def _references(sc: Scenario, res: Result, n_ref: int, h: float):
    """Each robot's plan on the fine grid ``i h`` (i < n_ref), held after its last sample: arrays
    (R, n_ref) of x, y, theta (unwrapped), v, omega (unicycles; 0 for single integrators) and the
    single integrators' feed-forward velocity (vx, vy) (forward differences, 0 after the end)."""
    if res.status != Status.SOLVED:
        raise ParameterError(f"result: status is {res.status.value!r}, not 'solved': there is no plan to execute")
    by_name = {tr.robot: tr for tr in res.trajectories}
    tf = np.arange(n_ref) * h
    R = len(sc.robots)
    ref = np.zeros((7, R, n_ref))
    for i, rb in enumerate(sc.robots):
        tr = by_name.get(rb.name)
        if tr is None:
            raise ParameterError(f"result: no trajectory for robot {rb.name!r}")
        ref[0, i] = np.interp(tf, tr.t, tr.x)
        ref[1, i] = np.interp(tf, tr.t, tr.y)
        if isinstance(rb.dynamics, Unicycle):
            if tr.theta is None or tr.v is None or tr.omega is None:
                raise ParameterError(
                    f"result: robot {rb.name!r} is a unicycle but its trajectory is {tr.model!r} without "
                    f"theta, v and omega (smooth it first: stlplan smooth)")
            ref[2, i] = np.interp(tf, tr.t, np.unwrap(tr.theta))
            ref[3, i] = np.interp(tf, tr.t, tr.v)
            ref[4, i] = np.interp(tf, tr.t, tr.omega)
        else:
            ref[5, i, :-1] = np.diff(ref[0, i]) / h
            ref[6, i, :-1] = np.diff(ref[1, i]) / h
    return ref


def _draws(seed: int, K: int, B: int, R: int):
    """Unit disturbance draws, prefix-stable in the knot count K (shape (K, B, R), C order) and each
    from its own stream, so that a longer simulation or another bound keeps the same draws."""
    g = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(5)]
    jit = g[0].uniform(-1.0, 1.0, (B, R))
    nv = g[1].uniform(-1.0, 1.0, (K, B, R))
    nw = g[2].uniform(-1.0, 1.0, (K, B, R))
    rad = np.sqrt(g[3].uniform(0.0, 1.0, (K, B, R)))
    ang = g[4].uniform(0.0, 2.0 * math.pi, (K, B, R))
    return jit, nv, nw, rad * np.cos(ang), rad * np.sin(ang)


def _knot_values(knots: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation of knots (K, B, R) at fractional knot indices s (C,) -> (C, B*R)."""
    j = np.minimum(np.floor(s).astype(np.int64), knots.shape[0] - 2)
    f = np.clip(s - j, 0.0, 1.0)[:, None]
    flat = knots.reshape(knots.shape[0], -1)
    return flat[j] * (1.0 - f) + flat[j + 1] * f


def _clearance_of(world: World, P: np.ndarray, agents: np.ndarray, isbox: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Static clearance (bounds included) of the footprints of ``agents`` (M,) at positions P (M, 2)."""
    out = np.empty(len(agents))
    box = isbox[agents]
    for shape, m in (("box", box), ("disc", ~box)):
        if m.any():
            out[m] = world.capped_clearance(P[m], shape, 0.0, _CAP) - sizes[agents[m]]
    return out


def _static_min(world: World, buf: np.ndarray, sub: int, isbox: np.ndarray, sizes: np.ndarray,
                run_of: np.ndarray, run_min: np.ndarray, exact_below: float) -> None:
    """Lower ``run_min`` (B,) to the minimum static clearance (bounds included) over a block of
    fine-step positions ``buf`` (C, N, 2) (C - 1 a multiple of ``sub``), evaluating each fine step
    only where it can matter, in three levels: the block's first sample for every agent, then the
    dt samples (every ``sub``-th) of the agents that could come closer, then the fine steps of the
    dt intervals that could.

    A footprint's clearance is 1-Lipschitz in its position (inf-norm and 2-norm distance alike,
    both bounded by the 2-norm displacement), so a sample's clearance minus the largest displacement
    from it over an interval bounds the interval's clearance from below; a part whose bound stays
    at or above ``min(its run's minimum so far, exact_below)`` is not evaluated further. The
    minimum is then exact at the fine steps wherever it is below ``exact_below`` (collisions and the
    margin are decided at every fine step), and above it exact at least at the block's first sample
    and within one block's motion of the truth.
    """
    C, N = buf.shape[0], buf.shape[1]
    allN = np.arange(N)
    c0 = _clearance_of(world, buf[0], allN, isbox, sizes)
    np.minimum.at(run_min, run_of, c0)
    if C < 2:
        return
    d = buf - buf[0][None]
    disp = np.sqrt(np.max(d[..., 0] ** 2 + d[..., 1] ** 2, axis=0))
    cand = np.flatnonzero((c0 - disp) < np.minimum(run_min[run_of], exact_below))
    if not len(cand):
        return
    # level 1: the dt samples of the candidates
    qs = np.arange(sub, C, sub)  # dt samples after the first
    if len(qs):
        Pq = buf[qs][:, cand]  # (nq, nc, 2)
        cq = _clearance_of(world, Pq.reshape(-1, 2), np.tile(cand, len(qs)), isbox, sizes).reshape(len(qs), len(cand))
        np.minimum.at(run_min, run_of[cand], cq.min(axis=0))
        cdt = np.concatenate([c0[cand][None], cq])  # (nq + 1, nc): clearance at each dt sample
    else:
        cdt = c0[cand][None]
    n_iv = (C - 1) // sub
    # level 2: the fine steps of each dt interval whose bound can beat the threshold
    blk = buf[:n_iv * sub + 1][:, cand]  # (n_iv * sub + 1, nc, 2)
    starts = blk[:-1:sub]  # (n_iv, nc, 2)
    fine = blk[1:].reshape(n_iv, sub, len(cand), 2)  # the fine steps after each interval's start
    dd = fine - starts[:, None]
    dmax = np.sqrt(np.max(dd[..., 0] ** 2 + dd[..., 1] ** 2, axis=1))  # (n_iv, nc)
    thr = np.minimum(run_min[run_of[cand]], exact_below)
    iv, ag = np.nonzero((cdt[:n_iv] - dmax) < thr[None, :])
    if not len(iv):
        return
    P = fine[iv, :, ag]  # (m, sub, 2)
    agents = np.repeat(cand[ag], sub)
    c = _clearance_of(world, P.reshape(-1, 2), agents, isbox, sizes)
    np.minimum.at(run_min, run_of[agents], c)


def execute(scenario: Scenario, result: Result, disturbance: Disturbance | Sequence[Disturbance],
            options: SimOptions) -> Execution:
    """Run ``options.runs`` closed-loop executions of ``result``'s plan under each disturbance.

    Parameters
    ----------
    scenario : Scenario
        The plan's scenario (its ``epsilon`` is not used here; the margins are judged by the caller).
    result : Result
        A solved result with one trajectory per robot (unicycles need theta, v, omega).
    disturbance : Disturbance, or a sequence of L of them (one ``tau``)
        Several bounds run in one loop (``L x runs`` runs, level-major), each level with the same
        unit draws (common random numbers), which costs far less than L loops on small teams.
    options : SimOptions

    Returns
    -------
    Execution
        ``L x runs`` runs, those of level ``l`` at ``l * runs ... (l + 1) * runs - 1``.

    Raises
    ------
    ParameterError
        Not solved, a robot without trajectory, a unicycle with a single-integrator trajectory,
        disturbances with different ``tau``.
    """
    sc, opt = scenario, options
    levels = [disturbance] if isinstance(disturbance, Disturbance) else list(disturbance)
    if not levels or not all(isinstance(d, Disturbance) for d in levels):
        raise ParameterError("disturbance: must be a Disturbance or a non-empty sequence of them")
    tau = levels[0].tau
    if any(d.tau != tau for d in levels):
        raise ParameterError("disturbance: the levels run together must share one tau")
    L, runs = len(levels), opt.runs
    R, B = len(sc.robots), L * runs
    N = B * R
    sub = opt.substeps
    dt = float(sc.dt)
    h = dt / sub
    jmax = max(d.jitter for d in levels)
    t_plan = max((float(tr.t[-1]) for tr in result.trajectories), default=0.0)
    t_sim = t_plan + jmax + opt.settle
    n_dt = int(math.ceil(t_sim / dt - 1e-9)) + 1
    n_steps = (n_dt - 1) * sub
    n_ref = n_steps + 1
    ref = _references(sc, result, n_ref, h)
    K = int(math.ceil((n_steps + _CHUNK_DT * sub) * h / tau)) + 2
    ujit, nv, nw, ex, ey = _draws(opt.seed, K, runs, R)
    if L > 1:
        ujit = np.tile(ujit, (L, 1))
        nv, nw, ex, ey = (np.tile(a, (1, L, 1)) for a in (nv, nw, ex, ey))

    def per_agent(attr):
        return np.repeat(np.array([getattr(d, attr) for d in levels], float), runs * R)

    vnoise, wnoise, epos, jit = (per_agent(a) for a in ("speed", "turn", "position", "jitter"))

    robots = sc.robots
    r_of = np.tile(np.arange(R), B)  # agent -> robot
    run_of = np.repeat(np.arange(B), R)  # agent -> run
    base = r_of * n_ref
    last = base + n_ref - 1
    RX, RY, RTH, RV, RW, RVX, RVY = (a.ravel() for a in ref)
    shift = np.rint(ujit.ravel() * jit / h).astype(np.int64)  # fine steps late (> 0) or early
    sizes = np.array([robots[r].size for r in r_of])
    isbox_r = np.array([rb.shape == "box" for rb in robots])
    isbox = isbox_r[r_of]
    groups = [(s, np.flatnonzero(isbox == (s == "box"))) for s in ("box", "disc")]
    groups = [(s, i) for s, i in groups if len(i)]
    allbox = bool(isbox.all())
    uni_r = np.array([isinstance(rb.dynamics, Unicycle) for rb in robots])
    Ui = np.flatnonzero(uni_r[r_of])
    Si = np.flatnonzero(~uni_r[r_of])
    # index with slices where one model holds every agent (no fancy-indexing copies in the loop)
    U = slice(None) if len(Ui) == N else Ui
    S_ = slice(None) if len(Si) == N else Si
    nU, nS = len(Ui), len(Si)

    def lim(attr, default=np.nan):
        return np.array([getattr(robots[r].dynamics, attr, default) for r in r_of], float)

    vmin, vmax, amax, wmax, almax = (lim(a)[U] for a in ("v_min", "v_max", "a_max", "omega_max", "alpha_max"))
    rev = np.where(vmin < 0, vmin, -np.inf)
    si_vmax = lim("v_max")[S_]
    si_inf = np.array([isinstance(robots[r].dynamics, SingleIntegrator) and robots[r].dynamics.norm == "inf"
                       for r in r_of])[S_]
    vn_u, wn_u = vnoise[U], wnoise[U]
    vn_s = vnoise[S_]
    baseU, lastU, baseS = base[U], last[U], base[S_]

    # start states: the plan's first sample (the scenario's start, at rest)
    X = RX[base].copy()
    Y = RY[base].copy()
    S = np.zeros((nU, 5))
    S[:, 0], S[:, 1], S[:, 2] = X[U], Y[U], RTH[baseU]
    use_u = {k: np.zeros(nU) for k in ("speed", "reverse", "omega", "accel", "alpha")}
    use_s = np.zeros(nS)

    world = World(sc)
    pair_groups = []
    if R > 1:
        I, J = np.triu_indices(R, 1)
        keys = {}
        for i, j in zip(I, J):
            keys.setdefault((robots[i].shape, robots[i].size, robots[j].shape, robots[j].size), []).append((i, j))
        for (shi, si, shj, sj), ij in keys.items():
            ij = np.array(ij)
            pair_groups.append((ij[:, 0], ij[:, 1], shi, si, shj, sj))
    pair_min = np.full(B, math.inf)
    obs_min = np.full(B, math.inf)
    max_err = np.zeros(N)
    pos_dt = np.empty((n_dt, N, 2))
    err_dt = np.empty((n_dt, N))
    states = np.empty((n_steps + 1, N, 5)) if opt.record_states else None
    chunk = _CHUNK_DT * sub
    buf = np.empty((chunk + 1, N, 2))
    exact_below = float(sc.epsilon) + _EXACT_ABOVE_EPS
    nb = 0
    noise_k0 = -1
    for k in range(n_steps + 1):
        # ------------------------------------------------ evaluate the true state s_k
        if nU:
            X[U], Y[U] = S[:, 0], S[:, 1]
        pi = base + min(k, n_ref - 1)
        dx, dy = X - RX[pi], Y - RY[pi]
        if allbox:
            err = np.maximum(np.abs(dx), np.abs(dy))
        else:
            err = np.where(isbox, np.maximum(np.abs(dx), np.abs(dy)), np.hypot(dx, dy))
        np.maximum(max_err, err, out=max_err)
        if k % sub == 0:
            q = k // sub
            pos_dt[q, :, 0], pos_dt[q, :, 1] = X, Y
            err_dt[q] = err
        if states is not None:
            states[k, :, 0], states[k, :, 1] = X, Y
            if nU:
                states[k, U, 2:] = S[:, 2:]
        if pair_groups:
            XY = np.stack([X, Y], axis=-1).reshape(B, R, 2)
            for I, J, shi, si, shj, sj in pair_groups:
                c = pair_clearance(XY[:, I], XY[:, J], shi, si, shj, sj)
                np.minimum(pair_min, c.min(axis=1), out=pair_min)
        if sc.dynamic_obstacles:
            for shape, idx in groups:
                P = np.stack([X[idx], Y[idx]], axis=1)
                c = world.dynamic_clearance(P, np.full(len(idx), k * h), shape, 0.0) - sizes[idx]
                np.minimum.at(obs_min, run_of[idx], c)
        buf[nb, :, 0], buf[nb, :, 1] = X, Y
        nb += 1
        if nb == chunk + 1 or k == n_steps:
            _static_min(world, buf[:nb], sub, isbox, sizes, run_of, obs_min, exact_below)
            buf[0] = buf[nb - 1]  # the next chunk starts where this one ended
            nb = 1
        if k == n_steps:
            break
        # ------------------------------------------------ disturbances at t_k (chunks of knots)
        if noise_k0 < 0 or k >= noise_k0 + chunk:
            noise_k0 = k
            s = (k + np.arange(chunk)) * h / tau
            Nv, Nw = _knot_values(nv, s), _knot_values(nw, s)  # unit noises, scaled where used
            Ex, Ey = _knot_values(ex, s) * epos, _knot_values(ey, s) * epos
        c_ = k - noise_k0
        xh, yh = X + Ex[c_], Y + Ey[c_]
        ii = base + np.clip(k - shift, 0, n_ref - 1)
        # ------------------------------------------------ unicycles: Kanayama tracking, bounds, RK4
        if nU:
            iu = ii[U]
            th, v, w = S[:, 2], S[:, 3], S[:, 4]
            ddx, ddy = RX[iu] - xh[U], RY[iu] - yh[U]
            c, s_ = np.cos(th), np.sin(th)
            e_x = c * ddx + s_ * ddy
            e_y = c * ddy - s_ * ddx
            e_th = RTH[iu] - th
            e_th = (e_th + math.pi) % (2.0 * math.pi) - math.pi
            # feed-forward: the plan's speed and turn rate at the END of the step (the robot reaches a
            # command within the step, so the value at its start would lag the plan by one step)
            inx = np.minimum(iu + 1, lastU)
            vr = RV[inx]
            vc = vr * np.cos(e_th) + opt.kx * e_x + vn_u * Nv[c_][U]
            wc = RW[inx] + vr * (opt.ky * e_y + opt.ktheta * np.sin(e_th)) + wn_u * Nw[c_][U]
            # the bounds, in this order (np.minimum/maximum: np.clip's wrapper costs more here)
            vc = np.minimum(np.maximum(vc, vmin), vmax)
            vn = np.minimum(np.maximum(vc, v - amax * h), v + amax * h)
            wc = np.minimum(np.maximum(wc, -wmax), wmax)
            wn = np.minimum(np.maximum(wc, w - almax * h), w + almax * h)
            a, al = (vn - v) / h, (wn - w) / h
            np.maximum(use_u["speed"], vn / vmax, out=use_u["speed"])
            np.maximum(use_u["reverse"], vn / rev, out=use_u["reverse"])
            np.maximum(use_u["omega"], np.abs(wn) / wmax, out=use_u["omega"])
            np.maximum(use_u["accel"], np.abs(a) / amax, out=use_u["accel"])
            np.maximum(use_u["alpha"], np.abs(al) / almax, out=use_u["alpha"])
            S = rk4_step(S, a, al, h)
            S[:, 3], S[:, 4] = vn, wn  # exact: v and omega are the clipped commands, not v + h a rounded
        # ------------------------------------------------ single integrators: proportional tracking
        if nS:
            isi = ii[S_]
            ux = RVX[isi] + opt.kp * (RX[isi] - xh[S_]) + vn_s * Nv[c_][S_]
            uy = RVY[isi] + opt.kp * (RY[isi] - yh[S_]) + vn_s * Nw[c_][S_]
            n2 = np.hypot(ux, uy)
            f2 = np.where(n2 > si_vmax, si_vmax / np.maximum(n2, 1e-300), 1.0)
            ux = np.where(si_inf, np.clip(ux, -si_vmax, si_vmax), ux * f2)
            uy = np.where(si_inf, np.clip(uy, -si_vmax, si_vmax), uy * f2)
            sp = np.where(si_inf, np.maximum(np.abs(ux), np.abs(uy)), np.hypot(ux, uy))
            np.maximum(use_s, sp / si_vmax, out=use_s)
            X[S_] += ux * h
            Y[S_] += uy * h
            if states is not None:
                states[k + 1, S_, 3] = sp
    if states is not None and nS:
        states[:, S_, 2] = 0.0
        states[:, S_, 4] = 0.0
        states[0, S_, 3] = 0.0
    uses = {k: np.full(N, np.nan) for k in use_u}
    for k, v in use_u.items():
        uses[k][U] = np.maximum(v, 0.0)
    uses["speed"][S_] = use_s

    t = np.arange(n_dt) * dt
    P = pos_dt.reshape(n_dt, B, R, 2).transpose(1, 2, 0, 3)
    goals = np.array([rb.goal_xy for rb in robots])
    gd = np.max(np.abs(P - goals[None, :, None, :]), axis=-1)  # (B, R, n)
    inside = gd <= sc.goal_radius
    reached = inside[:, :, t <= sc.horizon + 1e-9].any(axis=2) & inside[:, :, -1]
    return Execution(
        t=t, positions=P, tracking_error=err_dt.reshape(n_dt, B, R).transpose(1, 2, 0),
        max_tracking_error=max_err.reshape(B, R), pair_min=pair_min, obstacle_min=obs_min, reached=reached,
        jitter=(shift * h).reshape(B, R), bound_use={k: v.reshape(B, R) for k, v in uses.items()},
        states=None if states is None else states.reshape(n_steps + 1, B, R, 5).transpose(1, 2, 0, 3), h=h)
