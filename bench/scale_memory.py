"""Where the memory of an STL-KCBS solve is (docs/decisions/034-scale.md): the plans, branch constraints and
node containers of every constraint-tree node generated, the common grid, the detector's peak
(tracemalloc), and the detector's time on the final node's plans.

Usage: ``PYTHONPATH=$PWD python bench/scale_memory.py ENV N SEED [TIME_LIMIT]`` (one JSON line).
"""
import sys, json, time, resource, tracemalloc
import numpy as np
from stlplan.envs import make_env
from stlplan.planners import make_planner
from stlplan.gp import single_threaded_blas
import stlplan.planners.kcbs as kcbs
from stlplan.conflicts import detect_conflicts, common_grid
env, n, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
tl = float(sys.argv[4]) if len(sys.argv) > 4 else 120.0
nodes = []
orig = kcbs._Search._finish_node
def hook(self, node, *a, **k):
    out = orig(self, node, *a, **k); nodes.append(out); return out
kcbs._Search._finish_node = hook
sc = make_env(env, n, seed)
p = make_planner("stlcbot"); p.startup(sc)
with single_threaded_blas():
    r = p.solve(sc, seed=seed, time_limit=tl)
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
plans = {}
cons = {}
cont = 0
for nd in nodes:
    cont += sys.getsizeof(nd.plans) + sys.getsizeof(nd.cons) + sys.getsizeof(nd.group) + sys.getsizeof(nd.lens) \
        + sys.getsizeof(nd.counts) + sys.getsizeof(nd.conflicts) + 64 * len(nd.conflicts) + 200
    for lp in nd.plans:
        plans[id(lp)] = lp
    for cs in nd.cons:
        for c in cs:
            cons[id(c)] = c
pb = sum(lp.t.nbytes + lp.states.nbytes for lp in plans.values())
cb = sum(c.t.nbytes + c.xy.nbytes for c in cons.values())
final = [plans[id(x)] for x in nodes[-1].plans] if nodes else []
grid = common_grid(nodes[-1].plans, sc.dt)
tracemalloc.start()
detect_conflicts(sc, grid=grid); full_peak = tracemalloc.get_traced_memory()[1]; tracemalloc.stop()
tracemalloc.start()
detect_conflicts(sc, grid=grid, involving=[0]); one_peak = tracemalloc.get_traced_memory()[1]; tracemalloc.stop()
tracemalloc.start()
common_grid(nodes[-1].plans, sc.dt); grid_peak = tracemalloc.get_traced_memory()[1]; tracemalloc.stop()
t0 = time.perf_counter(); [detect_conflicts(sc, grid=grid) for _ in range(3)]; tfull = (time.perf_counter() - t0) / 3
t0 = time.perf_counter(); [detect_conflicts(sc, grid=grid, involving=[k]) for k in range(20)]; tone = (time.perf_counter() - t0) / 20
t0 = time.perf_counter(); [common_grid(nodes[-1].plans, sc.dt) for _ in range(5)]; tgrid = (time.perf_counter() - t0) / 5
MB = 2 ** 20
print(json.dumps(dict(env=env, n=n, seed=seed, status=str(r.status), runtime=r.runtime_s, rss_mb=rss, ct_nodes=len(nodes),
    plans=len(plans), plans_mb=pb / MB, constraints=len(cons), constraints_mb=cb / MB, node_containers_mb=cont / MB,
    grid_shape=list(grid[1].shape), grid_mb=grid[1].nbytes / MB, grid_peak_mb=grid_peak / MB,
    detect_all_peak_mb=full_peak / MB, detect_one_peak_mb=one_peak / MB,
    detect_all_s=tfull, detect_one_s=tone, grid_s=tgrid)))
