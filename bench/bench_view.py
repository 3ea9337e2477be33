"""The HTML viewer's size, write time and frame times (issue 23; docs/decisions/031).

For plans of 1, 12 and 50 robots (STLcBOT on the empty map, the forest, the empty map; one seed each),
and the 12-robot plan next to its smoothed version with 50 executed runs around it (a runs file made
here: the plan plus 3 cm noise every 0.1 s, in the ``stlplan.simruns/1`` shape):

- ``write``: :func:`stlplan.view.write_html` in this process, median and max of ``--repeats`` calls
  (the scenario and results loaded already), with and without the verifier's verdict;
- ``cli``: ``stlplan view`` as a user runs it, the whole process's wall time (imports included);
- ``bytes``: the file's size;
- ``frames`` (when ``/usr/bin/chromium``, ``/usr/bin/chromedriver`` and selenium are there): the page
  in headless Chromium, the slider stepped through 61 times (each frame read back, so drawn), then 2 s
  of playing at 10x; apart, the page's layout at load (its static layers and trail keyframes drawn)
  and the first frame after it. ``--screenshot FILE`` saves the page of the
  12-robot comparison at t = 21 s.

Usage::

    python bench/bench_view.py [--repeats 5] [--out bench/data/view.json] [--screenshot docs/viewer.png]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
CASES = (("empty", 1, 0), ("forest", 12, 3), ("empty", 50, 0))
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _runs_file(sc, res, path: Path, n: int = 50, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    runs = []
    for _ in range(n):
        trajs = {}
        for tr in res.trajectories:
            t = np.arange(0.0, tr.t[-1] + 1e-9, 0.1)
            trajs[tr.robot] = {"t": np.round(t, 3).tolist(),
                               "x": np.round(np.interp(t, tr.t, tr.x) + rng.normal(0, 0.03, len(t)), 4).tolist(),
                               "y": np.round(np.interp(t, tr.t, tr.y) + rng.normal(0, 0.03, len(t)), 4).tolist()}
        runs.append({"trajectories": trajs})
    path.write_text(json.dumps({"format": "stlplan.simruns/1", "result": "r.json", "runs": runs}))


def _browser(size: str):
    if not (os.path.exists("/usr/bin/chromium") and os.path.exists("/usr/bin/chromedriver")):
        return None
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        return None
    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    for a in FLAGS + [f"--user-data-dir={tempfile.mkdtemp(prefix='bench-view-')}", f"--window-size={size}"]:
        opts.add_argument(a)
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)


def _frames(drv, page: Path) -> dict:
    t0 = time.perf_counter()
    drv.get(page.resolve().as_uri())
    load_s = time.perf_counter() - t0
    first = drv.execute_script("return stlplanView.frameStats()")
    step = drv.execute_script(
        "stlplanView.setFlush(true); stlplanView.resetStats(); var s = document.getElementById('time');"
        "var T = stlplanView.state().t_end;"
        "for (var k = 0; k <= 60; k++) { s.value = String(T * k / 60); s.dispatchEvent(new Event('input')); }"
        "return stlplanView.frameStats();")
    drv.execute_script("stlplanView.setFlush(false); stlplanView.resetStats(); var s = document.getElementById('speed');"
                       "s.value = '10'; s.dispatchEvent(new Event('change')); stlplanView.setTime(0);"
                       "stlplanView.play(true);")
    time.sleep(2.0)
    play = drv.execute_script("stlplanView.play(false); return stlplanView.frameStats();")
    keep = ("frames", "max_ms", "median_ms", "mean_ms")
    return {"load_s": round(load_s, 3), "layout_ms": round(first["layout_ms"], 1),
            "first_draw_ms": round(first["max_ms"], 1),
            "steps": {k: round(step[k], 2) for k in keep}, "playing": {k: round(play[k], 2) for k in keep}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--screenshot", type=Path, default=None)
    args = ap.parse_args()
    sys.path.insert(0, str(REPO))
    from stlplan.envs import make_env
    from stlplan.planners import make_planner
    from stlplan.result import save_result
    from stlplan.scenario import save_scenario
    from stlplan.smooth import smooth
    from stlplan.view import write_html

    tmp = Path(tempfile.mkdtemp(prefix="bench-view-"))
    rows, pages = [], {}
    for env, n, seed in CASES:
        sc = make_env(env, n, seed)
        res = make_planner("stlcbot").solve(sc, seed=0, time_limit=60)
        assert res, res.message
        d = tmp / f"{env}{n}"
        d.mkdir()
        save_scenario(sc, d / "s.json")
        save_result(res, d / "r.json")
        cases = [("plan", [d / "r.json"], None)]
        if n == 12:
            sm = smooth(sc, res)
            save_result(sm, d / "r_smooth.json")
            _runs_file(sc, res, d / "runs.json")
            cases.append(("plan + smoothed + 50 runs", [d / "r.json", d / "r_smooth.json"], [d / "runs.json"]))
        for what, results, runs in cases:
            out = d / ("view.html" if runs is None else "compare.html")
            times = {}
            for verify in (False, True):
                ts = []
                for _ in range(args.repeats):
                    t0 = time.perf_counter()
                    info = write_html(sc, results, out, runs=runs, verify=verify)
                    ts.append(time.perf_counter() - t0)
                times["verify" if verify else "plain"] = (statistics.median(ts), max(ts))
            write_html(sc, results, out, runs=runs)
            cli = []
            argv = [sys.executable, "-m", "stlplan", "view", str(d / "s.json"), *map(str, results), "-o", str(out)]
            for r in runs or []:
                argv += ["--runs", str(r)]
            for _ in range(3):
                t0 = time.perf_counter()
                subprocess.run(argv, check=True, capture_output=True, env={**os.environ, "PYTHONPATH": str(REPO)})
                cli.append(time.perf_counter() - t0)
            makespan = max(tr.duration for tr in res.trajectories)
            rows.append({"case": f"{env}, {n} robots", "what": what, "makespan_s": round(makespan, 1),
                         "bytes": info["bytes"], "write_s": round(times["plain"][0], 3),
                         "write_max_s": round(times["plain"][1], 3), "write_verify_s": round(times["verify"][0], 3),
                         "cli_s": round(statistics.median(cli), 3)})
            pages[(n, what)] = out
            print(json.dumps(rows[-1]), flush=True)
    drv = _browser("1500,1480")
    if drv is not None:
        try:
            for row, key in zip(rows, pages):
                row["frames"] = _frames(drv, pages[key])
                print(row["case"], row["what"], json.dumps(row["frames"]), flush=True)
            if args.screenshot is not None:
                drv.get(pages[(12, "plan + smoothed + 50 runs")].resolve().as_uri())
                drv.execute_script("var s = document.getElementById('time'); s.value = '21';"
                                   "s.dispatchEvent(new Event('input'));")
                drv.save_screenshot(str(args.screenshot))
                try:  # a palette PNG: a quarter of the size, the same picture to a person
                    from PIL import Image

                    Image.open(args.screenshot).convert("RGB").quantize(colors=128).save(args.screenshot, optimize=True)
                except ImportError:
                    pass
                print(f"screenshot {args.screenshot}: {args.screenshot.stat().st_size} bytes")
        finally:
            drv.quit()
    else:
        print("no headless Chromium (apt-get install chromium chromium-driver) or selenium: no frame times")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"machine": f"{platform.machine()}, {os.cpu_count()} cores, "
                                                   f"Python {platform.python_version()}",
                                        "load": os.getloadavg(), "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
