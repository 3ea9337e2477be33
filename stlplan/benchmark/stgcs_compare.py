"""Runs on the ST-GCS benchmark (Tang et al. 2025) beside its published results and the original code.

The ST-GCS paper's instances (:func:`stlplan.importers.load_stgcs`: three
maps, 1-10 robots, 12 instances each) come with two references in the
ST-GCS data folder (:func:`stlplan.importers.stgcs_data_dir`):

- ``results.json``: the published results (MOSEK, the authors' machine,
  150 s limit): per map, method and team size, the cost of each instance
  (``None`` where it failed) and its runtime;
- ``original_drake_clarabel_here.jsonl`` (optional): the original code run
  on this project's kind of machine with Clarabel instead of MOSEK.

:func:`stgcs_markdown` puts a runs file's ST-GCS runs beside both: per
planner (label) and cell (map, team size), verified successes against the
published ones, the sum of costs (ST-GCS's: per robot, arrival time minus
start time) on the instances both solved and its ratio, and mean runtimes;
for the runs of the original-code instances, the runtime ratio per
instance. ``stlplan bench report`` writes it as ``stgcs.md`` when the runs
include ST-GCS instances.
"""

from __future__ import annotations

import json
import math
import statistics
from functools import lru_cache
from pathlib import Path

__all__ = ["PUBLISHED_METHOD", "published_instance", "stgcs_markdown", "stgcs_sum_of_costs"]

#: our planner -> the published methods it reproduces (``results.json``'s names), the first one a map
#: has is used (ST-RRT*: the plain variant where published, simple2d, else the "-C" one)
PUBLISHED_METHOD = {"pbs-stgcs": ("PBS+STGCS",), "sp-stgcs": ("SP+STGCS",), "rp-stgcs": ("PP+STGCS",),
                    "sp-strrtstar": ("SP+ST-RRTStar", "SP+ST-RRTStar-C")}
_MAPS = ("empty2d", "simple2d", "complex2d")


@lru_cache(maxsize=4)
def _published_file(path: str) -> dict:
    with open(path) as f:
        return json.load(f)["results"]


def _published(data_dir: Path) -> dict:
    return _published_file(str(Path(data_dir) / "results.json"))


def _original_here(data_dir: Path) -> dict:
    """(map, n, seed) -> the original code's record run here with Clarabel ({} where not shipped)."""
    p = data_dir / "original_drake_clarabel_here.jsonl"
    out = {}
    if p.is_file():
        for line in p.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                out[(r["map"], int(r["n"]), int(r["seed"]))] = r
    return out


@lru_cache(maxsize=4096)
def _instance(map_name: str, n: int, seed: int, data_dir: str) -> tuple[int, tuple[tuple[str, float], ...]]:
    """The instance's index in its (map, n) list (that of ``costs_per_instance``) and its robots' start
    times, from :func:`stlplan.importers.load_stgcs` (built once per instance)."""
    from ..importers import load_stgcs

    sc = load_stgcs(map_name, int(n), int(seed), data_dir=data_dir)
    return int(sc.meta["stgcs"]["index"]), tuple((r.name, float(r.start_time)) for r in sc.robots)


def _method(planner: str, published_map: dict) -> str | None:
    """The published method a map has for ``planner`` (the first of :data:`PUBLISHED_METHOD`'s)."""
    return next((x for x in PUBLISHED_METHOD.get(planner, ()) if x in published_map), None)


def published_instance(planner: str, map_name: str, n: int, seed: int,
                       data_dir: str | Path | None = None) -> tuple[str | None, float | None, float | None]:
    """The published result of ``planner``'s method on one instance: ``(method, sum of costs [s] or
    None where it failed, runtime [s] or None)``; ``(None, None, None)`` for a planner or cell that was
    not published."""
    from ..importers import stgcs_data_dir

    ddir = stgcs_data_dir(data_dir)
    pub = _published(ddir).get(map_name, {})
    method = _method(planner, pub)
    cell = pub.get(method, {}).get(str(n)) if method else None
    if cell is None:
        return method, None, None
    k = _instance(map_name, n, seed, str(ddir))[0]
    c = cell["costs_per_instance"][k]
    return method, (float(sum(c)) if c else None), float(cell["runtime_s_all"][k])


def stgcs_sum_of_costs(rec: dict, data_dir: Path | None = None) -> float | None:
    """ST-GCS's sum of costs of a verified run: per robot, arrival time minus start time [s] (the
    instance's start times); ``None`` for a run that was not verified."""
    if not rec.get("success"):
        return None
    m = (rec.get("result") or {}).get("metrics") or {}
    if "stgcs_sum_of_costs" in m:  # records of the retired bench_stgcs.py runner carry it
        return float(m["stgcs_sum_of_costs"])
    arrival = m.get("arrival")
    if not isinstance(arrival, dict):
        return None
    from ..importers import stgcs_data_dir

    run = rec["run"]
    start = _instance(run["scenario_ref"], int(run["n"]), int(run["seed"]), str(stgcs_data_dir(data_dir)))[1]
    return float(sum(float(arrival[name]) - t0 for name, t0 in start))


def _fmt(x, d=2) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{d}f}"


