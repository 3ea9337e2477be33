"""Multi-robot benchmark: the paper's comparison (success, runtime, path length vs team size).

For each environment, team size and seed, every planner solves the same
scenario (``stlplan.envs.make_env(env, n, seed)``) under a time limit; each
result is checked by the independent verifier (a success is only a verified
one). Records are appended to a JSON-lines file as they come, so an
interrupted sweep resumes where it stopped (records already there are
skipped). ``--plot`` draws the paper's figure: one row per environment,
columns success rate, runtime and total path length against team size.

Usage::

    python bench/bench_multi.py --out bench/out/multi.jsonl            # the full sweep (long)
    python bench/bench_multi.py --planners stlcbot --sizes 2,4,12 --seeds 0-2
    python bench/bench_multi.py --out bench/out/multi.jsonl --table     # markdown table of what is there
    python bench/bench_multi.py --out bench/out/multi.jsonl --plot bench/multi.png
    python bench/bench_multi.py --out bench/out/multi.jsonl --kinds     # cBOT-based vs RRT-based lengths

Each run is executed in a child process with a hard wall-clock guard of
``time_limit + 30`` s, so one planner that overruns or crashes cannot stop
the sweep (it is recorded as ``error``).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time

import numpy as np

PLANNERS = ["stlcbot", "kcbot", "ppcbot", "stlrrt", "krrt", "pprrt"]
ENVS = ["empty", "cross-hall", "forest", "bugtrap"]
SIZES = [2, 4, 6, 8, 10, 12, 50]


def _run_one(env, n, seed, planner, time_limit, q, params=None):
    try:
        from stlplan.envs import make_env
        from stlplan.gp import single_threaded_blas
        from stlplan.planners import make_planner
        from stlplan.verify import verify

        sc = make_env(env, n, seed)
        lb = float(sum(sc.meta.get("lower_bounds", {}).values())) if isinstance(sc.meta.get("lower_bounds"), dict) \
            else float(sum(sc.meta.get("lower_bounds", []) or [0.0]))
        with single_threaded_blas():
            res = make_planner(planner, **(params or {})).solve(sc, seed=seed, time_limit=time_limit)
        rep = verify(sc, res)
        q.put({"env": env, "n": n, "seed": seed, "planner": planner, "status": res.status.value,
               "verified": bool(rep.success), "runtime_s": res.runtime_s,
               "path_length_total": res.metrics.get("path_length_total"), "lower_bound_total": lb,
               "makespan": res.metrics.get("makespan"), "stats": res.stats,
               "failed_checks": rep.failed_checks() if hasattr(rep, "failed_checks") else [],
               "message": res.message[:300]})
    except Exception as e:  # recorded, never fatal for the sweep
        q.put({"env": env, "n": n, "seed": seed, "planner": planner, "status": "error", "verified": False,
               "runtime_s": None, "message": f"{type(e).__name__}: {e}"[:300]})


def _warm_up():
    """Every planner's one-time start-up (kernels, imports) in the parent: forked runs inherit it."""
    from stlplan.planners import warm_up

    warm_up()
    import stlplan.envs  # noqa: F401
    import stlplan.verify  # noqa: F401


def run_guarded(env, n, seed, planner, time_limit, params=None):
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_run_one, args=(env, n, seed, planner, time_limit, q, params))
    t0 = time.time()
    p.start()
    p.join(time_limit + 30)
    if p.is_alive():
        p.kill()
        p.join()
        return {"env": env, "n": n, "seed": seed, "planner": planner, "status": "error", "verified": False,
                "runtime_s": time.time() - t0, "message": "killed by the benchmark's wall-clock guard"}
    try:
        return q.get(timeout=5)
    except Exception:
        return {"env": env, "n": n, "seed": seed, "planner": planner, "status": "error", "verified": False,
                "runtime_s": None, "message": f"child exited with code {p.exitcode}"}


