"""Time of one conflict-tree node's detection (the common grid of all plans and the conflicts involving one
robot), of the grid alone and of a full detection [ms], on the plain plans of every robot alone (seed 0),
cached in a pickle so that two codes see the same plans; ``sig`` fingerprints the conflicts found.

Usage: ``PYTHONPATH=<code> python bench/scale_detect.py ENV N`` once per code (docs/decisions/034-scale.md).
"""
import json
import os
import pickle
import sys
import time
import numpy as np
from stlplan.envs import make_env
from stlplan.conflicts import detect_conflicts, common_grid
env, n = sys.argv[1], int(sys.argv[2])
import tempfile
f = os.path.join(tempfile.gettempdir(), f"stlplan_scale_plans_{env}_{n}.pkl")
sc = make_env(env, n, 0)
if not os.path.exists(f):
    from stlplan.planners import make_planner
    low = make_planner("cbot")
    plans = [low.plan(r, sc, seed=k) for k, r in enumerate(sc.robots)]
    pickle.dump([(p.t, p.states) for p in plans], open(f, "wb"))
tr = [(t, s[:, :2]) for t, s in pickle.load(open(f, "rb"))]
res = {}
for name, fn in (("grid", lambda k: common_grid(tr, sc.dt)),
                 ("node", lambda k: detect_conflicts(sc, mode="stl", grid=common_grid(tr, sc.dt), involving={k})),
                 ("full", lambda k: detect_conflicts(sc, mode="stl", grid=common_grid(tr, sc.dt)))):
    reps = 3 if name == "full" else 30
    fn(0)
    t0 = time.perf_counter()
    outs = [fn(k % n) for k in range(reps)]
    res[name] = (time.perf_counter() - t0) / reps
full = detect_conflicts(sc, mode="stl", grid=common_grid(tr, sc.dt))
one = [detect_conflicts(sc, mode="stl", grid=common_grid(tr, sc.dt), involving={k}) for k in range(0, n, 7)]
print(json.dumps(dict(path=os.environ.get("PYTHONPATH", ""), env=env, n=n, conflicts=len(full), sig=hash(tuple((c.i, c.j, c.t_s, c.t_e, c.robustness) for c in full + sum(one, []))), **{k: round(v * 1e3, 2) for k, v in res.items()})))
