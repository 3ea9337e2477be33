"""Benchmark ``milp-stl`` (Sun et al. 2022's timed-waypoint MILP, HiGHS) on the four environments and
Sun et al.'s own scenarios.

Environments (``stlplan.envs.make_env``): the robots made single integrators
(``v_max`` of the map's unicycle, 2-norm), so that a plan verifies in full as
the single integrator it is. Team sizes grow (2, 4, 6, ...) while at least one
seed solves within the time limit. Every result is checked by
``stlplan.verify.verify``; the table counts verified successes only.

    python bench/bench_milp_planner.py --time-limit 60 --seeds 0,1 --out bench/data/milp_planner.jsonl
    python bench/bench_milp_planner.py --table bench/data/milp_planner.jsonl > bench/milp_planner_table.md
"""

from __future__ import annotations

import argparse
import json
import platform
import shlex
import sys
import time
from pathlib import Path


from stlplan.envs import make_env  # noqa: E402
from stlplan.planners import make_planner  # noqa: E402
from stlplan.scenario import load_scenario  # noqa: E402
from stlplan.verify import verify  # noqa: E402

ENVS = ("empty", "cross-hall", "forest", "bugtrap")
#: Sun et al.'s scenarios, the segments they used (num_segs) and the MIP gap of their scripts
SUN = {"wall": (6, 0.3), "rover-1": (20, 0.85), "rover-2": (10, 0.7), "doorpuzzle": (26, 0.99)}


def as_single_integrators(sc):
    return sc.as_single_integrators("2")


def run_one(sc, time_limit: float, **params) -> dict:
    p = make_planner("milp-stl", **params)
    p.startup(sc)
    t0 = time.perf_counter()
    res = p.solve(sc, seed=0, time_limit=time_limit)
    wall = time.perf_counter() - t0
    rep = verify(sc, res)
    last = res.stats.get("milp", [{}])[-1] if res.stats.get("milp") else {}
    return {"scenario": sc.name, "robots": len(sc.robots), "status": res.status.value, "verified": rep.success,
            "safe": rep.safe, "reached": rep.reached, "spec_ok": rep.spec_ok,
            "spec_robustness": rep.spec_robustness, "runtime_s": round(res.runtime_s, 3), "wall_s": round(wall, 3),
            "sum_of_costs": res.metrics.get("sum_of_costs"), "segments": last.get("segments"),
            "variables": last.get("variables"), "binaries": last.get("binaries"), "rows": last.get("rows"),
            "milp_gap": last.get("gap"), "milp": res.stats.get("milp"), "params": params,
            "message": res.message[:300]}


def bench_envs(args, out):
    for env in args.envs:
        for n in args.robots:
            solved = 0
            for seed in args.seeds:
                sc = as_single_integrators(make_env(env, n, seed))
                row = run_one(sc, args.time_limit, **{"gap": args.gap, "segments": args.segments, **args.extra})
                row.update(kind="env", env=env, seed=seed)
                print(json.dumps({k: row[k] for k in ("env", "robots", "seed", "status", "verified", "runtime_s",
                                                       "sum_of_costs", "segments", "binaries", "rows")}),
                      flush=True)
                out.write(json.dumps(row) + "\n")
                out.flush()
                solved += row["verified"]
            if solved == 0:
                break  # larger teams of this map would not solve either


def bench_sun(args, out):
    for name in args.sun:
        K, paper_gap = SUN[name]
        from baselines_milp.scenarios import path as scenario_path

        sc = load_scenario(scenario_path(name))
        for gap in (paper_gap, args.gap) if args.sun_gaps == "both" else (paper_gap,):
            row = run_one(sc, args.sun_time_limit or args.time_limit,
                          **{"segments": K, "max_segments": max(K, 30), **args.extra, "gap": gap})
            row.update(kind="sun", env=name, seed=0)
            print(json.dumps({k: row[k] for k in ("env", "robots", "status", "verified", "runtime_s",
                                                   "sum_of_costs", "segments", "binaries", "rows", "milp_gap")}),
                  flush=True)
            out.write(json.dumps(row) + "\n")
            out.flush()


def _highs_version() -> str:
    try:
        import highspy

        h = highspy.Highs()
        return f"{h.versionMajor()}.{h.versionMinor()}.{h.versionPatch()}"
    except Exception:  # noqa: BLE001 - only a label
        return "?"


def _optimal(r: dict) -> bool:
    """The last MILP was solved to the asked gap (not stopped by the time limit)."""
    return bool(r.get("milp")) and r["milp"][-1].get("status") == "optimal"