def _parse_range(s):
    out = []
    for part in s.split(","):
        if "-" in part:
            a, b = part.split("-")
            out.extend(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


def load(path):
    recs = []
    if path and os.path.exists(path):
        with open(path) as f:
            for line in f:
                line = line.strip()
                if line:
                    recs.append(json.loads(line))
    return recs


def summarize(recs):
    """(env, planner, n) -> success rate, median runtime, median path length and ratio to the lower bound."""
    cells = {}
    for r in recs:
        if r.get("status") == "not_run":
            continue
        cells.setdefault((r["env"], r["planner"], r["n"]), []).append(r)
    out = {}
    for k, rs in cells.items():
        ok = [r for r in rs if r["verified"]]
        out[k] = {
            "runs": len(rs), "success": len(ok) / len(rs),
            "runtime_med": float(np.median([r["runtime_s"] for r in rs if r.get("runtime_s") is not None]))
            if any(r.get("runtime_s") is not None for r in rs) else float("nan"),
            "runtime_med_ok": float(np.median([r["runtime_s"] for r in ok])) if ok else float("nan"),
            "length_med": float(np.median([r["path_length_total"] for r in ok])) if ok else float("nan"),
            "ratio_med": float(np.median([r["path_length_total"] / r["lower_bound_total"] for r in ok
                                          if r.get("lower_bound_total")])) if ok else float("nan"),
        }
    return out


def table(recs) -> str:
    s = summarize(recs)
    lines = ["| env | planner | robots | runs | verified success | median runtime [s] | median total length [m] "
             "| length / lower bound |", "|---|---|---|---|---|---|---|---|"]
    for (env, pl, n) in sorted(s, key=lambda k: (ENVS.index(k[0]) if k[0] in ENVS else 9,
                                                 PLANNERS.index(k[1]) if k[1] in PLANNERS else 9, k[2])):
        c = s[(env, pl, n)]
        lines.append(f"| {env} | {pl} | {n} | {c['runs']} | {100 * c['success']:.0f} % | {c['runtime_med']:.2f} | "
                     f"{c['length_med']:.1f} | {c['ratio_med']:.3f} |")
    return "\n".join(lines)


def pivot(recs) -> str:
    """Per environment: planners x team sizes, each cell 'success % / median runtime s / length ratio'."""
    s = summarize(recs)
    skipped = {(r["env"], r["planner"], r["n"]) for r in recs if r.get("status") == "not_run"}
    out = []
    for env in [e for e in ENVS if any(k[0] == e for k in s)]:
        sizes = sorted({k[2] for k in s if k[0] == env} | {k[2] for k in skipped if k[0] == env})
        out.append(f"**Env {ENVS.index(env) + 1}: {env}** (cell: verified success / median runtime / median "
                   "total length over the lower bound; runs per cell in brackets)\n")
        out.append("| planner | " + " | ".join(f"{n}" for n in sizes) + " |")
        out.append("|---|" + "---|" * len(sizes))
        for pl in [p for p in PLANNERS if any(k[0] == env and k[1] == p for k in set(s) | skipped)]:
            cells = []
            for n in sizes:
                c = s.get((env, pl, n))
                if c is None:
                    cells.append("not run" if (env, pl, n) in skipped else "")
                    continue
                ratio = "-" if c["ratio_med"] != c["ratio_med"] else f"{c['ratio_med']:.2f}"
                cells.append(f"{100 * c['success']:.0f} % / {c['runtime_med']:.2f} s / {ratio} ({c['runs']})")
            out.append(f"| {pl} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def kinds(recs) -> str:
    """The target "cBOT-based paths shorter than RRT-based ones": per map and team size where both kinds
    have a verified run, the worst cBOT-based planner's median length ratio against the best RRT-based one."""
    s = summarize(recs)
    out = []
    for env in [e for e in ENVS if any(k[0] == e for k in s)]:
        cells, met = [], True
        for n in sorted({k[2] for k in s if k[0] == env}):
            cb = [s[k]["ratio_med"] for k in s if k[0] == env and k[2] == n and k[1].endswith("cbot")
                  and s[k]["success"] > 0]
            rr = [s[k]["ratio_med"] for k in s if k[0] == env and k[2] == n and k[1].endswith("rrt")
                  and s[k]["success"] > 0]
            if cb and rr:
                cells.append(f"{n}: {max(cb):.2f} vs {min(rr):.2f}")
                met = met and max(cb) < min(rr)
        if cells:
            out.append(f"{env}: " + ", ".join(cells) + ("" if met else " (not met)"))
    return "; ".join(out)


def plot(recs, path):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    s = summarize(recs)
    envs = [e for e in ENVS if any(k[0] == e for k in s)]
    planners = [p for p in PLANNERS if any(k[1] == p for k in s)]
    fig = Figure(figsize=(12, 2.8 * len(envs)))
    axes = fig.subplots(len(envs), 3, squeeze=False)
    for i, env in enumerate(envs):
        for pl in planners:
            ns = sorted(k[2] for k in s if k[0] == env and k[1] == pl)
            if not ns:
                continue
            style = "-o" if "cbot" in pl else "--s"
            axes[i, 0].plot(ns, [100 * s[(env, pl, n)]["success"] for n in ns], style, label=pl, ms=4)
            axes[i, 1].plot(ns, [s[(env, pl, n)]["runtime_med"] for n in ns], style, label=pl, ms=4)
            axes[i, 2].plot(ns, [s[(env, pl, n)]["length_med"] for n in ns], style, label=pl, ms=4)
        axes[i, 0].set_ylabel(f"Env {ENVS.index(env) + 1}: {env}\nsuccess [%]")
        axes[i, 1].set_ylabel("median runtime [s]")
        axes[i, 1].set_yscale("log")
        axes[i, 2].set_ylabel("median total path [m]")
        for ax in axes[i]:
            ax.set_xlabel("robots")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--envs", default=",".join(ENVS))
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--stop-after-failing", action="store_true",
                    help="per environment and planner, skip the larger team sizes once every seed of a size failed "
                         "(recorded as not_run)")
    ap.add_argument("--out", default="bench/out/multi.jsonl",
                    help="records file; --table/--pivot/--plot accept several, comma-separated "
                         "(a later file's record of a run replaces an earlier one)")
    ap.add_argument("--table", action="store_true", help="print the table of the records in --out and exit")
    ap.add_argument("--pivot", action="store_true", help="print one planners x sizes table per environment and exit")
    ap.add_argument("--kinds", action="store_true",
                    help="print, per map and size, the worst cBOT-based against the best RRT-based median length "
                         "ratio and exit")
    ap.add_argument("--plot", default=None, help="draw the figure of the records in --out to this file and exit")
    a = ap.parse_args(argv)
    if a.table or a.plot or a.pivot or a.kinds:
        # a record of a later file replaces the same run (env, n, seed, planner) of an earlier one
        by_run = {}
        for path in a.out.split(","):
            for r in load(path):
                by_run[(r["env"], r["n"], r["seed"], r["planner"])] = r
        recs = list(by_run.values())
        if a.table:
            print(table(recs))
        if a.pivot:
            print(pivot(recs))
        if a.kinds:
            print(kinds(recs))
        if a.plot:
            plot(recs, a.plot)
        return
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    _warm_up()
    old = load(a.out)
    done = {(r["env"], r["n"], r["seed"], r["planner"]) for r in old}
    failed_all = {}  # (env, planner) -> the smallest size at which every seed failed
    for env in a.envs.split(","):
        for n in _parse_range(a.sizes):
            for seed in _parse_range(a.seeds):
                for pl in a.planners.split(","):
                    if (env, n, seed, pl) in done:
                        continue
                    if a.stop_after_failing and (env, pl) in failed_all:
                        rec = {"env": env, "n": n, "seed": seed, "planner": pl, "status": "not_run",
                               "verified": False, "runtime_s": None,
                               "message": f"not run: every seed failed at {failed_all[(env, pl)]} robots"}
                    else:
                        rec = run_guarded(env, n, seed, pl, a.time_limit)
                    with open(a.out, "a") as f:
                        f.write(json.dumps(rec) + "\n")
                    old.append(rec)
                    print(f"{env:10s} n={n:3d} seed={seed} {pl:8s} {rec['status']:8s} "
                          f"verified={rec['verified']} t={rec.get('runtime_s') or float('nan'):.2f}s", file=sys.stderr,
                          flush=True)
            if a.stop_after_failing:
                for pl in a.planners.split(","):
                    rs = [r for r in old if r["env"] == env and r["n"] == n and r["planner"] == pl
                          and r["status"] != "not_run"]
                    if rs and not any(r["verified"] for r in rs) and (env, pl) not in failed_all:
                        failed_all[(env, pl)] = n


if __name__ == "__main__":
    main()
