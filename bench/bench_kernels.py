"""The compiled pieces of cBOT's inner loop against their numpy reference forms, at the planner's sizes.

The sizes are those of a crowded low-level call on the 50-robot cross-hall
(seed 0; a window: 11 rollouts of 30 steps, 49 moving footprints, 3 GP
models on 11 points predicted on 128 candidates). For each piece: the numpy
form the tests compare the kernel with, and the kernel, in microseconds per
query (best of 5 repeats of a loop), and whether they agree (the two
hyperparameter optimizers reach different points; their likelihood gains
are compared in tests/test_gp.py).

Usage::

    python bench/bench_kernels.py
"""

from __future__ import annotations

import time

import numpy as np

from stlplan.constraints import ConstraintSet
from stlplan.dynamics import rollout_commands
from stlplan.envs import make_env
from stlplan.geometry import World, pair_clearance
from stlplan.gp import GaussianProcess, fit_many, single_threaded_blas
from stlplan.planners import warm_up
from stlplan.planners.cbot_params import CBOTParams
from stlplan.planners.cbot_search import CBOTQuery
from stlplan.planners.team import trajectory_constraint


def per_call(f, n):
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            f()
        best = min(best, (time.perf_counter() - t0) / n)
    return 1e6 * best


def main():
    warm_up()
    sc = make_env("cross-hall", 50, 0)
    rng = np.random.default_rng(0)
    # the others' plans: straight-line motions at 0.5 m/s from their starts to their goals
    from stlplan.planners import LowLevelPlan
    from stlplan.result import Status

    plans = {}
    for q, r in enumerate(sc.robots[1:], start=1):
        d = np.hypot(*(r.goal_xy - r.start_xy))
        t = np.linspace(0.0, max(d / 0.5, 0.1), 60)
        xy = r.start_xy + (r.goal_xy - r.start_xy) * (t / t[-1])[:, None]
        S = np.column_stack([xy, np.zeros((60, 3))])
        plans[q] = LowLevelPlan(Status.SOLVED, t, S)
    cons = ConstraintSet([trajectory_constraint(sc, q, p) for q, p in plans.items()])
    r = sc.robots[0]
    pb = CBOTQuery(r, sc, cons, CBOTParams())
    S0 = np.r_[r.start_xy, 0.3, 0.5, 0.0]
    X = rollout_commands(S0, rng.uniform([-0.2, -1], [1.0, 1], (11, 2)), 30, sc.dt, r.dynamics)
    tk = sc.dt * (50 + np.arange(31))
    P = np.ascontiguousarray(X[:, 1:, :2])
    world = World(sc)
    Pf = P.reshape(-1, 2)
    Z = rng.uniform(-1, 1, (11, 2))
    Zs = rng.uniform(-1, 1, (128, 2))
    Y = np.column_stack([rng.normal(size=11), rng.normal(size=11), np.full(11, 2.0)])
    th = np.tile(np.log([0.6, 0.6, 1.0, 1e-4]), (3, 1))

    def gp_ref_out():
        out = [GaussianProcess().fit(Z, Y[:, j], warm_start=th[j]).predict(Zs) for j in range(3)]
        return np.column_stack([o[0] for o in out]), np.column_stack([o[1] for o in out])

    k = np.rint(tk[1:] / sc.dt).astype(np.intp)

    def grid_numpy():  # the former numpy form of the grid query: one broadcast per footprint group
        out = np.full(P.shape[:2], np.inf)
        for shp, sz, margin, Q, act in cons._stack(sc.dt, int(k[-1])):
            cl = pair_clearance(P[:, None], Q[None, :, k], r.shape, r.size, shp, sz) - margin[None, :, None]
            out = np.minimum(out, np.where(act[None, :, k], cl, np.inf).min(axis=1))
        return out

    rows = [
        ("clearance to 49 moving footprints (11 x 30 samples), per constraint",
         lambda: cons.clearance_grid(P, tk[1:], r.shape, r.size),
         lambda: cons.clearance_grid(P, tk[1:], r.shape, r.size, dt=sc.dt), 300),
        ("the same, numpy broadcast over the resampled constraints (the former code)",
         grid_numpy, lambda: cons.clearance_grid(P, tk[1:], r.shape, r.size, dt=sc.dt), 300),
        ("clearance to the static obstacles and bounds (330 points)",
         lambda: np.minimum(np.minimum(world.bounds_clearance(Pf, r.shape, r.size),
                                       world.static_clearance(Pf, r.shape, r.size, cap=5.0)), 5.0),
         lambda: world.clearance(Pf, r.shape, r.size, cap=5.0), 1000),
        ("3 GP fits at fixed hyperparameters, 11 points, predicted on 128",
         gp_ref_out, lambda: fit_many(Z, Y, Zs, th, optimize=None)[:2], 300),
        ("3 GP fits with 3 hyperparameter iterations (scipy L-BFGS-B / compiled BFGS)",
         lambda: fit_many(Z, Y, Zs, th, optimize="lbfgs", max_iter=3)[:2],
         lambda: fit_many(Z, Y, Zs, th, optimize="bfgs", max_iter=3)[:2], 100, False),
        ("objective of a window (11 rollouts)",
         lambda: pb.window_objective_reference(X, Z, 6.0), lambda: pb.window_objective(X, Z, 6.0), 2000),
    ]
    print("| piece | numpy reference (us) | compiled (us) | ratio | agree |")
    print("|---|---:|---:|---:|---|")
    with single_threaded_blas():
        for name, ref, new, n, *same in rows:
            a, b = ref(), new()
            agree = "- (two optimizers)" if same == [False] else all(np.allclose(np.nan_to_num(x, posinf=1e9), np.nan_to_num(y, posinf=1e9), rtol=1e-9, atol=1e-9)
                        for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)))
            tr, tn = per_call(ref, n), per_call(new, n)
            print(f"| {name} | {tr:.1f} | {tn:.1f} | {tr / tn:.1f}x | {agree} |", flush=True)


if __name__ == "__main__":
    main()
