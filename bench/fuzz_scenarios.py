"""Randomized scenarios over every feature of the scenario format, solved by every planner.

Each seed draws one scenario: random bounds anywhere in the plane, box,
circle and polygon obstacles, moving circles, 1-5 robots (``--large``: 4-12
on bigger maps) with box or disc footprints, random headings, unicycle
limits or single-integrator robots (2- or inf-norm), optional start times,
time steps 0.05-0.2 s, horizons off the time grid, epsilon 0-0.05, and now
and then a spec (a reach-by deadline, an avoided box, a waypoint to visit in a
window, a pairwise distance).
Scenarios the format's semantic checks refuse are counted and skipped.
Every planner solves every kept scenario under ``--time-limit``; the
verifier checks every result. Printed: any crash, any ``error`` result,
any ``solved`` that the verifier does not confirm, any run that overran its
limit by more than 1.5 s, then a table of outcomes per planner.

A ``solved`` that does not verify for the spec alone is expected where the
spec has parts no planner enforces (reported as "monitored only" in the
result's message): it is listed but not counted as a defect.

Usage::

    python bench/fuzz_scenarios.py --seeds 0-40 --time-limit 4
    python bench/fuzz_scenarios.py --seeds 100-125 --large --planners stlcbot,kcbot --time-limit 8
"""

from __future__ import annotations

import argparse
import json
import math
import time
import traceback

import numpy as np

PLANNERS = ["cbot", "rrt", "stlcbot", "kcbot", "ppcbot", "stlrrt", "krrt", "pprrt"]


