"""The report of a sweep: cells, the paper's figure, tables, a before/after comparison, OMPL logs.

A *cell* is one (source, team size, planner label) with its runs over the
seeds. Per cell (:func:`cells`): runs, verified successes (the verifier's,
never the planner's own status) and, for single-integrator plans,
geometric successes apart; over the verified runs the median and the
25-75 % spread of runtime (planning only), total path length, its ratio to
the sum of the robots' shortest-path lower bounds, makespan, mission
robustness, and the integrated squared angular acceleration of the plan
where it has headings.

:func:`write_report` writes ``figure.png`` and ``figure.pdf`` (the paper's
Fig. 4 layout: environments as rows; success rate, runtime on a log axis
and total path length as columns; a line per planner against team size,
the band its spread over seeds), ``cells.md`` and ``cells.csv``; with
``baseline``, ``compare.md`` (cell by cell: success, runtime and length
before and after); with ``ompl``, one OMPL benchmark log per
(source, team size) in ``ompl/``, which ``ompl_benchmark_statistics.py``
turns into a database that Planner Arena reads.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .runner import read_records

__all__ = ["Cell", "cells", "write_report", "cells_markdown", "compare_markdown", "write_ompl_logs", "draw_figure",
           "load_runs", "legacy_record"]


@dataclass
class Cell:
    """One (source, n, planner) of a sweep, aggregated over its seeds."""

    source: str
    n: int
    planner: str
    runs: int = 0
    verified: int = 0
    geometric: int = 0
    statuses: dict = field(default_factory=dict)
    runtime: list = field(default_factory=list)      # verified runs' planning seconds
    length: list = field(default_factory=list)       # verified runs' total path length [m]
    ratio: list = field(default_factory=list)        # ... over the lower bound
    makespan: list = field(default_factory=list)
    robustness: list = field(default_factory=list)
    smoothness: list = field(default_factory=list)   # integrated squared angular acceleration

    @property
    def success(self) -> float:
        return self.verified / self.runs if self.runs else 0.0

    def stat(self, name: str) -> tuple[float, float, float]:
        """(median, 25 %, 75 %) of a list of the verified runs; NaNs when there is none."""
        v = [x for x in getattr(self, name) if x is not None and math.isfinite(x)]
        if not v:
            return (math.nan,) * 3
        q = np.percentile(v, [50, 25, 75])
        return float(q[0]), float(q[1]), float(q[2])


def _n(rec: dict) -> int:
    n = rec["run"]["n"]
    return int(n) if n else int((rec.get("scenario") or {}).get("robots") or 0)


def cells(records: list[dict]) -> dict[tuple[str, int, str], Cell]:
    """The records grouped into cells, keyed ``(source, n, planner label)``."""
    out: dict[tuple[str, int, str], Cell] = {}
    for rec in records:
        r = rec["run"]
        key = (r["source"], _n(rec), r["label"])
        c = out.setdefault(key, Cell(*key))
        c.runs += 1
        res = rec.get("result") or {}
        st = res.get("status", "error")
        c.statuses[st] = c.statuses.get(st, 0) + 1
        c.geometric += bool(rec.get("geometric"))
        if not rec.get("success"):
            continue
        c.verified += 1
        m = res.get("metrics") or {}
        c.runtime.append(res.get("runtime_s"))
        length = m.get("path_length_total")
        c.length.append(length)
        lb = rec.get("lower_bound")
        c.ratio.append(length / lb if length is not None and lb else None)
        c.makespan.append(m.get("makespan"))
        c.robustness.append(m.get("robustness"))
        c.smoothness.append(m.get("angular_acceleration_sq"))
    return out


def _order(keys, first: list) -> list:
    seen = list(dict.fromkeys(keys))
    return sorted(seen, key=lambda k: (first.index(k) if k in first else len(first), str(k)))


def _fmt(x: float, digits: int = 2) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def cells_markdown(cs: dict) -> str:
    """Every cell as a markdown table row: success (verified / runs, geometric), median runtime with its
    spread, median length and ratio to the lower bound, makespan, robustness, statuses."""
    lines = ["| source | n | planner | verified | geometric | runtime [s] median (25-75 %) | length [m] | "
             "length / bound | makespan [s] | robustness | statuses |",
             "|---|---:|---|---:|---:|---|---:|---:|---:|---:|---|"]
    for key in sorted(cs, key=lambda k: (k[0], k[1], k[2])):
        c = cs[key]
        rt = c.stat("runtime")
        sts = ", ".join(f"{k} {v}" for k, v in sorted(c.statuses.items()))
        lines.append(f"| {c.source} | {c.n} | {c.planner} | {c.verified}/{c.runs} | {c.geometric}/{c.runs} | "
                     f"{_fmt(rt[0], 3)} ({_fmt(rt[1], 3)}-{_fmt(rt[2], 3)}) | {_fmt(c.stat('length')[0])} | "
                     f"{_fmt(c.stat('ratio')[0], 3)} | {_fmt(c.stat('makespan')[0])} | "
                     f"{_fmt(c.stat('robustness')[0], 3)} | {sts} |")
    return "\n".join(lines) + "\n"


def _write_csv(cs: dict, path: Path) -> None:
    cols = ["source", "n", "planner", "runs", "verified", "geometric", "success_rate"]
    stats = ["runtime", "length", "ratio", "makespan", "robustness", "smoothness"]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols + [f"{s}_{q}" for s in stats for q in ("median", "p25", "p75")])
        for key in sorted(cs, key=lambda k: (k[0], k[1], k[2])):
            c = cs[key]
            w.writerow([c.source, c.n, c.planner, c.runs, c.verified, c.geometric, f"{c.success:.4f}"]
                       + [("" if not math.isfinite(v) else f"{v:.6g}") for s in stats for v in c.stat(s)])


def compare_markdown(before: dict, after: dict) -> str:
    """Cell by cell, the cells of two sweeps (before and after a change): verified runs, median runtime
    and its ratio, median length and its ratio; cells only one side has are listed too."""
    lines = ["| source | n | planner | verified before | verified after | runtime before [s] | runtime after [s] | "
             "runtime after/before | length before [m] | length after [m] | length after/before |",
             "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for key in sorted(set(before) | set(after), key=lambda k: (k[0], k[1], k[2])):
        b, a = before.get(key), after.get(key)

        def v(c, name):
            return c.stat(name)[0] if c is not None else math.nan

        rb, ra, lb, la = v(b, "runtime"), v(a, "runtime"), v(b, "length"), v(a, "length")
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | "
                     f"{f'{b.verified}/{b.runs}' if b else '-'} | {f'{a.verified}/{a.runs}' if a else '-'} | "
                     f"{_fmt(rb, 3)} | {_fmt(ra, 3)} | {_fmt(ra / rb if rb else math.nan, 2)} | "
                     f"{_fmt(lb)} | {_fmt(la)} | {_fmt(la / lb if lb else math.nan, 3)} |")
    return "\n".join(lines) + "\n"


def draw_figure(cs: dict, path_png: Path, path_pdf: Path | None = None) -> None:
    """The paper's figure: a row per source, columns success rate, runtime (log) and total path length
    against team size; a line per planner, its 25-75 % band over seeds."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from ..envs import ENV_NAMES
    from .config import PAPER_PLANNERS

    sources = _order([k[0] for k in cs], list(ENV_NAMES))
    planners = _order([k[2] for k in cs], list(PAPER_PLANNERS))
    fig = Figure(figsize=(13, 2.9 * len(sources)))
    axes = fig.subplots(len(sources), 3, squeeze=False)
    colors = matplotlib.colormaps["tab20"].colors
    for i, src in enumerate(sources):
        for j, pl in enumerate(planners):
            ns = sorted(k[1] for k in cs if k[0] == src and k[2] == pl)
            if not ns:
                continue
            style = dict(color=colors[(2 * j) % 20 if j < 10 else (2 * j + 1) % 20], ms=4,
                         ls="-" if "cbot" in pl else "--", marker="o" if "cbot" in pl else "s", label=pl)
            row = [cs[(src, n, pl)] for n in ns]
            axes[i, 0].plot(ns, [100 * c.success for c in row], **style)
            for col, name in ((1, "runtime"), (2, "length")):
                st = np.array([c.stat(name) for c in row])
                axes[i, col].plot(ns, st[:, 0], **style)
                axes[i, col].fill_between(ns, st[:, 1], st[:, 2], color=style["color"], alpha=0.15, lw=0)
        label = f"Env {ENV_NAMES.index(src) + 1}: {src}" if src in ENV_NAMES else src
        axes[i, 0].set_ylabel(f"{label}\nverified success [%]")
        axes[i, 0].set_ylim(-5, 105)
        axes[i, 1].set_ylabel("runtime [s] (verified runs)")
        axes[i, 1].set_yscale("log")
        axes[i, 2].set_ylabel("total path length [m]")
        for ax in axes[i]:
            ax.set_xlabel("robots")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path_png, dpi=90)
    if path_pdf is not None:
        fig.savefig(path_pdf)


