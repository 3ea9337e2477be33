"""The tight-coordination families (issue 22) through ``stlplan.benchmark``: sweep and table.

Every family of :mod:`stlplan.families` at its documented sizes
(``FAMILY_SIZES``), the planners given (default ``stlcbot`` and ``ppcbot``),
each optionally in arms of parameters (``--arm LABEL=JSON``, e.g. the
coordination moves off and on), seeds and time limit as given; each run is
a verified ``stlplan.benchmark`` run (own process, hard guard), written to
``OUT/runs.jsonl`` (resumable). ``--table`` prints, per cell, success %,
median planning time of the verified runs and the median ratio of the total
path length to the sum of the lower bounds.

Usage::

    nice python bench/bench_tight.py --out bench/data/tight --seeds 0-9 --time-limit 60
    nice python bench/bench_tight.py --out bench/data/tight --families alcove --sizes 2,3 --seeds 0-1
    python bench/bench_tight.py --runs bench/data/tight/runs.jsonl --table
"""

from __future__ import annotations

import argparse
import json
import sys

from stlplan.benchmark import config_from_dict, run_sweep
from stlplan.benchmark.report import cells, load_runs
from stlplan.families import FAMILY_NAMES, FAMILY_SIZES


def _range(s: str) -> list[int]:
    out = []
    for part in s.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def sweep(a) -> None:
    planners = []
    for p in a.planners.split(","):
        if not a.arm:
            planners.append({"name": p})
        for arm in a.arm:
            label, _, js = arm.partition("=")
            planners.append({"name": p, "label": f"{p}:{label}", "params": json.loads(js or "{}")})
    for fam in a.families.split(","):
        sizes = _range(a.sizes) if a.sizes else list(FAMILY_SIZES[fam])
        cfg = config_from_dict({"name": "bench_tight", "time_limit": a.time_limit, "grace": a.grace,
                                "seeds": _range(a.seeds),
                                "scenarios": [{"env": fam, "sizes": sizes}], "planners": planners})
        run_sweep(cfg, a.out, workers=a.workers, stream=sys.stderr)


def table(files) -> str:
    cs = cells(load_runs(files))
    lines = ["| family | n | planner | success | median time [s] | length / lower bound | statuses |",
             "|---|---:|---|---:|---:|---:|---|"]
    order = {f: i for i, f in enumerate(FAMILY_NAMES)}
    for key in sorted(cs, key=lambda k: (order.get(k[0], 99), k[1], k[2])):
        c = cs[key]
        t = c.stat("runtime")[0]
        r = c.stat("ratio")[0]
        st = ", ".join(f"{k} {v}" for k, v in sorted(c.statuses.items()))
        lines.append(f"| {c.source} | {c.n} | {c.planner} | {100 * c.success:.0f} % ({c.verified}/{c.runs}) | "
                     f"{'-' if t != t else f'{t:.2f}'} | {'-' if r != r else f'{r:.3f}'} | {st} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", help="sweep output folder (runs.jsonl)")
    ap.add_argument("--families", default=",".join(FAMILY_NAMES))
    ap.add_argument("--sizes", default="", help="team sizes (default: each family's documented sizes)")
    ap.add_argument("--planners", default="stlcbot,ppcbot")
    ap.add_argument("--arm", action="append", default=[], metavar="LABEL=JSON",
                    help="a parameter arm of every planner (repeatable), e.g. 'off={\"x\": 0}'")
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--grace", type=float, default=240.0,
                    help="wall-clock seconds beyond the time limit before a run is killed (dense 16 takes up to "
                         "about 100 s to generate on a loaded machine)")
    ap.add_argument("--runs", help="comma-separated runs files to tabulate")
    ap.add_argument("--table", action="store_true")
    a = ap.parse_args(argv)
    if a.out:
        sweep(a)
    if a.table:
        print(table((a.runs or f"{a.out}/runs.jsonl").split(",")))


if __name__ == "__main__":
    main()
