"""A/B runs of one multi-robot planner with different parameters on the same scenarios.

Each case ``env:n:seed`` (``stlplan.envs.make_env``) is solved once per arm
(a JSON dict of planner parameters); the arms of one case run at the same
time, one per core (``--parallel``, default: one process per arm), so they
share the machine's load alike. Every result is verified
(``bench_multi.run_guarded``: child process, hard wall-clock guard).
Prints a markdown table: runtime in seconds of verified runs, else the
status.

Usage::

    python bench/ab_multi.py --planner stlcbot --arms '{}' '{"lazy_children": false}' \\
        --cases cross-hall:20:1,cross-hall:30:2,bugtrap:50:0
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ThreadPoolExecutor

from bench_multi import _warm_up, run_guarded


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--planner", default="stlcbot")
    ap.add_argument("--arms", nargs="+", required=True, help="JSON dicts of planner parameters")
    ap.add_argument("--cases", required=True, help="comma-separated env:n:seed")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--parallel", type=int, default=0, help="processes at a time (0: one per arm)")
    ap.add_argument("--json", default=None, help="append the raw records here")
    a = ap.parse_args(argv)
    arms = [json.loads(x) for x in a.arms]
    cases = []
    for c in a.cases.split(","):
        env, n, seed = c.split(":")
        cases.append((env, int(n), int(seed)))
    _warm_up()
    print("| case | " + " | ".join(json.dumps(x) for x in arms) + " |")
    print("|---|" + "---|" * len(arms))
    with ThreadPoolExecutor(max_workers=a.parallel or len(arms)) as pool:
        for env, n, seed in cases:
            recs = list(pool.map(lambda kw: run_guarded(env, n, seed, a.planner, a.time_limit, kw), arms))
            cells = []
            for kw, r in zip(arms, recs):
                r["params"] = kw
                if r["verified"]:
                    cells.append(f"{r['runtime_s']:.2f} s, {r['path_length_total']:.0f} m")
                else:
                    cells.append(r["status"])
                if a.json:
                    with open(a.json, "a") as f:
                        f.write(json.dumps(r) + "\n")
            print(f"| {env} {n}, seed {seed} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