def write_ompl_logs(records: list[dict], out_dir: Path) -> list[Path]:
    """One OMPL benchmark log per (source, team size): an experiment whose planners are the sweep's
    labels and whose runs are the seeds, with the properties ``time REAL`` (planning seconds),
    ``solved BOOLEAN`` (verified), ``status ENUM`` (the result's status), ``path length REAL``,
    ``makespan REAL`` and ``robustness REAL`` (empty where not verified). ``ompl_benchmark_statistics.py LOG -d db`` reads
    them; Planner Arena (plannerarena.org) shows the database."""
    from .runs import environment

    out_dir.mkdir(parents=True, exist_ok=True)
    groups: dict[tuple[str, int], dict[str, list]] = {}
    for rec in records:
        r = rec["run"]
        groups.setdefault((r["source"], _n(rec)), {}).setdefault(r["label"], []).append(rec)
    env = environment()
    statuses = ["solved", "failed", "timeout", "error", "invalid_input"]
    paths = []
    for (src, n), by_planner in sorted(groups.items()):
        any_rec = next(iter(by_planner.values()))[0]
        limit = any_rec["run"]["time_limit"]
        lines = [f"stlplan version {env['version']}", f"Experiment {src}-n{n}", f"Running on {env['host']}",
                 f"Starting at {time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime())} UTC", "<<<|",
                 f"stlplan sweep: source {src}, {n} robots; success is the independent verifier's", "|>>>",
                 "0 is the random seed", f"{limit:g} seconds per run", "-1 MB per run",
                 f"{max(len(v) for v in by_planner.values())} runs per planner",
                 f"{sum((rec.get('wall_s') or 0.0) for v in by_planner.values() for rec in v):.3f} seconds spent "
                 f"to collect the data",
                 "1 enum types", "status|" + "|".join(statuses), f"{len(by_planner)} planners"]
        for label, recs in sorted(by_planner.items()):
            lines += [label.replace(" ", "_"), "0 common properties", "6 properties for each run", "time REAL",
                      "solved BOOLEAN", "status ENUM", "path length REAL", "makespan REAL", "robustness REAL",
                      f"{len(recs)} runs"]
            for rec in sorted(recs, key=lambda x: x["run"]["seed"]):
                res = rec.get("result") or {}
                m = res.get("metrics") or {}
                st = res.get("status", "error")
                vals = [res.get("runtime_s"), int(bool(rec.get("success"))),
                        statuses.index(st) if st in statuses else statuses.index("error"),
                        m.get("path_length_total") if rec.get("success") else None,
                        m.get("makespan") if rec.get("success") else None,
                        m.get("robustness") if rec.get("success") else None]
                # OMPL ends every value with "; " (its reader splits on "; " and drops the last piece)
                lines.append("".join(("" if v is None else f"{v:.6g}" if isinstance(v, float) else str(v)) + "; "
                                     for v in vals))
            lines.append(".")
        p = out_dir / f"{src}-n{n}.log".replace("/", "_").replace(":", "_")
        p.write_text("\n".join(lines) + "\n")
        paths.append(p)
    return paths