def stgcs_markdown(records: list[dict], data_dir: str | Path | None = None) -> str | None:
    """The ST-GCS runs of ``records`` beside the published results (markdown); ``None`` when there
    are no ST-GCS runs. Without the ST-GCS data folder the text says so instead of a table."""
    runs = [r for r in records if (r.get("run") or {}).get("kind") == "stgcs"]
    if not runs:
        return None
    from ..errors import StlplanError
    from ..importers import stgcs_data_dir

    try:
        ddir = stgcs_data_dir(data_dir)
        pub = _published(ddir)
    except (StlplanError, OSError) as e:
        return f"# ST-GCS benchmark\n\n{len(runs)} runs; the published results were not found ({e}).\n"
    orig = _original_here(ddir)
    lines = ["# ST-GCS benchmark: these runs beside the published results\n",
             "Success: verified by `stlplan.verify` (ours) and as published (theirs: MOSEK, the authors' "
             "machine, 150 s). Sum of costs (SoC): per robot arrival time - start time, summed; the means "
             "and their ratio are over the instances both solved. Runtime: mean over the solved instances.\n"]
    by: dict[tuple, list] = {}
    for r in runs:
        run = r["run"]
        by.setdefault((run.get("label") or run["planner"], run["planner"], run["time_limit"]), []).append(r)
    for (label, planner, tl), rs in sorted(by.items(), key=lambda kv: (kv[0][0], kv[0][2] or 0)):
        methods = PUBLISHED_METHOD.get(planner)
        lines.append(f"\n## {label} (limit {tl:g} s per instance) vs "
                     f"{' or '.join(methods) if methods else 'no published method'}\n")
        if methods is None:
            continue
        lines.append("| map | n | instances | success ours | success theirs | SoC ours | SoC theirs | SoC ratio "
                     "| both | runtime ours [s] | runtime theirs [s] |")
        lines.append("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        cells: dict[tuple, list] = {}
        for r in rs:
            cells.setdefault((r["run"]["scenario_ref"], int(r["run"]["n"])), []).append(r)
        for (m, n), cs in sorted(cells.items(), key=lambda kv: (_MAPS.index(kv[0][0]), kv[0][1])):
            method = _method(planner, pub.get(m, {}))
            P = pub.get(m, {}).get(method, {}).get(str(n)) if method else None
            if P is None:
                continue
            idx = [_instance(m, n, int(r["run"]["seed"]), str(ddir))[0] for r in cs]
            costs_t, rt_t = P["costs_per_instance"], P["runtime_s_all"]
            soc = [stgcs_sum_of_costs(r, ddir) for r in cs]
            ok = [k for k, r in enumerate(cs) if r.get("success")]
            ok_t = [k for k in range(len(cs)) if idx[k] is not None and costs_t[idx[k]]]
            both = [k for k in ok if k in ok_t and soc[k] is not None]
            soc_o = statistics.mean(soc[k] for k in both) if both else None
            soc_t = statistics.mean(sum(costs_t[idx[k]]) for k in both) if both else None
            ratio = statistics.mean(soc[k] / sum(costs_t[idx[k]]) for k in both) if both else None
            rto = statistics.mean(cs[k]["result"]["runtime_s"] for k in ok) if ok else None
            rtt = statistics.mean(rt_t[idx[k]] for k in ok_t) if ok_t else None
            lines.append(f"| {m} | {n} | {len(cs)} | {len(ok)}/{len(cs)} | {len(ok_t)}/{len(cs)} | {_fmt(soc_o)} | "
                         f"{_fmt(soc_t)} | {_fmt(ratio, 3)} | {len(both)} | {_fmt(rto)} | {_fmt(rtt)} |")
        pairs = [(r, orig[(r["run"]["scenario_ref"], int(r["run"]["n"]), int(r["run"]["seed"]))]) for r in rs
                 if (r["run"]["scenario_ref"], int(r["run"]["n"]), int(r["run"]["seed"])) in orig]
        if planner == "pbs-stgcs" and pairs:
            lines.append(f"\n### {label} vs the original code run with Clarabel on this kind of machine\n")
            lines.append("| map | n | seed | ours | original | ours [s] | original [s] | ratio | SoC ours | SoC orig |")
            lines.append("|---|---:|---:|---|---|---:|---:|---:|---:|---:|")
            ratios = []
            for r, c in sorted(pairs, key=lambda rc: (_MAPS.index(rc[0]["run"]["scenario_ref"]), rc[0]["run"]["n"],
                                                       rc[0]["run"]["seed"])):
                t_o = r["result"].get("runtime_s")
                ratio = t_o / c["runtime_s"] if t_o is not None and c["runtime_s"] > 0 else math.nan
                if r.get("success") and c["success"]:
                    ratios.append(ratio)
                lines.append(f"| {r['run']['scenario_ref']} | {r['run']['n']} | {r['run']['seed']} | "
                             f"{'ok' if r.get('success') else r['result'].get('status')} | "
                             f"{'ok' if c['success'] else 'fail'} | {_fmt(t_o)} | {c['runtime_s']:.2f} | "
                             f"{_fmt(ratio, 3)} | {_fmt(stgcs_sum_of_costs(r, ddir))} | "
                             f"{_fmt(c.get('sum_of_costs'))} |")
            if ratios:
                faster = sum(x < 1.0 for x in ratios)
                gm = math.exp(statistics.mean(math.log(max(x, 1e-9)) for x in ratios))
                lines.append(f"\nBoth solved: {len(ratios)}; ours faster on {faster}; runtime ratio ours/original "
                             f"median {statistics.median(ratios):.3f}, geometric mean {gm:.3f}.")
    return "\n".join(lines) + "\n"