def random_scenario(seed: int, large: bool = False) -> dict:
    """One scenario document (``stlplan.scenario/1``) drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    lo, hi = (8, 20) if large else (4, 12)
    W, H = rng.uniform(lo, hi, 2)
    x0, y0 = rng.uniform(-10, 10, 2)

    def inside(a=0.1, b=0.9):
        return [float(x0 + rng.uniform(a, b) * W), float(y0 + rng.uniform(a, b) * H)]

    obstacles = []
    for _ in range(int(rng.integers(0, 12 if large else 5))):
        c = inside(0.2, 0.8)
        kind = rng.choice(["box", "circle", "polygon"])
        if kind == "box":
            obstacles.append({"type": "box", "center": c, "size": rng.uniform(0.2, 1.2, 2).tolist()})
        elif kind == "circle":
            obstacles.append({"type": "circle", "center": c, "radius": float(rng.uniform(0.1, 0.6))})
        else:
            ang = np.sort(rng.uniform(0, 2 * np.pi, int(rng.integers(3, 7))))
            r = rng.uniform(0.2, 0.7)
            obstacles.append({"type": "polygon",
                              "vertices": [[c[0] + r * math.cos(a), c[1] + r * math.sin(a)] for a in ang]})
    moving = []
    for _ in range(int(rng.integers(0, 3))):
        t0 = float(rng.uniform(0, 3))
        moving.append({"type": "circle", "radius": float(rng.uniform(0.1, 0.3)),
                       "waypoints": [[t0, inside()], [t0 + float(rng.uniform(2, 10)), inside()]]})
    n = int(rng.integers(4, 13)) if large else int(rng.integers(1, 6))
    model = str(rng.choice(["unicycle", "unicycle", "single_integrator"]))
    robots = []
    for i in range(n):
        start = inside(0.05, 0.95)
        if rng.random() < 0.5:
            start.append(float(rng.uniform(-3.14, 3.14)))
        dyn = {"model": model}
        if model == "unicycle" and rng.random() < 0.5:
            dyn.update(v_max=float(rng.uniform(0.5, 2.0)), a_max=float(rng.uniform(0.3, 2.0)))
        elif model == "single_integrator":
            dyn.update(v_max=float(rng.uniform(0.5, 2.0)), norm=str(rng.choice(["2", "inf"])))
        r = {"name": f"q{i}", "start": start, "goal": inside(0.05, 0.95), "shape": str(rng.choice(["box", "disc"])),
             "size": float(rng.uniform(0.1, 0.3)), "dynamics": dyn}
        if rng.random() < 0.3:
            r["start_time"] = float(rng.uniform(0, 3))
        robots.append(r)
    spec, u = None, rng.random()
    if u < 0.15:
        spec = f"F[0,{rng.uniform(15, 40):.1f}](reach(q0, 0.3))"
    elif u < 0.3:
        spec = (f"G[0,20](!in_box(q0, {x0 + 0.4 * W:.2f}, {y0 + 0.4 * H:.2f}, {x0 + 0.6 * W:.2f}, "
                f"{y0 + 0.6 * H:.2f}))")
    elif u < 0.4 and n >= 2:
        spec = "G[0,10](dist2(q0, q1) > 0.8)"
    elif u < 0.5:  # a waypoint to visit in a window
        a = float(rng.uniform(0, 10))
        wx, wy = inside(0.2, 0.8)
        spec = f"F[{a:.1f},{a + rng.uniform(15, 30):.1f}](dist_point(q0, {wx:.2f}, {wy:.2f}) < 0.4)"
    return {"format": "stlplan.scenario/1", "name": f"fuzz-{seed}", "bounds": [x0, y0, x0 + W, y0 + H],
            "obstacles": obstacles, "dynamic_obstacles": moving, "robots": robots,
            "dt": float(rng.choice([0.05, 0.1, 0.2])), "horizon": float(rng.uniform(30, 90)),
            "goal_radius": float(rng.uniform(0.15, 0.5)), "epsilon": float(rng.choice([0.0, 0.02, 0.05])),
            "spec": spec}


def main(argv=None) -> int:
    from stlplan.errors import ScenarioError
    from stlplan.gp import single_threaded_blas
    from stlplan.planners import make_planner, warm_up
    from stlplan.scenario import scenario_from_dict
    from stlplan.verify import verify

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="0-40", help="range a-b (b excluded)")
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--time-limit", type=float, default=4.0)
    ap.add_argument("--large", action="store_true", help="4-12 robots on 8-20 m maps")
    ap.add_argument("--params", default="{}", help="JSON dict of parameters for every planner, e.g. "
                    "'{\"low_level_params\": {\"crowd_min\": 1}}' (cBOT's crowd settings in every call)")
    a = ap.parse_args(argv)
    params = json.loads(a.params)
    k0, k1 = map(int, a.seeds.split("-"))
    planners = a.planners.split(",")
    warm_up()
    outcomes: dict[str, dict[str, int]] = {p: {} for p in planners}
    refused = defects = 0
    for k in range(k0, k1):
        doc = random_scenario(k, a.large)
        try:
            sc = scenario_from_dict(doc)
        except ScenarioError:
            refused += 1
            continue
        for p in planners:
            if p in ("cbot", "rrt") and len(sc.robots) > 1:
                continue
            t0 = time.perf_counter()
            try:
                with single_threaded_blas():
                    res = make_planner(p, **params).solve(sc, seed=k, time_limit=a.time_limit)
                rep = verify(sc, res)
            except Exception as e:  # a defect: planners and verifier must not raise
                defects += 1
                print(f"CRASH seed={k} {p}: {type(e).__name__}: {e}")
                traceback.print_exc()
                continue
            wall = time.perf_counter() - t0
            st = res.status.value
            key = "verified" if rep.success else st
            if st == "solved" and not rep.success:
                failed = rep.failed_checks()
                spec_only = failed == ["spec"] and "monitored only" in res.message
                key = "solved, spec not met (monitored only)" if spec_only else "solved, NOT verified"
                if not spec_only:
                    defects += 1
                print(f"{'note' if spec_only else 'UNVERIFIED'} seed={k} {p}: {failed} {rep.problems[:2]}")
            if st == "error":
                defects += 1
                print(f"ERROR seed={k} {p}: {res.message[:200]}")
            if wall > a.time_limit + 1.5:
                defects += 1
                print(f"LATE seed={k} {p}: {wall:.2f} s for a {a.time_limit:g} s limit ({st})")
            outcomes[p][key] = outcomes[p].get(key, 0) + 1
    keys = sorted({k for o in outcomes.values() for k in o})
    print(f"\nseeds {a.seeds}{' (large)' if a.large else ''}, {a.time_limit:g} s, {refused} scenarios refused "
          f"by the format's checks; defects: {defects}\n")
    print("| planner | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    for p in planners:
        print(f"| {p} | " + " | ".join(str(outcomes[p].get(k, 0)) for k in keys) + " |")
    return 1 if defects else 0


if __name__ == "__main__":
    raise SystemExit(main())