def write_report(runs_files: list[str | Path], out_dir: str | Path, *, baseline: list[str | Path] | None = None,
                 ompl: bool = False) -> list[Path]:
    """Write the report of the runs files (a later file's record of a run replaces an earlier one) to
    ``out_dir``; returns the paths written."""
    from ..errors import ParameterError

    out = Path(out_dir)
    records = load_runs(runs_files)
    if not records:
        raise ParameterError(f"runs: no records in {', '.join(map(str, runs_files))}")
    out.mkdir(parents=True, exist_ok=True)
    cs = cells(records)
    written = [out / "figure.png", out / "figure.pdf", out / "cells.md", out / "cells.csv"]
    draw_figure(cs, written[0], written[1])
    written[2].write_text(cells_markdown(cs))
    _write_csv(cs, written[3])
    if baseline:
        p = out / "compare.md"
        p.write_text(compare_markdown(cells(load_runs(baseline)), cs))
        written.append(p)
    if ompl:
        written += write_ompl_logs(records, out / "ompl")
    from .stgcs_compare import stgcs_markdown

    text = stgcs_markdown(records)
    if text is not None:
        p = out / "stgcs.md"
        p.write_text(text)
        written.append(p)
    return written


def legacy_record(rec: dict) -> dict:
    """A record of the retired ``bench/bench_multi.py`` runner (flat: env, n, seed, planner, status,
    verified, runtime_s, path_length_total, lower_bound_total, makespan) in this module's shape, so the
    runs files in ``bench/data/`` still make figures and tables (no verifier's report, no trajectories)."""
    metrics = {k: rec.get(k) for k in ("path_length_total", "makespan") if rec.get(k) is not None}
    status = rec.get("status", "error")
    return {"key": f"legacy-{rec['env']}-{rec['n']}-{rec['seed']}-{rec['planner']}",
            "run": {"source": rec["env"], "kind": "env", "scenario_ref": rec["env"], "n": rec["n"],
                    "seed": rec["seed"], "planner": rec["planner"], "label": rec["planner"], "params": {},
                    "time_limit": rec.get("time_limit")},
            "result": {"status": status, "runtime_s": rec.get("runtime_s"), "metrics": metrics,
                       "message": rec.get("message", ""), "stats": rec.get("stats") or {}},
            "success": bool(rec.get("verified")), "geometric": bool(rec.get("verified")),
            "lower_bound": rec.get("lower_bound_total"), "wall_s": None, "error": ""}


