"""Issue 22, scale: 100 robots in each of the four maps, 200 in the empty map, and the growth per robot.

Runs through :func:`stlplan.benchmark.run_sweep` (each run in its own worker process, verified, resumable;
the worker records ``peak_rss_mb``, its peak resident memory) and tabulates the records. By default the
runs' time limits and runtimes are CPU seconds of the run's process (``STLPLAN_CLOCK=process``, recorded
as ``clock`` in each record): on the shared 2-core machine a wall-clock second is worth a fifth to a
half of a CPU second, depending on the others' load; ``--wall`` for an idle machine.

Sweeps (``--sweep``; each writes ``OUT/<sweep>/runs.jsonl``):

``scale``   the four maps at 100 robots, ``stlcbot`` and ``ppcbot``, 60 s
``large``   the empty map at 200 robots, ``stlcbot`` and ``ppcbot``, 120 s
``growth``  the empty map at 25 and 50 robots, ``stlcbot``, 60 s (with ``scale`` and ``large``: 25/50/100/200)
``grid``    the issue-4 grid cells at 12 and 50 robots: four maps, ``stlcbot``, ``kcbot``, ``ppcbot``, 60 s

``grid`` is the before/after check: run it twice at the same time, once with the code before the change
on ``PYTHONPATH`` and once after, into two directories (``--out bench/data/scale/grid_main`` and
``.../grid_scale``), then ``--compare A B``.

Usage::

    PYTHONPATH=$PWD nice python bench/bench_scale.py --sweep scale --seeds 0-9 --out bench/data/scale
    PYTHONPATH=$PWD nice python bench/bench_scale.py --table bench/data/scale        # every cell, growth fit
    PYTHONPATH=$PWD nice python bench/bench_scale.py --compare bench/data/scale/grid_main bench/data/scale/grid_scale
"""

from __future__ import annotations

import argparse
import json
import math
import statistics as st
import sys
from pathlib import Path

SWEEPS = {
    "scale": dict(envs=("empty", "cross-hall", "forest", "bugtrap"), sizes=(100,), planners=("stlcbot", "ppcbot"),
                  time_limit=60.0),
    "large": dict(envs=("empty",), sizes=(200,), planners=("stlcbot", "ppcbot"), time_limit=120.0),
    "growth": dict(envs=("empty",), sizes=(25, 50), planners=("stlcbot",), time_limit=60.0),
    "grid": dict(envs=("empty", "cross-hall", "forest", "bugtrap"), sizes=(12, 50),
                 planners=("stlcbot", "kcbot", "ppcbot"), time_limit=60.0),
}


def config(sweep: str, seeds, grace: float = 60.0, envs=None, options=None):
    from stlplan.benchmark import PlannerEntry, Source, SweepConfig

    s = dict(SWEEPS[sweep])
    if envs:
        s["envs"] = tuple(envs)
    return SweepConfig(name=f"scale-{sweep}", sources=tuple(Source("env", e, tuple(s["sizes"]), dict(options or {}))
                                                               for e in s["envs"]),
                       seeds=tuple(seeds), planners=tuple(PlannerEntry(p) for p in s["planners"]),
                       time_limit=s["time_limit"], memory_mb=4096, grace=grace)


def parse_seeds(text: str):
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def load(dirs) -> list[dict]:
    from stlplan.benchmark import read_records

    recs: dict = {}
    for d in dirs:
        for p in sorted(Path(d).rglob("runs.jsonl")):
            for r in read_records(p):
                recs[r["key"]] = r  # a run recorded twice (two sweeps over one cell): the later file's
    return list(recs.values())


def cells(recs) -> dict:
    """(env, n, planner) -> the cell's numbers."""
    by: dict = {}
    for r in recs:
        run = r["run"]
        src = run["source"] + "".join(f" {k}={v}" for k, v in sorted((run.get("options") or {}).items()))
        by.setdefault((src, run["n"], run["planner"]), []).append(r)
    out = {}
    for k, rs in sorted(by.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2])):
        ok = [r for r in rs if r.get("success")]
        times = [r["result"]["runtime_s"] for r in rs if r.get("result") and r["result"].get("runtime_s") is not None]
        okt = [r["result"]["runtime_s"] for r in ok]
        ratio = [r["result"]["metrics"]["path_length_total"] / r["lower_bound"] for r in ok
                 if r.get("lower_bound") and r["result"].get("metrics", {}).get("path_length_total")]
        rss = [r["peak_rss_mb"] for r in rs if r.get("peak_rss_mb") is not None]
        det = [r["result"]["stats"].get("detect_s", 0.0) for r in ok]
        nodes = [r["result"]["stats"].get("ct_nodes", 0) for r in ok]
        statuses: dict = {}
        for r in rs:
            s = (r.get("result") or {}).get("status", "error")
            statuses[s] = statuses.get(s, 0) + 1
        out[k] = dict(runs=len(rs), ok=len(ok), seeds=sorted(r["run"]["seed"] for r in rs),
                      t_med=st.median(times) if times else None, t_ok_med=st.median(okt) if okt else None,
                      t_max=max(times) if times else None, ratio=st.median(ratio) if ratio else None,
                      rss=max(rss) if rss else None, rss_med=st.median(rss) if rss else None,
                      detect=st.median(det) if det else None, nodes=st.median(nodes) if nodes else None,
                      statuses=statuses)
    return out


