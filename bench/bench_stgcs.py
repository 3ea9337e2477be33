"""Reproduce the ST-GCS paper's table (Tang et al. 2025) on its own instances, through ``stlplan bench``.

A thin front end of :func:`stlplan.benchmark.run_sweep` (each run in its own
worker process, verified, resumable) and of
:func:`stlplan.benchmark.stgcs_compare.stgcs_markdown` (the runs beside the
published results and the original code run here with Clarabel): the same as
``stlplan bench run stgcs`` and ``stlplan bench report``, with the subsets of
the 360 instances this machine has time for.

Usage::

    python bench/bench_stgcs.py run --planners pbs-stgcs --maps empty2d simple2d complex2d \\
        --n 1 2 3 4 --seeds 0-11 --time-limit 60 --out bench/data/stgcs
    python bench/bench_stgcs.py run --planners pbs-stgcs --clarabel-set --time-limit 150 --out bench/data/stgcs
    python bench/bench_stgcs.py table bench/data/stgcs_runs.jsonl bench/data/stgcs/runs.jsonl --md bench/stgcs_table.md

``table`` also reads the flat records of this script's earlier runner
(``bench/data/stgcs_runs.jsonl``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path



def _clarabel_set() -> list[tuple[str, int, int]]:
    """(map, n, seed) of the original code's runs here with Clarabel."""
    from stlplan.importers import stgcs_data_dir

    with open(stgcs_data_dir() / "original_drake_clarabel_here.jsonl") as f:
        return sorted({(r["map"], int(r["n"]), int(r["seed"])) for r in map(json.loads, f) if r})


def cmd_run(a) -> None:
    from stlplan.benchmark import config_from_dict, run_sweep

    if a.clarabel_set:
        groups: dict[tuple, list] = {}
        for m, n, s in _clarabel_set():
            groups.setdefault((m, n), []).append(s)
        scenarios = [{"stgcs": m, "sizes": [n], "seeds": seeds} for (m, n), seeds in sorted(groups.items())]
    else:
        scenarios = [{"stgcs": m, "sizes": a.n} for m in a.maps]
    cfg = config_from_dict({"name": "stgcs-subset", "time_limit": a.time_limit, "seeds": ",".join(a.seeds),
                            "scenarios": scenarios, "planners": [{"name": p} for p in a.planners]})
    summary = run_sweep(cfg, a.out, workers=a.workers, stream=sys.stdout)
    print(f"{summary.ran} run ({summary.verified} verified), {summary.skipped} done before; {summary.path}")


def cmd_table(a) -> None:
    from stlplan.benchmark.report import load_runs
    from stlplan.benchmark.stgcs_compare import stgcs_markdown

    text = stgcs_markdown(load_runs(a.runs))
    if text is None:
        raise SystemExit("table: no ST-GCS runs in " + ", ".join(a.runs))
    if a.note:
        text = text.replace("\n\n", "\n\n" + a.note + "\n\n", 1)
    Path(a.md).write_text(text)
    print(text)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--planners", nargs="+", default=["pbs-stgcs"])
    r.add_argument("--maps", nargs="+", default=["empty2d", "simple2d", "complex2d"])
    r.add_argument("--n", nargs="+", type=int, default=[1, 2, 3, 4])
    r.add_argument("--seeds", nargs="+", default=["0-11"])
    r.add_argument("--clarabel-set", action="store_true", help="the 36 instances of the Clarabel records")
    r.add_argument("--time-limit", type=float, default=60.0)
    r.add_argument("--workers", type=int, default=1, help="parallel runs (1 for timings)")
    r.add_argument("--out", default="bench/data/stgcs", help="folder of the runs file")
    t = sub.add_parser("table")
    t.add_argument("runs", nargs="+", help="runs files (stlplan.benchrun/1 or this script's earlier flat records)")
    t.add_argument("--md", default="bench/stgcs_table.md")
    t.add_argument("--note", default="", help="a paragraph under the header (commits, load)")
    a = ap.parse_args(argv)
    {"run": cmd_run, "table": cmd_table}[a.cmd](a)


if __name__ == "__main__":
    main()