def legacy_stgcs_record(rec: dict) -> dict:
    """A record of the retired ``bench/bench_stgcs.py`` runner (flat: planner, map, n, seed, status,
    verified, runtime_s, time_limit, sum_of_costs) in this module's shape; its ST-GCS sum of costs
    goes to ``metrics["stgcs_sum_of_costs"]``."""
    metrics = {"stgcs_sum_of_costs": rec["sum_of_costs"]} if rec.get("sum_of_costs") is not None else {}
    m, tl = rec["map"], rec.get("time_limit")
    return {"key": f"legacy-stgcs-{m}-{rec['n']}-{rec['seed']}-{rec['planner']}-{tl}",
            "run": {"source": f"stgcs:{m}", "kind": "stgcs", "scenario_ref": m, "n": rec["n"], "seed": rec["seed"],
                    "planner": rec["planner"], "label": rec["planner"], "params": {}, "time_limit": tl},
            "result": {"status": rec.get("status", "error"), "runtime_s": rec.get("runtime_s"), "metrics": metrics,
                       "message": rec.get("message", ""), "stats": rec.get("stats") or {}},
            "success": bool(rec.get("verified")), "geometric": bool(rec.get("verified")), "lower_bound": None,
            "wall_s": rec.get("wall_s"), "error": "",
            "env": {"host": rec.get("machine"), "commit": rec.get("commit"), "date": rec.get("date")}}


def load_runs(files) -> list[dict]:
    """The records of runs files (a later file's record of a run replaces an earlier one); records of
    the retired ``bench_multi.py`` and ``bench_stgcs.py`` runners are read too (:func:`legacy_record`,
    :func:`legacy_stgcs_record`), ``not_run`` placeholders skipped."""
    import json

    from ..errors import ParameterError

    by_key = {}
    for f in files:
        if not Path(f).is_file():
            raise ParameterError(f"runs: no such file {str(f)!r}")
        with open(f) as fh:
            first = fh.readline()
        try:
            head = json.loads(first) if first.strip() else {}
        except json.JSONDecodeError:
            head = {}
        flat = isinstance(head, dict) and "key" not in head
        convert = legacy_record if flat and "env" in head else legacy_stgcs_record if flat and "map" in head else None
        if convert is not None:
            for line in Path(f).read_text().splitlines():
                if line.strip():
                    rec = json.loads(line)
                    if rec.get("status") != "not_run":
                        rec = convert(rec)
                        by_key[rec["key"]] = rec
            continue
        for rec in read_records(f):
            by_key[rec["key"]] = rec
    return list(by_key.values())

