"""Alternatives measured for docs/decisions/032 (controller gains, open loop, fine step, batching).

One plan (cross-hall, 4 robots, seed 0, planned with epsilon 0.05 by stlcbot, from bench_simulate's
cache), 100 runs, seed 0. Writes bench/data/simulate/alternatives.json and prints a table.

    nice python bench/simulate_alternatives.py
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    from stlplan.envs import make_env
    from stlplan.result import load_result
    from stlplan.simulate import Disturbance, SimOptions, simulate, simulate_many

    sc = make_env("cross-hall", 4, 0).with_epsilon(0.05)
    res = load_result(ROOT / "bench/data/simulate/plans/cross-hall-n4-s0-stlcbot-e0.05.json")
    rows = []

    def row(name, opt, d):
        t0, c0 = time.perf_counter(), time.process_time()
        s = simulate(sc, res, Disturbance.scaled(d), opt, robustness=False).summary
        rows.append({"variant": name, "d": d, "collision_free": s["collision_free"]["p"],
                     "margin_kept": s["margin_kept"]["p"], "success": s["success"]["p"],
                     "err_p95": s["tracking_error"]["p95"], "err_max": s["max_tracking_error"]["max"],
                     "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0})
        print(json.dumps(rows[-1]), flush=True)

    gains = {"kanayama kx=1 ky=1 ktheta=2 (default)": {}, "kanayama kx=2 ky=4 ktheta=4": dict(kx=2, ky=4, ktheta=4),
             "kanayama soft kx=0.5 ky=0.25 ktheta=1": dict(kx=0.5, ky=0.25, ktheta=1),
             "kanayama stiff kx=4 ky=16 ktheta=8": dict(kx=4, ky=16, ktheta=8),
             "open loop (feed-forward only)": dict(kx=0, ky=0, ktheta=0)}
    for d in (0.0, 0.05, 0.1):
        for name, g in gains.items():
            row(name, SimOptions(runs=100, keep_trajectories=0, **g), d)
    for sub in (1, 2, 5, 10):
        for d in (0.0, 0.05):
            row(f"substeps {sub} (h = {0.1 / sub:g} s)", SimOptions(runs=100, keep_trajectories=0, substeps=sub), d)
    # batching: 8 levels in one loop against 8 loops
    levels = [Disturbance.scaled(d) for d in (0, 0.025, 0.05, 0.075, 0.1, 0.15, 0.2, 0.3)]
    opt = SimOptions(runs=200, keep_trajectories=0)
    t0, c0 = time.perf_counter(), time.process_time()
    simulate_many(sc, res, levels, opt, robustness=False)
    one = {"variant": "8 levels x 200 runs, one loop", "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}
    t0, c0 = time.perf_counter(), time.process_time()
    for lv in levels:
        simulate(sc, res, lv, opt, robustness=False)
    sep = {"variant": "8 levels x 200 runs, 8 loops", "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}
    rows += [one, sep]
    print(json.dumps(one), json.dumps(sep))
    (ROOT / "bench/data/simulate/alternatives.json").write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())
