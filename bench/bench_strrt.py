"""SP+ST-RRT* (``sp-strrtstar``): the four environments and ST-GCS instances, verified.

For each case the planner solves under a time limit and the independent
verifier checks the result (a success is only a verified one). Records go to
a JSON-lines file as they come (an interrupted run resumes: records already
there are skipped); ``--table`` writes the markdown table.

Cases
    ``env``: ``stlplan.envs.make_env(env, n, seed)``; ``--model si`` turns
    every robot into a single integrator with the unicycle's ``v_max`` in the
    2-norm (the model ST-GCS and the paper's SP+ST-RRT* plan), ``--model
    unicycle`` keeps the paper's unicycles (planned stop-turn-go, decision 028).
    ``stgcs``: ``stlplan.importers.load_stgcs(map, n, seed)`` (inf-norm single
    integrators; simple2d has moving discs), with the published SP+ST-RRT*
    result of the same instance beside ours (their 150 s anytime runs, on
    their machine).

Usage::

    python bench/bench_strrt.py --out bench/data/strrt.jsonl --envs empty,cross-hall,forest,bugtrap \\
        --sizes 2,4,8 --seeds 0-2 --model si --time-limit 60
    python bench/bench_strrt.py --out bench/data/strrt.jsonl --stgcs empty2d,simple2d,complex2d --sizes 2,4,8 \\
        --seeds 0-2
    python bench/bench_strrt.py --out bench/data/strrt.jsonl --table bench/strrt_table.md

Each run is a child process with a hard wall-clock guard of ``time_limit + 60`` s.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import subprocess
import sys
import time


PLANNER = "sp-strrtstar"


def _scenario(kind: str, name: str, n: int, seed: int, model: str):
    if kind == "stgcs":
        from stlplan.importers import load_stgcs

        return load_stgcs(name, n, seed)
    from stlplan.envs import make_env

    sc = make_env(name, n, seed)
    if model == "si":
        sc = sc.as_single_integrators("2")
    return sc


def _run_one(case: dict, time_limit: float, params: dict, q) -> None:
    try:
        from stlplan.planners import make_planner
        from stlplan.verify import verify

        sc = _scenario(case["kind"], case["name"], case["n"], case["seed"], case["model"])
        pl = make_planner(PLANNER, **params)
        startup = pl.startup(sc)
        res = pl.solve(sc, seed=case["seed"], time_limit=time_limit)
        rep = verify(sc, res)
        lbs = sc.meta.get("lower_bounds")
        arr = res.metrics.get("arrival") or {}
        # ST-GCS's cost: each robot's arrival minus its start time
        net = float(sum(arr[r.name] - r.start_time for r in sc.robots)) if arr else None
        q.put({**case, "status": res.status.value, "verified": bool(rep.success), "runtime_s": res.runtime_s,
               "startup_s": startup, "sum_of_costs": res.metrics.get("sum_of_costs"), "sum_of_costs_net": net,
               "makespan": res.metrics.get("makespan"), "path_length_total": res.metrics.get("path_length_total"),
               "lower_bound_total": float(sum(lbs.values())) if isinstance(lbs, dict) else None,
               "low_level_calls": res.stats.get("low_level_calls"), "samples": res.stats.get("samples"),
               "problems": rep.problems[:2], "message": res.message[:300]})
    except Exception as e:  # recorded, never fatal for the sweep
        q.put({**case, "status": "error", "verified": False, "message": f"{type(e).__name__}: {e}"})


def _key(rec: dict) -> tuple:
    return rec["kind"], rec["name"], rec["n"], rec["seed"], rec["model"], rec.get("time_limit")


def _published(name: str, n: int, seed: int):
    """The published SP+ST-RRT* sum of costs and runtime of an ST-GCS instance (None when unsolved)."""
    from stlplan.benchmark.stgcs_compare import published_instance

    return published_instance("sp-strrtstar", name, n, seed)


def _ranges(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def sweep(args) -> None:
    done = set()
    if os.path.exists(args.out):
        with open(args.out) as f:
            done = {_key(json.loads(ln)) for ln in f if ln.strip()}
    cases = []
    for n in _ranges(args.sizes):
        for name in [e for e in args.envs.split(",") if e]:
            for seed in _ranges(args.seeds):
                cases.append({"kind": "env", "name": name, "n": n, "seed": seed, "model": args.model})
        for name in [e for e in args.stgcs.split(",") if e]:
            for seed in _ranges(args.seeds):
                cases.append({"kind": "stgcs", "name": name, "n": n, "seed": seed, "model": "si-inf"})
    params = json.loads(args.params) if args.params else {}
    ctx = mp.get_context("spawn")
    for case in cases:
        case["time_limit"] = args.time_limit
        if _key(case) in done:
            continue
        q = ctx.Queue()
        p = ctx.Process(target=_run_one, args=(case, args.time_limit, params, q))
        t0 = time.perf_counter()
        p.start()
        try:
            rec = q.get(timeout=args.time_limit + 60)
        except Exception:
            rec = {**case, "status": "error", "verified": False, "message": "wall-clock guard hit"}
        p.join(5)
        if p.is_alive():
            p.kill()
        rec["wall_s"] = time.perf_counter() - t0
        if case["kind"] == "stgcs":
            rec["published_method"], rec["published_sum_of_costs"], rec["published_runtime_s"] = \
                _published(case["name"], case["n"], case["seed"])
        with open(args.out, "a") as f:
            f.write(json.dumps(rec) + "\n")
        print(f"{case['kind']} {case['name']} n={case['n']} s={case['seed']} {case['model']}: {rec['status']} "
              f"verified={rec['verified']} {rec.get('runtime_s', float('nan')):.2f} s "
              f"soc={rec.get('sum_of_costs')}", flush=True)


def _fmt(x, nd=2):
    return "-" if x is None else f"{x:.{nd}f}"


def table(args) -> str:
    import numpy as np

    with open(args.out) as f:
        recs = [json.loads(ln) for ln in f if ln.strip()]
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=os.path.dirname(os.path.abspath(__file__))).stdout.strip()
    except OSError:  # pragma: no cover
        commit = "?"
    lines = [f"# SP+ST-RRT* (`sp-strrtstar`)", "",
             f"Records: `{args.out}`; table written {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} at "
             f"{commit} on {platform.machine()} ({os.cpu_count()} cores, shared with other jobs: runtimes are "
             f"noisy), Python {platform.python_version()}.", "",
             "Commands (each resumes from the records; the machine was shared with three other helpers' jobs):", "",
             "```bash",
             "python bench/bench_strrt.py --out bench/data/strrt.jsonl --envs empty,cross-hall,forest,bugtrap "
             "--sizes 2,4,8 --seeds 0-2 --model si --time-limit 60",
             "python bench/bench_strrt.py --out bench/data/strrt.jsonl --stgcs empty2d,simple2d,complex2d "
             "--sizes 2,4,8 --seeds 0-2 --time-limit 60",
             "python bench/bench_strrt.py --out bench/data/strrt.jsonl --envs empty,cross-hall,forest,bugtrap "
             "--sizes 2,4 --seeds 0-1 --model unicycle --time-limit 60",
             "python bench/bench_strrt.py --out bench/data/strrt.jsonl --table bench/strrt_table.md",
             "```", "",
             "A success is verified (`stlplan.verify`). Sum of costs: the robots' arrival times (s); path: total "
             "length (m) and, for the environments, its ratio to the sum of the shortest-path lower bounds; "
             "medians over the verified runs.", ""]
    groups: dict = {}
    for r in recs:
        groups.setdefault((r["kind"], r["name"], r["model"], r["n"], r.get("time_limit")), []).append(r)
    for kind in ("env", "stgcs"):
        keys = sorted(k for k in groups if k[0] == kind)
        if not keys:
            continue
        if kind == "env":
            lines += ["## The four environments", "",
                      "| env | model | n | limit (s) | verified | median runtime (s) | max runtime (s) | median sum of "
                      "costs (s) | median path (m) | path / lower bound |",
                      "|---|---|---|---|---|---|---|---|---|---|"]
        else:
            lines += ["", "## ST-GCS instances (`load_stgcs`), with the published SP+ST-RRT* beside", "",
                      "Sum of costs as ST-GCS counts it: arrival minus start time, summed over the robots.", "",
                      "Published: the per-instance results of `../shared/anchors/stgcs/results.json` (their "
                      "SP+ST-RRT*: 150 s anytime runs of their code on their machine; `-C`: their sampler "
                      "draws only inside the free-space polygons, the only variant they ran on empty2d and "
                      "complex2d).", "",
                      "| map | n | limit (s) | verified | median runtime (s) | median sum of costs (s) | published "
                      "method | published: solved | published median sum of costs (s) | ours / published sum of "
                      "costs (both solved, median) |", "|---|---|---|---|---|---|---|---|---|---|"]
        for k in keys:
            rs = groups[k]
            ok = [r for r in rs if r["verified"]]
            rt = [r["runtime_s"] for r in ok]
            soc = [r["sum_of_costs"] if kind == "env" else r["sum_of_costs_net"] for r in ok]
            if kind == "env":
                pl = [r["path_length_total"] for r in ok]
                ratio = [r["path_length_total"] / r["lower_bound_total"] for r in ok if r.get("lower_bound_total")]
                lines.append(f"| {k[1]} | {k[2]} | {k[3]} | {_fmt(k[4], 0)} | {len(ok)}/{len(rs)} | "
                             f"{_fmt(np.median(rt) if rt else None)} | {_fmt(max(rt) if rt else None)} | "
                             f"{_fmt(np.median(soc) if soc else None, 1)} | {_fmt(np.median(pl) if pl else None, 1)} | "
                             f"{_fmt(np.median(ratio) if ratio else None, 3)} |")
            else:
                pub = [r.get("published_sum_of_costs") for r in rs]
                psolved = sum(p is not None for p in pub)
                both = [r["sum_of_costs_net"] / r["published_sum_of_costs"] for r in ok if r.get("published_sum_of_costs")]
                lines.append(f"| {k[1]} | {k[3]} | {_fmt(k[4], 0)} | {len(ok)}/{len(rs)} | "
                             f"{_fmt(np.median(rt) if rt else None)} | {_fmt(np.median(soc) if soc else None)} | "
                             f"{rs[0].get('published_method', '-')} | {psolved}/{len(rs)} | "
                             f"{_fmt(np.median([p for p in pub if p is not None]) if psolved else None)} | "
                             f"{_fmt(np.median(both) if both else None, 3)} |")
    fails = [r for r in recs if not r["verified"]]
    if fails:
        lines += ["", "Not verified:", ""]
        for r in fails:
            lines.append(f"- {r['kind']} {r['name']} n={r['n']} seed={r['seed']} {r['model']}: {r['status']}: "
                         f"{r.get('message', '')[:200]}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench/data/strrt.jsonl")
    ap.add_argument("--envs", default="")
    ap.add_argument("--stgcs", default="")
    ap.add_argument("--sizes", default="2,4,8")
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--model", choices=["si", "unicycle"], default="si")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--params", default="", help="planner overrides as JSON, e.g. '{\"low_level_time\": 20}'")
    ap.add_argument("--table", default="", help="write the markdown table of the records to this file")
    args = ap.parse_args(argv)
    if args.table:
        text = table(args)
        with open(args.table, "w") as f:
            f.write(text)
        print(text)
        return 0
    sweep(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
