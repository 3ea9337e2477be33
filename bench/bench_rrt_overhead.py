"""OMPL's Python-callback RRT (``ompl-rrt``) against the numpy RRT (``rrt``).

Two measurements on the same single-robot queries of :mod:`stlplan.envs`
(20 m straight-line trips by default):

1. throughput: propagation steps per second (OMPL: state-propagator calls;
   numpy: rolled-out steps) and clearance points evaluated per second;
2. quality: success within the time limit, planning time and path length
   (with ``rrt`` also at ``control_samples=1``, OMPL's own one-control
   extension, to separate the speed of the loop from the steering).

Every solved plan is also checked by :func:`stlplan.verify.verify`.

Usage::

    python bench/bench_rrt_overhead.py [--envs empty,forest] [--seeds 5] [--time-limit 10]
                                       [--distance 20] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def run(envs, seeds, time_limit, distance, planners):
    from stlplan.envs import make_query
    from stlplan.planners import make_planner
    from stlplan.verify import verify

    rows = []
    for env in envs:
        for seed in range(seeds):
            sc = make_query(env, seed, distance=distance)
            lb = sc.meta["lower_bounds"]["r0"]
            for label, name, over in planners:
                pl = make_planner(name, **over)
                t0 = time.perf_counter()
                res = pl.solve(sc, seed=seed, time_limit=time_limit)
                wall = time.perf_counter() - t0
                ok = bool(res) and verify(sc, res).success
                st = res.stats
                steps = st.get("propagations", st.get("samples", 0))
                rows.append({
                    "env": env, "seed": seed, "planner": label, "status": res.status.value, "verified": ok,
                    "time_s": wall, "path_length": res.metrics.get("path_length_total") if res else None,
                    "lower_bound": lb, "steps": steps, "checks": st.get("checks", 0),
                    "steps_per_s": steps / max(wall, 1e-9), "checks_per_s": st.get("checks", 0) / max(wall, 1e-9),
                    "tree_nodes": st.get("tree_nodes", 0),
                })
                r = rows[-1]
                print(f"{env:10s} q{seed:<2d} {label:14s} {r['status']:8s} verified={ok!s:5s} "
                      f"{wall:6.2f} s  len={r['path_length'] or float('nan'):6.2f} (lb {lb:5.2f})  "
                      f"{r['steps_per_s']:9.0f} steps/s  {r['checks_per_s']:9.0f} checks/s  "
                      f"nodes={r['tree_nodes']}", flush=True)
    return rows


def summarize(rows):
    out = {}
    for env in sorted({r["env"] for r in rows}):
        for label in dict.fromkeys(r["planner"] for r in rows):
            rs = [r for r in rows if r["env"] == env and r["planner"] == label]
            ok = [r for r in rs if r["verified"]]
            out[f"{env}/{label}"] = {
                "success": f"{len(ok)}/{len(rs)}",
                "median_time_s": float(np.median([r["time_s"] for r in rs])),
                "mean_length_solved": float(np.mean([r["path_length"] for r in ok])) if ok else None,
                "mean_length_over_lb": float(np.mean([r["path_length"] / r["lower_bound"] for r in ok])) if ok else None,
                "steps_per_s": float(np.median([r["steps_per_s"] for r in rs])),
                "checks_per_s": float(np.median([r["checks_per_s"] for r in rs])),
            }
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", default="empty,forest")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--distance", type=float, default=20.0)
    ap.add_argument("--no-ompl", action="store_true", help="skip ompl-rrt (e.g. when ompl is missing)")
    ap.add_argument("--json", default=None, help="write the rows and the summary here")
    a = ap.parse_args(argv)
    planners = [("rrt", "rrt", {}), ("rrt[k=1]", "rrt", {"control_samples": 1})]
    if not a.no_ompl:
        try:
            import ompl  # noqa: F401
        except ImportError:
            print("ompl is not installed: skipping ompl-rrt", file=sys.stderr)
        else:
            planners.append(("ompl-rrt", "ompl-rrt", {}))
    rows = run([e for e in a.envs.split(",") if e], a.seeds, a.time_limit, a.distance, planners)
    summ = summarize(rows)
    print()
    print(f"{'env/planner':28s} {'success':>8s} {'med t(s)':>9s} {'len':>7s} {'len/lb':>7s} {'steps/s':>9s} {'checks/s':>9s}")
    for k, v in summ.items():
        ln = f"{v['mean_length_solved']:7.2f}" if v["mean_length_solved"] is not None else "      -"
        rl = f"{v['mean_length_over_lb']:7.2f}" if v["mean_length_over_lb"] is not None else "      -"
        print(f"{k:28s} {v['success']:>8s} {v['median_time_s']:9.2f} {ln} {rl} {v['steps_per_s']:9.0f} "
              f"{v['checks_per_s']:9.0f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows, "summary": summ}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
