"""Benchmark conflict detection: vectorized (spatial hash) vs the naive pair loop vs the STL monitor.

Workloads, 50 robots x 1,000 steps (dt = 0.1 s) unless ``--robots`` /
``--steps`` say otherwise, robots of half-width 0.2 m, epsilon = 0.05:

``lines``
    The 50 start/goal pairs of ``make_env("empty", 50, seed=0)`` (30 m x 30 m),
    each robot driving the straight line at 0.2-1 m/s (a seeded draw) and
    then parking at its goal: what a K-CBS root looks like.
``dense``
    Random walks (0.15 m per step) in a 16 m x 16 m square: many crossings,
    hundreds of conflicts, the broad phase prunes less.

For each workload: milliseconds per ``detect_conflicts`` call (STL mode,
between-samples check on) with ``method="hash"`` and ``"naive"`` (median of
repeats), the same for K-CBS intersection mode, and the per-pair monitor
(Algorithm 2, one ``add_sample`` per step) measured on ``--monitor-pairs``
pairs and extrapolated to all pairs. Every method's conflicts are checked
equal. Prints a markdown table.

Run: ``python bench/bench_conflicts.py [--robots 50] [--steps 1000]``.
"""

import argparse
import os
import platform
import time

import numpy as np

from stlplan.conflicts import common_grid, detect_conflicts, stl_pair_conflicts
from stlplan.scenario import Robot, Scenario


def _scenario(n: int) -> Scenario:
    robots = tuple(Robot(f"r{k}", (0.0, 0.0, 0.0), (1.0, 1.0), "box", 0.2) for k in range(n))
    return Scenario("bench", (-50, -50, 50, 50), robots, dt=0.1, horizon=1e4, epsilon=0.05)


def lines(n: int, steps: int, seed: int = 0):
    from stlplan.envs import make_env

    env = make_env("empty", n, seed=seed)
    rng = np.random.default_rng(seed)
    dt = 0.1
    t = dt * np.arange(steps)
    out = []
    for r in env.robots:
        a, b = r.start_xy, r.goal_xy
        v = rng.uniform(0.2, 1.0)
        f = np.clip(v * t / max(np.hypot(*(b - a)), 1e-9), 0.0, 1.0)[:, None]
        out.append((t, (1 - f) * a + f * b))
    return out


def dense(n: int, steps: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = 0.1 * np.arange(steps)
    return [(t, np.clip(np.cumsum(rng.normal(scale=0.15, size=(steps, 2)), axis=0) + rng.uniform(-8, 8, 2),
                        -8, 8)) for _ in range(n)]


def _ms(fn, repeat: int) -> float:
    fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=50)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--monitor-pairs", type=int, default=40)
    a = ap.parse_args(argv)
    sc = _scenario(a.robots)
    npairs = a.robots * (a.robots - 1) // 2
    print(f"# conflict detection, {a.robots} robots x {a.steps} steps ({npairs} pairs)")
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
          f"{os.cpu_count()} cpus\n")
    print("| workload | conflicts | mode | hash (ms) | naive loop (ms) | speed-up | monitor, extrapolated (ms) |")
    print("|---|---|---|---|---|---|---|")
    for name, gen in (("lines", lines), ("dense", dense)):
        trajs = gen(a.robots, a.steps)
        grid = common_grid(trajs, sc.dt)
        g_ms = _ms(lambda: common_grid(trajs, sc.dt), a.repeat)
        for mode in ("stl", "intersect"):
            fast = detect_conflicts(sc, grid=grid, mode=mode)
            slow = detect_conflicts(sc, grid=grid, mode=mode, method="naive")
            if fast != slow:
                raise SystemExit(f"{name}/{mode}: hash and naive disagree")
            h = _ms(lambda: detect_conflicts(sc, grid=grid, mode=mode), a.repeat)
            nv = _ms(lambda: detect_conflicts(sc, grid=grid, mode=mode, method="naive"), max(3, a.repeat // 5))
            mon = "-"
            if mode == "stl":
                rng = np.random.default_rng(0)
                I, J = np.triu_indices(a.robots, 1)
                pick = rng.choice(len(I), size=min(a.monitor_pairs, len(I)), replace=False)
                t0 = time.perf_counter()
                got = []
                for q in pick:
                    got += stl_pair_conflicts(sc, None, int(I[q]), int(J[q]), grid=grid)
                per_pair = (time.perf_counter() - t0) / len(pick)
                want = [c for c in fast if any((c.i, c.j) == (int(I[q]), int(J[q])) for q in pick)]
                if sorted(got, key=lambda c: (c.i, c.j, c.t_s)) != want:
                    raise SystemExit(f"{name}: monitor and hash disagree")
                mon = f"{1e3 * per_pair * npairs:.0f}"
            print(f"| {name} | {len(fast)} | {mode} | {h:.2f} | {nv:.1f} | {nv / h:.0f}x | {mon} |")
        print(f"| {name} | | common_grid | {g_ms:.2f} | | | |")


if __name__ == "__main__":
    main()