def _f(v, fmt="{:.2f}", none="-"):
    return none if v is None else fmt.format(v)


def table(recs) -> str:
    lines = ["| map | robots | planner | verified | median time (all runs) | slowest | length / lower bound "
             "| peak RSS (max) | detection (median) | CT nodes (median) | statuses | seeds |",
             "|---|---:|---|---|---:|---:|---:|---:|---:|---:|---|---|"]
    for (env, n, p), c in cells(recs).items():
        sts = ", ".join(f"{k} {v}" for k, v in sorted(c["statuses"].items()))
        seeds = c["seeds"]
        sd = f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ",".join(map(str, seeds))
        lines.append(f"| {env} | {n} | {p} | {c['ok']}/{c['runs']} ({100.0 * c['ok'] / c['runs']:.0f} %) "
                     f"| {_f(c['t_med'])} s | {_f(c['t_max'])} s | {_f(c['ratio'], '{:.3f}')} "
                     f"| {_f(c['rss'], '{:.0f}')} MiB | {_f(c['detect'])} s | {_f(c['nodes'], '{:.0f}')} | {sts} | {sd} |")
    return "\n".join(lines)


def fit(xs, ys):
    """Least-squares line y = a + b x and the log-log slope (growth exponent)."""
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    lx = [math.log(x) for x in xs]
    ly = [math.log(y) for y in ys]
    mlx, mly = sum(lx) / n, sum(ly) / n
    e = sum((u - mlx) * (v - mly) for u, v in zip(lx, ly)) / sum((u - mlx) ** 2 for u in lx)
    return my - b * mx, b, e


def growth(recs, planner: str = "stlcbot", env: str = "empty") -> str:
    """Time and memory against team size in one map: medians per size, the fitted slope per added robot
    (over every verified run, not the medians) and the log-log exponent of the medians."""
    rows = [r for r in recs if r["run"]["source"] == env and r["run"]["planner"] == planner
            and r.get("success")]
    sizes = sorted({r["run"]["n"] for r in rows})
    if len(sizes) < 2:
        return f"(growth: fewer than two sizes of {planner} in {env})"
    lines = [f"Growth of {planner} in the {env} map (verified runs):", "",
             "| robots | runs | median time | median peak RSS | median detection | median CT nodes |",
             "|---:|---:|---:|---:|---:|---:|"]
    med_t, med_m = [], []
    for n in sizes:
        rs = [r for r in rows if r["run"]["n"] == n]
        t = st.median(r["result"]["runtime_s"] for r in rs)
        m = [r["peak_rss_mb"] for r in rs if r.get("peak_rss_mb") is not None]
        d = st.median(r["result"]["stats"].get("detect_s", 0.0) for r in rs)
        nd = st.median(r["result"]["stats"].get("ct_nodes", 0) for r in rs)
        med_t.append(t)
        med_m.append(st.median(m) if m else None)
        lines.append(f"| {n} | {len(rs)} | {t:.2f} s | {_f(med_m[-1], '{:.0f}')} MiB | {d:.2f} s | {nd:.0f} |")
    steps = [f"{a}->{b}: {(tb - ta) / (b - a):.3f} s" + (f", {(mb - ma) / (b - a):.2f} MiB" if ma and mb else "")
             for a, b, ta, tb, ma, mb in zip(sizes, sizes[1:], med_t, med_t[1:], med_m, med_m[1:])]
    lines += ["", "per added robot between sizes (medians): " + "; ".join(steps)]
    xs = [r["run"]["n"] for r in rows]
    a, b, _ = fit(xs, [r["result"]["runtime_s"] for r in rows])
    _, _, e = fit(sizes, med_t)
    lines += [f"time: {b:.3f} s per added robot (least squares over the runs, {a:+.1f} s at 0), "
                  f"log-log exponent of the medians {e:.2f}"]
    mm = [(r["run"]["n"], r["peak_rss_mb"]) for r in rows if r.get("peak_rss_mb") is not None]
    if len({n for n, _ in mm}) >= 2:
        a, b, _ = fit([n for n, _ in mm], [m for _, m in mm])
        lines.append(f"peak RSS: {b:.2f} MiB per added robot ({a:.0f} MiB at 0: the interpreter, numpy and the "
                     "compiled kernels)")
    return "\n".join(lines)


