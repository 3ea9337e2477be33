"""Space-time leads: the compiled bit-set kernels against plain numpy on boolean grids, on real calls.

Solves a 50-robot cross-hall with STL-KCBS (no shortening pass), records the
inputs of the leads built in cBOT calls under at least 30 moving constraints
(the crowded calls that dominate the search), then builds every recorded
lead again twice: with ``SpaceTimeLead.build`` (stlplan.kernels.lead) and
with the numpy version of the same sweeps and walks (stlplan.guide_reference,
the library's first implementation), each from empty caches, in the calls'
order (so later leads of a constraint set reuse its grid, as in the
planner). Checks that both give the same leads and prints ms per lead.

Usage: ``python bench/bench_leads.py [--env cross-hall] [--n 50] [--seed 0] [--max 400]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from stlplan import guide
from stlplan import guide_reference as ref
from stlplan.envs import make_env
from stlplan.gp import single_threaded_blas
from stlplan.planners import make_planner, warm_up


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="cross-hall")
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--min-constraints", type=int, default=30)
    ap.add_argument("--max", type=int, default=400)
    a = ap.parse_args(argv)
    warm_up()
    sc = make_env(a.env, a.n, a.seed)
    calls = []
    build = guide.SpaceTimeLead.build.__func__

    def recording(cls, scenario, robot, cons, p0, t0, **kw):
        if len(cons.items) >= a.min_constraints and len(calls) < a.max:
            calls.append((robot, cons, np.array(p0, float), t0, kw))
        return build(cls, scenario, robot, cons, p0, t0, **kw)

    guide.SpaceTimeLead.build = classmethod(recording)
    with single_threaded_blas():
        make_planner("stlcbot", **{"shorten.time": 0.0}).solve(sc, seed=a.seed, time_limit=60.0)
    guide.SpaceTimeLead.build = classmethod(build)
    sets = {id(c[1]): c[1] for c in calls}

    def clear():
        for cs in sets.values():
            cs.__dict__.pop("_lead_grids", None)

    clear()
    t = time.perf_counter()
    new = [guide.SpaceTimeLead.build(sc, r, cs, p0, t0, **kw) for r, cs, p0, t0, kw in calls]
    t_new = time.perf_counter() - t
    clear()
    t = time.perf_counter()
    old = [ref.build(sc, r, cs, p0, t0, **kw) for r, cs, p0, t0, kw in calls]
    t_old = time.perf_counter() - t
    same = sum((x is None and y is None) or (x is not None and y is not None and np.array_equal(x.t, y[0])
                                              and np.array_equal(x.xy, y[1])) for x, y in zip(new, old))
    n = len(calls)
    print(f"{n} leads of {len(sets)} constraint sets ({a.env}, {a.n} robots, seed {a.seed}; "
          f">= {a.min_constraints} constraints), identical: {same}/{n}, no lead: {sum(x is None for x in new)}")
    print("| version | ms per lead | ratio |\n|---|---:|---:|")
    print(f"| numpy, boolean grids | {1e3 * t_old / n:.2f} | 1.0x |")
    print(f"| compiled, bit sets | {1e3 * t_new / n:.2f} | {t_old / t_new:.1f}x |")
    return 0 if same == n else 1


if __name__ == "__main__":
    raise SystemExit(main())
