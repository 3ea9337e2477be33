"""Start-up and wall time of the command line (issue 16; docs/decisions/020 and 021).

Measures, each in new processes as a user runs them:

- ``warm``: ``stlplan solve`` of a 2-robot scenario of each map (STLcBOT),
  wall time of the whole process, its ``runtime_s`` and ``stats.startup_s``,
  ``--repeats`` times (the compiled kernels, or numba's warm cache);
- ``fresh``: the first ``stlplan demo --no-gif`` after an install, with an
  empty numba cache: with the ahead-of-time kernels (the default install),
  and just in time (``STLPLAN_KERNELS=jit``, the path of an install without a
  C compiler), then that again on the now warm cache;
- ``build``: building the wheel (the ahead-of-time compile moved there) from
  a clean copy of the checkout, once.

``--baseline DIR`` runs the ``warm`` and ``fresh`` measurements with the
package of another checkout too (e.g. a worktree of 8752540, the commit the
issue measured), interleaved, in the same run, so the two are compared on
the same machine state. Each version gets its own numba cache.

Usage::

    python bench/bench_startup.py [--repeats 5] [--baseline /tmp/wt_8752540] [--no-build]
        [--out bench/data/startup.json]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAPS = ("empty", "cross-hall", "forest", "bugtrap")


def _run(args, env, cwd):
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "stlplan", *args], env=env, cwd=cwd, capture_output=True,
                         text=True, timeout=900)
    wall = time.perf_counter() - t
    if out.returncode != 0:
        raise RuntimeError(f"stlplan {' '.join(args)} failed ({out.returncode}): {out.stderr[-500:]}")
    return wall


def _env(pkg: Path, cache: Path, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("STLPLAN_KERNELS", "NUMBA_CACHE_DIR")}
    env["PYTHONPATH"] = str(pkg)
    env["NUMBA_CACHE_DIR"] = str(cache)
    env.update(extra)
    return env


def warm(versions: dict, repeats: int, tmp: Path) -> list[dict]:
    rows = []
    scen = {}
    first = next(iter(versions.values()))
    for m in MAPS:
        scen[m] = tmp / f"{m}.json"
        _run(["scenario", "make", "--env", m, "--robots", "2", "--seed", "0", "-o", str(scen[m])],
             _env(first, tmp / "cache-make"), tmp)
    for label, pkg in versions.items():  # fill each version's numba cache (no-op with compiled kernels)
        _run(["solve", str(scen["forest"]), "--planner", "stlcbot", "-o", str(tmp / "r.json")],
             _env(pkg, tmp / f"cache-{label}"), tmp)
    for rep in range(repeats):
        for m in MAPS:
            for label, pkg in versions.items():  # interleaved
                res = tmp / f"r-{label}.json"
                wall = _run(["solve", str(scen[m]), "--planner", "stlcbot", "--seed", "0", "--time-limit", "10",
                             "-o", str(res)], _env(pkg, tmp / f"cache-{label}"), tmp)
                r = json.loads(res.read_text())
                rows.append({"what": "warm", "version": label, "map": m, "repeat": rep, "wall_s": wall,
                             "status": r["status"], "runtime_s": r["runtime_s"],
                             "startup_s": r.get("stats", {}).get("startup_s")})
    return rows


def fresh(versions: dict, tmp: Path) -> list[dict]:
    rows = []
    for label, pkg in versions.items():
        for mode, extra in (("compiled", {}), ("jit", {"STLPLAN_KERNELS": "jit"})):
            if mode == "compiled" and label != "current":
                continue  # older versions have no compiled module
            cache = tmp / f"fresh-{label}-{mode}"
            for run in ("empty cache", "warm cache"):
                out = tmp / f"demo-{label}-{mode}"
                wall = _run(["demo", "--no-gif", "--out", str(out)], _env(pkg, cache, **extra), tmp)
                r = json.loads((out / "result.json").read_text())
                rows.append({"what": "fresh", "version": label, "kernels": mode, "run": run, "wall_s": wall,
                             "runtime_s": r["runtime_s"], "startup_s": r.get("stats", {}).get("startup_s"),
                             "length_m": r.get("metrics", {}).get("path_length_total")})
                if mode == "compiled":
                    break  # nothing is cached with the compiled module
    return rows


def build(tmp: Path) -> list[dict]:
    src = tmp / "src"
    src.mkdir()
    subprocess.run(f"git -C '{REPO}' archive HEAD | tar -x -C '{src}'", shell=True, check=True)
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w",
                          str(tmp / "wheel"), str(src)], capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - t
    if out.returncode != 0:
        raise RuntimeError(f"pip wheel failed: {out.stderr[-500:]}")
    size = sum(f.stat().st_size for f in (tmp / "wheel").glob("*.whl"))
    return [{"what": "build", "wall_s": wall, "wheel_bytes": size}]


def report(rows: list[dict]) -> None:
    w = [r for r in rows if r["what"] == "warm"]
    if w:
        print("stlplan solve, 2 robots, STLcBOT (medians over repeats)")
        print(f"{'version':10s} {'map':11s} {'wall [s]':>9s} {'runtime [s]':>12s} {'startup [s]':>12s}")
        for label in dict.fromkeys(r["version"] for r in w):
            for m in MAPS:
                g = [r for r in w if r["version"] == label and r["map"] == m]
                su = [r["startup_s"] for r in g if r["startup_s"] is not None]
                print(f"{label:10s} {m:11s} {statistics.median(r['wall_s'] for r in g):9.2f} "
                      f"{statistics.median(r['runtime_s'] for r in g):12.3f} "
                      f"{(statistics.median(su) if su else float('nan')):12.3f}")
    f = [r for r in rows if r["what"] == "fresh"]
    if f:
        print("\nstlplan demo --no-gif after an install")
        print(f"{'version':10s} {'kernels':9s} {'run':12s} {'wall [s]':>9s} {'startup [s]':>12s} {'runtime [s]':>12s}"
              f" {'length [m]':>11s}")
        for r in f:
            su = r["startup_s"]
            print(f"{r['version']:10s} {r['kernels']:9s} {r['run']:12s} {r['wall_s']:9.2f} "
                  f"{(su if su is not None else float('nan')):12.2f} {r['runtime_s']:12.3f} {r['length_m']:11.3f}")
    for r in rows:
        if r["what"] == "build":
            print(f"\nwheel build (pip wheel, the ahead-of-time compile): {r['wall_s']:.1f} s, "
                  f"{r['wheel_bytes'] / 1e6:.2f} MB")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--baseline", type=Path, help="another checkout's root, measured alongside")
    ap.add_argument("--no-build", action="store_true")
    ap.add_argument("--out", type=Path, help="write the rows as JSON")
    a = ap.parse_args(argv)
    versions = {"current": REPO}
    if a.baseline is not None:
        versions["baseline"] = a.baseline.resolve()
    tmp = Path(tempfile.mkdtemp(prefix="stlplan-startup-"))
    try:
        rows = warm(versions, a.repeats, tmp) + fresh(versions, tmp) + ([] if a.no_build else build(tmp))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    meta = {"date": time.strftime("%Y-%m-%d"), "python": sys.version.split()[0], "cpus": os.cpu_count(),
            "baseline": str(a.baseline) if a.baseline else None}
    if a.out:
        a.out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    report(rows)


if __name__ == "__main__":
    main()
