"""Per-phase time of one solve (docs/decisions/034-scale.md): root, low-level calls, detection, common grid,
shortening, verification; peak RSS; optionally a pyinstrument profile (``pyi``) or tracemalloc (``mem``).

Usage: ``PYTHONPATH=$PWD python bench/scale_phases.py ENV N SEED PLANNER TIME_LIMIT [PARAMS_JSON] [pyi|mem]``
(prints one JSON line; the profile goes to standard error). ``STLPLAN_CLOCK=process`` for CPU seconds.
"""
import sys, time, json, resource, tracemalloc
from stlplan.envs import make_env
from stlplan.planners import make_planner
from stlplan.gp import single_threaded_blas
from stlplan.verify import verify
import stlplan.planners.team as team_mod, stlplan.planners.kcbs as kcbs, stlplan.planners.shorten as sh
env, n, seed, pl, tl = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], float(sys.argv[5])
params = json.loads(sys.argv[6]) if len(sys.argv) > 6 and sys.argv[6] else {}
prof = len(sys.argv) > 7 and sys.argv[7]
T = {}
def wrap(obj, name, key):
    f = getattr(obj, name)
    def g(*a, **k):
        t0 = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            T[key] = T.get(key, 0.0) + time.perf_counter() - t0
    setattr(obj, name, g)
wrap(team_mod.Team, "plan", "low_level")
wrap(kcbs._Search, "_root", "root")
wrap(kcbs, "shorten_if_large", "shorten")
import stlplan.planners.prioritized as pp
if hasattr(pp, "shorten_if_large"): wrap(pp, "shorten_if_large", "shorten")
wrap(kcbs, "detect_conflicts", "detect")
wrap(kcbs, "common_grid", "grid")
sc = make_env(env, n, seed)
p = make_planner(pl, **params)
p.startup(sc)
if prof == "mem":
    tracemalloc.start()
if prof == "pyi":
    from pyinstrument import Profiler
    P = Profiler(interval=0.002); P.start()
t0 = time.perf_counter()
with single_threaded_blas():
    r = p.solve(sc, seed=seed, time_limit=tl)
ts = time.perf_counter() - t0
if prof == "pyi":
    P.stop()
peak = None
if prof == "mem":
    cur, peak = tracemalloc.get_traced_memory(); snap = tracemalloc.take_snapshot(); tracemalloc.stop()
    for s in snap.statistics("lineno")[:15]: print(s, file=sys.stderr)
t1 = time.perf_counter(); rep = verify(sc, r); T["verify"] = time.perf_counter() - t1
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
st = {k: v for k, v in r.stats.items() if isinstance(v, (int, float))}
print(json.dumps(dict(env=env, n=n, seed=seed, planner=pl, params=params, status=str(r.status), runtime=r.runtime_s, solve_wall=ts,
  success=rep.success, length=r.metrics.get("path_length_total"), rss_mb=rss, tracemalloc_peak_mb=peak and peak/2**20,
  phases={k: round(v, 3) for k, v in T.items()}, stats=st, msg=r.message[:200]), default=str))
if prof == "pyi":
    print(P.output_text(show_all=False), file=sys.stderr)
