"""Single-robot benchmark: cBOT against the control-space RRT, side by side in one run.

For each of the four environments, ``--queries`` single-robot queries (fixed
seeds, ``stlplan.envs.make_query``) are solved by every planner with a time
limit; each result is checked by the independent verifier. Reported per
(environment, planner): verified success rate, planning time (median, p90),
path length as a ratio to the shortest-path lower bound (median, p90), samples
(rollouts / propagations) to the first solution (median), and smoothness (the
integral of the squared angular acceleration, median). Also a line for the
20 m query in the empty map (the planning-time target).

Usage::

    python bench/bench_single.py                      # 100 queries, 10 s limit
    python bench/bench_single.py --queries 20 --planners cbot
    python bench/bench_single.py --json bench/out/single.json
    python bench/bench_single.py --queries 30 --planners cbot,nc --variant 'nc=cbot:{"connect.dist": 0}'

The cost-to-go field of a query is built inside the first plan of that
scenario and counts in its planning time.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from datetime import date

import numpy as np

from stlplan.envs import ENV_NAMES, make_query
from stlplan.geometry import shortest_path_length
from stlplan.gp import single_threaded_blas
from stlplan.planners import make_planner
from stlplan.verify import verify


def smoothness(tr) -> float:
    """Integral of the squared angular acceleration of a trajectory (rad^2 / s^3)."""
    if tr.omega is None or len(tr.t) < 2:
        return float("nan")
    dt = np.diff(tr.t)
    alpha = np.diff(tr.omega) / dt
    return float(np.sum(alpha ** 2 * dt))


def run(planners, envs, n, time_limit, seed0=0, distance20=True, variants=None):
    """``planners``: labels, each a registered name or a key of ``variants`` (label -> (name, params))."""
    variants = variants or {}
    rows = []
    suites = [(env, [make_query(env, seed0 + s) for s in range(n)]) for env in envs]
    if distance20:
        suites.append(("empty 20 m", [make_query("empty", seed0 + 5000 + s, distance=20.0) for s in range(n)]))
    # warm up numba's compiled rollouts (cached on disk) outside the timings
    make_planner("cbot").solve(suites[0][1][0], seed=0, time_limit=time_limit)
    for env, queries in suites:
        for name in planners:
            base, params = variants.get(name, (name, {}))
            pl = make_planner(base, **params)
            recs = []
            for s, sc0 in enumerate(queries):
                sc = sc0.with_robots(sc0.robots)  # a fresh object: no field cached across planners
                r = sc.robots[0]
                res = pl.solve(sc, seed=s, time_limit=time_limit)
                rep = verify(sc, res)
                lb = shortest_path_length(sc, r.start_xy, r.goal_xy, r.shape, r.size)
                ok = bool(rep.success)
                tr = res.trajectories[0] if res.trajectories else None
                recs.append({
                    "seed": s, "status": res.status.value, "verified": ok, "time_s": res.runtime_s,
                    "ratio": (tr.path_length() / lb) if (ok and lb > 0) else None,
                    "samples": res.stats.get("samples"), "smooth": smoothness(tr) if ok else None,
                })
            rows.append({"env": env, "planner": name, "records": recs})
            print(_fmt_row(rows[-1]), flush=True, file=sys.stderr)
    return rows


def _q(vals, p):
    vals = [v for v in vals if v is not None and np.isfinite(v)]
    return float(np.percentile(vals, p)) if vals else float("nan")


def _summary(row):
    rec = row["records"]
    ok = [r for r in rec if r["verified"]]
    return {
        "env": row["env"], "planner": row["planner"], "n": len(rec),
        "success": len(ok) / max(1, len(rec)),
        "time_med_ms": 1e3 * _q([r["time_s"] for r in rec], 50),
        "time_p90_ms": 1e3 * _q([r["time_s"] for r in rec], 90),
        "ratio_med": _q([r["ratio"] for r in ok], 50),
        "ratio_p90": _q([r["ratio"] for r in ok], 90),
        "samples_med": _q([r["samples"] for r in ok], 50),
        "smooth_med": _q([r["smooth"] for r in ok], 50),
    }


def _fmt_row(row):
    s = _summary(row)
    return (f"| {s['env']} | {s['planner']} | {s['n']} | {100 * s['success']:.0f} % | {s['time_med_ms']:.1f} | "
            f"{s['time_p90_ms']:.1f} | {s['ratio_med']:.3f} | {s['ratio_p90']:.3f} | {s['samples_med']:.0f} | "
            f"{s['smooth_med']:.2f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--queries", type=int, default=100)
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--planners", default="cbot,rrt")
    ap.add_argument("--envs", default=",".join(ENV_NAMES))
    ap.add_argument("--json", default=None, help="also write the raw records here")
    ap.add_argument("--variant", action="append", default=[], metavar="LABEL=NAME:JSON",
                    help="a planner with parameters, e.g. 'cbot-noconnect=cbot:{\"connect.dist\": 0}'; "
                         "run it by putting LABEL in --planners")
    a = ap.parse_args(argv)
    planners = a.planners.split(",")
    variants = {}
    for v in a.variant:
        label, _, rest = v.partition("=")
        name, _, js = rest.partition(":")
        try:
            variants[label] = (name, json.loads(js) if js else {})
        except json.JSONDecodeError as e:
            ap.error(f"--variant {v!r}: parameters are not JSON ({e.msg})")
    t0 = time.time()
    with single_threaded_blas():
        rows = run(planners, a.envs.split(","), a.queries, a.time_limit, variants=variants)
    print(f"Single-robot benchmark, {a.queries} queries per environment, {a.time_limit:g} s limit; "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, {date.today()}; "
          f"wall {time.time() - t0:.0f} s\n")
    print("| env | planner | queries | verified success | time median [ms] | time p90 [ms] | length ratio median "
          "| length ratio p90 | samples to 1st solution (median) | smoothness median [rad^2/s^3] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        print(_fmt_row(row))
    if a.json:
        os.makedirs(os.path.dirname(a.json) or ".", exist_ok=True)
        with open(a.json, "w") as f:
            json.dump({"rows": rows, "summary": [_summary(r) for r in rows]}, f, indent=1)


if __name__ == "__main__":
    main()
