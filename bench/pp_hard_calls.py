"""Time the hardest low-level calls of prioritized planning in a crowd, under cBOT parameter variants.

PPcBOT is run on one scenario (default ``make_env("cross-hall", 50, 0)``)
with cBOT's defaults until its first failed low-level call; every call's
robot, constraints and seed are recorded. The last ``--calls`` calls (the
failed one and those before it, the robots planned last, among the most
moving footprints) are then replanned alone, ``--seeds`` seeds each, with a
``--budget`` per call, once per variant (a JSON dict of cBOT parameters
merged over the team's large-team low level). Prints, per call and variant,
how many seeds succeeded within the budget and their median time.

Usage::

    python bench/pp_hard_calls.py --variants '{}' '{"lead.weight": 4.0}' \\
        '{"lead.weight": 4.0, "window.lookahead_time": 3.0}' --calls 2 --seeds 8 --budget 3
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


class _Stop(Exception):
    pass


def record_calls(env: str, n: int, seed: int, time_limit: float):
    """(scenario, calls): the low-level calls of one PPcBOT solve up to and including its first failure."""
    import stlplan.planners.team as pp
    from stlplan.envs import make_env
    from stlplan.planners import make_planner

    sc = make_env(env, n, seed=seed)
    calls = []
    orig = pp.Team.plan

    def plan(team, r, cons, s, **kw):
        lp = orig(team, r, cons, s, **kw)
        calls.append((r, list(cons), s, bool(lp)))
        if not lp:
            raise _Stop
        return lp

    pp.Team.plan = plan
    try:
        make_planner("ppcbot").solve(sc, seed=0, time_limit=time_limit)
    except _Stop:
        pass
    finally:
        pp.Team.plan = orig
    return sc, calls


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", default="cross-hall:50:0", help="env:n:seed")
    ap.add_argument("--variants", nargs="+", default=["{}"], help="JSON dicts of cBOT parameters")
    ap.add_argument("--calls", type=int, default=2, help="how many of the last calls to replan")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--budget", type=float, default=3.0, help="seconds per call")
    a = ap.parse_args(argv)
    from threadpoolctl import threadpool_limits

    from stlplan.planners import warm_up
    from stlplan.planners import Deadline
    from stlplan.planners.team import Team, team_low_level

    env, n, seed = a.case.split(":")
    warm_up()
    with threadpool_limits(1):
        sc, calls = record_calls(env, int(n), int(seed), 120.0)
        print(f"{a.case}: {len(calls)} calls recorded, the last {'failed' if not calls[-1][3] else 'succeeded'}")
        print("| call (robot, constraints) | " + " | ".join(a.variants) + " |")
        print("|---|" + "---|" * len(a.variants))
        for r, cons, s, _ in calls[-a.calls:]:
            cells = []
            for v in a.variants:
                low = team_low_level("cbot", json.loads(v), len(sc.robots), 4)
                times = []
                for k in range(a.seeds):
                    team = Team(sc, low, Deadline(a.budget), a.budget)
                    t0 = time.perf_counter()
                    lp = team.plan(r, cons, s + k)
                    if lp:
                        times.append(time.perf_counter() - t0)
                med = f", median {np.median(times):.2f} s" if times else ""
                cells.append(f"{len(times)}/{a.seeds}{med}")
            print(f"| {sc.robots[r].name} ({len(cons)}) | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