def table(path: str) -> str:
    rows = [json.loads(ln) for ln in open(path) if ln.strip()]
    metas = [r for r in rows if r.get("kind") == "meta"] or [{}]
    out = ["# milp-stl (Sun et al. 2022's timed-waypoint MILP, HiGHS)", ""]
    for meta in metas:
        out += [f"Command: `{meta.get('command', '?')}`  ", f"Machine: {meta.get('machine', '?')}  ",
                f"Date: {meta.get('date', '?')}", ""]
    out += [f"HiGHS {_highs_version()}; every result checked by `stlplan.verify`; `verified` counts its "
            "successes, `proven optimal` those whose last MILP reached the asked gap (1e-4 unless said) "
            "before the time limit; runtimes are wall-clock planning seconds (upper median of the seeds).", "",
           "## The four environments (robots as 2-norm single integrators, v_max 1 m/s)", "",
           "| env | robots | seeds | verified | proven optimal | median runtime s | sum of costs s (median) | "
           "segments | variables | binaries | rows |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    envs = [r for r in rows if r.get("kind") == "env"]
    keys = sorted({(r["env"], r["robots"]) for r in envs}, key=lambda k: (ENVS.index(k[0]), k[1]))
    for env, n in keys:
        g = [r for r in envs if r["env"] == env and r["robots"] == n]
        ok = [r for r in g if r["verified"]]
        med = lambda xs: sorted(xs)[len(xs) // 2] if xs else None  # noqa: E731
        fmt = lambda v, d=2: "-" if v is None else f"{v:.{d}f}"  # noqa: E731
        opt = [r for r in ok if _optimal(r)]
        out.append(f"| {env} | {n} | {len(g)} | {len(ok)}/{len(g)} | {len(opt)}/{len(g)} | "
                   f"{fmt(med([r['runtime_s'] for r in g]))} | "
                   f"{fmt(med([r['sum_of_costs'] for r in ok]))} | "
                   f"{'/'.join(str(r['segments']) for r in g)} | {'/'.join(str(r['variables']) for r in g)} | "
                   f"{'/'.join(str(r['binaries']) for r in g)} | {'/'.join(str(r['rows']) for r in g)} |")
    out += ["", "Status per seed: " + "; ".join(f"{r['env']} {r['robots']} s{r['seed']}: {r['status']}"
                                                + ("" if r["verified"] or r["status"] != "solved" else " (NOT verified)")
                                                for r in envs), ""]
    sun = [r for r in rows if r.get("kind") == "sun"]
    if sun:
        out += ["## Sun et al.'s scenarios (baselines_milp/scenarios)", "",
                "| scenario | robots | MIP gap asked | status | verified | spec robustness | runtime s | "
                "sum of costs s | segments | variables | binaries | rows | gap reached |",
                "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in sun:
            fmt = lambda v, d=3: "-" if v is None else f"{v:.{d}f}"  # noqa: E731
            out.append(f"| {r['env']} | {r['robots']} | {r['params']['gap']} | {r['status']} | {r['verified']} | "
                       f"{fmt(r['spec_robustness'])} | {fmt(r['runtime_s'], 2)} | {fmt(r['sum_of_costs'], 2)} | "
                       f"{r['segments']} | {r['variables']} | {r['binaries']} | {r['rows']} | "
                       f"{fmt(r['milp_gap'])} |")
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--envs", default=",".join(ENVS))
    ap.add_argument("--robots", default="2,4,6,8,10")
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--gap", type=float, default=1e-4)
    ap.add_argument("--segments", type=int, default=2)
    ap.add_argument("--sun", default=",".join(SUN), help="Sun et al.'s scenarios ('' for none)")
    ap.add_argument("--no-envs", action="store_true")
    ap.add_argument("--sun-gaps", choices=("paper", "both"), default="both",
                    help="Sun et al.'s scenarios at their scripts' MIP gap only, or also at --gap")
    ap.add_argument("--sun-time-limit", type=float, default=None, help="their time limit (default --time-limit)")
    ap.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                    help="a milp-stl parameter for every run (VALUE read as JSON when it parses)")
    ap.add_argument("--out", default="bench/data/milp_planner.jsonl")
    ap.add_argument("--table", metavar="JSONL", help="print the markdown table of a results file and exit")
    args = ap.parse_args(argv)
    if args.table:
        sys.stdout.write(table(args.table))
        return 0
    args.envs = [e for e in args.envs.split(",") if e]
    args.robots = [int(x) for x in args.robots.split(",") if x]
    args.seeds = [int(x) for x in args.seeds.split(",") if x]
    args.sun = [s for s in args.sun.split(",") if s]
    args.extra = {}
    for kv in args.param:
        k, _, v = kv.partition("=")
        try:
            args.extra[k] = json.loads(v)
        except json.JSONDecodeError:
            args.extra[k] = v
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    import highspy  # noqa: F401

    with open(args.out, "a") as out:
        out.write(json.dumps({"kind": "meta", "command": "python bench/bench_milp_planner.py " + shlex.join(
            argv if argv is not None else sys.argv[1:]), "machine": f"{platform.node()} ({platform.processor() or platform.machine()}), "
            "2 cores shared with other jobs", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}) + "\n")
        if not args.no_envs:
            bench_envs(args, out)
        bench_sun(args, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
