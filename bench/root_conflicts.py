"""Conflicts of K-CBS roots (every robot planned alone), per robot: what ``crowd_conflicts`` reads.

STL-KCBS / K-CBS (``avoid="auto"``) replan a root with more than
``crowd_conflicts`` conflicts per robot with avoidance. This prints, per
case, the plain root's conflicts (STL monitors' detection, as STL-KCBS),
the robot pairs in conflict and the conflicts per robot.

Usage::

    python bench/root_conflicts.py --cases cross-hall:50:0,bugtrap:50:0,empty:50:0
"""

from __future__ import annotations

import argparse
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", required=True, help="comma-separated env:n:seed")
    ap.add_argument("--low-level", default="cbot")
    a = ap.parse_args(argv)

    from stlplan.conflicts import detect_conflicts
    from stlplan.envs import make_env
    from stlplan.gp import single_threaded_blas
    from stlplan.planners import warm_up
    from stlplan.planners import Deadline, derive_seed
    from stlplan.planners.kcbs_params import KCBSParams
    from stlplan.planners.team import Team, team_low_level

    warm_up()
    print("| case | root (s) | conflicts | pairs | per robot |\n|---|---|---|---|---|")
    for case in a.cases.split(","):
        env, n, seed = case.split(":")
        sc = make_env(env, int(n), int(seed))
        low = team_low_level(a.low_level, {}, len(sc.robots), KCBSParams.small_team)
        team = Team(sc, low, Deadline(600.0), KCBSParams.low_level_time)
        t = time.perf_counter()
        with single_threaded_blas():
            plans = [team.plan(r, (), derive_seed(int(seed), 0, 0, r)) for r in range(len(sc.robots))]
        t = time.perf_counter() - t
        if not all(plans):
            print(f"| {case} | {t:.2f} | a robot could not be planned alone | | |")
            continue
        cs = detect_conflicts(sc, plans, mode="stl")
        pairs = {(c.i, c.j) for c in cs}
        print(f"| {case} | {t:.2f} | {len(cs)} | {len(pairs)} | {len(cs) / len(sc.robots):.2f} |", flush=True)


if __name__ == "__main__":
    main()