def compare(a_dir, b_dir) -> str:
    ca, cb = cells(load([a_dir])), cells(load([b_dir]))
    lines = [f"before: {a_dir}; after: {b_dir}", "",
             "| map | robots | planner | verified before | after | median time before | after | after / before "
             "| length ratio before | after |", "|---|---:|---|---|---|---:|---:|---:|---:|---:|"]
    for k in sorted(set(ca) | set(cb)):
        x, y = ca.get(k), cb.get(k)
        if not x or not y:
            continue
        q = y["t_med"] / x["t_med"] if x["t_med"] and y["t_med"] else None
        lines.append(f"| {k[0]} | {k[1]} | {k[2]} | {x['ok']}/{x['runs']} | {y['ok']}/{y['runs']} | {_f(x['t_med'])} s "
                     f"| {_f(y['t_med'])} s | {_f(q)} | {_f(x['ratio'], '{:.3f}')} | {_f(y['ratio'], '{:.3f}')} |")
    # paired: the same run (map, size, planner, seed) before and after
    ra = {(r["run"]["source"], r["run"]["n"], r["run"]["planner"], r["run"]["seed"]): r for r in load([a_dir])}
    rb = {(r["run"]["source"], r["run"]["n"], r["run"]["planner"], r["run"]["seed"]): r for r in load([b_dir])}
    both = [k for k in ra if k in rb and ra[k].get("success") and rb[k].get("success")]
    lost = [k for k in ra if k in rb and ra[k].get("success") and not rb[k].get("success")]
    won = [k for k in ra if k in rb and rb[k].get("success") and not ra[k].get("success")]
    if both:
        q = [rb[k]["result"]["runtime_s"] / ra[k]["result"]["runtime_s"] for k in both]
        same = sum(1 for k in both if abs(rb[k]["result"]["metrics"]["path_length_total"]
                                          - ra[k]["result"]["metrics"]["path_length_total"]) < 1e-6)
        gm = math.exp(sum(math.log(x) for x in q) / len(q))
        lines += ["", f"paired runs verified in both: {len(both)}; runtime after/before: geometric mean {gm:.3f}, "
                      f"median {st.median(q):.3f}, range {min(q):.2f}-{max(q):.2f}; identical total length in "
                      f"{same} of {len(both)}; verified before only: {len(lost)} {sorted(lost)}; after only: "
                      f"{len(won)} {sorted(won)}"]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", choices=sorted(SWEEPS))
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--out", default="bench/data/scale")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--envs", help="comma-separated maps instead of the sweep's own")
    ap.add_argument("--options", default="{}", help="environment options as JSON, e.g. '{\"sep_margin\": 0.3}'")
    ap.add_argument("--wall", action="store_true",
                    help="time limits in wall-clock seconds (default: CPU seconds of each run's process, "
                         "STLPLAN_CLOCK=process, for a machine shared with other work)")
    ap.add_argument("--grace", type=float, default=None,
                    help="wall-clock seconds beyond the time limit before a run is killed (default 60 with "
                         "--wall, else 1500: on a loaded machine CPU seconds take longer)")
    ap.add_argument("--table", nargs="+", metavar="DIR")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    a = ap.parse_args(argv)
    if a.sweep:
        from stlplan.benchmark import run_sweep

        import os

        if not a.wall:
            os.environ["STLPLAN_CLOCK"] = "process"  # the workers inherit it
        grace = a.grace if a.grace is not None else (60.0 if a.wall else 1500.0)
        out = Path(a.out) / a.sweep if a.sweep != "grid" else Path(a.out)
        envs = a.envs.split(",") if a.envs else None
        s = run_sweep(config(a.sweep, parse_seeds(a.seeds), grace, envs, json.loads(a.options)), out, workers=a.workers, stream=sys.stdout)
        print(json.dumps({"ran": s.ran, "verified": s.verified, "statuses": s.statuses}))
    if a.table:
        recs = load(a.table)
        print(table(recs))
        print()
        print(growth(recs))
    if a.compare:
        print(compare(*a.compare))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
